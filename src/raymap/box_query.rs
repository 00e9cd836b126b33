//! Box queries: every ray whose indexed segment meets an axis-aligned box, as keys only
//! (the form invalidation of moving objects wants).
//!
//! The traversal of `range.rs` with one shortcut: below a node whose padded box lies inside
//! the query box no leaf is split. Splitting there would only multiply the references met:
//! a swept box spans many leaves, and every ray crossing it would be met once per leaf.
//!
//! # One leaf answers for each ray
//! A ray crossing the box is referenced by every reached leaf its segment passes, but only
//! one of them reports it: the leaf that owns the point where the segment enters the box.
//! The leaves' boxes tile the root box (a spatial split's children share its plane, a
//! directional split's children hold disjoint rays), so with each shared face given to
//! the leaf above it exactly one leaf owns any point of the root box, and that leaf
//! references the ray: the point lies on the segment, inside the leaf's box, and the leaf
//! holds every ray whose segment meets its padded box. The entry point is computed from the
//! ray's segment copy, the same bits in every leaf (every reference goes through the same
//! four-lane clip and ownership test, the last block of a leaf padded with a repeat). So
//! the leaves are tested in parallel with no set of rays already met, and the store is
//! asked once per ray whether it is live (or not at all: [`RayMap::box_candidates`]).

use super::RayMap;
use super::build::{Access, Frozen, Lazy};
use super::geometry::{SegLanes, clip4};
use super::leaf_ray::LeafRay;
use super::node::NodeKind;
use super::scratch::QueryScratch;
use crate::math::{Aabb, Vec3, Vec4};
use crate::paths::{PathStore, RayKey};
use glam::BVec4A;
use rayon::prelude::*;

/// A lazy box query splits only leaves holding more than this many times
/// [`super::RayMapSettings::max_leaf_rays`] references (65,536 at the default), and only
/// those most of whose references miss the box (see [`SPLIT_MET_FRACTION`]). Box queries
/// come once per edit, and each split they make is paid again by every later patch, which
/// filters or walks the references the split copied. A smaller size let a small map
/// refine without end where its boxes went: in `examples/long_run.rs` (68,000 rays, 1000
/// frames) 1,024 references grew the map from 68,000 references to 167,000 and the live
/// heap from 10.5 to 19.4 MiB, 16,384 to 145,000 and 17.2 MiB, while at 65,536 the map
/// stays at 90,000 references in three nodes and the heap at 11.8–13.4 MiB; the bundled
/// animations' updates came out the same within the noise.
const BOX_SPLIT_FACTOR: usize = 1024;

/// Refinement ahead of an engine's first edits around its objects
/// ([`RayMap::refine_ahead`]) stops once the map holds this many times the references it
/// held before: after `Engine::new` the map holds about 3 × 40 bytes per indexed ray at any
/// scale (the split that passes the cap may add up to its leaf's references again, and the
/// frames' own lazy splits add more later). A box query's first splits from an unrefined root are a
/// chain of copies of millions of references: in the large room at 10⁶ paths, nine splits
/// took the first edit's search 0.6–1.8 s against 1–2 ms later. Around a small object the
/// splits ahead add little; around a wall or a floor, which most rays end on, they can add
/// as many references again as the whole map holds (the Cornell box's floor, at 10⁵
/// paths: +105 %). `raymap bench update`, frames 0–5, one run each; first edit / p50 of
/// the later frames, ray-map bytes per stored ray, and the later frames' p50: at 10⁶ paths
/// a cap of twice the references gave 2.94 and 1.42 (large room, block slide), 89 and 90
/// B, 49.5 and 404 ms; three times 1.01 and 1.31, 123 and 124 B, 44.3 and 450 ms; at 10⁵
/// three times 0.99 and 1.07, 113 and 109 B. Splitting every leaf of more than 2^20
/// references first, unconditionally, and then the boxes up to twice the references that
/// left, gave 1.16 and 1.02, 153 and 171 B, 48.1 and 492 ms, and at 4 × 10⁶ paths 270 B
/// per ray, the block slide's patch then filtering 93 million references a frame (1.8–3.4
/// s). With a cap of 1.5 times (at 10⁵ paths) the large room's crossing sphere, which comes
/// after its sixteen smaller spheres, was left unrefined (4.4, against 1.25 with twice),
/// and so it was when every object's splits went level by level (4.9).
const AHEAD_REFS_FACTOR: usize = 3;

