//! Incremental re-rendering: the camera side of a frame kept for the next one, so that a
//! frame costs what the edits since touched.
//!
//! For each pixel sample a [`FrameCache`] keeps its first diffuse point (through any
//! specular chain), the emission seen on the way, direct light by a shadow ray, and its two
//! density estimates with the regions they gathered from. An edit dirties the samples
//! whose camera path or shadow ray meets a moved object's swept box (or ends on a changed
//! material), every sample's direct light when a light changes, and the density terms
//! whose gather region a changed ray may enter (each test conservative: it may re-do a
//! term that did not change, never keep one that did) — found by a reverse query of the
//! changed rays against the samples' gather balls, so its cost grows with the changed
//! rays, not with the pixels.
//!
//! The indirect estimate is additive: a radius fixed per point by the photon paths of the
//! scene as loaded ([`RestRadius`]) and an exact integer sum of the rays within it
//! ([`ExactSum`]), so adding and subtracting changed rays gives the from-scratch value
//! bit for bit. Caustics keep a per-frame kNN capped at that radius, re-queried where a
//! changed caustic ray can enter it. A frame therefore equals the same frame rendered
//! from scratch in a fresh process.
//!
//! This stage sits above `photon/`, `raymap/`, `estimate/` and `render/`, and below the
//! engine, which feeds it the changes of each update.

mod changes;
mod exact_sum;
mod frame;
mod gather;
mod kept_sample;
mod regions;
mod rest_radius;
mod scratch_pool;
mod shade;

pub use changes::FrameChanges;
pub use exact_sum::{ExactSum, Quantum, add_units};
pub(crate) use frame::FrameInputs;
pub use frame::{FrameCache, FrameStats};
pub(crate) use gather::GatherRule;
pub use rest_radius::RestRadius;
