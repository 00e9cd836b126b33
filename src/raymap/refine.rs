//! Refining the tree around known query points in parallel, before the queries run.
//!
//! A lazy query splits the leaves it enters one at a time, on one thread. When the query
//! points are known in advance (a render's visible points), the leaves that hold them can
//! be split level by level instead: every frontier leaf's split is worked out in parallel,
//! read-only, and then made in frontier order, so the tree does not depend on the thread
//! count. Queries then find most of the refinement they need done, and split lazily only
//! what is left (leaves next to the points). Answers never depend on the tree's shape (kNN
//! ties are broken by ray, not by traversal order), so neither do images. The same level
//! by level splitting bounds the size of every leaf ([`RayMap::refine_larger_than`]).

use rayon::prelude::*;

use super::RayMap;
use super::build::{SplitOutcome, SplitScratch};
use super::node::NodeKind;
use crate::math::Vec3;
use crate::paths::PathStore;

impl RayMap {
    /// Splits, level by level and each level in parallel, every leaf whose padded box
    /// holds one of `points` (metres) while the split rules and the memory budget allow:
    /// a split that would exceed the budget is not made (nothing is collapsed here; lazy
    /// refinement does that). Does nothing with deferred removals pending (lazy refinement
    /// handles them). Stale keys of the split leaves (see
    /// [`super::RayMapSettings::lazy_leaf_removals`]) are dropped against `store`, the
    /// map's store. Returns the number of splits made.
    pub fn refine_around(&mut self, store: &PathStore, points: &[Vec3]) -> usize {
        if !self.deferred.is_empty() {
            return 0;
        }
        let root = self.padded(&self.arena.nodes[0].bounds);
        let inside: Vec<u32> = (0..points.len() as u32)
            .filter(|&p| root.contains(points[p as usize]))
            .collect();
        if inside.is_empty() {
            return 0;
        }
        self.begin_epoch();
        let mut splits = 0;
        // Nodes to look at, each with the points inside its padded box.
        let mut frontier: Vec<(u32, Vec<u32>)> = vec![(0, inside)];
        while !frontier.is_empty() {
            let map = &*self;
            let outcomes: Vec<SplitOutcome> = frontier
                .par_iter()
                .map_init(SplitScratch::default, |scratch, &(i, _)| {
                    map.prepare_leaf_split(i, scratch, store)
                })
                .collect();
            let mut old_lists = Vec::new();
            for (&(i, _), outcome) in frontier.iter().zip(outcomes) {
                if let Some(refs) = self.apply_outcome(i, outcome) {
                    splits += 1;
                    old_lists.push(refs);
                }
            }
            old_lists.into_par_iter().for_each(drop);
            // The next level: each interior node's points go to the children that hold
            // them (both, on a boundary or below a directional split).
            let map = &*self;
            frontier = frontier
                .par_iter()
                .flat_map_iter(|(i, pts)| {
                    let children = map.arena.nodes[*i as usize].children();
                    children.into_iter().flat_map(move |c| {
                        [c, c + 1].into_iter().filter_map(move |child| {
                            let b = map.padded(&map.arena.nodes[child as usize].bounds);
                            let held: Vec<u32> = pts
                                .iter()
                                .copied()
                                .filter(|&p| b.contains(points[p as usize]))
                                .collect();
                            (!held.is_empty()).then_some((child, held))
                        })
                    })
                })
                .collect();
        }
        splits
    }

