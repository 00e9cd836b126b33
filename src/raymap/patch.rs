//! Patching the map in place with many rays at once: the form an incremental update wants
//! (tens of thousands of rays out, as many in).
//!
//! One ray at a time ([`RayMap::insert`], [`RayMap::remove`]) each walk writes to the
//! nodes it passes and each removal scans the leaves it reaches. Here the added batch is
//! walked read-only in parallel (see `walk.rs`), which yields the leaves it reaches, and so
//! is the removed batch when that pays; in a map that does not defer (below), removals
//! that reach most leaves anyway (a reshot path's rays spread over the whole map) filter
//! every leaf instead of walking. Then every reached leaf (or every leaf) is filtered once
//! against the removed keys and extended with its new references, leaves in parallel;
//! last, the direction bounds of the interior nodes are grown bottom-up to hold their
//! children's. Whatever the thread count, the references
//! come out in the same order.
//!
//! # Deferred filtering of large leaves
//! Filtering reads every reference of a leaf, and in a lightly refined map a few removed
//! rays reach every one of its large leaves: removal would cost a scan of the whole map
//! per frame. So, when [`super::RayMapSettings::defer_large_leaf_removals`] is set, a leaf
//! holding at least [`DEFER_MIN_REFS`] references is not filtered:
//! it keeps the removed rays as *stale* references (counted in its `stale` field and in
//! [`RayMap::reference_count`]) and their keys join the map's deferred set. Queries
//! already ignore stale keys (range and box queries check the store, kNN re-runs an
//! answer holding one), the next split or collapse of the leaf drops them, and once the
//! deferred references exceed 1/[`DEFERRED_FRACTION`] of all references every leaf with
//! stale ones is filtered against the deferred set, which bounds the memory they hold.
//! Such leaves are ones no query refined, or that cannot split. A kNN answer holding a
//! stale key is computed again, which made renders from patched density maps twice as
//! slow; hence the setting, which the engine turns on for its box-query map only.
//!
//! # Lazy leaves
//! In a finely refined map (the render's indirect map at 10⁶ paths: 49 million
//! references) a frame's removed rays reach leaves holding most of the references. With
//! [`super::RayMapSettings::lazy_leaf_removals`] (and without deferral) any leaf keeps its
//! removed rays as stale references, counted in its `stale` field, until they would reach
//! 1/[`LAZY_STALE_FRACTION`] of its references; it is then filtered against the store's
//! live keys ([`PathStore::is_live`]), so no key set is kept and nothing is flushed. A
//! patch reads about that many references per removed reference it leaves, a split or
//! collapse drops the stale keys of the leaf, and turning the setting off
//! ([`RayMap::set_lazy_leaf_removals`]) filters every leaf that holds some.

use std::collections::HashSet;

use rayon::prelude::*;

use super::geometry::Seg;
use super::leaf_ray::LeafRay;
use super::node::NodeKind;
use super::{LAZY_STALE_FRACTION, RayMap, RayMapSettings};
use crate::paths::{PathStore, RayKey, StoredRay};

/// Rays per parallel walk task (large enough to amortise the task, small enough to balance).
const WALK_CHUNK: usize = 4096;

/// References one removal walk costs as much as filtering, per removed ray (the rule of
/// maps that defer large leaves' removals, and of batches whose reach is unknown; see
/// `walks_removals`). Measured on the bundled
/// animations: walking 47,000 rays of the block slide through its tree took 21 ms on one
/// thread (≈ 0.45 µs a ray); filtering the large room's 708,000 references took ≈ 5 ms on
/// two (≈ 14 ns of thread time a reference). Both bundled cases fall far from the
/// crossover.
const WALK_COST_REFS: usize = 32;

/// References one leaf visit of a removal walk costs as much as filtering, in a refined
/// map (block slide render maps: walking 43,000 rays, 549,000 leaf visits, took 23–30 ms
/// on two threads; filtering the 3.4 M references 18–40 ms).
const WALK_COST_PER_LEAF: f64 = 8.0;

/// Added rays needed to estimate the leaves a removed ray reaches (fewer: the per-ray
/// rule of [`WALK_COST_REFS`]).
const REACH_SAMPLE: usize = 256;

/// Leaves holding at least this many references (4 × the default leaf size: leaves that
/// a query reaching them would split) defer their filtering.
const DEFER_MIN_REFS: usize = 256;

/// Deferred references are filtered out once they exceed 1/this of all references.
const DEFERRED_FRACTION: usize = 8;

