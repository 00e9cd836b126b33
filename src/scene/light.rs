use std::collections::HashMap;
use std::f32::consts::PI;

use crate::color::Rgb;
use crate::math::Vec3;
use crate::sampling::Distribution1D;
use crate::scene::Scene;

/// A light from KHR_lights_punctual, placed in the world.
///
/// `color × intensity` is radiant intensity (W·sr⁻¹) for point and spot lights and
/// irradiance (W·m⁻²) for directional lights; no photometric conversion is applied.
#[derive(Clone, Debug, PartialEq)]
pub enum Light {
    /// Emits uniformly in all directions from a point.
    Point {
        /// Node name.
        name: String,
        /// World position, metres.
        position: Vec3,
        /// Radiant intensity, W·sr⁻¹ per channel.
        intensity: Rgb,
    },
    /// A point light restricted to a cone, with glTF's smooth falloff between the inner and
    /// outer cone angles.
    Spot {
        /// Node name.
        name: String,
        /// World position, metres.
        position: Vec3,
        /// Unit axis of the cone (direction of emission: the node's −Z).
        direction: Vec3,
        /// Radiant intensity on the axis, W·sr⁻¹ per channel.
        intensity: Rgb,
        /// Cosine of the inner cone angle (full intensity inside).
        cos_inner: f32,
        /// Cosine of the outer cone angle (zero outside).
        cos_outer: f32,
    },
    /// Parallel light from infinitely far away.
    Directional {
        /// Node name.
        name: String,
        /// Unit direction in which the light travels (the node's −Z).
        direction: Vec3,
        /// Irradiance on a surface facing the light, W·m⁻² per channel.
        irradiance: Rgb,
    },
}

impl Light {
    /// The node name the light hangs on.
    #[must_use]
    pub fn name(&self) -> &str {
        match self {
            Light::Point { name, .. }
            | Light::Spot { name, .. }
            | Light::Directional { name, .. } => name,
        }
    }

    /// Moves the light: world `position` (metres; ignored by directional lights) and unit
    /// emission axis `direction` (ignored by point lights).
    pub fn set_pose(&mut self, position: Vec3, direction: Vec3) {
        match self {
            Light::Point { position: p, .. } => *p = position,
            Light::Spot {
                position: p,
                direction: d,
                ..
            } => {
                *p = position;
                *d = direction;
            }
            Light::Directional { direction: d, .. } => *d = direction,
        }
    }

    /// Sets the emission `color × intensity`: radiant intensity (W·sr⁻¹) of a point or
    /// spot light, irradiance (W·m⁻²) of a directional light, per channel.
    pub fn set_emission(&mut self, emission: Rgb) {
        match self {
            Light::Point { intensity, .. } | Light::Spot { intensity, .. } => {
                *intensity = emission;
            }
            Light::Directional { irradiance, .. } => *irradiance = emission,
        }
    }

    /// glTF's angular attenuation of a spot light for a direction with cosine `cos` to the
    /// axis: `saturate((cos − cos_outer) / (cos_inner − cos_outer))²`.
    #[must_use]
    pub fn spot_falloff(cos: f32, cos_inner: f32, cos_outer: f32) -> f32 {
        let scale = 1.0 / (cos_inner - cos_outer).max(1e-3);
        let a = ((cos - cos_outer) * scale).clamp(0.0, 1.0);
        a * a
    }

    /// Total emitted power, W per channel. Directional lights are taken over the disc that
    /// covers a scene of bounding radius `scene_radius`.
    #[must_use]
    pub fn power(&self, scene_radius: f32) -> Rgb {
        match self {
            Light::Point { intensity, .. } => *intensity * (4.0 * PI),
            Light::Spot {
                intensity,
                cos_inner,
                cos_outer,
                ..
            } => {
                // ∫ falloff dω = 2π [(1 − cos_inner) + (cos_inner − cos_outer) / 3].
                let ci = cos_inner.max(*cos_outer);
                *intensity * (2.0 * PI * ((1.0 - ci) + (ci - cos_outer) / 3.0))
            }
            Light::Directional { irradiance, .. } => {
                *irradiance * (PI * scene_radius * scene_radius)
            }
        }
    }
}