    /// Splits, level by level and each level in parallel, every leaf holding more than
    /// `max_refs` references while the split rules and the memory budget allow (as
    /// [`RayMap::refine_around`] does for leaves holding points). Does nothing with deferred
    /// removals pending. Returns the number of splits made.
    pub fn refine_larger_than(&mut self, store: &PathStore, max_refs: usize) -> usize {
        if !self.deferred.is_empty() {
            return 0;
        }
        let large = |map: &RayMap, i: u32| match &map.arena.nodes[i as usize].kind {
            NodeKind::Leaf { refs, .. } => refs.len() > max_refs,
            _ => false,
        };
        // Every large leaf of the tree as it stands (a fresh map's is its root).
        let mut frontier: Vec<u32> = Vec::new();
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            match self.arena.nodes[i as usize].children() {
                Some(c) => stack.extend([c + 1, c]),
                None if large(self, i) => frontier.push(i),
                None => {}
            }
        }
        if frontier.is_empty() {
            return 0;
        }
        self.begin_epoch();
        let mut splits = 0;
        while !frontier.is_empty() {
            let map = &*self;
            let outcomes: Vec<SplitOutcome> = frontier
                .par_iter()
                .map_init(SplitScratch::default, |scratch, &i| {
                    map.prepare_leaf_split(i, scratch, store)
                })
                .collect();
            let mut old_lists = Vec::new();
            let mut next = Vec::new();
            for (&i, outcome) in frontier.iter().zip(outcomes) {
                if let Some(refs) = self.apply_outcome(i, outcome) {
                    splits += 1;
                    old_lists.push(refs);
                    if let Some(c) = self.arena.nodes[i as usize].children() {
                        next.extend([c, c + 1].into_iter().filter(|&c| large(self, c)));
                    }
                }
            }
            old_lists.into_par_iter().for_each(drop);
            frontier = next;
        }
        splits
    }
}

#[cfg(test)]
mod tests {
    use crate::color::Rgb;
    use crate::math::{Aabb, Vec3};
    use crate::paths::{PathStore, RayKey, StoredRay};
    use crate::raymap::node::NodeKind;
    use crate::raymap::{KnnQuery, KnnState, Metric, RayMap, RayMapSettings};
    use crate::sampling::{CounterRng, Domain};

    fn store(n: usize) -> PathStore {
        let mut rng = CounterRng::new(Domain::Misc, 3, 0, 0);
        let mut store = PathStore::default();
        for _ in 0..n {
            let o = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let d = Vec3::new(
                rng.next_f32() - 0.5,
                rng.next_f32() - 0.5,
                rng.next_f32() - 0.5,
            )
            .normalize();
            store.push_path(
                0,
                [StoredRay::new(
                    o,
                    d,
                    0.05 + 0.3 * rng.next_f32(),
                    Rgb::WHITE,
                )],
            );
        }
        store
    }