/// True when, under `settings`, a leaf of `refs` references keeps removed rays as stale
/// references.
fn defers_filtering(settings: &RayMapSettings, refs: usize) -> bool {
    settings.defer_large_leaf_removals && refs >= DEFER_MIN_REFS
}

/// What one [`RayMap::patch`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PatchStats {
    /// References dropped from the leaves.
    pub refs_removed: usize,
    /// References added to the leaves.
    pub refs_added: usize,
    /// Rays of the `added` batch that were indexed (live and inside the root box).
    pub rays_indexed: usize,
    /// Leaves filtered or extended.
    pub leaves_touched: usize,
    /// References of removed rays left in leaves for later: in large leaves of a map that
    /// defers, or in lazy leaves (see the module docs; the walk's counts, upper bounds).
    pub refs_deferred: usize,
    /// True when this patch filtered every leaf holding deferred references.
    pub flushed: bool,
    /// True when the removed rays were walked to the leaves holding them; false when every
    /// leaf was filtered instead (see the module docs).
    pub walked: bool,
}

/// A set of removed ray keys, looked up by slot bit first (almost every kept key fails
/// there), then by the slot's removed version. A slot removed again after being reused
/// (deferred removals of several patches) keeps its other versions in `others`.
#[derive(Clone, Debug, Default)]
pub(crate) struct RemovedSet {
    bits: Vec<u64>,
    /// Per slot, the version removed (0: none; slotmap versions of live keys are odd).
    versions: Vec<u32>,
    others: HashSet<RayKey>,
    len: usize,
}

impl RemovedSet {
    fn from_keys(keys: impl IntoIterator<Item = RayKey>) -> Self {
        let mut set = RemovedSet::default();
        keys.into_iter().for_each(|k| set.insert(k));
        set
    }

    fn insert(&mut self, k: RayKey) {
        let s = k.slot();
        if s >= self.versions.len() {
            self.versions.resize((s + 1).next_power_of_two(), 0);
            self.bits.resize(self.versions.len().div_ceil(64), 0);
        }
        let v = k.version();
        let held = &mut self.versions[s];
        if *held == v || (*held != 0 && self.others.contains(&k)) {
            return;
        }
        if *held == 0 {
            *held = v;
        } else {
            self.others.insert(k);
        }
        self.bits[s / 64] |= 1 << (s % 64);
        self.len += 1;
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn clear(&mut self) {
        self.bits.iter_mut().for_each(|w| *w = 0);
        self.versions.iter_mut().for_each(|v| *v = 0);
        self.others.clear();
        self.len = 0;
    }

    #[inline]
    fn contains(&self, k: RayKey) -> bool {
        let s = k.slot();
        self.bits
            .get(s / 64)
            .is_some_and(|w| w & (1 << (s % 64)) != 0)
            && (self.versions[s] == k.version()
                || (!self.others.is_empty() && self.others.contains(&k)))
    }
}

impl RayMap {
    /// Removes every reference to the rays `removed` (keys with the values they had, as
    /// [`PathStore::truncate_path`] returns them; the store may have dropped them), then
    /// indexes the live rays `added` of `store` (keys not indexed yet) in their order.
    /// Large leaves may keep removed rays as stale references for a while (see the module
    /// docs); answers are as if they were gone.
    /// Leaves that grow are re-split lazily by later queries; when the map grows past its
    /// budget ([`RayMap::memory_budget_bytes`]), least recently used subtrees are
    /// collapsed.
    pub fn patch(
        &mut self,
        store: &PathStore,
        removed: &[(RayKey, StoredRay)],
        added: &[RayKey],
    ) -> PatchStats {
        let new_refs: Vec<LeafRay> = added
            .par_iter()
            .with_min_len(WALK_CHUNK)
            .filter_map(|&key| {
                let seg = self.seg(store.ray(key)?)?;
                Some(LeafRay { seg, key })
            })
            .collect();
        self.patch_refs(store, removed, &new_refs)
    }

    /// [`RayMap::patch`] with the added rays' values given beside their keys (as `store`
    /// holds them: live rays, not indexed yet), so that the store is not read for them —
    /// for a caller that has just written them, like an update's reshoot.
    pub fn patch_rays(
        &mut self,
        store: &PathStore,
        removed: &[(RayKey, StoredRay)],
        added: &[(RayKey, StoredRay)],
    ) -> PatchStats {
        debug_assert!(
            added
                .iter()
                .all(|(k, r)| store.ray(*k).is_some_and(|s| s.to_bits() == r.to_bits())),
            "added rays as the store holds them"
        );
        let new_refs: Vec<LeafRay> = added
            .par_iter()
            .with_min_len(WALK_CHUNK)
            .filter_map(|&(key, ref ray)| {
                Some(LeafRay {
                    seg: self.seg(ray)?,
                    key,
                })
            })
            .collect();
        self.patch_refs(store, removed, &new_refs)
    }

