//! Lazy subdivision of leaves, and the two ways a traversal enters a node (lazy or frozen).
//!
//! # When a leaf splits
//! When a `&mut` query enters a leaf holding more than `max_leaf_rays` references, at depth
//! below `max_depth` and with a box diagonal above `min_extent_fraction` of the root's.
//!
//! # Spatial split rule
//! Median of the midpoints of the rays' parts inside the leaf, on the longest axis of the
//! leaf box (the box centre if the median is on the boundary). A ray goes to every child
//! whose padded box its indexed segment meets. A split after which a child would still
//! hold more than `max_child_fraction` (default 7/8) of the parent's references is refused
//! and the next-longest axis is tried; when no axis passes, the leaf is split by direction
//! or settles.
//!
//! Why 7/8 and not "every reference": rays longer than the leaf straddle most planes
//! through it and are copied into both children. Where such rays dominate (a scene a
//! thousand times larger than the region its queries refine, crossed by long rays), a
//! split that separates one ray in ten leaves both children with about as many
//! references to scan as the parent while adding nearly one reference per ray; accepted
//! level after level down to `max_depth` — the diagonal limit does not stop it, as the
//! refused long axis leaves needle-shaped leaves whose diagonal stays long — the
//! references grow exponentially with depth (the Cornell box with its back wall scaled
//! 1000×: 193 references per ray at 72,000 rays, 93 % of the splits keeping over 9/10 of
//! the references in a child). On the Cornell box about 1 % of the splits kept more than
//! 7/8 (most keep 1/2 to 3/4), so refusing them changes little there. Every accepted split shrinks the
//! larger child by at least 1/8, so a chain of splits from `n` references down to
//! `max_leaf_rays` is at most `log(n / max_leaf_rays) / log(8/7)` deep.
//!
//! # Directional split rule and policy
//! A directional node splits by the *sign* of one direction component (`d[a] < 0` left,
//! `d[a] ≥ 0` right), on the axis whose sign split is most balanced. Both children keep the
//! parent's box and every ray goes to exactly one child, so it costs two nodes and no
//! extra references. For a front-side query with normal `±e_a` one child is then skipped
//! outright (its direction bounds give `min d·n ≥ 0`); a median threshold would skip
//! nothing for axis-aligned normals, which is why the sign is used.
//!
//! Policy (measured on 200k room rays with 32-ray leaves, front-side kNN k = 50 at floor
//! points): a leaf holding at most `directional_below_refs` references (default 128 =
//! 2 × 64) prefers the sign split, so the last level above the leaves culls by direction:
//! −27 % references examined, ≈ −10 % time. Larger leaves split spatially unless the spatial split is poor:
//! its expected relative cost `(n_l·V_l + n_r·V_r)/(n·V)` for point queries (≈ ½ when it
//! separates well, → 1 when long rays straddle the plane) exceeds
//! `directional_split_cost` (default 0.85; a sign split costs ≈ 5/6 for front-side
//! queries with axis-aligned normals). A directional split is also taken when no spatial
//! split separates. Splitting by direction first (octants at the top) examined fewer
//! references but scored more rays and visited more nodes: slower.

use rayon::prelude::*;

use super::RayMap;
use super::leaf_ray::LeafRay;
use super::node::{Node, NodeKind, dir_bounds, split_box};
use super::scratch::QueryStats;
use super::walk::clip_slab;
use crate::math::{Aabb, Vec3, reserve_exact_huge};
use crate::paths::PathStore;

/// How a traversal enters nodes: [`Lazy`] refines and stamps, [`Frozen`] only reads.
pub(crate) trait Access {
    /// True when [`Access::enter`] may split nodes.
    const REFINES: bool;
    /// The map being traversed.
    fn map(&self) -> &RayMap;
    /// Called before the traversal reads node `i`; may split it.
    fn enter(&mut self, store: &PathStore, i: u32, stats: &mut QueryStats);
    /// Like [`Access::enter`], splitting only a leaf of more than `min_refs` references.
    fn enter_coarse(&mut self, store: &PathStore, i: u32, stats: &mut QueryStats, min_refs: usize);
}

/// Read-only traversal: unsplit leaves are answered as they are.
pub(crate) struct Frozen<'a>(pub &'a RayMap);

