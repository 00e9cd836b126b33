//! Removing many rays at once. [`RayMap::remove`] scans each leaf it reaches for the key,
//! which costs the leaf's size per ray — seconds when thousands of rays leave large
//! unsplit leaves. Here each reached leaf is filtered once against the whole batch.

use std::collections::HashSet;

use slotmap::Key;

use super::RayMap;
use super::node::NodeKind;
use crate::paths::{RayKey, StoredRay};

impl RayMap {
    /// Removes every reference to the rays `rays` (keys with the values they had, e.g. from
    /// [`crate::paths::PathStore::truncate_path`]; the store may already have dropped
    /// them). Same result as calling [`RayMap::remove`] for each; returns the number of
    /// references removed.
    pub fn remove_batch(&mut self, rays: &[(RayKey, StoredRay)]) -> usize {
        // The leaves the rays' segments reach, found as `remove` finds them.
        let mut leaves: HashSet<u32> = HashSet::new();
        for (_, ray) in rays {
            if let Some(seg) = self.seg(ray) {
                self.walk_no_grow(&seg, |i, _| {
                    leaves.insert(i);
                });
            }
        }
        // Filter each reached leaf once. A bit per slot index screens out almost every
        // kept key before the exact (slot and version) lookup.
        let keys: HashSet<RayKey> = rays.iter().map(|(k, _)| *k).collect();
        let slot = |k: &RayKey| (k.data().as_ffi() & 0xffff_ffff) as usize;
        let mut bits = vec![0u64; keys.iter().map(slot).max().map_or(0, |m| m / 64 + 1)];
        for k in &keys {
            bits[slot(k) / 64] |= 1 << (slot(k) % 64);
        }
        let gone = |k: &RayKey| {
            let s = slot(k);
            bits.get(s / 64).is_some_and(|w| w & (1 << (s % 64)) != 0) && keys.contains(k)
        };
        let mut removed = 0;
        for leaf in leaves {
            if let NodeKind::Leaf { refs, .. } = &mut self.arena.nodes[leaf as usize].kind {
                let before = refs.len();
                refs.retain(|r| !gone(&r.key));
                removed += before - refs.len();
            }
        }
        self.ref_total -= removed;
        removed
    }
}

#[cfg(test)]
mod tests {
    use crate::color::Rgb;
    use crate::math::{Aabb, Vec3};
    use crate::paths::{PathStore, StoredRay};
    use crate::raymap::{RayMap, RayMapSettings};

    #[test]
    fn batch_removal_equals_one_by_one() {
        let ray = |i: usize| {
            let f = i as f32;
            StoredRay::new(
                Vec3::new((f * 0.37) % 1.0, (f * 0.61) % 1.0, (f * 0.83) % 1.0),
                Vec3::new(1.0, (f * 0.3).sin(), (f * 0.7).cos()).normalize(),
                0.3,
                Rgb::WHITE,
            )
        };
        let mut store = PathStore::default();
        for p in 0..20 {
            store.push_path(0, (p * 30..p * 30 + 30).map(ray).collect::<Vec<_>>());
        }
        let settings = RayMapSettings {
            max_leaf_rays: 4,
            ..RayMapSettings::default()
        };
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let mut batch = RayMap::build_eager(&store, b, settings);
        let mut single = batch.clone();
        let mut gone = Vec::new();
        for p in (0..20).step_by(3) {
            gone.extend(store.truncate_path(p, 10));
        }
        let n: usize = gone.iter().map(|(k, r)| single.remove(r, *k)).sum();
        assert!(n >= gone.len());
        assert_eq!(batch.remove_batch(&gone), n);
        assert_eq!(batch.reference_count(), single.reference_count());
        batch.validate(&store).unwrap();
    }
}