/// References a box query samples, evenly spaced, from a leaf it may split.
const SPLIT_SAMPLE: usize = 256;

/// A box query splits a leaf only when fewer than 1/this of its sampled references meet
/// the box. Splitting a leaf most of whose rays cross the box spares little of its scan,
/// and copies every ray crossing the split plane into both children, which the box then
/// meets both of. On the bundled animations (`raymap bench update`, 100,000 paths, frames
/// 0–19, one run each; full / incremental and search / full), splitting every leaf of more
/// than 65,536 references gave 1.94× and 5.4 % (glass sphere), 2.34× and 3.8 % (block
/// lift), 3.31× and 2.7 % (block slide), 41.7× and 0.30 % (large room); splitting those
/// of more than 1,024 when under a quarter of the sample met the box 2.06×, 4.2 %; 2.33×,
/// 3.3 %; when under an eighth 2.33×, 3.1 %; 2.64×, 3.1 %; 3.37×, 3.2 %; 41.8×, 0.31 %:
/// the Cornell box's map then stays one or two leaves (every ray is scanned once or
/// twice), and the large room's small box still splits its way down. Splitting from
/// 65,536 references on (see [`BOX_SPLIT_FACTOR`]) with this rule, measured on a later
/// build (with the four-lane ownership test, the any-hit exact tests and the patch
/// taking the reshoot's values), gave 2.48×, 1.8 %; 2.63×, 2.4 %; 3.60×, 2.2 %; 40.9×,
/// 0.22 %.
const SPLIT_MET_FRACTION: usize = 8;

/// Stack-entry flag: the node's padded box lies inside the query box.
const INSIDE: u32 = 1 << 31;

/// References per parallel task of a box query's test pass.
const TEST_CHUNK: usize = 4096;

/// Which of four entry points a leaf owns (see the module docs): a point owned by the
/// leaf with box `b` lies in `b` taken half-open, `[min, max)`, except on the root box's
/// upper faces, which the leaves there own. Points are first clamped into the root box,
/// where the leaves tile (they leave it by a rounding at most).
struct OwnerTest {
    min: [Vec4; 3],
    max: [Vec4; 3],
    /// Per axis: the leaf's upper face is the root's, and closed.
    closed: [BVec4A; 3],
    root_min: [Vec4; 3],
    root_max: [Vec4; 3],
}

impl OwnerTest {
    fn new(b: &Aabb, root: &Aabb) -> Self {
        let lanes = |v: Vec3| [0, 1, 2].map(|a| Vec4::splat(v[a]));
        OwnerTest {
            min: lanes(b.min),
            max: lanes(b.max),
            closed: [0, 1, 2].map(|a| BVec4A::splat(b.max[a] == root.max[a])),
            root_min: lanes(root.min),
            root_max: lanes(root.max),
        }
    }

    /// Lane `i` is set when the leaf owns the point of segment `i` at parameter `t[i]`.
    #[inline(always)]
    fn owned(&self, segs: &SegLanes, t: Vec4) -> u32 {
        let mut own = BVec4A::splat(true);
        for a in 0..3 {
            let p = (segs.o[a] + segs.d[a] * t)
                .max(self.root_min[a])
                .min(self.root_max[a]);
            own &= p.cmpge(self.min[a]) & (p.cmplt(self.max[a]) | self.closed[a]);
        }
        own.bitmask()
    }
}

/// The fewest references a leaf must hold for a lazy box query over `aabb` to split it:
/// [`BOX_SPLIT_FACTOR`] leaves' worth when fewer than 1/[`SPLIT_MET_FRACTION`] of an even
/// sample of them meet the box, else none (`usize::MAX`).
fn box_split_min_refs(map: &RayMap, i: u32, aabb: &Aabb) -> usize {
    let min_refs = BOX_SPLIT_FACTOR.saturating_mul(map.settings.max_leaf_rays);
    let NodeKind::Leaf { refs, .. } = &map.arena.nodes[i as usize].kind else {
        return min_refs;
    };
    if refs.len() <= min_refs {
        return min_refs;
    }
    let step = refs.len().div_ceil(SPLIT_SAMPLE);
    let (mut sampled, mut met) = (0, 0);
    for r in refs.iter().step_by(step) {
        sampled += 1;
        met += usize::from(r.seg.clip(aabb).is_some());
    }
    if met * SPLIT_MET_FRACTION < sampled {
        min_refs
    } else {
        usize::MAX
    }
}