impl Access for Frozen<'_> {
    const REFINES: bool = false;

    #[inline]
    fn map(&self) -> &RayMap {
        self.0
    }

    #[inline]
    fn enter(&mut self, _store: &PathStore, _i: u32, stats: &mut QueryStats) {
        stats.nodes_visited += 1;
    }

    #[inline]
    fn enter_coarse(&mut self, _store: &PathStore, _i: u32, stats: &mut QueryStats, _: usize) {
        stats.nodes_visited += 1;
    }
}

/// Refining traversal: stamps the LRU clock and splits big leaves on entry.
pub(crate) struct Lazy<'a>(pub &'a mut RayMap);

impl<'a> Lazy<'a> {
    /// Starts a `&mut` query on `map` (advances its epoch).
    pub fn begin(map: &'a mut RayMap) -> Self {
        map.begin_epoch();
        Lazy(map)
    }
}

impl Access for Lazy<'_> {
    const REFINES: bool = true;

    #[inline]
    fn map(&self) -> &RayMap {
        self.0
    }

    fn enter(&mut self, store: &PathStore, i: u32, stats: &mut QueryStats) {
        self.enter_coarse(store, i, stats, 0);
    }

    fn enter_coarse(&mut self, store: &PathStore, i: u32, stats: &mut QueryStats, min_refs: usize) {
        stats.nodes_visited += 1;
        let map = &mut *self.0;
        let epoch = map.epoch;
        map.arena.nodes[i as usize].last_visit = epoch;
        let large = || match &map.arena.nodes[i as usize].kind {
            NodeKind::Leaf { refs, .. } => refs.len() > min_refs,
            _ => false,
        };
        if map.wants_split(i) && large() && map.try_split(store, i) {
            stats.splits += 1;
        }
        // Stamp the children too: they may wait in the caller's queue.
        if let Some(c) = map.arena.nodes[i as usize].children() {
            map.arena.nodes[c as usize].last_visit = epoch;
            map.arena.nodes[c as usize + 1].last_visit = epoch;
        }
    }
}

/// A leaf of at least this many references is split with its passes over them in
/// parallel (clipping, midpoints, sides, the children's copies and direction bounds), so
/// the few huge splits at the top of a large map (millions of references each, one at a
/// time) use every core. Every pass computes what the sequential one does, in the same
/// order, so the tree does not depend on the thread count.
const PARALLEL_SPLIT_REFS: usize = 1 << 15;

/// What a leaf turns into.
#[derive(Clone, Copy, Debug)]
enum Plan {
    Spatial {
        axis: usize,
        pos: f32,
        nl: usize,
        nr: usize,
        cost: f32,
    },
    Directional {
        axis: usize,
    },
}

/// Memory one leaf split works in, reused from split to split.
#[derive(Clone, Debug, Default)]
pub(crate) struct SplitScratch {
    /// Midpoint coordinates, for the median.
    vals: Vec<f32>,
    /// Per reference of the leaf being split: its interval clipped to the leaf's box.
    clipped: Vec<Option<(f32, f32)>>,
    /// Per reference of the leaf being split: the children it goes to (bit 0 left, 1 right).
    sides: Vec<u8>,
}

/// A leaf's split worked out but not yet made: the plan and the two children's boxes and
/// references.
pub(crate) struct PreparedSplit {
    plan: Plan,
    boxes: (Aabb, Aabb),
    left: Vec<LeafRay>,
    right: Vec<LeafRay>,
    /// Direction bounds of `left` and `right`.
    dirs: [(Vec3, Vec3); 2],
}

/// What a leaf's split would do.
pub(crate) enum SplitOutcome {
    /// Split it so.
    Split(PreparedSplit),
    /// No split separates its references: mark it settled.
    Settle,
    /// Leave it (small enough, or not a leaf that may split).
    Keep,
}

impl RayMap {
    /// True when node `i` is a leaf that the termination rules allow to split.
    #[inline]
    pub(crate) fn wants_split(&self, i: u32) -> bool {
        let node = &self.arena.nodes[i as usize];
        match &node.kind {
            NodeKind::Leaf { refs, settled, .. } => {
                !settled
                    && refs.len() > self.settings.max_leaf_rays
                    && node.depth < self.settings.max_depth
                    && node.bounds.diagonal() > self.min_diagonal
            }
            _ => false,
        }
    }