/// One entry of a [`LightSet`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightRef {
    /// Index into [`Scene::punctual_lights`].
    Punctual(u32),
    /// An emissive triangle of an instance.
    Area {
        /// Instance index.
        instance: u32,
        /// Triangle index within the instance's mesh.
        triangle: u32,
    },
}

/// Every light of a scene with a selection distribution proportional to emitted power.
#[derive(Clone, Debug, Default)]
pub struct LightSet {
    /// The lights, punctual first, then emissive triangles in instance order.
    pub lights: Vec<LightRef>,
    /// Power of each light, W per channel.
    pub powers: Vec<Rgb>,
    /// Selection probabilities proportional to the mean channel of `powers`.
    pub distribution: Distribution1D,
    /// World area of each entry (m², 0 for punctual lights).
    pub areas: Vec<f32>,
    area_index: HashMap<(u32, u32), u32>,
    /// Bounding-sphere radius of the scene used for directional-light power, metres.
    pub scene_radius: f32,
    /// Bounding-sphere centre, metres.
    pub scene_center: Vec3,
}

impl LightSet {
    /// Collects the lights of `scene`.
    #[must_use]
    pub fn new(scene: &Scene) -> Self {
        let bounds = scene.bounds();
        let (scene_center, scene_radius) = if bounds.is_empty() {
            (Vec3::ZERO, 1.0)
        } else {
            (bounds.center(), (bounds.diagonal() * 0.5).max(1e-3))
        };
        let mut set = LightSet {
            scene_radius,
            scene_center,
            ..Default::default()
        };
        for (i, light) in scene.punctual_lights.iter().enumerate() {
            set.lights.push(LightRef::Punctual(i as u32));
            set.powers.push(light.power(scene_radius));
            set.areas.push(0.0);
        }
        for (ii, inst) in scene.instances.iter().enumerate() {
            let mesh = &scene.meshes[inst.mesh as usize];
            for (t, &m) in mesh.triangle_materials.iter().enumerate() {
                let mat = &scene.materials[m as usize];
                if !mat.is_emissive() {
                    continue;
                }
                let [a, b, c] = mesh
                    .corners(t)
                    .map(|p| inst.world_from_object.transform_point3(p));
                let area = 0.5 * (b - a).cross(c - a).length();
                let sides = if mat.double_sided { 2.0 } else { 1.0 };
                set.area_index
                    .insert((ii as u32, t as u32), set.lights.len() as u32);
                set.lights.push(LightRef::Area {
                    instance: ii as u32,
                    triangle: t as u32,
                });
                set.powers.push(mat.emission * (PI * area * sides));
                set.areas.push(area);
            }
        }
        set.distribution = Distribution1D::new(set.powers.iter().map(|p| f64::from(p.average())));
        set
    }

    /// Index of the area light on triangle `triangle` of instance `instance`, if emissive.
    #[must_use]
    pub fn area_light_index(&self, instance: u32, triangle: u32) -> Option<u32> {
        self.area_index.get(&(instance, triangle)).copied()
    }

    /// Total emitted power of the scene, W per channel.
    #[must_use]
    pub fn total_power(&self) -> Rgb {
        self.powers.iter().fold(Rgb::BLACK, |a, &p| a + p)
    }

    /// True when nothing emits.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.distribution.total() <= 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spot_power_matches_numeric_integral() {
        let (ci, co) = (0.9f32, 0.6f32);
        let l = Light::Spot {
            name: "s".into(),
            position: Vec3::ZERO,
            direction: Vec3::NEG_Z,
            intensity: Rgb::WHITE,
            cos_inner: ci,
            cos_outer: co,
        };
        let n = 100_000;
        let numeric: f32 = (0..n)
            .map(|i| {
                let c = -1.0 + 2.0 * (i as f32 + 0.5) / n as f32;
                Light::spot_falloff(c, ci, co) * 2.0 * PI * (2.0 / n as f32)
            })
            .sum();
        assert!((l.power(1.0).0[0] - numeric).abs() < 1e-3 * numeric);
    }
}