    /// The patch of `removed` and the new references `new_refs`, then the budget.
    fn patch_refs(
        &mut self,
        store: &PathStore,
        removed: &[(RayKey, StoredRay)],
        new_refs: &[LeafRay],
    ) -> PatchStats {
        let stats = self.apply_patch(removed, new_refs, Some(store));
        if stats.refs_added > 0 && !self.fits(0) {
            self.make_room(store, 0, None);
        }
        stats
    }

    /// Removes every reference to the rays `rays` (keys with the values they had, e.g. from
    /// [`PathStore::truncate_path`]; the store may already have dropped them). Same answers
    /// as calling [`RayMap::remove`] for each; large leaves may keep them as stale
    /// references for a while (see the module docs). Returns the number of references
    /// dropped now.
    pub fn remove_batch(&mut self, rays: &[(RayKey, StoredRay)]) -> usize {
        self.apply_patch(rays, &[], None).refs_removed
    }

    /// Turns [`RayMapSettings::lazy_leaf_removals`] on or off. Turning it off filters
    /// every leaf holding stale references against `store`'s live keys, so that later kNN
    /// answers meet none. A map that defers large leaves' removals ignores the setting.
    pub fn set_lazy_leaf_removals(&mut self, store: &PathStore, on: bool) {
        if self.settings.defer_large_leaf_removals {
            self.settings.lazy_leaf_removals = on;
            return;
        }
        if !on && self.settings.lazy_leaf_removals {
            let dropped: usize = self
                .arena
                .nodes
                .par_iter_mut()
                .map(|node| match &mut node.kind {
                    NodeKind::Leaf { refs, stale, .. } if *stale > 0 => {
                        let before = refs.len();
                        refs.retain(|r| store.is_live(r.key));
                        *stale = 0;
                        before - refs.len()
                    }
                    _ => 0,
                })
                .sum();
            self.ref_total -= dropped;
        }
        self.settings.lazy_leaf_removals = on;
    }

