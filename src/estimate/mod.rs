//! Density estimation from nearby photon rays: irradiance and radiance at surface points,
//! fluence in free space.
//!
//! Every estimator divides the power of the rays found in a neighbourhood by the
//! neighbourhood's cross-section *as seen by each ray*, so that under a constant radiance
//! field it returns the exact irradiance (tested):
//!
//! | estimator | neighbourhood | weight of a ray with cos θ = −d·n |
//! |---|---|---|
//! | [`Estimator::Disc`] | rays crossing the tangent disc of radius r | 1 / (π r²) |
//! | [`Estimator::HalfBall`] | segments meeting the half-ball on the front side | 2 cos θ / (1 + cos θ) / (π r²) |
//! | [`Estimator::Line`] | supporting lines within r of x | cos θ / (π r²) |
//!
//! The half-ball seen from direction θ projects to π r² (1 + cos θ)/2, the tangent disc to
//! π r² cos θ and the cylinder of radius r around a line to π r²; the weights undo those
//! areas. Only rays arriving from the front (d·n < 0) count at a surface.
//! [`fluence`] is the track-length estimate Σ Φ ℓ / V for a ball in free space.

mod surface;
mod volume;

pub use surface::{Kernel, irradiance, radiance_lambertian};
pub use volume::{chord_length, fluence};

/// Which neighbourhood the rays were gathered from, which fixes their normalisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// Tangent-plane disc (the photon-map form over ray crossings); distance = distance
    /// from x to the ray's plane crossing.
    Disc,
    /// Half-ball on the front side; distance = distance from x to the segment.
    HalfBall,
    /// Cylinder around each ray's supporting line; distance = perpendicular distance.
    Line,
}