/// True when `inner` lies inside the closed box `outer`.
fn contains_box(outer: &Aabb, inner: &Aabb) -> bool {
    inner.min.cmpge(outer.min).all() && inner.max.cmple(outer.max).all()
}

/// The descent of a box query shared by the lazy and frozen modes: visits (and in the lazy
/// mode splits, while the map holds fewer than `max_refs` references) the nodes the box
/// reaches, and returns the test pass's work, (leaf, first reference, end) in traversal
/// order.
fn descend<A: Access>(
    acc: &mut A,
    store: &PathStore,
    aabb: &Aabb,
    scratch: &mut QueryScratch,
    max_refs: usize,
) -> Vec<(u32, usize, usize)> {
    debug_assert!(!aabb.min.is_nan() && !aabb.max.is_nan());
    scratch.begin();
    let mut units: Vec<(u32, usize, usize)> = Vec::new();
    // The flag of a node the box overlaps, or `None`.
    let entry = |map: &RayMap, i: u32| {
        let b = map.padded(&map.arena.nodes[i as usize].bounds);
        b.overlaps(aabb)
            .then(|| i | if contains_box(aabb, &b) { INSIDE } else { 0 })
    };
    if let Some(e) = entry(acc.map(), 0) {
        scratch.stack.push(e);
    }
    while let Some(e) = scratch.stack.pop() {
        let (i, inside) = (e & !INSIDE, e & INSIDE != 0);
        debug_assert!(i < INSIDE, "node index overflows the flag bit");
        if inside {
            scratch.stats.nodes_visited += 1;
        } else {
            // A frozen traversal splits nothing: no need to sample.
            let min_refs = if A::REFINES && acc.map().ref_total < max_refs {
                box_split_min_refs(acc.map(), i, aabb)
            } else {
                usize::MAX
            };
            acc.enter_coarse(store, i, &mut scratch.stats, min_refs);
        }
        let map = acc.map();
        let node = &map.arena.nodes[i as usize];
        if let Some(c) = node.children() {
            for child in [c, c + 1] {
                if inside {
                    scratch.stack.push(child | INSIDE);
                } else if let Some(e) = entry(map, child) {
                    scratch.stack.push(e);
                }
            }
            continue;
        }
        if let NodeKind::Leaf { refs, .. } = &node.kind {
            // Test the leaf's references later, with every other reached leaf's.
            for start in (0..refs.len()).step_by(TEST_CHUNK) {
                units.push((i, start, (start + TEST_CHUNK).min(refs.len())));
            }
        }
    }
    units
}

/// The box query shared by the lazy and frozen modes; pushes each ray once, and with
/// `live_only` only the rays `store` holds.
fn box_search<A: Access>(
    acc: &mut A,
    store: &PathStore,
    aabb: &Aabb,
    scratch: &mut QueryScratch,
    live_only: bool,
    out: &mut Vec<RayKey>,
) {
    let units = descend(acc, store, aabb, scratch, usize::MAX);
    // Each reached leaf reports the live rays whose entry point into the box it owns
    // (see the module docs), leaves in parallel chunks, gathered in traversal order.
    let map = acc.map();
    let root = map.arena.nodes[0].bounds;
    let found: Vec<Vec<RayKey>> = units
        .par_iter()
        .map(|&(i, start, end)| {
            let node = &map.arena.nodes[i as usize];
            let NodeKind::Leaf { refs, .. } = &node.kind else {
                return Vec::new();
            };
            let mut keys = Vec::new();
            let owner = OwnerTest::new(&node.bounds, &root);
            let mut test = |block: [&LeafRay; 4], lanes: u32| {
                let segs = SegLanes::new(block.map(|r| &r.seg));
                let (met, t_in) = clip4(&segs, aabb);
                let mut found = met & lanes & owner.owned(&segs, t_in);
                while found != 0 {
                    keys.push(block[found.trailing_zeros() as usize].key);
                    found &= found - 1;
                }
            };
            // Four references at a time; the last block repeats its last reference.
            let (blocks, rest) = refs[start..end].as_chunks::<4>();
            for b in blocks {
                test(b.each_ref(), 0b1111);
            }
            if let Some(last) = rest.last() {
                let block = std::array::from_fn(|j| rest.get(j).unwrap_or(last));
                test(block, (1 << rest.len()) - 1);
            }
            // The store lookups in a loop of their own, so that their misses overlap.
            if live_only {
                keys.retain(|&k| store.ray(k).is_some());
            }
            keys
        })
        .collect();
    scratch.stats.rays_tested += units.iter().map(|u| (u.2 - u.1) as u32).sum::<u32>();
    let first = out.len();
    out.reserve(found.iter().map(Vec::len).sum());
    for keys in &found {
        out.extend_from_slice(keys);
    }
    scratch.stats.rays_scored += (out.len() - first) as u32;
}

