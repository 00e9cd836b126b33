use std::f32::consts::FRAC_1_PI;

use crate::color::Rgb;
use crate::math::{Frame, Vec2, Vec3};
use crate::sampling::{cosine_hemisphere_pdf, sample_cosine_hemisphere};
use crate::scene::{Material, Scene, SurfaceInteraction};

/// Which quantity a path carries; refraction scales radiance by 1/η² but not power.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    /// Camera paths (radiance).
    Radiance,
    /// Light paths (photon power / importance).
    Importance,
}

/// The scattering function at one surface point (see [`Material`] for the model): a mix
/// of a smooth dielectric, a perfect mirror and a Lambertian lobe.
#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    /// Shading frame; `z` is the shading normal on the front (counter-clockwise) side.
    pub frame: Frame,
    /// Geometric normal, front side.
    pub ng: Vec3,
    /// Base colour (albedo / tint) at the point.
    pub base_color: Rgb,
    /// Lobe weights (dielectric, mirror, diffuse).
    pub weights: [f32; 3],
    /// Index of refraction of the dielectric lobe.
    pub ior: f32,
}

/// A sampled scattering direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// Unit world direction towards the next vertex.
    pub wi: Vec3,
    /// `f · |cos θi| / pdf`: the factor the path throughput is multiplied by.
    pub weight: Rgb,
    /// Solid-angle density of the sample (of the whole mixture; ∞ for delta lobes).
    pub pdf: f32,
    /// True when a delta lobe (mirror or dielectric) was sampled.
    pub is_specular: bool,
    /// True when the sample passed through the surface (refraction).
    pub is_transmission: bool,
}

/// Fresnel reflectance of a smooth dielectric for `cos_i` (> 0) and relative index `eta`
/// (transmitted side over incident side). Returns (F, cos_t); F = 1 at total internal
/// reflection.
#[must_use]
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> (f32, f32) {
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return (1.0, 0.0);
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    (0.5 * (rs * rs + rp * rp), cos_t)
}

impl Bsdf {
    /// The BSDF of material `m` at `si` (base-colour texture applied).
    #[must_use]
    pub fn new(scene: &Scene, m: &Material, si: &SurfaceInteraction) -> Self {
        let mut base_color = m.base_color;
        if let Some(tex) = m.base_color_texture {
            base_color *= scene.textures[tex.texture as usize].sample(si.uv);
        }
        Bsdf {
            frame: Frame::from_normal(si.ns),
            ng: si.ng,
            base_color,
            weights: m.lobe_weights(),
            ior: m.ior,
        }
    }

    /// True when there is a diffuse lobe (so light sampling is useful).
    #[must_use]
    pub fn has_diffuse(&self) -> bool {
        self.weights[2] > 0.0 && !self.base_color.is_black()
    }