    #[test]
    fn refining_around_points_splits_where_they_are_and_keeps_answers() {
        let store = store(4000);
        let root = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let settings = RayMapSettings {
            max_leaf_rays: 16,
            ..RayMapSettings::default()
        };
        let mut rng = CounterRng::new(Domain::Misc, 5, 0, 0);
        let points: Vec<Vec3> = (0..200)
            .map(|_| Vec3::new(rng.next_f32(), rng.next_f32(), 0.5 * rng.next_f32()))
            .collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut map = RayMap::new(&store, root, settings);
                let splits = map.refine_around(&store, &points);
                (map, splits)
            })
        };
        let (mut refined, splits) = run(2);
        refined.validate(&store).unwrap();
        assert!(splits > 50, "{splits} splits");
        // The same tree whatever the thread count: node by node, the same kind, box and
        // references in the same order.
        let shape = |map: &RayMap| -> Vec<(Option<u32>, [u32; 6], Vec<RayKey>)> {
            map.arena
                .nodes
                .iter()
                .map(|n| {
                    let b = [n.bounds.min.to_array(), n.bounds.max.to_array()]
                        .concat()
                        .iter()
                        .map(|v| v.to_bits())
                        .collect::<Vec<_>>();
                    let refs = match &n.kind {
                        NodeKind::Leaf { refs, .. } => refs.iter().map(|r| r.key).collect(),
                        _ => Vec::new(),
                    };
                    (n.children(), b.try_into().unwrap(), refs)
                })
                .collect()
        };
        for threads in [1, 3] {
            let (other, other_splits) = run(threads);
            assert_eq!(other_splits, splits, "{threads} threads");
            assert!(
                shape(&other) == shape(&refined),
                "{threads} threads: trees differ"
            );
        }
        // Every leaf holding a point is small or settled.
        for p in &points {
            let mut i = 0u32;
            while let Some(c) = refined.arena.nodes[i as usize].children() {
                i = if refined
                    .padded(&refined.arena.nodes[c as usize].bounds)
                    .contains(*p)
                {
                    c
                } else {
                    c + 1
                };
            }
            assert!(
                !refined.wants_split(i),
                "leaf {i} at {p} still wants a split"
            );
        }
        // Answers equal an unrefined map's.
        let mut fresh = RayMap::new(&store, root, settings);
        let (mut state, mut a, mut b) = (KnnState::new(), Vec::new(), Vec::new());
        for (q, p) in points.iter().enumerate().take(40) {
            let metric = if q % 2 == 0 {
                Metric::Segment
            } else {
                Metric::Line
            };
            let query = KnnQuery::free(*p, metric, 12);
            refined.knn(&store, &query, &mut state, &mut a);
            fresh.knn(&store, &query, &mut state, &mut b);
            assert_eq!(a, b);
        }
        // Under a tight budget the splits stop where it binds, and answers stay the same.
        let budget = refined.memory_bytes() / 2;
        let mut budgeted = RayMap::new(
            &store,
            root,
            RayMapSettings {
                memory_budget_bytes: Some(budget),
                ..settings
            },
        );
        let made = budgeted.refine_around(&store, &points);
        assert!(made > 0 && made < splits, "{made} of {splits} splits");
        assert!(budgeted.memory_bytes() <= budget);
        assert!(budgeted.stats().budget_refusals > 0);
        budgeted.validate(&store).unwrap();
        for (q, p) in points.iter().enumerate().take(40) {
            let query = KnnQuery::free(*p, Metric::Segment, 12 + q % 5);
            budgeted.knn(&store, &query, &mut state, &mut a);
            fresh.knn(&store, &query, &mut state, &mut b);
            assert_eq!(a, b);
            assert!(budgeted.memory_bytes() <= budget);
        }
    }

    #[test]
    fn refining_large_leaves_bounds_every_leaf_and_keeps_box_answers() {
        // Enough rays that the top splits run their passes in parallel.
        let store = store(50_000);
        let root = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let settings = RayMapSettings {
            max_leaf_rays: 16,
            reserve_leaf_growth: true,
            ..RayMapSettings::default()
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut map = RayMap::new(&store, root, settings);
                let splits = map.refine_larger_than(&store, 2000);
                (map, splits)
            })
        };
        let (mut map, splits) = run(2);
        map.validate(&store).unwrap();
        assert!(splits >= 8, "{splits} splits");
        // The same tree on one thread: node by node, the same references in the same order.
        let (one, one_splits) = run(1);
        assert_eq!(one_splits, splits);
        type Shape = (Option<u32>, Vec<u32>, Vec<RayKey>);
        let shape = |m: &RayMap| -> Vec<Shape> {
            m.arena
                .nodes
                .iter()
                .map(|n| {
                    // Boxes and direction bounds bit for bit (the sign of a zero too).
                    let [a, b] = [n.bounds.min, n.bounds.max];
                    let (d0, d1) = (n.dir_min, n.dir_max);
                    let bits = [a, b, d0, d1]
                        .iter()
                        .flat_map(|v| v.to_array().map(f32::to_bits))
                        .collect();
                    match &n.kind {
                        NodeKind::Leaf { refs, .. } => {
                            (None, bits, refs.iter().map(|r| r.key).collect())
                        }
                        _ => (n.children(), bits, Vec::new()),
                    }
                })
                .collect()
        };
        assert!(
            shape(&one) == shape(&map),
            "trees differ with the thread count"
        );
        // Every leaf is small enough, or no split separates it; split children have room
        // to grow.
        let mut roomy = 0;
        for (i, n) in map.arena.nodes.iter().enumerate() {
            if let NodeKind::Leaf { refs, settled, .. } = &n.kind {
                assert!(refs.len() <= 2000 || *settled, "leaf {i}: {}", refs.len());
                if i > 0 && refs.len() >= 8 {
                    assert!(refs.capacity() >= refs.len() + refs.len() / 8, "leaf {i}");
                    roomy += 1;
                }
            }
        }
        assert!(roomy > 8);
        // Box answers equal a scan of every ray (an unsplit map's one leaf, read frozen).
        let scan = RayMap::new(&store, root, settings);
        let mut rng = CounterRng::new(Domain::Misc, 9, 0, 0);
        let mut scratch = crate::raymap::QueryScratch::default();
        let (mut got, mut want) = (Vec::new(), Vec::new());
        for _ in 0..60 {
            let c = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let h = Vec3::splat(0.02 + 0.2 * rng.next_f32());
            let b = Aabb::new(c - h, c + h);
            map.rays_in_box(&store, b, &mut scratch, &mut got);
            got.sort_unstable();
            scan.rays_in_box_frozen(&store, b, &mut scratch, &mut want);
            want.sort_unstable();
            assert!(!want.is_empty());
            assert_eq!(got, want);
        }
        // Nothing to do below the bound; on a map already split, the leaves above a lower
        // one are found wherever they are.
        assert_eq!(map.refine_larger_than(&store, 2000), 0);
        assert!(map.refine_larger_than(&store, 500) > 0);
        map.validate(&store).unwrap();
        for n in &map.arena.nodes {
            if let NodeKind::Leaf { refs, settled, .. } = &n.kind {
                assert!(refs.len() <= 500 || *settled, "{}", refs.len());
            }
        }
    }

    #[test]
    fn refining_for_boxes_leaves_their_queries_nothing_to_split_and_keeps_answers() {
        let store = store(60_000);
        let root = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let settings = RayMapSettings {
            max_leaf_rays: 4,
            ..RayMapSettings::default()
        };
        let mut rng = CounterRng::new(Domain::Misc, 11, 0, 0);
        let boxes: Vec<Aabb> = (0..6)
            .map(|_| {
                let c = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                let h = Vec3::splat(0.01 + 0.05 * rng.next_f32());
                Aabb::new(c - h, c + h)
            })
            .collect();
        let mut scratch = crate::raymap::QueryScratch::default();
        // A cap at the references held already splits nothing.
        let mut capped = RayMap::new(&store, root, settings);
        let held = capped.reference_count();
        assert_eq!(
            capped.refine_for_boxes(&store, &boxes, held, &mut scratch),
            0
        );
        assert_eq!(capped.reference_count(), held);
        // Uncapped, the boxes' own lazy queries then find nothing left to split ...
        let mut map = RayMap::new(&store, root, settings);
        let splits = map.refine_for_boxes(&store, &boxes, usize::MAX, &mut scratch);
        assert!(splits > 0);
        map.validate(&store).unwrap();
        let scan = RayMap::new(&store, root, settings);
        let (mut got, mut want) = (Vec::new(), Vec::new());
        for b in &boxes {
            map.rays_in_box(&store, *b, &mut scratch, &mut got);
            assert_eq!(scratch.stats.splits, 0, "{b:?}");
            // ... and answer as a scan of every ray does.
            got.sort_unstable();
            scan.rays_in_box_frozen(&store, *b, &mut scratch, &mut want);
            want.sort_unstable();
            assert!(!want.is_empty());
            assert_eq!(got, want);
        }
        // The cap of `refine_ahead`: three times the references, plus what the split that
        // passed it added (no more than the map held).
        let mut ahead = RayMap::new(&store, root, settings);
        let before = ahead.reference_count();
        ahead.refine_ahead(&store, &boxes, &mut scratch);
        assert!(ahead.reference_count() <= 6 * before, "{before}");
        assert!(ahead.reference_count() > before);
    }
}