impl RayMap {
    /// Refinement ahead of an engine's first edits, so that the first edit does not split
    /// its way down from the root: [`RayMap::refine_for_boxes`] over `boxes` (metres; the
    /// objects' boxes, smallest first, whose chains of splits from a large leaf are the
    /// longest against the rays they meet) until the map holds [`AHEAD_REFS_FACTOR`] times
    /// the references it held. Returns the splits made.
    pub fn refine_ahead(
        &mut self,
        store: &PathStore,
        boxes: &[Aabb],
        scratch: &mut QueryScratch,
    ) -> usize {
        let cap = self.ref_total.saturating_mul(AHEAD_REFS_FACTOR);
        self.refine_for_boxes(store, boxes, cap, scratch)
    }

    /// Splits the leaves that lazy box queries over `boxes` (metres), in order, would
    /// split, testing no ray, and none once the map holds `max_refs` references:
    /// refinement ahead of queries expected there (the engine passes its objects' boxes,
    /// which their first swept boxes hold). Returns the splits made.
    pub fn refine_for_boxes(
        &mut self,
        store: &PathStore,
        boxes: &[Aabb],
        max_refs: usize,
        scratch: &mut QueryScratch,
    ) -> usize {
        let mut splits = 0;
        for b in boxes {
            if self.ref_total >= max_refs {
                break;
            }
            descend(&mut Lazy::begin(self), store, b, scratch, max_refs);
            splits += scratch.stats.splits as usize;
        }
        splits
    }

    /// Keys of every ray whose indexed segment meets the closed box `aabb` (metres) into
    /// `out` (cleared; unordered). Splits the leaves the query reaches as needed, except
    /// inside the box. Parts of
    /// rays outside the root box are not indexed, so they are never found.
    pub fn rays_in_box(
        &mut self,
        store: &PathStore,
        aabb: Aabb,
        scratch: &mut QueryScratch,
        out: &mut Vec<RayKey>,
    ) {
        out.clear();
        box_search(&mut Lazy::begin(self), store, &aabb, scratch, true, out);
    }

    /// Like [`RayMap::rays_in_box`] without modifying the map.
    pub fn rays_in_box_frozen(
        &self,
        store: &PathStore,
        aabb: Aabb,
        scratch: &mut QueryScratch,
        out: &mut Vec<RayKey>,
    ) {
        out.clear();
        box_search(&mut Frozen(self), store, &aabb, scratch, true, out);
    }

    /// Like [`RayMap::rays_in_box`] (or [`RayMap::rays_in_box_frozen`] when not `refine`),
    /// without asking the store whether each ray is live: `out` may also hold keys of
    /// removed rays (ones whose removal the map has not applied yet, or was not told of).
    /// For callers that look every key up anyway, as the exact tests of an update do:
    /// each lookup is a cache miss into the store, paid once instead of twice.
    pub fn box_candidates(
        &mut self,
        store: &PathStore,
        aabb: Aabb,
        refine: bool,
        scratch: &mut QueryScratch,
        out: &mut Vec<RayKey>,
    ) {
        out.clear();
        if refine {
            box_search(&mut Lazy::begin(self), store, &aabb, scratch, false, out);
        } else {
            box_search(&mut Frozen(self), store, &aabb, scratch, false, out);
        }
    }
}