    /// The patch itself: drops the references of `removed` (or defers them, or leaves
    /// them stale), appends `new_refs`. Without `store` no leaf is left stale.
    fn apply_patch(
        &mut self,
        removed: &[(RayKey, StoredRay)],
        new_refs: &[LeafRay],
        store: Option<&PathStore>,
    ) -> PatchStats {
        let nodes = self.arena.nodes.len();

        // The leaves each new reference goes to; the removed keys' set is built meanwhile
        // (a pass over memory of its own).
        let (parts, gone) = rayon::join(
            || self.reached_leaves(new_refs, |r| &r.seg),
            || RemovedSet::from_keys(removed.iter().map(|(k, _)| *k)),
        );

        // Removed references per leaf: found by walking the removed rays, or `u32::MAX`
        // ("filter, count unknown") for every leaf when walking would not pay (see
        // `walks_removals`). The segments are only needed for the walk.
        let reached_per_ray = (new_refs.len() >= REACH_SAMPLE)
            .then(|| parts.iter().map(Vec::len).sum::<usize>() as f64 / new_refs.len() as f64);
        let walk = self.walks_removals(removed.len(), reached_per_ray);
        // Not walking means filtering every leaf — unless no removed ray is indexed at all.
        let filter_all = !walk && removed.iter().any(|(_, r)| self.seg(r).is_some());
        let old_segs: Vec<(RayKey, Seg)> = if walk {
            removed
                .par_iter()
                .with_min_len(WALK_CHUNK)
                .filter_map(|&(key, ref ray)| Some((key, self.seg(ray)?)))
                .collect()
        } else {
            Vec::new()
        };
        let mut removals: Vec<u32> = vec![if filter_all { u32::MAX } else { 0 }; nodes];
        let mut defer_keys = Vec::new();
        let mut refs_deferred = 0;
        if walk {
            let reached = self.reached_leaves(&old_segs, |(_, s)| s);
            for &(leaf, _) in reached.iter().flatten() {
                removals[leaf as usize] += 1;
            }
            let defers = |leaf: u32| match &self.arena.nodes[leaf as usize].kind {
                NodeKind::Leaf { refs, .. } => defers_filtering(&self.settings, refs.len()),
                _ => false,
            };
            for &(leaf, j) in reached.iter().flatten() {
                if defers(leaf) {
                    refs_deferred += 1;
                    defer_keys.push(old_segs[j as usize].0);
                }
            }
        }
        // Filtering every leaf drops the deferred references too: that is a flush.
        let flush = !self.deferred.is_empty()
            && (filter_all
                || (self.deferred_refs + refs_deferred) * DEFERRED_FRACTION > self.ref_total);
        if flush {
            // Everything removed goes now, with what waited.
            refs_deferred = 0;
            defer_keys.clear();
        }
        for k in defer_keys {
            self.deferred.insert(k);
        }
        self.deferred_refs += refs_deferred;

        // The new references grouped by leaf in batch order (a counting sort): leaf `i`
        // takes `new_refs[j]` for `j` in `order[run[i].0..run[i].1]`.
        let mut run: Vec<(u32, u32)> = vec![(0, 0); nodes];
        for &(leaf, _) in parts.iter().flatten() {
            run[leaf as usize].1 += 1;
        }
        let mut total = 0;
        for r in &mut run {
            let count = r.1;
            *r = (total, total);
            total += count;
        }
        let mut order = vec![0u32; total as usize];
        for &(leaf, j) in parts.iter().flatten() {
            let end = &mut run[leaf as usize].1;
            order[*end as usize] = j;
            *end += 1;
        }

        let settings = self.settings;
        let deferred = &self.deferred;
        // Lazy leaves (see `RayMapSettings::lazy_leaf_removals`) need the live keys.
        let live =
            store.filter(|_| settings.lazy_leaf_removals && !settings.defer_large_leaf_removals);
        let (refs_removed, refs_added, leaves_touched, refs_left_stale) = self
            .arena
            .nodes
            .par_iter_mut()
            .zip(removals.par_iter().zip(run.par_iter()))
            .map(|(node, (&c, &(a, b)))| {
                let NodeKind::Leaf {
                    refs,
                    settled,
                    stale,
                } = &mut node.kind
                else {
                    return (0, 0, 0, 0);
                };
                let old_stale = flush && *stale > 0;
                if c == 0 && a == b && !old_stale {
                    return (0, 0, 0, 0);
                }
                let before = refs.len();
                let defer = !flush && c != u32::MAX && defers_filtering(&settings, before);
                let mut left_stale = 0;
                if c > 0 && defer {
                    *stale += c;
                } else if let (Some(store), true) = (live, c > 0) {
                    // The walk's count is an upper bound (a reached leaf may not hold a
                    // removed ray), so the leaf is filtered no later than it should be.
                    if c != u32::MAX
                        && (*stale as usize + c as usize) * LAZY_STALE_FRACTION < before
                    {
                        *stale += c;
                        left_stale = c as usize;
                    } else if *stale > 0 {
                        refs.retain(|r| !gone.contains(r.key) && store.is_live(r.key));
                        *stale = 0;
                    } else {
                        refs.retain(|r| !gone.contains(r.key));
                    }
                } else if c > 0 || old_stale {
                    if *stale > 0 && !deferred.is_empty() {
                        // Filtering drops this leaf's earlier deferred references too.
                        refs.retain(|r| !gone.contains(r.key) && !deferred.contains(r.key));
                        *stale = 0;
                    } else {
                        // Stale references a lazy patch left (no deferred set names them)
                        // stay, and so does their count.
                        refs.retain(|r| !gone.contains(r.key));
                    }
                }
                let dropped = before - refs.len();
                let mut dirs = (node.dir_min, node.dir_max);
                // Grown by an eighth, not doubled: a full leaf's copy is paid once
                // either way, and doubling the leaves a refined map's first patch reaches
                // had copied 1.6 GB into 3.2 GB (the large room at 10⁶ paths). An
                // eighth covers what later patches add before lazy leaves are filtered
                // (1/16 stale); maps kept between frames leave that room at each split
                // (`reserve_leaf_growth`), so their first patch moves nothing.
                let extra = b as usize - a as usize;
                if refs.capacity() - refs.len() < extra {
                    let grow = extra.max(refs.len() / super::LEAF_GROWTH_FRACTION).max(8);
                    crate::math::reserve_exact_huge(refs, grow);
                }
                for &j in &order[a as usize..b as usize] {
                    let r = new_refs[j as usize];
                    dirs = (dirs.0.min(r.seg.d), dirs.1.max(r.seg.d));
                    refs.push(r);
                }
                (node.dir_min, node.dir_max) = dirs;
                // Changed references may now split; so may stale ones be dropped by a split.
                *settled = false;
                (dropped, (b - a) as usize, 1, left_stale)
            })
            .reduce(
                || (0, 0, 0, 0),
                |x, y| (x.0 + y.0, x.1 + y.1, x.2 + y.2, x.3 + y.3),
            );
        if flush {
            self.deferred.clear();
            self.deferred_refs = 0;
        }
        if refs_added > 0 {
            self.grow_interior_dirs();
        }
        self.ref_total = self.ref_total - refs_removed + refs_added;
        PatchStats {
            refs_removed,
            refs_added,
            rays_indexed: new_refs.len(),
            leaves_touched,
            refs_deferred: refs_deferred + refs_left_stale,
            flushed: flush,
            walked: walk,
        }
    }