    /// The non-delta part of the BSDF value f(wo, wi), sr⁻¹ (zero when wo and wi lie on
    /// different sides of the geometric surface: diffuse reflection never transmits).
    #[must_use]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Rgb {
        if self.ng.dot(wo) * self.ng.dot(wi) <= 0.0 {
            return Rgb::BLACK;
        }
        self.base_color * (self.weights[2] * FRAC_1_PI)
    }

    /// Solid-angle density with which [`Bsdf::sample`] produces the non-delta direction wi.
    #[must_use]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if self.ng.dot(wo) * self.ng.dot(wi) <= 0.0 {
            return 0.0;
        }
        let n = self.side_normal(wo);
        self.weights[2] * cosine_hemisphere_pdf(n.dot(wi))
    }

    /// Shading normal flipped to the side of `wo` (scattering is two-sided).
    #[must_use]
    pub fn side_normal(&self, wo: Vec3) -> Vec3 {
        if self.ng.dot(wo) >= 0.0 {
            self.frame.z
        } else {
            -self.frame.z
        }
    }

    /// Samples wi given wo with uniform numbers `u_lobe` (lobe choice) and `u` (direction).
    #[must_use]
    pub fn sample(
        &self,
        wo: Vec3,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        let front = self.ng.dot(wo) >= 0.0;
        let n = self.side_normal(wo);
        let [wt, wm, _] = self.weights;
        if u_lobe < wt {
            // Smooth dielectric: reflect with probability F, else refract.
            let u_fresnel = u_lobe / wt;
            let cos_i = n.dot(wo).max(1e-8);
            let eta = if front { self.ior } else { 1.0 / self.ior };
            let (f, cos_t) = fresnel_dielectric(cos_i, eta);
            if u_fresnel < f {
                let wi = 2.0 * cos_i * n - wo;
                return Some(BsdfSample {
                    wi,
                    weight: Rgb::WHITE,
                    pdf: f32::INFINITY,
                    is_specular: true,
                    is_transmission: false,
                });
            }
            let wi = (-wo / eta + (cos_i / eta - cos_t) * n).normalize();
            let scale = match mode {
                TransportMode::Radiance => 1.0 / (eta * eta),
                TransportMode::Importance => 1.0,
            };
            return Some(BsdfSample {
                wi,
                weight: self.base_color * scale,
                pdf: f32::INFINITY,
                is_specular: true,
                is_transmission: true,
            });
        }
        if u_lobe < wt + wm {
            let wi = 2.0 * n.dot(wo) * n - wo;
            if self.ng.dot(wi) * self.ng.dot(wo) <= 0.0 {
                return None;
            }
            return Some(BsdfSample {
                wi,
                weight: self.base_color,
                pdf: f32::INFINITY,
                is_specular: true,
                is_transmission: false,
            });
        }
        // Lambertian: cosine-weighted around the shading normal on wo's side.
        let local = sample_cosine_hemisphere(u);
        let frame = Frame::from_normal(n);
        let wi = frame.to_world(local);
        if self.ng.dot(wi) * self.ng.dot(wo) <= 0.0 || local.z <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi,
            // f cos / pdf = (w_d ρ/π) cos / (w_d cos/π) = ρ.
            weight: self.base_color,
            pdf: self.weights[2] * cosine_hemisphere_pdf(local.z),
            is_specular: false,
            is_transmission: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresnel_limits() {
        // Normal incidence: ((η−1)/(η+1))².
        let (f, _) = fresnel_dielectric(1.0, 1.5);
        assert!((f - 0.04).abs() < 1e-6);
        // Total internal reflection beyond the critical angle from inside glass.
        let (f, _) = fresnel_dielectric(0.5, 1.0 / 1.5);
        assert_eq!(f, 1.0);
        // Grazing incidence reflects everything.
        let (f, _) = fresnel_dielectric(1e-6, 1.5);
        assert!(f > 0.999);
    }

    fn lambert(albedo: f32) -> Bsdf {
        Bsdf {
            frame: Frame::from_normal(Vec3::Y),
            ng: Vec3::Y,
            base_color: Rgb::splat(albedo),
            weights: [0.0, 0.0, 1.0],
            ior: 1.5,
        }
    }

    #[test]
    fn lambert_sample_weight_matches_eval_over_pdf() {
        let b = lambert(0.7);
        let wo = Vec3::new(0.3, 0.9, 0.1).normalize();
        let mut rng = crate::sampling::CounterRng::new(crate::sampling::Domain::Misc, 1, 0, 0);
        for _ in 0..1000 {
            let s = b
                .sample(wo, 0.5, rng.next_2d(), TransportMode::Radiance)
                .unwrap();
            let f = b.eval(wo, s.wi);
            let expect = f * (s.wi.y.abs() / s.pdf);
            assert!((expect.0[0] - s.weight.0[0]).abs() < 1e-4);
            assert!((b.pdf(wo, s.wi) - s.pdf).abs() < 1e-4);
        }
    }

    #[test]
    fn refraction_obeys_snell_and_energy_is_conserved() {
        let b = Bsdf {
            weights: [1.0, 0.0, 0.0],
            base_color: Rgb::WHITE,
            ..lambert(1.0)
        };
        let wo = Vec3::new(0.6, 0.8, 0.0);
        let (f, _) = fresnel_dielectric(0.8, 1.5);
        let refl = b
            .sample(wo, 0.5 * f, Vec2::ZERO, TransportMode::Importance)
            .unwrap();
        assert!(!refl.is_transmission && (refl.wi - Vec3::new(-0.6, 0.8, 0.0)).length() < 1e-5);
        let refr = b
            .sample(wo, 0.999, Vec2::ZERO, TransportMode::Importance)
            .unwrap();
        assert!(refr.is_transmission);
        // sin θt = sin θi / η.
        assert!((refr.wi.x.abs() - 0.6 / 1.5).abs() < 1e-5 && refr.wi.y < 0.0);
        assert_eq!(refr.weight, Rgb::WHITE);
    }
}
