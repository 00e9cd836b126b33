//! Rendering: camera rays, BSDFs, direct lighting and the reference path tracer, over
//! image tiles in parallel.
//!
//! Every pixel sample draws its random numbers from a [`crate::sampling::CounterRng`]
//! keyed by (seed, pixel, sample index) and pixels are summed in a fixed order, so images
//! are bit-identical whatever the thread count.

mod bsdf;
mod density;
mod density_cache;
mod density_render;
mod direct;
mod film;
mod geometry_aov;
mod path;
mod prepared;
mod visible;

pub use bsdf::{Bsdf, BsdfSample, TransportMode};
pub use density::{DensityMaps, DensitySettings, DensitySource, DensityStats, Neighbourhood};
pub use density_cache::DensityCache;
pub use density_render::render_density;
pub use direct::{LightSample, sample_light};
pub use film::{RenderSettings, RenderStats, render_image};
pub use geometry_aov::geometry_aov;
pub use path::PathTracer;
pub use prepared::PreparedScene;
pub use visible::{VisiblePoint, first_diffuse_hit, pixels_in_tile_order, visible_points};
