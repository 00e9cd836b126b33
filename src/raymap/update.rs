//! Incremental updates: inserting and removing rays without rebuilding.
//!
//! Both walk the nodes the ray's indexed segment reaches as the splits placed it (see
//! `walk.rs`), so they meet exactly the leaves that reference the ray. An inserted reference carries the ray's
//! segment copy, computed from the store like every other.

use super::RayMap;
use super::geometry::Seg;
use super::leaf_ray::LeafRay;
use super::node::NodeKind;
use crate::paths::{PathStore, RayKey, StoredRay};

impl RayMap {
    /// Indexes the ray `key` of `store`: appends the key to every leaf its indexed segment
    /// reaches (a leaf that grows is re-split lazily) and grows the direction bounds on the
    /// way. Returns `false` (and does nothing) when the key is stale or the ray lies
    /// outside the root box. Inserting a key that is already indexed duplicates its
    /// references; don't. When the map grows past its budget
    /// ([`RayMap::memory_budget_bytes`]), least recently used subtrees are collapsed.
    pub fn insert(&mut self, store: &PathStore, key: RayKey) -> bool {
        let Some(ray) = store.ray(key) else {
            return false;
        };
        let Some(seg) = self.seg(ray) else {
            return false;
        };
        let mut added = 0;
        self.walk(&seg, |_, node_kind| {
            if let NodeKind::Leaf { refs, settled, .. } = node_kind {
                debug_assert!(!refs.iter().any(|r| r.key == key), "key inserted twice");
                refs.push(LeafRay { seg, key });
                *settled = false;
                added += 1;
            }
        });
        self.ref_total += added;
        if !self.fits(0) {
            self.make_room(store, 0, None);
        }
        true
    }

    /// Removes every reference to `key`, whose ray value was `ray` (pass the value the
    /// store returned when removing it, e.g. from [`PathStore::truncate_path`], so this may
    /// be called after the store dropped the ray). Returns the number of references
    /// removed. Direction bounds are left as they are (still conservative).
    pub fn remove(&mut self, ray: &StoredRay, key: RayKey) -> usize {
        let Some(seg) = self.seg(ray) else {
            return 0;
        };
        let mut removed = 0;
        self.walk_no_grow(&seg, |_, node_kind| {
            if let NodeKind::Leaf { refs, .. } = node_kind
                && let Some(p) = refs.iter().position(|r| r.key == key)
            {
                refs.swap_remove(p);
                removed += 1;
            }
        });
        self.ref_total -= removed;
        removed
    }

    /// Visits every node the segment reaches, growing each one's direction bounds, and
    /// calls `leaf` with each leaf's index and kind.
    fn walk(&mut self, seg: &Seg, leaf: impl FnMut(u32, &mut NodeKind)) {
        self.walk_impl(seg, true, leaf);
    }

    /// Like [`RayMap::walk`] without touching the direction bounds.
    fn walk_no_grow(&mut self, seg: &Seg, leaf: impl FnMut(u32, &mut NodeKind)) {
        self.walk_impl(seg, false, leaf);
    }

    fn walk_impl(&mut self, seg: &Seg, grow: bool, mut leaf: impl FnMut(u32, &mut NodeKind)) {
        let mut stack = std::mem::take(&mut self.walk_stack);
        let mut reached = std::mem::take(&mut self.walk_nodes);
        reached.clear();
        self.walk_segment(seg, &mut stack, |i, _| reached.push(i));
        for &i in &reached {
            let node = &mut self.arena.nodes[i as usize];
            if grow {
                node.grow_dir(seg.d);
            }
            if let NodeKind::Leaf { .. } = node.kind {
                leaf(i, &mut node.kind);
            }
        }
        self.walk_stack = stack;
        self.walk_nodes = reached;
    }
}

#[cfg(test)]
mod tests {
    use crate::color::Rgb;
    use crate::math::{Aabb, Vec3};
    use crate::paths::{PathStore, StoredRay};
    use crate::raymap::{RayMap, RayMapSettings};

    fn ray(i: usize) -> StoredRay {
        let f = i as f32;
        StoredRay::new(
            Vec3::new((f * 0.37) % 1.0, (f * 0.61) % 1.0, (f * 0.83) % 1.0),
            Vec3::new(1.0, (f * 0.3).sin(), (f * 0.7).cos()).normalize(),
            0.2,
            Rgb::WHITE,
        )
    }

    #[test]
    fn insert_then_remove_restores_the_reference_count() {
        let mut store = PathStore::default();
        store.push_path(0, (0..200).map(ray).collect::<Vec<_>>());
        let settings = RayMapSettings {
            max_leaf_rays: 4,
            ..RayMapSettings::default()
        };
        let mut map = RayMap::build_eager(&store, Aabb::new(Vec3::ZERO, Vec3::ONE), settings);
        let refs = map.reference_count();
        let keys = store.append_rays(0, (200..260).map(ray));
        for &k in &keys {
            assert!(map.insert(&store, k));
        }
        map.validate(&store).unwrap();
        assert!(map.reference_count() >= refs + keys.len());
        for (k, r) in store.truncate_path(0, 200) {
            assert!(map.remove(&r, k) >= 1);
        }
        map.validate(&store).unwrap();
        assert_eq!(map.reference_count(), refs);
        // A stale key is not inserted.
        assert!(!map.insert(&store, keys[0]));
    }
}
