//! Incremental updates of the photon paths and the ray map when a scene changes.
//!
//! An update takes the scene the paths were traced in, the edits since (moved, added and
//! removed objects, changed materials and lights) and makes the [`PathStore`] equal — ray
//! for ray and bit for bit — to a full retrace of the edited scene with the same seed,
//! while reshooting only the paths the edits touch.
//!
//! # The algorithm
//! 1. **Accelerator.** Moved instances move their leaf of the top-level BVH; when
//!    instances are added or removed the top level is rebuilt (new meshes get their own
//!    BVH). The light set is rebuilt.
//! 2. **Search.** Each changed object's *swept box* — its old world bounds ∪ its new ones
//!    (an added object has only new bounds, a removed one only old), grown by a small
//!    margin — is a box query on the ray map. Rays outside the map's root box are not
//!    indexed, so when a swept box leaves the root box every stored ray is a candidate
//!    instead (`scan_fallbacks` in [`UpdateStats`]).
//! 3. **Exact test.** A candidate ray is affected when it ended on the object in its old
//!    pose (`end_instance`), or when its segment — to a hair past its end, so that ties
//!    are caught — hits the object in its new pose anywhere (an any-hit test of the
//!    single instance).
//!    A ray that ended on a triangle whose material changed makes its path reshoot from
//!    the next bounce (the scattering there changes). When the light set changed, the
//!    emission of the paths that may emit differently is evaluated again (every path when
//!    the light list or its power distribution changed in any bit — one emission sample
//!    per path, no ray casts — else only the paths of the edited lights): a path whose
//!    emitted ray differs in any bit is reshot whole.
//! 4. **Reshoot.** Each affected path is cut at its first affected ray `b` and the
//!    suffix reshot with the path's own random streams ([`crate::photon::retrace_from`]
//!    from ray `b − 1`, or the whole path when `b = 0`).
//! 5. **Patch.** The removed rays are removed from the ray map and the new ones
//!    inserted; the map is started afresh only when most of the rays were replaced or
//!    the scene grew out of its root box.
//!
//! # Why it is exact
//! A ray's hit depends only on the instances its segment meets: the closest hit is the
//! smallest `(t, instance index)` over instances, each instance's hit a function of its
//! own mesh BVH and transform ([`crate::accel::SceneAccel::intersect`]) — not of the
//! top-level tree's shape, which differs between a moved and a freshly built BVH. So a ray
//! neither ending on a changed object nor meeting one in its new pose has the same hit in
//! the edited scene; with its vertex material unchanged, the same scattering; and its
//! path, drawing random numbers keyed by (seed, path, bounce) only, the same next ray.
//! Every ray the tests do not mark therefore reappears bit for bit in a full retrace,
//! and reshot suffixes are exactly the full retrace's rays. Being conservative (marking
//! more than needed) costs time, never exactness. The "full retrace" this equals is
//! [`crate::photon::trace_photons`] over `PreparedScene::new` of the edited scene.
//!
//! Instance indices shift down after a removal; the stored rays' `end_instance` is
//! renumbered (a pass over every ray), as a full retrace would number them.

pub mod changes;
mod cuts;
mod emission;
pub(crate) mod reshoot;
mod search;
pub mod stats;
mod update;
pub mod validate;

pub use changes::{ObjectChange, SceneChanges};
pub(crate) use search::{object_boxes, swept_box};
pub use stats::{CrossCheck, FrameTimeTails, UpdateStats};
pub(crate) use update::{StoreDelta, UpdateTarget, update};

#[cfg(doc)]
use crate::paths::PathStore;
