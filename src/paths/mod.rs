//! Photon paths kept as sequences of rays: data only, no tracing.
//!
//! A [`PathStore`] holds every ray of every photon path in a slotmap (stable generational
//! [`RayKey`]s) and, per path, the ordered keys of its rays. Structures that index rays
//! (the ray map, the baselines) store `RayKey`s; a key whose ray was removed is detected
//! because the slotmap rejects it.

mod store;
mod stored_ray;

pub use store::{PathKeys, PathStore, PhotonPath, StoreDifference};
pub use stored_ray::{RayFlags, StoredRay};

slotmap::new_key_type! {
    /// Stable handle of a stored ray; stale once the ray is removed.
    pub struct RayKey;
}
