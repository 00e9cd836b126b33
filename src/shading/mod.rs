//! What photon tracing and rendering both stand on: the scene made ready to trace
//! ([`PreparedScene`]: BVH and light set), the BSDF of a surface point ([`Bsdf`], with the
//! [`TransportMode`] that says which way light flows) and light sampling for shadow rays
//! ([`sample_light`]).
//!
//! It sits below `photon/`, `dynamic/` and `render/`, so that photon tracing does not
//! depend on the renderer.

mod bsdf;
mod light_sample;
mod prepared;

pub use bsdf::{Bsdf, BsdfSample, TransportMode, fresnel_dielectric};
pub use light_sample::{LightSample, sample_light};
pub use prepared::PreparedScene;
