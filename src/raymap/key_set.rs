//! A small per-query set of ray keys: the duplicate filter of kNN candidates.
//!
//! A ray crossing several leaves is met once per leaf, but only the rays that beat the
//! current k-th distance are offered as candidates, a few hundred per query. An
//! open-addressing table sized to those stays in the first-level cache, where a stamp
//! per store slot (megabytes, hit in random order) missed the cache on most offers.

use slotmap::Key;

use crate::paths::RayKey;

/// A set of keys cleared in O(1) per query (entries carry the query's generation).
#[derive(Clone, Debug, Default)]
pub(crate) struct KeySet {
    /// `(generation, key bits)`; an entry of another generation is empty.
    slots: Vec<(u32, u64)>,
    /// Generation of the current query (never 0 once started, so zeroed slots are empty).
    generation: u32,
    /// Entries of the current generation.
    len: usize,
}

impl KeySet {
    /// Empties the set.
    pub fn clear(&mut self) {
        if self.slots.is_empty() {
            self.slots = vec![(0, 0); 256];
        }
        if self.generation == u32::MAX {
            self.slots.fill((0, 0));
            self.generation = 0;
        }
        self.generation += 1;
        self.len = 0;
    }

    /// Adds `key`; true when it was not in the set yet.
    #[inline]
    pub fn insert(&mut self, key: RayKey) -> bool {
        let bits = key.data().as_ffi();
        if !self.insert_bits(bits) {
            return false;
        }
        self.len += 1;
        if 2 * self.len > self.slots.len() {
            self.grow();
        }
        true
    }

    /// Linear probing from the key's hash; true when `bits` was added.
    #[inline]
    fn insert_bits(&mut self, bits: u64) -> bool {
        let mask = self.slots.len() - 1;
        // Fibonacci hashing of the slot index and version.
        let mut i = (bits.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as usize & mask;
        loop {
            let (g, b) = self.slots[i];
            if g != self.generation {
                self.slots[i] = (self.generation, bits);
                return true;
            }
            if b == bits {
                return false;
            }
            i = (i + 1) & mask;
        }
    }

    /// Doubles the table, keeping the current entries.
    fn grow(&mut self) {
        let doubled = vec![(0, 0); 2 * self.slots.len()];
        let old = std::mem::replace(&mut self.slots, doubled);
        for (g, b) in old {
            if g == self.generation {
                self.insert_bits(b);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use slotmap::KeyData;

    fn key(slot: u64, version: u64) -> RayKey {
        RayKey::from(KeyData::from_ffi((version << 32) | slot))
    }

    #[test]
    fn rejects_repeats_grows_and_clears() {
        let mut s = KeySet::default();
        s.clear();
        for i in 0..2000 {
            assert!(s.insert(key(i, 1)), "{i}");
        }
        for i in 0..2000 {
            assert!(!s.insert(key(i, 1)), "{i} repeated");
        }
        assert!(s.insert(key(5, 3)), "another version is another key");
        s.clear();
        assert!(s.insert(key(7, 1)), "cleared");
        s.generation = u32::MAX;
        s.clear();
        assert!(s.insert(key(7, 1)), "cleared at wrap-around");
        assert!(!s.insert(key(7, 1)));
    }
}
