//! The copy of a ray that a leaf holds.
//!
//! A leaf stores each referenced ray's indexed segment next to its key, so a query scans
//! its leaves' references contiguously instead of looking every key up in the store (52
//! bytes per ray, in random order). The store stays the source of truth: a key is checked
//! against the store only when its ray is about to enter an answer, which rejects stale
//! keys; a live key's ray never changes, so its copy stays exact.

use super::geometry::Seg;
use crate::paths::RayKey;

/// One leaf reference: the ray's key and its indexed segment, exactly as
/// [`super::RayMap::indexed_interval`] computes it from the store.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct LeafRay {
    /// The ray's indexed segment.
    pub seg: Seg,
    /// The ray.
    pub key: RayKey,
}