    /// Whether a patch finds the leaves holding its `removed` rays by walking them (else it
    /// filters every leaf). `reached_per_ray` is the mean number of leaves a ray of the
    /// batch reaches (the added rays', which replace the removed ones), when there are
    /// enough of them to tell.
    ///
    /// Walking costs about [`WALK_COST_PER_LEAF`] filtered references per leaf reached.
    /// A map that defers large leaves' removals filters little after a walk, so the walk
    /// pays while it costs less than filtering everything; else every reached leaf is
    /// filtered whole, and the walk pays only for the references of the leaves it spares:
    /// about `e^(−reached / leaves)` of them when removals spread over the map, as a
    /// reshot path's rays do (a clustered removal may be walked where filtering would have
    /// been cheaper, or the reverse; either way the patch is the same). On the block
    /// slide's render maps (50,000 nodes, 25,000 leaves, 3.4 M references, 43,000 rays out
    /// with 549,000 leaf visits) the walk took 23–30 ms and spared 4 % of the leaves.
    fn walks_removals(&self, removed: usize, reached_per_ray: Option<f64>) -> bool {
        // Lazy maps keep the rule of maps that filter at once, which overstates their walk's
        // cost (a lazy leaf is filtered only now and then) and so picks filtering every
        // leaf a little early: walking whenever it costs less than filtering all, as a
        // deferring map does, made the block slide's updates slower (medians of two
        // paired runs: 117 and 113 ms against 77 and 91 ms), its removals reaching
        // nearly every leaf.
        let (Some(per_ray), false) = (reached_per_ray, self.settings.defer_large_leaf_removals)
        else {
            return removed.saturating_mul(WALK_COST_REFS) < self.ref_total;
        };
        let reached = removed as f64 * per_ray;
        let spared = self.ref_total as f64 * (-reached / self.leaf_count() as f64).exp();
        reached * WALK_COST_PER_LEAF < spared
    }

    /// Every (leaf, item index) pair of the leaves each item's segment reaches (the walk
    /// of [`RayMap::insert`]), found in parallel without touching the map: one list per
    /// chunk of items, chunks in order, each in item order.
    fn reached_leaves<T: Sync>(
        &self,
        items: &[T],
        seg: impl Fn(&T) -> &Seg + Sync,
    ) -> Vec<Vec<(u32, u32)>> {
        items
            .par_chunks(WALK_CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let base = (c * WALK_CHUNK) as u32;
                let mut out = Vec::with_capacity(4 * chunk.len());
                self.walk_batch(chunk, &seg, |i, j| out.push((i, base + j)));
                out
            })
            .collect()
    }

