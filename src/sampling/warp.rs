//! Warps from the unit square to geometric domains, each with its pdf.
//!
//! Directions are in a local frame whose +Z is the surface normal.

use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};

/// Uniform point on the unit disc (concentric mapping, Shirley & Chiu).
#[must_use]
pub fn sample_concentric_disc(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o == Vec2::ZERO {
        return Vec2::ZERO;
    }
    let (r, theta) = if o.x.abs() > o.y.abs() {
        (o.x, PI / 4.0 * (o.y / o.x))
    } else {
        (o.y, PI / 2.0 - PI / 4.0 * (o.x / o.y))
    };
    r * Vec2::new(theta.cos(), theta.sin())
}

/// Cosine-weighted direction on the +Z hemisphere; pdf [`cosine_hemisphere_pdf`] (sr⁻¹).
#[must_use]
pub fn sample_cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = sample_concentric_disc(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// Density of [`sample_cosine_hemisphere`] for a direction with `cos θ = cos_theta`.
#[must_use]
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// Uniform direction on the unit sphere; pdf `1 / 4π`.
#[must_use]
pub fn sample_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Density of [`sample_uniform_sphere`] (sr⁻¹).
pub const UNIFORM_SPHERE_PDF: f32 = 0.25 * FRAC_1_PI;

/// Uniform direction inside the cone `cos θ ≥ cos_max` around +Z; pdf
/// `1 / (2π (1 − cos_max))`.
#[must_use]
pub fn sample_uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    let z = 1.0 - u.x * (1.0 - cos_max);
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Uniform barycentric coordinates `(b1, b2)` on a triangle (point = (1−b1−b2)·p0 + b1·p1 +
/// b2·p2), by the low-distortion square-to-triangle map of Heitz 2019.
#[must_use]
pub fn sample_uniform_triangle(u: Vec2) -> Vec2 {
    let (b0, b1);
    if u.x < u.y {
        b0 = u.x / 2.0;
        b1 = u.y - b0;
    } else {
        b1 = u.y / 2.0;
        b0 = u.x - b1;
    }
    Vec2::new(b1, 1.0 - b0 - b1)
}

/// The power heuristic (β = 2) weight of a sample drawn with density `pdf_a` when the other
/// strategy has density `pdf_b` (both with one sample).
#[must_use]
pub fn power_heuristic(pdf_a: f32, pdf_b: f32) -> f32 {
    let (a, b) = (pdf_a * pdf_a, pdf_b * pdf_b);
    if a.is_infinite() {
        return 1.0;
    }
    if a + b == 0.0 { 0.0 } else { a / (a + b) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{CounterRng, Domain};

    fn chi_square_cosine(bins_theta: usize, bins_phi: usize, n: usize) -> f64 {
        // Compares histogram counts of cos-weighted samples with the analytic integral of
        // cos θ / π over each (cos θ, φ) bin: P = (c0² − c1²)/2 · Δφ/π.
        let mut rng = CounterRng::new(Domain::Misc, 3, 0, 0);
        let mut hist = vec![0usize; bins_theta * bins_phi];
        for _ in 0..n {
            let d = sample_cosine_hemisphere(rng.next_2d());
            let ti = ((1.0 - d.z) * bins_theta as f32).min(bins_theta as f32 - 1.0) as usize;
            let phi = d.y.atan2(d.x).rem_euclid(2.0 * PI);
            let pi_ = ((phi / (2.0 * PI)) * bins_phi as f32).min(bins_phi as f32 - 1.0) as usize;
            hist[ti * bins_phi + pi_] += 1;
        }
        let mut chi2 = 0.0;
        for ti in 0..bins_theta {
            let c0 = 1.0 - ti as f64 / bins_theta as f64;
            let c1 = 1.0 - (ti + 1) as f64 / bins_theta as f64;
            let p = (c0 * c0 - c1 * c1) / 2.0 * (2.0 / bins_phi as f64);
            for pi_ in 0..bins_phi {
                let e = p * n as f64;
                let o = hist[ti * bins_phi + pi_] as f64;
                chi2 += (o - e) * (o - e) / e;
            }
        }
        chi2
    }

    #[test]
    fn cosine_hemisphere_passes_chi_square() {
        // 10×10 bins, 99 degrees of freedom: the 0.999 quantile is about 148.
        let chi2 = chi_square_cosine(10, 10, 200_000);
        assert!(chi2 < 148.0, "chi2 = {chi2}");
    }

    #[test]
    fn triangle_samples_stay_inside_and_are_uniform() {
        let mut rng = CounterRng::new(Domain::Misc, 4, 0, 0);
        let n = 100_000;
        let mut below = 0;
        for _ in 0..n {
            let b = sample_uniform_triangle(rng.next_2d());
            assert!(b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 + 1e-6);
            // The sub-triangle b1 + b2 < 1/2 holds a quarter of the area.
            if b.x + b.y < 0.5 {
                below += 1;
            }
        }
        let f = below as f64 / n as f64;
        assert!((f - 0.25).abs() < 0.01, "{f}");
    }

    #[test]
    fn sphere_and_cone_samples_are_unit_and_in_range() {
        let mut rng = CounterRng::new(Domain::Misc, 5, 0, 0);
        let mut mean = Vec3::ZERO;
        for _ in 0..10_000 {
            let d = sample_uniform_sphere(rng.next_2d());
            assert!((d.length() - 1.0).abs() < 1e-4);
            mean += d;
            let c = sample_uniform_cone(rng.next_2d(), 0.8);
            assert!(c.z >= 0.8 - 1e-6 && (c.length() - 1.0).abs() < 1e-4);
        }
        assert!((mean / 10_000.0).length() < 0.03);
    }
}
