//! Rendering: camera rays, visible points, the reference path tracer and the density
//! renderer over the photon maps, over image tiles in parallel. BSDFs, light sampling and
//! the prepared scene live below, in [`crate::shading`].
//!
//! Every pixel sample draws its random numbers from a [`crate::sampling::CounterRng`]
//! keyed by (seed, pixel, sample index) and pixels are summed in a fixed order, so images
//! are bit-identical whatever the thread count.

mod density;
mod density_cache;
mod density_render;
mod film;
mod geometry_aov;
mod path;
mod visible;

pub use density::{
    DensityMaps, DensitySettings, DensitySource, DensityStats, Neighbourhood, front_normal,
    is_caustic, is_global,
};
pub use density_cache::DensityCache;
pub use density_render::render_density;
pub use film::{RenderSettings, RenderStats, render_image};
pub use geometry_aov::geometry_aov;
pub use path::PathTracer;
pub use visible::{
    CameraPath, VisiblePoint, first_diffuse_hit, pixels_in_tile_order, trace_camera_path,
    visible_points,
};
