//! Photon emission: choosing a light and sampling the first ray of a path.
//!
//! Every emitted photon of a light `l` carries the same power
//! `Φ_l / (N · p_l)`, where `Φ_l` is the light's total power ([`LightSet::powers`]), `N`
//! the number of paths of the scene and `p_l` its selection probability (proportional to
//! the mean channel of `Φ_l`). The per-type estimators below all reduce to this constant
//! because each light is sampled exactly in proportion to what it emits:
//!
//! | light | position | direction | weight `L cos / (pdf_pos · pdf_dir)` = `Φ_l` |
//! |---|---|---|---|
//! | area (triangle, area `A`) | uniform, `1/A` | cosine about the emitting face, `cos/π`; a double-sided emitter picks its face with probability ½ | `L_e π A` (× 2 if double-sided) |
//! | point | — | uniform sphere, `1/4π` | `4π I` |
//! | spot | — | proportional to glTF's falloff inside the outer cone (see [`sample_spot_cos`]) | `2π I [(1 − cos_i) + (cos_i − cos_o)/3]` |
//! | directional | uniform on a disc of radius `R` (the scene's bounding sphere) perpendicular to the direction, outside the sphere, `1/πR²` | the light's direction (delta) | `E π R²` |
//!
//! So `E[Σ_i power_i] = Σ_l p_l · N · Φ_l / (N p_l) = Σ_l Φ_l =` [`LightSet::total_power`].

use std::f32::consts::PI;

use crate::color::Rgb;
use crate::math::{Frame, Vec2, Vec3, offset_origin};
use crate::sampling::{
    CounterRng, Domain, sample_concentric_disc, sample_cosine_hemisphere, sample_uniform_sphere,
    sample_uniform_triangle,
};
use crate::scene::{Light, LightRef, LightSet};
use crate::shading::PreparedScene;

/// The first ray of a photon path, before it is traced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Emission {
    /// Index of the chosen light in [`LightSet::lights`].
    pub light: u32,
    /// Ray origin, metres (pushed off the surface for area lights).
    pub origin: Vec3,
    /// Unit direction of travel.
    pub dir: Vec3,
    /// Power the photon carries, W per channel: `Φ_light / (N · p_light)`.
    pub power: Rgb,
}

/// Distance, in bounding radii, from the scene centre to the disc that directional-light
/// photons start on (just outside the bounding sphere).
pub const DIRECTIONAL_DISC_DISTANCE: f32 = 1.01;

/// Emits photon `index` of `photons` paths: picks a light with the [`LightSet`]
/// distribution and samples a ray leaving it. Draws only from the path's bounce-0 stream
/// `CounterRng::new(Domain::Photon, seed, index, 0)`, in the fixed order: light choice (1),
/// position (2), direction (2), face of a double-sided emitter (1).
///
/// Returns `None` when the scene has no light with non-zero power.
#[must_use]
pub fn emit_photon(scene: &PreparedScene, seed: u64, photons: u32, index: u32) -> Option<Emission> {
    let mut rng = CounterRng::new(Domain::Photon, seed, u64::from(index), 0);
    let u_select = rng.next_f32();
    let u_pos = rng.next_2d();
    let u_dir = rng.next_2d();
    let u_side = rng.next_f32();
    let lights = &scene.lights;
    let (l, p_select) = lights.distribution.sample(u_select)?;
    // Φ_l / (N p_l), computed in f64 so tiny selection probabilities keep their precision.
    let scale = (1.0 / (f64::from(photons.max(1)) * p_select)) as f32;
    let (origin, dir, phi) = match lights.lights[l] {
        LightRef::Area { instance, triangle } => {
            let b = sample_uniform_triangle(u_pos);
            let si = scene.scene.interaction(instance, triangle, b.x, b.y);
            let m = &scene.scene.materials[si.material as usize];
            let (n, sides) = if m.double_sided {
                (if u_side < 0.5 { si.ng } else { -si.ng }, 2.0)
            } else {
                (si.ng, 1.0)
            };
            let dir = Frame::from_normal(n)
                .to_world(sample_cosine_hemisphere(u_dir))
                .normalize();
            // L_e cos θ / (pdf_area · pdf_dir · p_side) = L_e cos θ / ((1/A)(cos θ/π)(1/sides)).
            let phi = m.emission * (PI * lights.areas[l] * sides);
            (offset_origin(si.p, n, dir), dir, phi)
        }
        LightRef::Punctual(i) => match &scene.scene.punctual_lights[i as usize] {
            light @ Light::Point { position, .. } => {
                (*position, sample_uniform_sphere(u_dir), light.power(0.0))
            }
            light @ Light::Spot {
                position,
                direction,
                cos_inner,
                cos_outer,
                ..
            } => {
                let local = sample_spot_direction(u_dir, *cos_inner, *cos_outer);
                let dir = Frame::from_normal(*direction).to_world(local).normalize();
                (*position, dir, light.power(0.0))
            }
            light @ Light::Directional { direction, .. } => {
                let origin = directional_origin(lights, *direction, u_pos);
                (origin, *direction, light.power(lights.scene_radius))
            }
        },
    };
    Some(Emission {
        light: l as u32,
        origin,
        dir,
        power: phi * scale,
    })
}