    /// Grows every interior node's direction bounds to hold its children's (post-order),
    /// which keeps them conservative after leaves grew.
    fn grow_interior_dirs(&mut self) {
        // Pre-order list of interior nodes; visiting it backwards sees children first.
        let mut order = Vec::new();
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            if let Some(c) = self.arena.nodes[i as usize].children() {
                order.push(i);
                stack.extend([c, c + 1]);
            }
        }
        for &i in order.iter().rev() {
            let c = self.arena.nodes[i as usize].children().unwrap_or(0) as usize;
            let (l, r) = (&self.arena.nodes[c], &self.arena.nodes[c + 1]);
            let lo = l.dir_min.min(r.dir_min);
            let hi = l.dir_max.max(r.dir_max);
            let n = &mut self.arena.nodes[i as usize];
            n.dir_min = n.dir_min.min(lo);
            n.dir_max = n.dir_max.max(hi);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::DEFERRED_FRACTION;
    use crate::color::Rgb;
    use crate::math::{Aabb, Vec3};
    use crate::paths::{PathStore, StoredRay};
    use crate::raymap::{RayMap, RayMapSettings};

    fn ray(i: usize) -> StoredRay {
        let f = i as f32;
        StoredRay::new(
            Vec3::new((f * 0.37) % 1.0, (f * 0.61) % 1.0, (f * 0.83) % 1.0),
            Vec3::new((f * 0.11).cos(), (f * 0.3).sin(), (f * 0.7).cos()).normalize(),
            0.3,
            Rgb::WHITE,
        )
    }

    #[test]
    fn removed_sets_hold_every_version_of_a_reused_slot() {
        use slotmap::KeyData;
        let key = |slot: u64, version: u64| {
            crate::paths::RayKey::from(KeyData::from_ffi((version << 32) | slot))
        };
        let mut set = super::RemovedSet::from_keys([key(3, 1), key(700, 5), key(3, 7)]);
        set.insert(key(3, 7));
        for k in [key(3, 1), key(700, 5), key(3, 7)] {
            assert!(set.contains(k), "{k:?}");
        }
        for k in [key(3, 3), key(700, 1), key(4, 1), key(1 << 20, 1)] {
            assert!(!set.contains(k), "{k:?}");
        }
        assert!(!set.is_empty());
        set.clear();
        assert!(set.is_empty() && !set.contains(key(3, 1)) && !set.contains(key(3, 7)));
    }

    /// Leaf contents in node order: the full observable state of the references.
    fn leaves(map: &RayMap) -> Vec<Vec<crate::paths::RayKey>> {
        map.arena
            .nodes
            .iter()
            .map(|n| match &n.kind {
                super::NodeKind::Leaf { refs, .. } => refs.iter().map(|r| r.key).collect(),
                _ => Vec::new(),
            })
            .collect()
    }

    /// 200 paths of 20 rays `ray(i)`.
    fn two_hundred_paths() -> PathStore {
        let mut store = PathStore::default();
        for p in 0..200 {
            store.push_path(0, (p * 20..p * 20 + 20).map(ray).collect::<Vec<_>>());
        }
        store
    }

    /// Range, box and kNN answers of `map` (frozen) equal those of a map built afresh over
    /// `store` with `settings` in the root box `b`, at 20 points across the box.
    fn assert_answers_as_fresh(map: &RayMap, store: &PathStore, b: Aabb, settings: RayMapSettings) {
        use crate::raymap::{Domain, KnnQuery, KnnState, Metric, QueryScratch, RangeQuery};
        let mut fresh = RayMap::build_eager(store, b, settings);
        let mut scratch = QueryScratch::new();
        let mut state = KnnState::new();
        for q in 0..20 {
            let x = Vec3::new(0.05 * q as f32, 0.5, 0.3 + 0.02 * q as f32);
            let range = RangeQuery::new(Domain::Sphere { x, r: 0.2 });
            let (mut a, mut f) = (Vec::new(), Vec::new());
            map.range_frozen(store, &range, &mut scratch, &mut a);
            fresh.range(store, &range, &mut scratch, &mut f);
            let keys = |v: &[crate::raymap::Neighbor]| {
                let mut k: Vec<_> = v.iter().map(|n| n.key).collect();
                k.sort_unstable();
                k
            };
            assert_eq!(keys(&a), keys(&f));
            let aabb = Aabb::new(x - 0.15, x + Vec3::new(0.1, 0.2, 0.05));
            let (mut a, mut f) = (Vec::new(), Vec::new());
            map.rays_in_box_frozen(store, aabb, &mut scratch, &mut a);
            fresh.rays_in_box(store, aabb, &mut scratch, &mut f);
            a.sort_unstable();
            f.sort_unstable();
            assert_eq!(a, f);
            let knn = KnnQuery::surface(x, Vec3::Y, Metric::Segment, 10);
            let (mut a, mut f) = (Vec::new(), Vec::new());
            map.knn_frozen(store, &knn, &mut state, &mut a);
            fresh.knn(store, &knn, &mut state, &mut f);
            let d =
                |v: &[crate::raymap::Neighbor]| v.iter().map(|n| n.distance).collect::<Vec<_>>();
            assert_eq!(d(&a), d(&f));
        }
    }

    /// `paths` paths of 30 rays `ray(i)` in the unit box, and an eagerly built map over
    /// them with 4-ray leaves.
    fn fine_map(paths: usize, ray: impl Fn(usize) -> StoredRay) -> (PathStore, RayMap) {
        let mut store = PathStore::default();
        for p in 0..paths {
            store.push_path(0, (p * 30..p * 30 + 30).map(&ray).collect::<Vec<_>>());
        }
        let settings = RayMapSettings {
            max_leaf_rays: 4,
            ..RayMapSettings::default()
        };
        let map = RayMap::build_eager(&store, Aabb::new(Vec3::ZERO, Vec3::ONE), settings);
        (store, map)
    }

    #[test]
    fn a_patch_equals_removing_and_inserting_one_by_one() {
        // Many paths cut (removals reach most leaves: every leaf is filtered), or one (its
        // rays are walked to their leaves).
        let mut walked = Vec::new();
        for (step, keep) in [(3, 7), (40, 28)] {
            let (mut store, mut batch) = fine_map(40, ray);
            let mut single = batch.clone();
            let mut gone = Vec::new();
            let mut added = Vec::new();
            for p in (0..40).step_by(step) {
                gone.extend(store.truncate_path(p as u32, keep));
                let first = 2000 + p * 50;
                added.extend(store.append_rays(p as u32, (first..first + 20).map(ray)));
            }
            single.remove_batch(&gone);
            for &k in &added {
                assert!(single.insert(&store, k));
            }
            // With the added rays' values given, the same patch.
            let mut by_value = batch.clone();
            let values: Vec<(crate::paths::RayKey, StoredRay)> =
                added.iter().map(|&k| (k, *store.ray(k).unwrap())).collect();
            let stats = batch.patch(&store, &gone, &added);
            assert_eq!(by_value.patch_rays(&store, &gone, &values), stats);
            assert!(leaves(&by_value) == leaves(&batch), "patch_rays differs");
            walked.push(stats.walked);
            assert_eq!(stats.rays_indexed, added.len());
            assert_eq!(batch.reference_count(), single.reference_count());
            assert!(leaves(&batch) == leaves(&single), "leaf contents differ");
            batch.validate(&store).unwrap();
            for (a, b) in batch.arena.nodes.iter().zip(&single.arena.nodes) {
                assert_eq!((a.dir_min, a.dir_max), (b.dir_min, b.dir_max));
            }
        }
        assert_eq!(
            walked,
            [false, true],
            "both ways of finding removed references"
        );
    }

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
        let (mut store, mut batch) = fine_map(20, ray);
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

    #[test]
    fn large_leaves_defer_removals_and_answers_stay_exact() {
        // Leaves far above DEFER_MIN_REFS: removals are deferred, then flushed.
        let mut store = two_hundred_paths();
        let settings = RayMapSettings {
            max_leaf_rays: 600,
            defer_large_leaf_removals: true,
            ..RayMapSettings::default()
        };
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let mut map = RayMap::build_eager(&store, b, settings);
        assert!(map.leaf_count() > 1, "the test wants several large leaves");
        // The same tree patched without deferral: its references are the live ones, so the
        // difference is exactly the stale references the deferring map holds.
        let mut exact = map.clone();
        exact.settings.defer_large_leaf_removals = false;
        let mut most_stale = 0;
        let mut deferred = 0;
        let mut flushed = false;
        for round in 0..80u32 {
            let mut gone = Vec::new();
            let mut added = Vec::new();
            // Few removals against many references: they are walked, not scanned for.
            for p in [round as usize * 5 % 200, (round as usize * 5 + 101) % 200] {
                gone.extend(store.truncate_path(p as u32, 15));
                let first = 10_000 + (round as usize * 200 + p) * 5;
                added.extend(store.append_rays(p as u32, (first..first + 5).map(ray)));
            }
            let stats = map.patch(&store, &gone, &added);
            assert_eq!(exact.patch(&store, &gone, &added).refs_deferred, 0);
            deferred += stats.refs_deferred;
            flushed |= stats.flushed;
            // The flush rule bounds the stale references by 1/8 of the map's.
            let stale = map.reference_count() - exact.reference_count();
            assert!(
                stale * DEFERRED_FRACTION <= map.reference_count(),
                "round {round}: {stale} stale of {} references",
                map.reference_count()
            );
            most_stale = most_stale.max(stale);
            if round % 4 != 3 {
                continue;
            }
            map.validate(&store).unwrap();
            assert_answers_as_fresh(&map, &store, b, settings);
        }
        // A patch that filters every leaf drops the deferred references with the rest.
        let gone = store.truncate_path(7, 15);
        let added = store.append_rays(7, (90_000..90_005).map(ray));
        map.patch(&store, &gone, &added);
        exact.patch(&store, &gone, &added);
        assert!(
            !map.deferred.is_empty(),
            "the test wants deferred references here"
        );
        let (mut gone, mut added) = (Vec::new(), Vec::new());
        for p in 0..200 {
            gone.extend(store.truncate_path(p, 1));
            let first = 100_000 + p as usize * 30;
            added.extend(store.append_rays(p, (first..first + 19).map(ray)));
        }
        let stats = map.patch(&store, &gone, &added);
        exact.patch(&store, &gone, &added);
        assert!(!stats.walked && stats.flushed, "{stats:?}");
        assert!(map.deferred.is_empty() && map.deferred_refs == 0);
        assert_eq!(map.reference_count(), exact.reference_count());
        map.validate(&store).unwrap();
        assert!(deferred > 0, "no removal was deferred");
        assert!(
            flushed,
            "the deferred references were never flushed ({deferred} deferred, {} refs)",
            map.reference_count()
        );
        assert!(most_stale > 0, "no stale reference was ever held");
    }

    #[test]
    fn lazy_leaves_keep_a_bounded_share_of_stale_keys_and_answers_stay_exact() {
        use super::LAZY_STALE_FRACTION;
        let mut store = two_hundred_paths();
        let settings = RayMapSettings {
            max_leaf_rays: 300,
            lazy_leaf_removals: true,
            // As the density maps an engine keeps: split leaves leave room to grow.
            reserve_leaf_growth: true,
            ..RayMapSettings::default()
        };
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let mut map = RayMap::build_eager(&store, b, settings);
        assert!(map.leaf_count() > 1, "the test wants several leaves");
        let mut exact = map.clone();
        exact.settings.lazy_leaf_removals = false;
        // Per leaf: (stale keys held, references, the leaf's stale count).
        let stale_of = |m: &RayMap, store: &PathStore| -> Vec<(usize, usize, usize)> {
            m.arena
                .nodes
                .iter()
                .filter_map(|n| match &n.kind {
                    super::NodeKind::Leaf { refs, stale, .. } => {
                        let dead = refs.iter().filter(|r| !store.is_live(r.key)).count();
                        Some((dead, refs.len(), *stale as usize))
                    }
                    _ => None,
                })
                .collect()
        };
        let mut left_stale = 0;
        for round in 0..60u32 {
            let (mut gone, mut added) = (Vec::new(), Vec::new());
            for p in [round as usize * 7 % 200, (round as usize * 7 + 101) % 200] {
                gone.extend(store.truncate_path(p as u32, 12));
                let first = 10_000 + (round as usize * 200 + p) * 8;
                added.extend(store.append_rays(p as u32, (first..first + 8).map(ray)));
            }
            left_stale += map.patch(&store, &gone, &added).refs_deferred;
            assert_eq!(exact.patch(&store, &gone, &added).refs_deferred, 0);
            // Every leaf's stale keys stay under 1/16 of its references, and its count
            // covers them (so turning lazy removals off finds them).
            for (dead, refs, count) in stale_of(&map, &store) {
                assert!(dead * LAZY_STALE_FRACTION <= refs, "{dead} stale of {refs}");
                assert!(dead <= count, "{dead} stale keys, counted {count}");
            }
            // A removal without the store (no lazy leaves) keeps the earlier counts.
            if round == 40 {
                let gone = store.truncate_path(3, 16);
                map.remove_batch(&gone);
                exact.remove_batch(&gone);
            }
            // Refining around points drops the stale keys of the leaves it splits.
            if round == 30 {
                let before = stale_of(&map, &store).iter().map(|s| s.0).sum::<usize>();
                let points: Vec<Vec3> = (0..50).map(|i| Vec3::splat(0.02 * i as f32)).collect();
                map.refine_around(&store, &points);
                let after = stale_of(&map, &store).iter().map(|s| s.0).sum::<usize>();
                assert!(
                    after <= before,
                    "{after} stale after refining, {before} before"
                );
            }
            if round % 5 != 4 {
                continue;
            }
            map.validate(&store).unwrap();
            assert_answers_as_fresh(&map, &store, b, settings);
        }
        assert!(left_stale > 0, "no removal was left stale");
        // Turning lazy removals off drops every stale key.
        map.set_lazy_leaf_removals(&store, false);
        assert!(stale_of(&map, &store).iter().all(|s| s.0 == 0));
        map.validate(&store).unwrap();
    }
}