    /// Refines every leaf the rules (and the budget) allow, top down.
    pub(crate) fn refine_all(&mut self, store: &PathStore) {
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            if self.wants_split(i) {
                self.try_split(store, i);
            }
            if let Some(c) = self.arena.nodes[i as usize].children() {
                stack.extend([c, c + 1]);
            }
        }
    }

    /// Splits leaf `i` (dropping its stale keys) if a useful split exists and fits in the
    /// budget; returns whether it split. A leaf that no split separates is marked settled.
    pub(crate) fn try_split(&mut self, store: &PathStore, i: u32) -> bool {
        let idx = i as usize;
        let NodeKind::Leaf { refs, .. } = &mut self.arena.nodes[idx].kind else {
            return false;
        };
        let mut refs = std::mem::take(refs);
        // Keep the live rays (their segment copies are exact); rays may have left the store
        // without the map being told (deferred removals, or removals from the store only).
        let before = refs.len();
        refs.retain(|r| store.is_live(r.key));
        self.ref_total -= before - refs.len();
        let n = refs.len();
        let mut scratch = std::mem::take(&mut self.split);
        let plan = if n > self.settings.max_leaf_rays {
            self.plan_split(&self.arena.nodes[idx], &refs, &mut scratch)
        } else {
            None
        };
        let Some(plan) = plan else {
            self.split = scratch;
            let settled = n > self.settings.max_leaf_rays;
            self.arena.nodes[idx].kind = NodeKind::Leaf {
                refs,
                settled,
                stale: 0,
            };
            return false;
        };
        // Make room in the budget, or give up for now.
        let extra_refs = match plan {
            Plan::Spatial { nl, nr, .. } => nl + nr - n,
            Plan::Directional { .. } => 0,
        };
        let extra = super::budget::bytes(2, extra_refs);
        if !self.fits(extra) && !self.make_room(store, extra, Some(self.epoch)) {
            self.split = scratch;
            self.stats.budget_refusals += 1;
            self.arena.nodes[idx].kind = NodeKind::Leaf {
                refs,
                settled: false,
                stale: 0,
            };
            return false;
        }
        let prepared = self.prepare(&self.arena.nodes[idx], plan, &refs, &scratch, None);
        self.split = scratch;
        drop(refs);
        self.commit(i, n, prepared);
        true
    }

    /// What splitting leaf `i` would do, worked out without changing the map (so leaves
    /// can be worked on in parallel); [`RayMap::apply_outcome`] then makes it so. The map
    /// must hold no deferred removals (their counts would be lost). A leaf holding lazy
    /// stale references (`stale > 0`) drops every key `store` no longer holds; otherwise
    /// references to rays removed from the store only are kept, and skipped by queries as
    /// ever.
    pub(crate) fn prepare_leaf_split(
        &self,
        i: u32,
        scratch: &mut SplitScratch,
        store: &PathStore,
    ) -> SplitOutcome {
        debug_assert!(self.deferred.is_empty());
        if !self.wants_split(i) {
            return SplitOutcome::Keep;
        }
        let node = &self.arena.nodes[i as usize];
        let NodeKind::Leaf { refs, stale, .. } = &node.kind else {
            return SplitOutcome::Keep;
        };
        // A leaf left stale by lazy removals drops its stale keys into no child.
        let live = (*stale > 0).then_some(store);
        match self.plan_split(node, refs, scratch) {
            Some(plan) => SplitOutcome::Split(self.prepare(node, plan, refs, scratch, live)),
            None => SplitOutcome::Settle,
        }
    }

    /// Makes `outcome` (from [`RayMap::prepare_leaf_split`] on leaf `i`, the map unchanged
    /// since). A split leaf's old reference list is handed back for the caller to free, in
    /// parallel with others: freeing large lists is not free. A split that does not fit in
    /// the budget is not made (nothing is collapsed for it) and the leaf is left to lazy
    /// refinement.
    pub(crate) fn apply_outcome(&mut self, i: u32, outcome: SplitOutcome) -> Option<Vec<LeafRay>> {
        match outcome {
            SplitOutcome::Split(split) => {
                let n = match &self.arena.nodes[i as usize].kind {
                    NodeKind::Leaf { refs, .. } => refs.len(),
                    _ => 0,
                };
                let added = split.left.len() + split.right.len();
                if !self.fits(super::budget::bytes(2, added.saturating_sub(n))) {
                    self.stats.budget_refusals += 1;
                    return None;
                }
                let refs = match &mut self.arena.nodes[i as usize].kind {
                    NodeKind::Leaf { refs, .. } => std::mem::take(refs),
                    _ => Vec::new(),
                };
                self.commit(i, refs.len(), split);
                Some(refs)
            }
            SplitOutcome::Settle => {
                if let NodeKind::Leaf { settled, .. } = &mut self.arena.nodes[i as usize].kind {
                    *settled = true;
                }
                None
            }
            SplitOutcome::Keep => None,
        }
    }

    /// Chooses the split of leaf `node` over the rays `segs`, or `None`.
    fn plan_split(
        &self,
        node: &Node,
        segs: &[LeafRay],
        scratch: &mut SplitScratch,
    ) -> Option<Plan> {
        let spatial = self.plan_spatial(node, segs, scratch);
        let directional = if self.settings.enable_directional_splits {
            match spatial {
                Some(Plan::Spatial { cost, .. })
                    if cost <= self.settings.directional_split_cost
                        && segs.len() > self.settings.directional_below_refs =>
                {
                    None
                }
                _ => plan_directional(segs, &self.padded(&node.bounds)),
            }
        } else {
            None
        };
        directional.or(spatial)
    }

    /// The median-midpoint spatial split on the longest axis that separates, or `None`.
    /// Leaves `scratch.sides` holding, per reference, which children of the returned split
    /// it goes to (bit 0 left, bit 1 right).
    fn plan_spatial(
        &self,
        node: &Node,
        segs: &[LeafRay],
        scratch: &mut SplitScratch,
    ) -> Option<Plan> {
        let b = node.bounds;
        let pb = self.padded(&b);
        let n = segs.len();
        let ext = b.extent();
        let mut axes = [0usize, 1, 2];
        axes.sort_by(|&a, &c| ext[c].total_cmp(&ext[a]));
        // Each reference's interval clipped to the leaf's padded box, once: a child's box
        // differs from it on the split axis only, so one slab test per child gives the
        // full clip against the child's padded box bit for bit (see `walk.rs`).
        let SplitScratch {
            vals,
            clipped,
            sides,
        } = scratch;
        let parallel = n >= PARALLEL_SPLIT_REFS;
        if parallel {
            segs.par_iter()
                .map(|r| r.seg.clip(&pb))
                .collect_into_vec(clipped);
        } else {
            clipped.clear();
            clipped.extend(segs.iter().map(|r| r.seg.clip(&pb)));
        }
        for axis in axes {
            let (lo, hi) = (b.min[axis], b.max[axis]);
            if hi <= lo {
                continue;
            }
            // Median of the midpoints of the parts inside the leaf.
            let midpoint = |(LeafRay { seg: s, .. }, c): (&LeafRay, &Option<(f32, f32)>)| {
                let (ta, tb) = c.unwrap_or((s.t0, s.t1));
                s.o[axis] + s.d[axis] * (0.5 * (ta + tb))
            };
            if parallel {
                segs.par_iter()
                    .zip(clipped.par_iter())
                    .map(midpoint)
                    .collect_into_vec(vals);
            } else {
                vals.clear();
                vals.extend(segs.iter().zip(clipped.iter()).map(midpoint));
            }
            let (_, med, _) = vals.select_nth_unstable_by(n / 2, f32::total_cmp);
            let mut pos = *med;
            if !(pos > lo && pos < hi) {
                pos = 0.5 * (lo + hi);
            }
            if !(pos > lo && pos < hi) {
                continue;
            }
            // Count both sides; refuse a split that leaves a child with nearly every
            // reference (at most `max_child_fraction`, and always fewer than all).
            let (l_lo, l_hi) = (lo - self.pad, pos + self.pad);
            let (r_lo, r_hi) = (pos - self.pad, hi + self.pad);
            let side_of = |(LeafRay { seg: s, .. }, c): (&LeafRay, &Option<(f32, f32)>)| {
                c.map_or(0u8, |(ta, tb)| {
                    let (o, d) = (s.o[axis], s.d[axis]);
                    let inv = 1.0 / d;
                    let l = clip_slab(o, d, inv, l_lo, l_hi, ta, tb).is_some();
                    let r = clip_slab(o, d, inv, r_lo, r_hi, ta, tb).is_some();
                    u8::from(l) | (u8::from(r) << 1)
                })
            };
            let count = |(l, r): (usize, usize), &side: &u8| {
                (l + usize::from(side & 1), r + usize::from(side >> 1))
            };
            let (nl, nr) = if parallel {
                segs.par_iter()
                    .zip(clipped.par_iter())
                    .map(side_of)
                    .collect_into_vec(sides);
                sides
                    .par_iter()
                    .fold(|| (0, 0), count)
                    .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
            } else {
                sides.clear();
                sides.extend(segs.iter().zip(clipped.iter()).map(side_of));
                sides.iter().fold((0, 0), count)
            };
            let larger = nl.max(nr);
            if larger < n && larger as f64 <= f64::from(self.settings.max_child_fraction) * n as f64
            {
                let cost =
                    (nl as f32 * (pos - lo) + nr as f32 * (hi - pos)) / (n as f32 * (hi - lo));
                return Some(Plan::Spatial {
                    axis,
                    pos,
                    nl,
                    nr,
                    cost,
                });
            }
        }
        None
    }

    /// The children of leaf `node` under `plan` (as [`RayMap::plan_split`] left `scratch`
    /// for it): their boxes and references (only those `live` holds, when given), the
    /// leaf itself untouched.
    fn prepare(
        &self,
        node: &Node,
        plan: Plan,
        refs: &[LeafRay],
        scratch: &SplitScratch,
        live: Option<&PathStore>,
    ) -> PreparedSplit {
        let keep = |r: &LeafRay| live.is_none_or(|s| s.is_live(r.key));
        let bounds = node.bounds;
        let mut left: Vec<LeafRay> = Vec::new();
        let mut right: Vec<LeafRay> = Vec::new();
        // Room for the references a child gets, and for growth when the map keeps it.
        let room = |n: usize| {
            if self.settings.reserve_leaf_growth {
                n + n / super::LEAF_GROWTH_FRACTION
            } else {
                n
            }
        };
        let boxes = match plan {
            Plan::Spatial {
                axis, pos, nl, nr, ..
            } => {
                reserve_exact_huge(&mut left, room(nl));
                reserve_exact_huge(&mut right, room(nr));
                debug_assert_eq!(scratch.sides.len(), refs.len());
                if refs.len() >= PARALLEL_SPLIT_REFS {
                    // Each child in reference order, as the loop below makes it.
                    let child = |bit: u8| {
                        refs.par_iter()
                            .zip(scratch.sides.par_iter())
                            .filter(move |&(r, &side)| side & bit != 0 && keep(r))
                            .map(|(r, _)| *r)
                    };
                    left.par_extend(child(1));
                    right.par_extend(child(2));
                } else {
                    for (r, &side) in refs.iter().zip(&scratch.sides) {
                        if !keep(r) {
                            continue;
                        }
                        if side & 1 != 0 {
                            left.push(*r);
                        }
                        if side & 2 != 0 {
                            right.push(*r);
                        }
                    }
                }
                split_box(&bounds, axis, pos)
            }
            Plan::Directional { axis } => {
                let nl = refs.iter().filter(|r| r.seg.d[axis] < 0.0).count();
                reserve_exact_huge(&mut left, room(nl));
                reserve_exact_huge(&mut right, room(refs.len() - nl));
                for r in refs.iter().filter(|r| keep(r)) {
                    if r.seg.d[axis] < 0.0 {
                        left.push(*r);
                    } else {
                        right.push(*r);
                    }
                }
                (bounds, bounds)
            }
        };
        // Minima and maxima: the same bounds in any order.
        let dirs_of = |refs: &[LeafRay]| {
            if refs.len() >= PARALLEL_SPLIT_REFS {
                // Chunks' bounds combined in chunk order, not in rayon's reduction tree:
                // min and max pick between -0 and +0 by order, and the tree's grouping
                // depends on the thread count.
                let chunks: Vec<_> = refs
                    .par_chunks(PARALLEL_SPLIT_REFS / 4)
                    .map(|c| dir_bounds(c.iter().map(|r| r.seg.d)))
                    .collect();
                chunks
                    .into_iter()
                    .fold(dir_bounds(std::iter::empty()), |a, b| {
                        (a.0.min(b.0), a.1.max(b.1))
                    })
            } else {
                dir_bounds(refs.iter().map(|r| r.seg.d))
            }
        };
        let dirs = [dirs_of(&left), dirs_of(&right)];
        PreparedSplit {
            plan,
            boxes,
            left,
            right,
            dirs,
        }
    }

    /// Replaces leaf `i`, which held `n` references (its list may already be taken out),
    /// by an interior node with the two leaf children of `split`.
    fn commit(&mut self, i: u32, n: usize, split: PreparedSplit) {
        let idx = i as usize;
        let depth = self.arena.nodes[idx].depth;
        let PreparedSplit {
            plan,
            boxes,
            left,
            right,
            dirs,
        } = split;
        match plan {
            Plan::Spatial { .. } => self.stats.spatial_splits += 1,
            Plan::Directional { .. } => self.stats.directional_splits += 1,
        }
        let added = left.len() + right.len();
        // Allocate the pair and turn the leaf into an interior node.
        let c = self.arena.alloc_pair();
        let epoch = self.epoch;
        self.arena.nodes[c as usize] = Node::leaf(boxes.0, dirs[0], left, depth + 1, epoch);
        self.arena.nodes[c as usize + 1] = Node::leaf(boxes.1, dirs[1], right, depth + 1, epoch);
        self.arena.nodes[idx].kind = match plan {
            Plan::Spatial { axis, pos, .. } => NodeKind::Spatial {
                axis: axis as u8,
                pos,
                children: c,
            },
            Plan::Directional { axis } => NodeKind::Directional {
                axis: axis as u8,
                threshold: 0.0,
                children: c,
            },
        };
        self.arena.live += 2;
        self.ref_total = self.ref_total + added - n;
    }
}

