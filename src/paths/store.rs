use slotmap::SlotMap;

use crate::math::prefetch;
use crate::paths::{RayKey, StoredRay};

/// The rays of one photon path, in order from the light.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PhotonPath {
    /// Index of the light the path was emitted from (into the scene's light set).
    pub light: u32,
    /// Keys of the path's rays; `rays[b]` has bounce index `b`.
    pub rays: PathKeys,
}

/// The ray keys of one path, in bounce order. Most photon paths have a few rays (3.85 on
/// average in the large room), so up to four keys are held inline: such a path needs no
/// allocation of its own.
pub type PathKeys = smallvec::SmallVec<[RayKey; 4]>;

/// Every photon path of a scene, stored as rays in a slotmap.
///
/// Paths are indexed densely by their path index `0..len()`; rays by generational keys
/// that stay valid while the ray exists.
#[derive(Clone, Debug, Default)]
pub struct PathStore {
    paths: Vec<PhotonPath>,
    rays: SlotMap<RayKey, StoredRay>,
    /// Per slot, the version of its live key (0 for a free slot): liveness in 4 bytes a
    /// slot, for indexes that check many keys (a slotmap lookup reads the slot's whole
    /// ray).
    live: Vec<u32>,
    /// Rays removed over the store's life: an index built when this was `n` holds no
    /// removed key while it is still `n`.
    removals: u64,
}

impl PathStore {
    /// An empty store with room for `paths` paths and `rays` rays.
    #[must_use]
    pub fn with_capacity(paths: usize, rays: usize) -> Self {
        PathStore {
            paths: Vec::with_capacity(paths),
            rays: SlotMap::with_capacity_and_key(rays),
            live: Vec::with_capacity(rays + 1),
            removals: 0,
        }
    }

    /// Number of paths.
    #[must_use]
    pub fn path_count(&self) -> usize {
        self.paths.len()
    }

    /// Number of stored rays.
    #[must_use]
    pub fn ray_count(&self) -> usize {
        self.rays.len()
    }

    /// The path with index `i`.
    #[must_use]
    pub fn path(&self, i: u32) -> &PhotonPath {
        &self.paths[i as usize]
    }

    /// Every path, by index.
    #[must_use]
    pub fn paths(&self) -> &[PhotonPath] {
        &self.paths
    }

    /// The ray behind `key`, or `None` if it was removed.
    #[must_use]
    pub fn ray(&self, key: RayKey) -> Option<&StoredRay> {
        self.rays.get(key)
    }

    /// Whether `key` names a live ray (as `ray(key).is_some()`, reading 4 bytes).
    #[inline]
    #[must_use]
    pub fn is_live(&self, key: RayKey) -> bool {
        self.live
            .get(key.slot())
            .is_some_and(|&v| v == key.version())
    }

    /// Records `key` as the live key of its slot.
    fn mark_live(live: &mut Vec<u32>, key: RayKey) {
        let slot = key.slot();
        if slot >= live.len() {
            live.resize(slot + 1, 0);
        }
        live[slot] = key.version();
    }

    /// Starts loading the slot of the live ray `key` into the cache (a hint for callers
    /// that know which rays they will cut next; nothing happens for a removed key). The
    /// lookup itself loads the slot's version; the prefetch adds the ray's bytes.
    /// Contents are unchanged.
    #[inline]
    pub fn prefetch_ray(&self, key: RayKey) {
        if let Some(address) = self.slot_address(key) {
            Self::prefetch_slot_at(address);
        }
    }

    /// Where the live ray `key` is held, as an address for [`PathStore::prefetch_slot_at`]
    /// (`None` for a removed key). Once the ray is removed, its slot goes on top of the
    /// store's free list: inserts reuse freed slots last freed first.
    #[must_use]
    pub fn slot_address(&self, key: RayKey) -> Option<usize> {
        self.rays.get(key).map(|r| std::ptr::from_ref(r) as usize)
    }

    /// Starts loading the slot whose ray was at `address` ([`PathStore::slot_address`])
    /// into the cache: the ray's bytes and what follows them. Inserting into a freed slot
    /// reads the link to the next free slot and the slot's version; in slotmap 1.1 the
    /// link is kept where the ray was and the version right after it, and freed slots are
    /// reused last freed first, each found through that link, so a run of inserts is a
    /// chain of cache misses unless the slots were loaded ahead. A hint only: should the
    /// slotmap lay its slots out otherwise, or the address be stale, it costs a wasted
    /// load and changes nothing.
    #[inline]
    pub fn prefetch_slot_at(address: usize) {
        let p = address as *const u8;
        prefetch(p, 1);
        prefetch(p.wrapping_add(std::mem::size_of::<StoredRay>()), 1);
    }

