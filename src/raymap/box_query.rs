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
//! ray's segment copy, the same bits in every leaf. So the leaves are tested in parallel
//! with no set of rays already met, and the store is asked once per ray whether it is
//! live.

use super::RayMap;
use super::build::{Access, Frozen, Lazy};
use super::geometry::{SegLanes, clip_misses4};
use super::leaf_ray::LeafRay;
use super::node::NodeKind;
use super::scratch::QueryScratch;
use crate::math::{Aabb, Vec3};
use crate::paths::{PathStore, RayKey};
use rayon::prelude::*;

/// A lazy box query splits only leaves holding more than this many times
/// [`super::RayMapSettings::max_leaf_rays`] references (65,536 at the default). Box
/// queries come once per edit, and each split they make is paid again by every later
/// patch, which walks the rays it replaces through the finer tree: on the bundled
/// animations (`raymap bench update`, 32 frames) a factor of 4 gave full / incremental
/// 0.86× (glass sphere), 1.44× (block) and 29.6× (large room), 1024 gave 1.29×, 2.01× and
/// 35.6×, and never splitting 1.68×, 2.33× and 18.9× — the large room's small box then
/// scans every ray.
const BOX_SPLIT_FACTOR: usize = 1024;

/// Stack-entry flag: the node's padded box lies inside the query box.
const INSIDE: u32 = 1 << 31;

/// References per parallel task of a box query's test pass.
const TEST_CHUNK: usize = 4096;

/// True when the leaf with box `b` owns the point `p` of the root box `root`: `b` taken
/// half-open, `[min, max)`, except on the root's upper faces, which the leaves there own.
#[inline]
fn owns(b: &Aabb, root: &Aabb, p: Vec3) -> bool {
    let mut own = true;
    for a in 0..3 {
        own &= (p[a] >= b.min[a]) & ((p[a] < b.max[a]) | (b.max[a] == root.max[a]));
    }
    own
}

/// True when `inner` lies inside the closed box `outer`.
fn contains_box(outer: &Aabb, inner: &Aabb) -> bool {
    inner.min.cmpge(outer.min).all() && inner.max.cmple(outer.max).all()
}

/// The box traversal shared by the lazy and frozen modes; pushes each live ray once.
fn box_search<A: Access>(
    acc: &mut A,
    store: &PathStore,
    aabb: &Aabb,
    scratch: &mut QueryScratch,
    out: &mut Vec<RayKey>,
) {
    debug_assert!(!aabb.min.is_nan() && !aabb.max.is_nan());
    scratch.begin();
    // (leaf, first reference, end): the work of the test pass.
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
            let min_refs = BOX_SPLIT_FACTOR * acc.map().settings.max_leaf_rays;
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
            let mut test = |r: &LeafRay| {
                if let Some((t_in, _)) = r.seg.clip(aabb)
                    // Within the root box, where the leaves tile (a rounding away at most).
                    && owns(&node.bounds, &root, r.seg.at(t_in).clamp(root.min, root.max))
                {
                    keys.push(r.key);
                }
            };
            // Most references miss the box: four at a time are sorted out first.
            let (blocks, rest) = refs[start..end].as_chunks::<4>();
            for b in blocks {
                let lanes = SegLanes::new(b.each_ref().map(|r| &r.seg));
                let mut met = !clip_misses4(&lanes, aabb) & 0b1111;
                while met != 0 {
                    test(&b[met.trailing_zeros() as usize]);
                    met &= met - 1;
                }
            }
            rest.iter().for_each(&mut test);
            // The store lookups in a loop of their own, so that their misses overlap.
            keys.retain(|&k| store.ray(k).is_some());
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
        box_search(&mut Lazy::begin(self), store, &aabb, scratch, out);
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
        box_search(&mut Frozen(self), store, &aabb, scratch, out);
    }
}