/// The sign split of one direction component that best separates the rays ending in the
/// leaf's (padded) box `b` from the rays starting in it, the more balanced one on a tie;
/// `None` if every component is one-signed. Where a leaf holds a piece of surface, the
/// rays ending there arrive at it and the rays starting there leave it, so the split falls
/// along its normal and a front-side query at the surface skips one child by its direction
/// bounds. (The most balanced split alone picked the first of several balanced components:
/// Cornell box, k = 16, 12 % more query time.)
fn plan_directional(segs: &[LeafRay], b: &Aabb) -> Option<Plan> {
    let n = segs.len();
    let inside = |p: Vec3| p.cmpge(b.min).all() && p.cmple(b.max).all();
    // Per component: Σ over rays of (ends inside − starts inside), signed by d's sign, and
    // the rays with a negative component.
    let (mut separation, mut negative) = ([0i64; 3], [0usize; 3]);
    for r in segs {
        let arrives = i64::from(inside(r.seg.at(r.seg.t1))) - i64::from(inside(r.seg.at(r.seg.t0)));
        for a in 0..3 {
            let neg = r.seg.d[a] < 0.0;
            separation[a] += if neg { arrives } else { -arrives };
            negative[a] += usize::from(neg);
        }
    }
    let mut best: Option<(usize, (i64, usize))> = None;
    for (axis, (sep, &neg)) in separation.iter().zip(&negative).enumerate() {
        let balance = neg.min(n - neg);
        let score = (sep.abs(), balance);
        if balance > 0 && best.is_none_or(|(_, b)| score > b) {
            best = Some((axis, score));
        }
    }
    best.map(|(axis, _)| Plan::Directional { axis })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;
    use crate::math::Aabb;
    use crate::paths::StoredRay;
    use crate::raymap::RayMapSettings;

    fn ray(o: Vec3, d: Vec3, length: f32) -> StoredRay {
        StoredRay::new(o, d.normalize(), length, Rgb::WHITE)
    }

    fn settings() -> RayMapSettings {
        RayMapSettings {
            max_leaf_rays: 4,
            ..RayMapSettings::default()
        }
    }

    #[test]
    fn a_directional_split_falls_along_the_surface_normal() {
        // A leaf around a piece of floor (y = 0): rays arrive from above and leave upwards,
        // their x and z components as balanced in sign as their y component.
        let b = Aabb::new(Vec3::new(0.0, -0.1, 0.0), Vec3::new(1.0, 0.1, 1.0));
        let mut segs = Vec::new();
        for i in 0..64 {
            let f = i as f32 / 64.0;
            let (sx, sz) = (
                if i % 2 == 0 { 1.0 } else { -1.0 },
                if i % 4 < 2 { 1.0 } else { -1.0 },
            );
            let p = Vec3::new(0.2 + 0.6 * f, 0.0, 0.8 - 0.6 * f);
            let arriving = i % 8 < 4;
            let d = Vec3::new(sx, if arriving { -1.0 } else { 1.0 }, sz).normalize();
            let (o, t1) = if arriving {
                (p - d * 2.0, 2.0)
            } else {
                (p, 2.0)
            };
            segs.push(LeafRay {
                seg: crate::raymap::geometry::Seg { o, d, t0: 0.0, t1 },
                key: crate::paths::RayKey::default(),
            });
        }
        assert!(matches!(
            plan_directional(&segs, &b),
            Some(Plan::Directional { axis: 1 })
        ));
    }

    #[test]
    fn a_split_that_separates_nothing_is_refused_and_settles() {
        // Identical rays: every plane through them keeps all references on one side.
        let mut store = PathStore::default();
        store.push_path(0, vec![ray(Vec3::splat(0.5), Vec3::X, 0.1); 20]);
        let mut map = RayMap::new(&store, Aabb::new(Vec3::ZERO, Vec3::ONE), settings());
        assert!(!map.try_split(&store, 0));
        assert!(!map.wants_split(0), "settled");
        assert_eq!(map.node_count(), 1);
        map.validate(&store).unwrap();
    }

    #[test]
    fn opposite_rays_at_one_place_split_by_direction() {
        // Rays through the same point in opposite directions: no spatial split separates
        // them, the sign of d_x does.
        let mut store = PathStore::default();
        let rays = (0..20).map(|i| {
            let s = if i % 2 == 0 { 1.0 } else { -1.0 };
            ray(Vec3::splat(0.5), Vec3::new(s, 0.01 * i as f32, 0.0), 0.05)
        });
        store.push_path(0, rays.collect::<Vec<_>>());
        let mut map = RayMap::new(&store, Aabb::new(Vec3::ZERO, Vec3::ONE), settings());
        map.refine_all(&store);
        assert!(map.stats().directional_splits >= 1, "{:?}", map.stats());
        map.validate(&store).unwrap();
        // Without directional splits the same rays stay in a settled leaf or split spatially.
        let off = RayMapSettings {
            enable_directional_splits: false,
            ..settings()
        };
        let mut plain = RayMap::new(&store, Aabb::new(Vec3::ZERO, Vec3::ONE), off);
        plain.refine_all(&store);
        assert_eq!(plain.stats().directional_splits, 0);
        plain.validate(&store).unwrap();
    }

    #[test]
    fn a_spatial_split_partitions_the_box_and_duplicates_straddlers() {
        let mut store = PathStore::default();
        let rays = (0..10).map(|i| ray(Vec3::new(0.05 + 0.1 * i as f32, 0.5, 0.5), Vec3::Y, 0.01));
        let mut all: Vec<StoredRay> = rays.collect();
        all.push(ray(Vec3::new(0.0, 0.4, 0.5), Vec3::X, 1.0));
        store.push_path(0, all);
        let off = RayMapSettings {
            enable_directional_splits: false,
            ..settings()
        };
        let mut map = RayMap::new(&store, Aabb::new(Vec3::ZERO, Vec3::ONE), off);
        assert!(map.try_split(&store, 0));
        assert_eq!(map.node_count(), 3);
        // The long ray along x is referenced by both children.
        assert_eq!(map.reference_count(), 12);
        map.validate(&store).unwrap();
    }
}
