use super::PreparedScene;
use crate::color::Rgb;
use crate::math::{Ray, Vec2, Vec3, offset_origin};
use crate::sampling::sample_uniform_triangle;
use crate::scene::{Light, LightRef};

/// A point sampled on a light, as seen from a receiving point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the receiver towards the light.
    pub wi: Vec3,
    /// Distance to the light point, metres (∞ for directional lights).
    pub distance: f32,
    /// Incident radiance (area lights, W·sr⁻¹·m⁻²) or irradiance-like delta contribution
    /// (punctual lights: intensity / distance², W·m⁻²) arriving along `wi`.
    pub li: Rgb,
    /// Solid-angle density including light selection (for delta lights, the selection
    /// probability alone).
    pub pdf: f32,
    /// True for punctual lights (no MIS with BSDF sampling).
    pub is_delta: bool,
    /// The sampled point on the light, metres (unused for directional lights).
    pub point: Vec3,
    /// Unit geometric normal at `point` (zero for punctual lights).
    pub normal: Vec3,
}

/// Picks a light in proportion to its power and samples a point on it as seen from `p`.
/// `u_select` chooses the light, `u` the point. Returns `None` when nothing emits towards
/// `p`.
#[must_use]
pub fn sample_light(scene: &PreparedScene, p: Vec3, u_select: f32, u: Vec2) -> Option<LightSample> {
    let (index, p_select) = scene.lights.distribution.sample(u_select)?;
    let p_select = p_select as f32;
    match scene.lights.lights[index] {
        LightRef::Punctual(i) => match &scene.scene.punctual_lights[i as usize] {
            Light::Point {
                position,
                intensity,
                ..
            } => {
                let d = *position - p;
                let dist2 = d.length_squared();
                (dist2 > 0.0).then(|| LightSample {
                    wi: d / dist2.sqrt(),
                    distance: dist2.sqrt(),
                    li: *intensity / dist2,
                    pdf: p_select,
                    is_delta: true,
                    point: *position,
                    normal: Vec3::ZERO,
                })
            }
            Light::Spot {
                position,
                direction,
                intensity,
                cos_inner,
                cos_outer,
                ..
            } => {
                let d = *position - p;
                let dist2 = d.length_squared();
                if dist2 <= 0.0 {
                    return None;
                }
                let wi = d / dist2.sqrt();
                let falloff = Light::spot_falloff(direction.dot(-wi), *cos_inner, *cos_outer);
                (falloff > 0.0).then(|| LightSample {
                    wi,
                    distance: dist2.sqrt(),
                    li: *intensity * (falloff / dist2),
                    pdf: p_select,
                    is_delta: true,
                    point: *position,
                    normal: Vec3::ZERO,
                })
            }
            Light::Directional {
                direction,
                irradiance,
                ..
            } => Some(LightSample {
                wi: -*direction,
                distance: f32::INFINITY,
                li: *irradiance,
                pdf: p_select,
                is_delta: true,
                point: p - *direction
                    * (2.0 * scene.lights.scene_radius + (p - scene.lights.scene_center).length()),
                normal: Vec3::ZERO,
            }),
        },
        LightRef::Area { instance, triangle } => {
            let b = sample_uniform_triangle(u);
            let si = scene.scene.interaction(instance, triangle, b.x, b.y);
            let d = si.p - p;
            let dist2 = d.length_squared();
            if dist2 <= 0.0 {
                return None;
            }
            let dist = dist2.sqrt();
            let wi = d / dist;
            let li = scene.emitted(&si, -wi);
            let cos_light = si.ng.dot(-wi).abs();
            if li.is_black() || cos_light <= 0.0 {
                return None;
            }
            let area = scene.lights.areas[index];
            Some(LightSample {
                wi,
                distance: dist,
                li,
                pdf: p_select * dist2 / (cos_light * area),
                is_delta: false,
                point: si.p,
                normal: si.ng,
            })
        }
    }
}

impl PreparedScene {
    /// True when nothing blocks the segment between the surface point `p` (geometric normal
    /// `ng`) and the light sample `ls`.
    ///
    /// Both ends are pushed off their surfaces and the direction is recomputed between the
    /// pushed ends: a shadow ray along the original direction from a pushed origin would
    /// meet the light's own plane just before the sampled point.
    #[must_use]
    pub fn unoccluded(&self, p: Vec3, ng: Vec3, ls: &LightSample) -> bool {
        let origin = offset_origin(p, ng, ls.wi);
        if ls.distance.is_infinite() {
            return !self.accel.occluded(&Ray::new(origin, ls.wi));
        }
        let target = if ls.normal == Vec3::ZERO {
            ls.point
        } else {
            offset_origin(ls.point, ls.normal, -ls.wi)
        };
        let d = target - origin;
        let len = d.length();
        if len <= 0.0 {
            return true;
        }
        !self.accel.occluded(&Ray::segment(origin, d / len, len))
    }

    /// Solid-angle density with which [`sample_light`] would pick the point `p_light`
    /// (normal `n_light`) on emissive triangle `triangle` of `instance`, seen from `p`.
    #[must_use]
    pub fn area_light_pdf(
        &self,
        instance: u32,
        triangle: u32,
        p: Vec3,
        p_light: Vec3,
        n_light: Vec3,
    ) -> f32 {
        let Some(index) = self.lights.area_light_index(instance, triangle) else {
            return 0.0;
        };
        let d = p_light - p;
        let dist2 = d.length_squared();
        let cos_light = n_light.dot(d).abs() / dist2.sqrt();
        if cos_light <= 0.0 {
            return 0.0;
        }
        let p_select = self.lights.distribution.pmf(index as usize) as f32;
        p_select * dist2 / (cos_light * self.lights.areas[index as usize])
    }
}