    /// Every live ray with its key.
    pub fn rays(&self) -> impl Iterator<Item = (RayKey, &StoredRay)> + '_ {
        self.rays.iter()
    }

    /// Appends a new path made of `rays` (in bounce order) emitted from `light`; its index
    /// is the previous [`PathStore::path_count`]. Each ray's `path` and `bounce` fields are
    /// overwritten to match.
    pub fn push_path(&mut self, light: u32, rays: impl IntoIterator<Item = StoredRay>) -> u32 {
        let index = self.paths.len() as u32;
        self.paths.push(PhotonPath {
            light,
            rays: PathKeys::new(),
        });
        // No list of new keys is built only to be dropped.
        self.append_each(index, rays, |_, _| {});
        index
    }

    /// Removes the rays of path `i` from bounce `from` on, returning their keys and values
    /// (so an index over them can be updated).
    pub fn truncate_path(&mut self, i: u32, from: usize) -> Vec<(RayKey, StoredRay)> {
        let mut out = Vec::new();
        self.truncate_path_into(i, from, &mut out);
        out
    }

    /// As [`PathStore::truncate_path`], appending the removed rays to `out`.
    pub fn truncate_path_into(&mut self, i: u32, from: usize, out: &mut Vec<(RayKey, StoredRay)>) {
        let path = &mut self.paths[i as usize];
        for k in path.rays.drain(from.min(path.rays.len())..) {
            if let Some(r) = self.rays.remove(k) {
                self.live[k.slot()] = 0;
                self.removals += 1;
                out.push((k, r));
            }
        }
    }

    /// Rays removed from the store so far (by [`PathStore::truncate_path`]). While it is
    /// unchanged, every key taken from the store since is still live.
    #[must_use]
    pub fn removals(&self) -> u64 {
        self.removals
    }

    /// Appends `rays` to path `i` (continuing its bounce numbering), returning the new keys.
    pub fn append_rays(
        &mut self,
        i: u32,
        rays: impl IntoIterator<Item = StoredRay>,
    ) -> Vec<RayKey> {
        let mut keys = Vec::new();
        self.append_rays_into(i, rays, &mut keys);
        keys
    }

    /// As [`PathStore::append_rays`], appending the new keys to `keys`.
    pub fn append_rays_into(
        &mut self,
        i: u32,
        rays: impl IntoIterator<Item = StoredRay>,
        keys: &mut Vec<RayKey>,
    ) {
        self.append_each(i, rays, |k, _| keys.push(k));
    }

    /// As [`PathStore::append_rays`], appending each new key with the ray as stored (its
    /// path and bounce set) to `added`.
    pub fn append_rays_with_values(
        &mut self,
        i: u32,
        rays: impl IntoIterator<Item = StoredRay>,
        added: &mut Vec<(RayKey, StoredRay)>,
    ) {
        self.append_each(i, rays, |k, r| added.push((k, *r)));
    }

    /// Appends `rays` to path `i`, numbering their bounces on from its last ray, and hands
    /// each new key (with the ray as stored) to `new_key`. The path's key list grows once,
    /// by the rays' size hint.
    fn append_each(
        &mut self,
        i: u32,
        rays: impl IntoIterator<Item = StoredRay>,
        mut new_key: impl FnMut(RayKey, &StoredRay),
    ) {
        let rays = rays.into_iter();
        self.paths[i as usize].rays.reserve(rays.size_hint().0);
        for mut r in rays {
            let path = &mut self.paths[i as usize];
            r.path = i;
            r.bounce = path.rays.len() as u8;
            let k = self.rays.insert(r);
            Self::mark_live(&mut self.live, k);
            self.paths[i as usize].rays.push(k);
            new_key(k, &r);
        }
    }

    /// Replaces every ray's `end_instance` `e` by `new_index(e)` (escaped rays keep
    /// [`StoredRay::ESCAPED`]); for renumbering after an instance was removed. Geometry is
    /// untouched, so indexes over the rays stay valid.
    pub fn remap_end_instances(&mut self, new_index: impl Fn(u32) -> u32) {
        for (_, r) in self.rays.iter_mut() {
            if r.end_instance != StoredRay::ESCAPED {
                r.end_instance = new_index(r.end_instance);
            }
        }
    }

    /// Sets the light of path `i`.
    pub fn set_light(&mut self, i: u32, light: u32) {
        self.paths[i as usize].light = light;
    }

    /// A store holding only the rays for which `keep` is true, with their fields (path,
    /// bounce, flags) unchanged and each path listing its kept rays in order. Keys differ
    /// from this store's.
    #[must_use]
    pub fn subset(&self, keep: impl Fn(&StoredRay) -> bool) -> PathStore {
        let mut out = PathStore::with_capacity(self.paths.len(), 0);
        for path in &self.paths {
            let rays = path
                .rays
                .iter()
                .filter_map(|&k| self.rays.get(k))
                .filter(|r| keep(r))
                .map(|r| {
                    let k = out.rays.insert(*r);
                    Self::mark_live(&mut out.live, k);
                    k
                })
                .collect();
            out.paths.push(PhotonPath {
                light: path.light,
                rays,
            });
        }
        out
    }

    /// The first place where `self` and `other` differ, comparing path count, then path by
    /// path the light index and every bit of every ray (origin, direction, length, power,
    /// path, bounce, end instance, flags); `None` when they hold the same paths. Ray keys
    /// and slot order are not compared (an incrementally updated store reuses slots).
    #[must_use]
    pub fn first_difference(&self, other: &PathStore) -> Option<StoreDifference> {
        if self.paths.len() != other.paths.len() {
            return Some(StoreDifference::PathCount {
                left: self.paths.len(),
                right: other.paths.len(),
            });
        }
        for (i, (a, b)) in self.paths.iter().zip(&other.paths).enumerate() {
            let same = a.light == b.light
                && a.rays.len() == b.rays.len()
                && a.rays.iter().zip(&b.rays).all(|(&ka, &kb)| {
                    match (self.rays.get(ka), other.rays.get(kb)) {
                        (Some(ra), Some(rb)) => ra.to_bits() == rb.to_bits(),
                        _ => false,
                    }
                });
            if !same {
                return Some(StoreDifference::Path(i as u32));
            }
        }
        None
    }

    /// Heap bytes the store holds: its ray slots (a ray and the slot's version, free slots
    /// included), the live versions, and the path list with the keys of paths too long to
    /// hold theirs inline.
    #[must_use]
    pub fn heap_bytes(&self) -> usize {
        // A slotmap slot is the value (or a free-list link) and a 4-byte version, aligned.
        let slot = (std::mem::size_of::<StoredRay>() + 4)
            .next_multiple_of(std::mem::align_of::<StoredRay>().max(4));
        let spilled: usize = self
            .paths
            .iter()
            .filter(|p| p.rays.spilled())
            .map(|p| p.rays.capacity() * std::mem::size_of::<RayKey>())
            .sum();
        self.rays.capacity() * slot
            + self.live.capacity() * 4
            + self.paths.capacity() * std::mem::size_of::<PhotonPath>()
            + spilled
    }

    /// Approximate heap bytes per stored ray (slot + key in its path list).
    #[must_use]
    pub fn bytes_per_ray() -> usize {
        std::mem::size_of::<StoredRay>() + 4 + std::mem::size_of::<RayKey>()
    }
}

