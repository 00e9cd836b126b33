use std::f32::consts::PI;

use crate::color::Rgb;
use crate::math::Vec3;
use crate::paths::StoredRay;

/// Length (metres) of the part of `ray`'s segment inside the ball of radius `r` around `x`.
#[must_use]
pub fn chord_length(ray: &StoredRay, x: Vec3, r: f32) -> f32 {
    // Solve |o + t d − x|² = r² for t, then clip to the segment.
    let oc = ray.origin - x;
    let b = oc.dot(ray.dir);
    let c = oc.length_squared() - r * r;
    let disc = b * b - c;
    if disc <= 0.0 {
        return 0.0;
    }
    let h = disc.sqrt();
    let t0 = (-b - h).max(0.0);
    let t1 = (-b + h).min(ray.length);
    (t1 - t0).max(0.0)
}

/// Fluence (W·m⁻²) at `x` in free space by the track-length estimate Σ Φ ℓ / V over the
/// rays meeting the ball of radius `r` (metres), V = 4/3 π r³.
#[must_use]
pub fn fluence<'a>(rays: impl IntoIterator<Item = &'a StoredRay>, x: Vec3, r: f32) -> Rgb {
    let volume = 4.0 / 3.0 * PI * r * r * r;
    rays.into_iter().fold(Rgb::BLACK, |acc, ray| {
        acc + ray.power * chord_length(ray, x, r)
    }) / volume
}
