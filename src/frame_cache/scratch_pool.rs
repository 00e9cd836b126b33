//! Query scratch memory kept between frames, one set per worker.
//!
//! A range query's scratch holds a dedupe stamp per ray slot of the store (8 bytes a
//! slot: 31 MB at 3.85 million rays), allocated on first use. Made afresh for each
//! parallel job of a frame, it cost the large room at 10⁶ paths about 45 ms of page
//! faults a frame; taken from this pool and given back, it is allocated once per worker
//! for the life of the kept frame. Answers never depend on the scratch (a warm kNN start
//! gives the same answer as a cold one), so neither does which set a job gets.

use std::ops::{Deref, DerefMut};
use std::sync::{Mutex, PoisonError};

use crate::raymap::{KnnState, Neighbor, QueryScratch};

/// One worker's scratch for the gather phase.
#[derive(Debug, Default)]
pub(crate) struct GatherScratch {
    /// The rest-radius kNN's state.
    pub rest: KnnState,
    /// The caustic kNN's state.
    pub caustic: KnnState,
    /// The indirect range query's scratch.
    pub range: QueryScratch,
    /// Answers.
    pub found: Vec<Neighbor>,
}

/// Scratch sets not in use.
#[derive(Debug, Default)]
pub(crate) struct ScratchPool(Mutex<Vec<GatherScratch>>);

impl ScratchPool {
    /// A scratch set, given back to the pool when dropped. Its kNN states start cold, as
    /// fresh ones would: a warm start re-scores the previous answer, which came from
    /// another job's samples.
    pub fn take(&self) -> Pooled<'_> {
        let mut scratch = self
            .0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .pop()
            .unwrap_or_default();
        scratch.rest.reset_coherence();
        scratch.caustic.reset_coherence();
        Pooled {
            pool: self,
            scratch: Some(scratch),
        }
    }
}

/// A scratch set out of its pool.
pub(crate) struct Pooled<'a> {
    pool: &'a ScratchPool,
    scratch: Option<GatherScratch>,
}

impl Deref for Pooled<'_> {
    type Target = GatherScratch;
    fn deref(&self) -> &GatherScratch {
        self.scratch.as_ref().expect("held until dropped")
    }
}

impl DerefMut for Pooled<'_> {
    fn deref_mut(&mut self) -> &mut GatherScratch {
        self.scratch.as_mut().expect("held until dropped")
    }
}

impl Drop for Pooled<'_> {
    fn drop(&mut self) {
        if let Some(s) = self.scratch.take() {
            self.pool
                .0
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .push(s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_are_given_back_and_reused() {
        let pool = ScratchPool::default();
        {
            let mut a = pool.take();
            a.found.reserve(100);
            let _b = pool.take();
        }
        assert_eq!(pool.0.lock().unwrap().len(), 2);
        let (a, b) = (pool.take(), pool.take());
        assert!(a.found.capacity().max(b.found.capacity()) >= 100);
        assert!(pool.0.lock().unwrap().is_empty());
    }
}