/// Where two path stores differ ([`PathStore::first_difference`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StoreDifference {
    /// The stores hold different numbers of paths.
    PathCount {
        /// Paths in the store compared.
        left: usize,
        /// Paths in the store it was compared with.
        right: usize,
    },
    /// The path with this index has a different light, ray count or ray (first such path).
    Path(u32),
}

impl std::fmt::Display for StoreDifference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StoreDifference::PathCount { left, right } => {
                write!(f, "{left} paths against {right}")
            }
            StoreDifference::Path(i) => write!(f, "path {i} differs"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;
    use crate::math::Vec3;

    fn ray(x: f32) -> StoredRay {
        StoredRay::new(Vec3::splat(x), Vec3::X, 1.0, Rgb::WHITE)
    }

    #[test]
    fn push_truncate_append_keep_bounce_order_and_stale_keys() {
        let mut s = PathStore::default();
        let p = s.push_path(3, [ray(0.0), ray(1.0), ray(2.0)]);
        assert_eq!(s.path(p).rays.len(), 3);
        let k2 = s.path(p).rays[2];
        let removed = s.truncate_path(p, 1);
        assert_eq!(removed.len(), 2);
        assert!(s.ray(k2).is_none(), "removed keys are stale");
        let new = s.append_rays(p, [ray(5.0)]);
        assert_eq!(s.ray(new[0]).unwrap().bounce, 1);
        assert_eq!(s.ray(new[0]).unwrap().path, p);
        assert!(
            s.ray(k2).is_none(),
            "a reused slot does not revive an old key"
        );
        assert_eq!(s.ray_count(), 2);
        assert!(std::mem::size_of::<StoredRay>() <= 56);
        let mut escaped = ray(6.0);
        escaped.end_instance = StoredRay::ESCAPED;
        s.append_rays(p, [escaped]);
        s.remap_end_instances(|e| e + 7);
        let ends: Vec<u32> = s
            .path(p)
            .rays
            .iter()
            .map(|&k| s.ray(k).unwrap().end_instance)
            .collect();
        assert_eq!(ends, vec![7, 7, StoredRay::ESCAPED]);
        // Appending with values hands over each ray as stored: path and bounce set.
        let mut added = Vec::new();
        let mut stray = ray(8.0);
        (stray.path, stray.bounce) = (99, 99);
        s.append_rays_with_values(p, [stray, ray(9.0)], &mut added);
        assert_eq!(added.len(), 2);
        for (i, (k, r)) in added.iter().enumerate() {
            assert_eq!(s.ray(*k).unwrap().to_bits(), r.to_bits());
            assert_eq!((r.path, usize::from(r.bounce)), (p, 3 + i));
        }
        assert_eq!(&s.path(p).rays[3..], &[added[0].0, added[1].0]);
    }

    proptest::proptest! {
        /// `is_live` agrees with the slotmap for every key ever handed out, through
        /// truncations, appends (reusing slots) and subsets.
        #[test]
        fn is_live_agrees_with_the_slotmap(ops in proptest::collection::vec((0u32..6, 0usize..4, 0usize..4), 1..60)) {
            let mut s = PathStore::default();
            let mut seen = Vec::new();
            for _ in 0..6 {
                s.push_path(0, [ray(0.0), ray(1.0)]);
            }
            for (path, from, add) in ops {
                seen.extend(s.truncate_path(path, from).into_iter().map(|(k, _)| k));
                seen.extend(s.append_rays(path, (0..add).map(|i| ray(i as f32))));
                for &k in &seen {
                    proptest::prop_assert_eq!(s.is_live(k), s.ray(k).is_some());
                }
            }
            let sub = s.subset(|r| r.bounce % 2 == 0);
            for (k, _) in sub.rays() {
                proptest::prop_assert!(sub.is_live(k));
            }
            proptest::prop_assert!(!sub.is_live(RayKey::default()));
        }
    }

    #[test]
    fn subset_keeps_fields_and_order() {
        let mut s = PathStore::default();
        s.push_path(0, [ray(0.0), ray(1.0), ray(2.0)]);
        s.push_path(1, [ray(3.0)]);
        let sub = s.subset(|r| r.bounce >= 1);
        assert_eq!(sub.path_count(), 2);
        assert_eq!(sub.ray_count(), 2);
        let bounces: Vec<u8> = sub
            .path(0)
            .rays
            .iter()
            .map(|&k| sub.ray(k).unwrap().bounce)
            .collect();
        assert_eq!(bounces, vec![1, 2]);
        assert!(sub.path(1).rays.is_empty());
    }

    #[test]
    fn first_difference_sees_every_bit_but_not_slot_order() {
        let mut a = PathStore::default();
        a.push_path(0, [ray(0.0), ray(1.0)]);
        a.push_path(1, [ray(2.0)]);
        // The same paths, with path 0's second ray in a reused slot.
        let mut b = PathStore::default();
        b.push_path(0, [ray(0.0), ray(9.0)]);
        b.push_path(1, [ray(2.0)]);
        b.truncate_path(0, 1);
        b.append_rays(0, [ray(1.0)]);
        assert_eq!(a.first_difference(&b), None);
        let mut c = b.clone();
        c.set_light(1, 4);
        assert_eq!(a.first_difference(&c), Some(StoreDifference::Path(1)));
        // One ulp in one coordinate is a difference.
        let mut nudged = ray(1.0);
        nudged.origin.x = 1.0 + f32::EPSILON;
        let mut d = PathStore::default();
        d.push_path(0, [ray(0.0), nudged]);
        d.push_path(1, [ray(2.0)]);
        assert_eq!(a.first_difference(&d), Some(StoreDifference::Path(0)));
        a.push_path(0, []);
        assert_eq!(
            a.first_difference(&b),
            Some(StoreDifference::PathCount { left: 3, right: 2 })
        );
    }
}
