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

impl RayKey {
    /// The key's slot index: the low half of its bits, where slotmap 1.1 keeps it (checked
    /// by a test in `raymap/scratch.rs`). Indexes dense per-slot arrays.
    #[inline]
    #[must_use]
    pub(crate) fn slot(self) -> usize {
        (slotmap::Key::data(&self).as_ffi() & 0xffff_ffff) as usize
    }

    /// The key's slot version: the high half of its bits (odd, so never 0, for a key a
    /// slotmap handed out).
    #[inline]
    #[must_use]
    pub(crate) fn version(self) -> u32 {
        (slotmap::Key::data(&self).as_ffi() >> 32) as u32
    }
}
