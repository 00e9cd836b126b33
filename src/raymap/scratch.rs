//! Reusable per-query state of range queries: the dedupe stamps of rays met in several
//! leaves, the traversal stack and the per-query counters.

use crate::paths::RayKey;

/// Counters of the last query made with a [`QueryScratch`] or [`super::KnnState`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueryStats {
    /// Nodes entered (interior and leaves).
    pub nodes_visited: u32,
    /// Leaf references whose metric was evaluated (including stale keys and duplicates).
    pub rays_tested: u32,
    /// Distinct live rays that passed the metric test and were looked up in the store
    /// (kNN: offered as candidates; range: reported).
    pub rays_scored: u32,
    /// Leaves split by this query (always 0 for frozen queries).
    pub splits: u32,
}

/// Reusable scratch memory for range queries; once warmed up (its stamp array as large as
/// the store's slot count) a query allocates nothing. One per thread.
#[derive(Clone, Debug, Default)]
pub struct QueryScratch {
    /// Per ray slot: (query stamp << 32 | key version) of the last meeting.
    stamps: Vec<u64>,
    /// Stamp of the current query.
    stamp: u32,
    /// DFS stack of node indices.
    pub(crate) stack: Vec<u32>,
    /// Counters of the last query.
    pub(crate) stats: QueryStats,
}

impl QueryScratch {
    /// Empty scratch memory (it grows on first use).
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Counters of the last query.
    #[must_use]
    pub fn stats(&self) -> QueryStats {
        self.stats
    }

    /// Heap bytes held: the dedupe stamps (8 bytes per store slot once warmed up, up to
    /// twice that as the array grows by doubling) and the traversal stack.
    #[must_use]
    pub fn heap_bytes(&self) -> usize {
        self.stamps.capacity() * 8 + self.stack.capacity() * 4
    }

    /// Starts a query: new stamp, counters reset.
    pub(crate) fn begin(&mut self) {
        if self.stamp == u32::MAX {
            self.stamps.fill(0);
            self.stamp = 0;
        }
        self.stamp += 1;
        self.stats = QueryStats::default();
        self.stack.clear();
    }

    /// True when the current query already met `key` (the same slot *and* version), so
    /// duplicates are rejected without reading the store.
    ///
    /// Indexed by the slot index, which slotmap 1.1 keeps in the low 32 bits of
    /// `key.data().as_ffi()` (the version is in the high 32 bits; checked by a unit test).
    #[inline]
    pub(crate) fn seen(&mut self, key: RayKey) -> bool {
        let (slot, tag) = self.slot_tag(key);
        if slot >= self.stamps.len() {
            let len = (slot + 1).max(self.stamps.len() * 2).max(1024);
            self.stamps.resize(len, 0);
        }
        self.stamps[slot] == tag
    }

    /// Records that the current query met the live ray `key` (call after [`Self::seen`]).
    #[inline]
    pub(crate) fn mark(&mut self, key: RayKey) {
        let (slot, tag) = self.slot_tag(key);
        self.stamps[slot] = tag;
    }

    /// The stamp slot of `key` and the tag (query stamp, key version) stored there.
    #[inline]
    fn slot_tag(&self, key: RayKey) -> (usize, u64) {
        (
            key.slot(),
            (u64::from(self.stamp) << 32) | u64::from(key.version()),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use slotmap::KeyData;

    fn first_visit(s: &mut QueryScratch, k: RayKey) -> bool {
        if s.seen(k) {
            return false;
        }
        s.mark(k);
        true
    }

    #[test]
    fn stamps_dedupe_within_a_query_and_reset_between() {
        let mut s = QueryScratch::new();
        let k = RayKey::from(KeyData::from_ffi((1 << 32) | 5));
        s.begin();
        assert!(first_visit(&mut s, k));
        assert!(!first_visit(&mut s, k));
        s.begin();
        assert!(first_visit(&mut s, k));
        // Wrap-around of the stamp clears the array.
        s.stamp = u32::MAX;
        s.begin();
        assert!(first_visit(&mut s, k));
        assert!(!first_visit(&mut s, k));
    }
}
