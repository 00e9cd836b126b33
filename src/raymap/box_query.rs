//! Box queries: every ray whose indexed segment meets an axis-aligned box, as keys only
//! (the form invalidation of moving objects wants).
//!
//! The traversal of `range.rs` with one shortcut: below a node whose padded box lies inside
//! the query box every reference is in the answer (it meets the padded box), so such
//! nodes are neither split nor tested ray by ray. Splitting there would only multiply the
//! references met: a swept box spans many leaves, and every ray crossing it would be met
//! once per leaf.

use super::RayMap;
use super::build::{Access, Frozen, Lazy};
use super::node::NodeKind;
use super::scratch::QueryScratch;
use crate::math::Aabb;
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

/// Answers per parallel task of a box query's liveness check.
const LIVE_CHUNK: usize = 2048;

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
    // (leaf, first reference, end, inside the box): the work of the test pass.
    let mut units: Vec<(u32, usize, usize, bool)> = Vec::new();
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
                units.push((i, start, (start + TEST_CHUNK).min(refs.len()), inside));
            }
        }
    }
    // The reached leaves' references, tested in parallel chunks, gathered in traversal
    // order (the same answer, in the same order, as testing them one leaf at a time).
    let map = acc.map();
    let leaf_refs = |i: u32| match &map.arena.nodes[i as usize].kind {
        NodeKind::Leaf { refs, .. } => refs.as_slice(),
        _ => &[],
    };
    let total: usize = units.iter().map(|u| u.2 - u.1).sum();
    let mut meets = std::mem::take(&mut scratch.meets);
    meets.clear();
    meets.resize(total, false);
    let mut slices = Vec::with_capacity(units.len());
    let mut rest = meets.as_mut_slice();
    for u in &units {
        let (head, tail) = rest.split_at_mut(u.2 - u.1);
        slices.push(head);
        rest = tail;
    }
    units
        .par_iter()
        .zip(slices.into_par_iter())
        .for_each(|(&(i, start, end, inside), flags)| {
            for (flag, r) in flags.iter_mut().zip(&leaf_refs(i)[start..end]) {
                *flag = inside || r.seg.overlaps(aabb);
            }
        });
    scratch.stats.rays_tested += total as u32;
    // Each ray once, then only the live ones: asking the store costs a cache miss, so it
    // is asked once per ray (not per reference), in parallel.
    let first = out.len();
    let mut flags = meets.iter();
    for &(i, start, end, _) in &units {
        for (r, &meets) in leaf_refs(i)[start..end].iter().zip(flags.by_ref()) {
            if meets && !scratch.seen(r.key) {
                scratch.mark(r.key);
                out.push(r.key);
            }
        }
    }
    scratch.meets = meets;
    let live: Vec<RayKey> = out[first..]
        .par_iter()
        .with_min_len(LIVE_CHUNK)
        .copied()
        .filter(|&k| store.ray(k).is_some())
        .collect();
    out.truncate(first);
    out.extend_from_slice(&live);
    scratch.stats.rays_scored += live.len() as u32;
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
