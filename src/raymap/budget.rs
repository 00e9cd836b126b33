//! Memory accounting and the LRU collapse of subtrees.
//!
//! # Accounting
//! `memory_bytes = live nodes × NODE_BYTES + leaf references × REF_BYTES`, where
//! [`NODE_BYTES`] is `size_of::<Node>()` (box, direction bounds, kind with the leaf's
//! `Vec` header, LRU stamp, depth) and [`REF_BYTES`] is the size of a leaf reference (key
//! and segment copy, 40 bytes). Not counted:
//! unused capacity of leaf vectors, free arena slots (reused before the arena grows, so the
//! arena never holds more than the peak live count), the map's split scratch buffers and
//! the `RayMap` header. The budget bounds this model, not the allocator's view.
//!
//! # LRU collapse
//! Each `&mut` query advances an epoch and stamps every node it enters, and the children
//! of every interior node it enters, with it (stamping the children protects nodes waiting
//! in a traversal queue). When a split would exceed the budget, interior nodes not stamped
//! by the current query are collapsed, least recently used first (ties: the shallower
//! first, which frees its whole subtree at once), each into one leaf holding the
//! deduplicated union of its subtree's live references, until the split fits with 1/16 of
//! the budget to spare. If it still does not fit the split is refused and the leaf is
//! answered as a leaf. The root leaf is the floor: the map never exceeds
//! `max(budget, bytes of the root leaf)`.
//!
//! # The default budget
//! Without an explicit [`RayMapSettings::memory_budget_bytes`] a map is bounded by
//! [`DEFAULT_BUDGET_FACTOR`] (48) times the bytes of its root leaf when it is built, and
//! by at least [`DEFAULT_BUDGET_FLOOR_BYTES`] (64 MiB): `max(64 MiB, 48 × (NODE_BYTES +
//! rays × REF_BYTES))`, about 1.9 KB per indexed ray. The refinement a render needs stays
//! well below it: 15–18 times the root on the bundled scenes at 100,000 photons and
//! 512×512, 23 times on `cornell-plates` at a million photons (the ratio grows slowly
//! with the ray count, as the tree deepens), so the rule binds only where refinement
//! runs away, and the map then holds at most 48 times its root leaf. The floor
//! keeps small maps (tests, a few thousand rays) free of collapses. The bound is fixed
//! when the map is built: a map whose ray count grows far past that should be rebuilt or
//! given an explicit budget.
//!
//! [`RayMapSettings::memory_budget_bytes`]: super::RayMapSettings::memory_budget_bytes

use super::RayMap;
use super::leaf_ray::LeafRay;
use super::node::{Node, NodeKind};
use crate::paths::PathStore;

/// Bytes charged per node (leaf or interior).
pub const NODE_BYTES: usize = std::mem::size_of::<Node>();

/// Bytes charged per leaf reference (the key and a copy of the ray's indexed segment).
pub const REF_BYTES: usize = std::mem::size_of::<LeafRay>();

/// The default budget is this many times the bytes of the root leaf (see the module docs).
pub const DEFAULT_BUDGET_FACTOR: usize = 48;

/// The default budget is at least this many bytes (64 MiB).
pub const DEFAULT_BUDGET_FLOOR_BYTES: usize = 64 << 20;

/// The default budget of a map whose root leaf holds `refs` references, bytes.
#[must_use]
pub(crate) fn default_budget_bytes(refs: usize) -> usize {
    bytes(1, refs)
        .saturating_mul(DEFAULT_BUDGET_FACTOR)
        .max(DEFAULT_BUDGET_FLOOR_BYTES)
}

/// Bytes of a tree with `nodes` nodes and `refs` references.
#[inline]
#[must_use]
pub(crate) fn bytes(nodes: usize, refs: usize) -> usize {
    nodes * NODE_BYTES + refs * REF_BYTES
}

impl RayMap {
    /// Bytes charged to the tree: nodes × [`NODE_BYTES`] + references × [`REF_BYTES`]
    /// (see the accounting rules in the budget docs).
    #[must_use]
    pub fn memory_bytes(&self) -> usize {
        bytes(self.arena.live, self.ref_total)
    }

    /// The upper bound of [`RayMap::memory_bytes`] in force, bytes: the settings' budget, or
    /// the default rule's for the rays indexed when the map was built (see the module
    /// docs); `usize::MAX` for no limit. The map may exceed it only up to the bytes of one
    /// leaf holding every indexed ray.
    #[must_use]
    pub fn memory_budget_bytes(&self) -> usize {
        self.budget
    }

