use std::f32::consts::PI;

use crate::color::Rgb;
use crate::estimate::Estimator;
use crate::math::Vec3;
use crate::paths::StoredRay;

/// Radial kernel over the neighbourhood's cross-section, normalised to integrate to one
/// over a disc of radius r.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kernel {
    /// Constant 1 / (π r²).
    #[default]
    Box,
    /// Epanechnikov, 2 / (π r²) · (1 − s²/r²).
    Epanechnikov,
}

impl Kernel {
    /// Weight of a ray at cross-section distance `s` in a neighbourhood of radius `r`, m⁻².
    #[must_use]
    pub fn weight(self, s: f32, r: f32) -> f32 {
        if s > r {
            return 0.0;
        }
        let area = PI * r * r;
        match self {
            Kernel::Box => 1.0 / area,
            Kernel::Epanechnikov => 2.0 / area * (1.0 - (s * s) / (r * r)),
        }
    }
}

/// Irradiance (W·m⁻²) at point `x` with unit normal `n` from `rays`, each given with its
/// distance under the estimator's metric, gathered within radius `r` (metres).
///
/// Rays that do not arrive from the front (d·n ≥ 0) are ignored. The half-ball estimator
/// supports only the box kernel (its cross-section is not a disc).
#[must_use]
pub fn irradiance<'a>(
    rays: impl IntoIterator<Item = (&'a StoredRay, f32)>,
    x: Vec3,
    n: Vec3,
    r: f32,
    estimator: Estimator,
    kernel: Kernel,
) -> Rgb {
    debug_assert!(x.is_finite() && (n.length() - 1.0).abs() < 1e-3 && r > 0.0);
    let mut sum = Rgb::BLACK;
    for (ray, s) in rays {
        let cos = -ray.dir.dot(n);
        if cos <= 0.0 {
            continue;
        }
        let w = match estimator {
            Estimator::Disc => kernel.weight(s, r),
            Estimator::HalfBall => {
                if s > r {
                    0.0
                } else {
                    2.0 * cos / (1.0 + cos) / (PI * r * r)
                }
            }
            Estimator::Line => cos * kernel.weight(s, r),
        };
        sum += ray.power * w;
    }
    sum
}

/// Outgoing radiance (W·sr⁻¹·m⁻²) of a Lambertian surface with albedo `albedo` lit by
/// irradiance `e`: ρ/π · E.
#[must_use]
pub fn radiance_lambertian(albedo: Rgb, e: Rgb) -> Rgb {
    albedo * e * (1.0 / PI)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_integrate_to_one_over_the_disc() {
        for k in [Kernel::Box, Kernel::Epanechnikov] {
            let r = 0.7;
            let n = 10_000;
            // ∫ w(s) 2π s ds over [0, r] by the midpoint rule.
            let total: f32 = (0..n)
                .map(|i| {
                    let s = (i as f32 + 0.5) / n as f32 * r;
                    k.weight(s, r) * 2.0 * PI * s * (r / n as f32)
                })
                .sum();
            assert!((total - 1.0).abs() < 1e-3, "{k:?}: {total}");
        }
    }
}