/// Start point of a directional-light photon: uniform on the disc of radius
/// `scene_radius` centred on the scene's bounding sphere, perpendicular to `direction`,
/// [`DIRECTIONAL_DISC_DISTANCE`] radii upstream of the centre (outside the sphere).
#[must_use]
pub fn directional_origin(lights: &LightSet, direction: Vec3, u: Vec2) -> Vec3 {
    let frame = Frame::from_normal(direction);
    let d = sample_concentric_disc(u) * lights.scene_radius;
    lights.scene_center - direction * (DIRECTIONAL_DISC_DISTANCE * lights.scene_radius)
        + frame.x * d.x
        + frame.y * d.y
}

/// Cosine to the axis of a spot-light direction sampled in proportion to glTF's falloff
/// `saturate((cos − cos_o)/(cos_i − cos_o))²` (per solid angle): with probability
/// `(1 − cos_i) / M` uniformly inside the inner cone, else in the ring between the cones
/// with density `∝ (cos − cos_o)²`, inverted as `cos_o + (cos_i − cos_o) ∛v`;
/// `M = (1 − cos_i) + (cos_i − cos_o)/3`. `u` in [0, 1). As [`Light::power`], a cone with
/// `cos_inner < cos_outer` is treated as `cos_inner = cos_outer` (a hard cone).
///
/// The falloff evaluated by [`Light::spot_falloff`] widens rings narrower than 1e-3 in
/// cosine to 1e-3; like [`Light::power`], this sampler uses the exact (narrow) ring.
#[must_use]
pub fn sample_spot_cos(u: f32, cos_inner: f32, cos_outer: f32) -> f32 {
    let ci = cos_inner.max(cos_outer);
    let inner = 1.0 - ci;
    let ring = (ci - cos_outer) / 3.0;
    let t = u * (inner + ring);
    if t < inner || ring <= 0.0 {
        (1.0 - t).max(ci)
    } else {
        let v = ((t - inner) / ring).clamp(0.0, 1.0);
        (cos_outer + (ci - cos_outer) * v.cbrt()).min(ci)
    }
}

/// A spot-light direction in the light's local frame (+Z = axis), distributed in
/// proportion to the falloff (see [`sample_spot_cos`]); uniform in azimuth.
#[must_use]
pub fn sample_spot_direction(u: Vec2, cos_inner: f32, cos_outer: f32) -> Vec3 {
    let z = sample_spot_cos(u.x, cos_inner, cos_outer);
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spot_cos_follows_the_falloff() {
        // Histogram of the sampled cosine against ∫ falloff dcos over each bin.
        let (ci, co) = (0.9f32, 0.6f32);
        let bins = 40;
        let n = 400_000;
        let mut hist = vec![0usize; bins];
        let mut rng = CounterRng::new(Domain::Misc, 11, 0, 0);
        for _ in 0..n {
            let c = sample_spot_cos(rng.next_f32(), ci, co);
            assert!((co..=1.0).contains(&c), "{c}");
            let b = (((c - co) / (1.0 - co)) * bins as f32).min(bins as f32 - 1.0) as usize;
            hist[b] += 1;
        }
        let total = 2.0 * PI * ((1.0 - ci) + (ci - co) / 3.0);
        let mut chi2 = 0.0;
        for (b, &count) in hist.iter().enumerate() {
            let (c0, c1) = (
                co + (1.0 - co) * b as f32 / bins as f32,
                co + (1.0 - co) * (b + 1) as f32 / bins as f32,
            );
            let steps = 200;
            let integral: f32 = (0..steps)
                .map(|k| {
                    let c = c0 + (c1 - c0) * (k as f32 + 0.5) / steps as f32;
                    Light::spot_falloff(c, ci, co) * 2.0 * PI * (c1 - c0) / steps as f32
                })
                .sum();
            let expect = f64::from(integral / total) * n as f64;
            chi2 += (count as f64 - expect).powi(2) / expect;
        }
        // 39 degrees of freedom: the 0.999 quantile is about 72.
        assert!(chi2 < 72.0, "chi2 = {chi2}");
    }

    #[test]
    fn hard_and_degenerate_cones() {
        for u in [0.0, 0.3, 0.999_999] {
            let c = sample_spot_cos(u, 0.8, 0.8);
            assert!((0.8..=1.0).contains(&c));
            // Inverted angles are a hard cone at the outer angle.
            let c = sample_spot_cos(u, 0.5, 0.8);
            assert!((0.8..=1.0).contains(&c));
        }
        let d = sample_spot_direction(Vec2::new(0.7, 0.2), 0.9, 0.6);
        assert!((d.length() - 1.0).abs() < 1e-5);
    }
}