    /// True when growing the tree by `extra` bytes keeps it within the budget.
    #[inline]
    pub(crate) fn fits(&self, extra: usize) -> bool {
        self.memory_bytes().saturating_add(extra) <= self.budget
    }

    /// Collapses least recently used subtrees until `extra` more bytes fit in the budget;
    /// nodes stamped with `protect` (the current epoch) are kept. Stale keys are dropped
    /// from the merged leaves. Returns whether `extra` now fits.
    pub(crate) fn make_room(
        &mut self,
        store: &PathStore,
        extra: usize,
        protect: Option<u32>,
    ) -> bool {
        let budget = self.budget;
        if self.fits(extra) {
            return true;
        }
        if protect.is_some() && self.exhausted_epoch == protect {
            return false;
        }
        let target = budget - budget / 16;
        // Rank collapsible interior nodes: oldest first, then shallowest.
        let mut cands: Vec<(u32, u32, u32)> = self
            .arena
            .nodes
            .iter()
            .enumerate()
            .filter(|(_, n)| n.is_interior() && protect.is_none_or(|e| n.last_visit < e))
            .map(|(i, n)| (n.last_visit, n.depth, i as u32))
            .collect();
        cands.sort_unstable();
        let mut merged = Vec::new();
        for &(_, _, i) in &cands {
            if self.memory_bytes() + extra <= target {
                break;
            }
            if self.arena.nodes[i as usize].is_interior() {
                self.collapse(store, i, &mut merged);
            }
        }
        let ok = self.fits(extra);
        if !ok && protect.is_some() {
            // Every candidate is gone: skip further attempts during this query.
            self.exhausted_epoch = protect;
        }
        ok
    }

    /// Turns the subtree at `i` into one leaf holding the deduplicated union of its live
    /// references; `merged` is scratch space.
    pub(crate) fn collapse(&mut self, store: &PathStore, i: u32, merged: &mut Vec<LeafRay>) {
        merged.clear();
        let mut stack = Vec::new();
        let mut removed_refs = 0usize;
        let mut freed = 0usize;
        if let Some(c) = self.arena.nodes[i as usize].children() {
            stack.push(c);
        }
        // Free every pair below `i`, gathering the leaves' references.
        while let Some(c) = stack.pop() {
            for j in [c, c + 1] {
                let kind = std::mem::take(&mut self.arena.nodes[j as usize].kind);
                match kind {
                    NodeKind::Leaf { refs, .. } => {
                        removed_refs += refs.len();
                        merged.extend(refs);
                    }
                    NodeKind::Spatial { children, .. } | NodeKind::Directional { children, .. } => {
                        stack.push(children);
                    }
                    NodeKind::Free => debug_assert!(false, "free node below an interior node"),
                }
            }
            self.arena.free_pair(c);
            freed += 2;
        }
        merged.sort_unstable_by_key(|r| r.key);
        merged.dedup_by_key(|r| r.key);
        merged.retain(|r| store.is_live(r.key));
        let refs: Vec<LeafRay> = merged.as_slice().into();
        self.ref_total = self.ref_total - removed_refs + refs.len();
        self.arena.live -= freed;
        self.arena.nodes[i as usize].kind = NodeKind::Leaf {
            refs,
            settled: false,
            stale: 0,
        };
        self.stats.collapses += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;
    use crate::math::{Aabb, Vec3};
    use crate::paths::StoredRay;
    use crate::raymap::RayMapSettings;

    #[test]
    fn collapse_restores_the_root_leaf() {
        // Rays crossing the whole box along x, spread over y: splits on y duplicate none,
        // splits on x duplicate all; collapsing must give back the original set.
        let mut store = PathStore::default();
        let rays: Vec<StoredRay> = (0..200)
            .map(|i| {
                StoredRay::new(
                    Vec3::new(0.0, i as f32 / 200.0, (i % 7) as f32 / 7.0),
                    Vec3::X,
                    1.0,
                    Rgb::WHITE,
                )
            })
            .collect();
        store.push_path(0, rays);
        let settings = RayMapSettings {
            max_leaf_rays: 4,
            ..RayMapSettings::default()
        };
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let mut map = RayMap::build_eager(&store, b, settings);
        assert!(map.node_count() > 10);
        map.validate(&store).unwrap();
        let mut merged = Vec::new();
        map.collapse(&store, 0, &mut merged);
        assert_eq!(map.node_count(), 1);
        assert_eq!(map.reference_count(), 200);
        assert_eq!(map.memory_bytes(), NODE_BYTES + 200 * REF_BYTES);
        map.validate(&store).unwrap();
    }
}
