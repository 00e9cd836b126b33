//! Telling live keys from stale ones without asking the store when the map knows.
//!
//! A map's references name rays the store may have removed since: removals the map was
//! never told of, and removals it was told of but left in large leaves for later (the
//! deferred set of `patch.rs`). The map counts the removals it was told of; while that
//! count equals [`PathStore::removals`], every referenced key is live except the deferred
//! ones, and queries check a key against the deferred set (a bit in a small array)
//! instead of looking it up in the store (a cache miss into tens of megabytes of rays).

use super::patch::RemovedSet;
use crate::paths::{PathStore, RayKey};

/// How a query knows whether a referenced key is live.
#[derive(Clone, Copy)]
pub(crate) enum Liveness<'a> {
    /// Every referenced key is live.
    All,
    /// Every referenced key is live except those of this set.
    AllBut(&'a RemovedSet),
    /// The store must be asked: it removed rays the map was not told of.
    Store(&'a PathStore),
}

impl Liveness<'_> {
    /// True when every referenced key is live (no check needed).
    #[inline]
    pub(crate) fn all_live(&self) -> bool {
        matches!(self, Liveness::All)
    }

    /// True when the referenced key `key` names a live ray of the store.
    #[inline]
    pub(crate) fn is_live(&self, key: RayKey) -> bool {
        match self {
            Liveness::All => true,
            Liveness::AllBut(gone) => !gone.contains(key),
            Liveness::Store(store) => store.ray(key).is_some(),
        }
    }
}
