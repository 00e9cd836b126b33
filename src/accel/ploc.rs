//! The binary BVH builder behind both levels: PLOC (Meister and Bittner 2018, "Parallel
//! Locally-Ordered Clustering for Bounding Volume Hierarchy Construction"), as obvhs 0.4
//! implements it, with two changes that keep it O(n log n) on coincident and regularly
//! spaced boxes.
//!
//! PLOC sorts the boxes along a Morton curve, then repeats passes in which every cluster
//! picks, among its neighbours within the search distance, the one whose union with it
//! has the least surface area; two clusters merge only when they pick each other.
//! obvhs breaks a tie towards the rightmost candidate. In a run of equal costs —
//! coincident boxes, repeated triangles, equal boxes evenly spaced along a row — every
//! cluster then picks its right neighbour and only the run's last pair agrees: each pass
//! merges one pair per run, the passes become O(n) and the build O(n²), and the tree is a
//! chain of depth O(n) (16,000 coincident instance boxes took 6 s).
//!
//! Here candidates are ranked by a total order on pairs: the cost, then the distance in
//! curve order, then whether the pair starts at an even position, then its position.
//! Ties therefore pair the clusters of a run as (0, 1), (2, 3), …, which all agree, and
//! a run halves with every pass. Costs that differ are ranked exactly as obvhs ranks
//! them, so inputs without exact ties get obvhs's tree node for node (same layout too).
//! Costs that decrease steadily along the curve still make a chain without ties; so a
//! pass that merges fewer than an eighth of the clusters is followed by one that pairs
//! neighbours unconditionally, which bounds the number of passes, and so the depth, by
//! O(log n).

use obvhs::aabb::Aabb;
use obvhs::bvh2::{
    Bvh2, DEFAULT_MAX_STACK_DEPTH, leaf_collapser::collapse, node::Bvh2Node,
    reinsertion::ReinsertionOptimizer,
};
use obvhs::cwbvh::{CwBvh, bvh2_to_cwbvh::bvh2_to_cwbvh};
use obvhs::ploc::PlocSearchDistance;
use obvhs::ploc::morton::morton_encode_u64_unorm;
use obvhs::triangle::Triangle;
use obvhs::{Boundable, BvhBuildParams};
use rayon::prelude::*;

/// Below this many clusters a pass's neighbour search runs on one thread (rayon's
/// overhead would dominate); the result does not depend on it.
const PARALLEL_MIN: usize = 16_384;

/// A pass that merges fewer than `1 / WEAK_PASS` of the clusters (as pairs) is followed by a
/// pass that pairs neighbours unconditionally.
const WEAK_PASS: usize = 8;

/// A binary BVH over `boxes` (primitive `i` = `boxes[i]`): obvhs's
/// `bvh2::builder::build_bvh2` with this module's PLOC — reinsertion, leaf collapse and
/// the second reinsertion as `params` set them.
pub(crate) fn build_bvh2(boxes: &[Aabb], params: BvhBuildParams) -> Bvh2 {
    let mut bvh = build(
        boxes,
        (0..boxes.len() as u32).collect(),
        search_radius(params.ploc_search_distance),
        params.search_depth_threshold,
    );
    let mut reinsertion = ReinsertionOptimizer::default();
    reinsertion.run(&mut bvh, params.reinsertion_batch_ratio, None);
    collapse(
        &mut bvh,
        params.max_prims_per_leaf.clamp(1, 255),
        params.collapse_traversal_cost,
    );
    reinsertion.run(
        &mut bvh,
        params.reinsertion_batch_ratio * params.post_collapse_reinsertion_batch_ratio_multiplier,
        None,
    );
    bvh
}

/// An 8-wide BVH over `triangles`: obvhs's `cwbvh::builder::build_cwbvh_from_tris` with
/// this module's PLOC (including the pre-splitting of large triangles when
/// `params.pre_split` asks for it).
pub(crate) fn build_cwbvh_from_tris(triangles: &[Triangle], params: BvhBuildParams) -> CwBvh {
    let mut boxes: Vec<Aabb> = triangles.iter().map(Boundable::aabb).collect();
    let mut indices: Vec<u32> = (0..triangles.len() as u32).collect();
    if params.pre_split && !triangles.is_empty() {
        let areas = boxes.iter().map(Aabb::half_area);
        let largest = areas.clone().fold(0.0f32, f32::max);
        let average = areas.sum::<f32>() / triangles.len() as f32;
        obvhs::splits::split_aabbs_preset(&mut boxes, &mut indices, triangles, average, largest);
    }
    let mut bvh = build(
        &boxes,
        indices,
        search_radius(params.ploc_search_distance),
        params.search_depth_threshold,
    );
    bvh.uses_spatial_splits = params.pre_split;
    ReinsertionOptimizer::default().run(&mut bvh, params.reinsertion_batch_ratio, None);
    bvh2_to_cwbvh(&bvh, params.max_prims_per_leaf.clamp(1, 3), true, false)
}

/// The neighbourhood radius (in clusters) of obvhs's search-distance setting.
fn search_radius(distance: PlocSearchDistance) -> usize {
    match distance {
        PlocSearchDistance::Minimum => 1,
        PlocSearchDistance::VeryLow => 2,
        PlocSearchDistance::Low => 6,
        PlocSearchDistance::Medium => 14,
        PlocSearchDistance::High => 24,
        PlocSearchDistance::VeryHigh => 32,
    }
}

/// Builds a binary BVH with one primitive per leaf over `boxes`; leaf `k` of the input
/// refers to primitive `indices[k]`. `search_distance` is PLOC's neighbourhood radius (in
/// clusters, 1..=32), used from pass `search_depth_threshold` on; the earlier passes use 1.
pub(crate) fn build(
    boxes: &[Aabb],
    indices: Vec<u32>,
    search_distance: usize,
    search_depth_threshold: usize,
) -> Bvh2 {
    assert_eq!(boxes.len(), indices.len());
    let n = boxes.len();
    let mut bvh = Bvh2 {
        nodes: vec![Bvh2Node::default(); (2 * n).saturating_sub(1)],
        primitive_indices: indices,
        ..Bvh2::default()
    };
    if n == 0 {
        return bvh;
    }
    let mut current: Vec<Bvh2Node> = boxes
        .iter()
        .zip(&bvh.primitive_indices)
        .map(|(b, &i)| Bvh2Node::new(*b, 1, i))
        .collect();
    sort_along_curve(&mut current);

    let mut next = Vec::with_capacity(n);
    let mut best = vec![0i8; n];
    // Children are written from the end of the node array towards the root, pairs of
    // siblings side by side, so every child comes after its parent (as obvhs lays out).
    let mut insert = bvh.nodes.len();
    let mut passes = 0;
    let mut force = false;
    while current.len() > 1 {
        let count = current.len();
        if force {
            pair_neighbours(&current, &mut best);
        } else {
            let radius = if passes < search_depth_threshold {
                1
            } else {
                search_distance.clamp(1, 32)
            };
            find_best(&current, radius, &mut best[..count]);
        }
        merge_agreed(
            &current,
            &best[..count],
            &mut next,
            &mut bvh.nodes,
            &mut insert,
        );
        let merged = count - next.len();
        force = !force && merged * WEAK_PASS < count;
        std::mem::swap(&mut current, &mut next);
        next.clear();
        passes += 1;
    }
    debug_assert_eq!(insert, 1);
    bvh.nodes[0] = current[0];
    // The traversal stack must hold the deepest path: the tree has at most one level per
    // pass.
    bvh.max_depth = DEFAULT_MAX_STACK_DEPTH.max(passes + 1);
    bvh.children_are_ordered_after_parents = true;
    bvh
}

/// Sorts the leaves along a 64-bit Morton curve over their box centres, normalised to the
/// bounds of all boxes (obvhs's normalisation, so the codes are its codes); equal codes
/// keep their input order.
fn sort_along_curve(nodes: &mut Vec<Bvh2Node>) {
    let mut total = Aabb::empty();
    for node in nodes.iter() {
        total = total.union(node.aabb());
    }
    let scale = 1.0 / total.diagonal().as_dvec3();
    let offset = -total.min.as_dvec3() * scale;
    let code =
        |node: &Bvh2Node| morton_encode_u64_unorm(node.aabb().center().as_dvec3() * scale + offset);
    // The code above the position: one integer compare, and the keys are distinct, so an
    // unstable sort gives one order.
    let key = |(i, node): (usize, &Bvh2Node)| (u128::from(code(node)) << 32) | i as u128;
    let mut keys: Vec<u128> = if nodes.len() >= PARALLEL_MIN {
        nodes.par_iter().enumerate().map(key).collect()
    } else {
        nodes.iter().enumerate().map(key).collect()
    };
    keys.par_sort_unstable();
    let sorted = |&k: &u128| nodes[(k as u32) as usize];
    *nodes = if keys.len() >= PARALLEL_MIN {
        keys.par_iter().map(sorted).collect()
    } else {
        keys.iter().map(sorted).collect()
    };
}

/// Whether merging the clusters at curve positions `a < b` at cost `cost` ranks before
/// the best candidate so far (`best_cost`, and `best_tie` from [`tie`]). Pairs are ranked
/// by cost, then by [`tie`]: a total order on pairs, so the least pair of a pass always
/// agrees, and equal costs pair up the clusters of a run two by two.
#[inline(always)]
fn before(cost: f32, a: usize, b: usize, best_cost: f32, best_tie: u64) -> bool {
    // Distinct costs (the common case) are decided by one comparison, as in obvhs.
    cost <= best_cost && (cost < best_cost || tie(a, b) < best_tie)
}

/// The tie-break key of the pair at curve positions `a < b`: nearer pairs first, then pairs
/// starting at an even position, then by position (`b − a` ≤ 32 and `a` < 2³² fit).
#[inline(always)]
fn tie(a: usize, b: usize) -> u64 {
    (((b - a) as u64) << 40) | (((a & 1) as u64) << 39) | a as u64
}

/// `best[i]` = offset to the neighbour within `radius` (rounded up to one of obvhs's
/// search distances) that cluster `i` would merge with.
fn find_best(nodes: &[Bvh2Node], radius: usize, best: &mut [i8]) {
    // A constant radius lets the compiler turn the ring buffer's `%` into cheap arithmetic.
    match radius {
        0..=1 => find_best_within::<1>(nodes, best),
        2 => find_best_within::<2>(nodes, best),
        3..=6 => find_best_within::<6>(nodes, best),
        7..=14 => find_best_within::<14>(nodes, best),
        15..=24 => find_best_within::<24>(nodes, best),
        _ => find_best_within::<32>(nodes, best),
    }
}

/// [`find_best`] for the radius `R`. Clusters are searched in chunks (in parallel); within
/// a chunk each pair's cost is computed once, by the earlier cluster, and kept in a ring
/// buffer for the later one.
fn find_best_within<const R: usize>(nodes: &[Bvh2Node], best: &mut [i8]) {
    let radius = R;
    // A few chunks per thread, as obvhs splits its search.
    let chunk = if nodes.len() >= PARALLEL_MIN {
        nodes
            .len()
            .div_ceil(4 * rayon::current_num_threads())
            .max(4096)
    } else {
        nodes.len()
    };
    let search = |(c, out): (usize, &mut [i8])| {
        let start = c * chunk;
        // ring[a % R][b % R] = cost of (a, b), a < b ≤ a + R.
        let mut ring = [[0.0f32; R]; R];
        for (k, b) in out.iter_mut().enumerate() {
            let i = start + k;
            let own = nodes[i].aabb();
            let mut choice = i;
            let mut choice_cost = f32::INFINITY;
            let mut choice_tie = u64::MAX;
            for j in i.saturating_sub(radius)..i {
                let cost = if j >= start {
                    ring[j % R][i % R]
                } else {
                    own.union(nodes[j].aabb()).half_area()
                };
                if before(cost, j, i, choice_cost, choice_tie) {
                    (choice, choice_cost, choice_tie) = (j, cost, tie(j, i));
                }
            }
            for j in i + 1..(i + radius + 1).min(nodes.len()) {
                let cost = own.union(nodes[j].aabb()).half_area();
                ring[i % R][j % R] = cost;
                if before(cost, i, j, choice_cost, choice_tie) {
                    (choice, choice_cost, choice_tie) = (j, cost, tie(i, j));
                }
            }
            *b = (choice as isize - i as isize) as i8;
        }
    };
    if nodes.len() >= PARALLEL_MIN {
        best.par_chunks_mut(chunk).enumerate().for_each(search);
    } else {
        best.chunks_mut(chunk.max(1)).enumerate().for_each(search);
    }
}

/// Unconditional pairs (0, 1), (2, 3), … of curve neighbours; an odd last cluster waits.
fn pair_neighbours(nodes: &[Bvh2Node], best: &mut [i8]) {
    for (i, b) in best[..nodes.len()].iter_mut().enumerate() {
        *b = match i & 1 {
            0 if i + 1 < nodes.len() => 1,
            0 => 0,
            _ => -1,
        };
    }
}

/// Merges every pair of clusters that picked each other: the children go to the node
/// array below `insert`, the parent to `next` in the later cluster's place; clusters that
/// did not merge move to `next` as they are.
fn merge_agreed(
    current: &[Bvh2Node],
    best: &[i8],
    next: &mut Vec<Bvh2Node>,
    nodes: &mut [Bvh2Node],
    insert: &mut usize,
) {
    for (i, &offset) in best.iter().enumerate() {
        let j = (i as isize + offset as isize) as usize;
        let agreed = j != i && (j as isize + best[j] as isize) as usize == i;
        if !agreed {
            next.push(current[i]);
            continue;
        }
        if j > i {
            // Merged when the loop reaches `j`.
            continue;
        }
        let (left, right) = (current[i], current[j]);
        *insert -= 2;
        nodes[*insert] = left;
        nodes[*insert + 1] = right;
        next.push(Bvh2Node::new(
            left.aabb().union(right.aabb()),
            0,
            *insert as u32,
        ));
    }
}

/// Depth of a binary BVH (a lone leaf has depth 1), found without recursion since the
/// trees under test may be chains.
#[cfg(test)]
pub(crate) fn depth(bvh: &Bvh2) -> usize {
    let mut deepest = 0;
    let mut stack = vec![(0usize, 1usize)];
    while let Some((node, d)) = stack.pop() {
        let n = &bvh.nodes[node];
        deepest = deepest.max(d);
        if !n.is_leaf() {
            let c = n.first_index as usize;
            stack.extend([(c, d + 1), (c + 1, d + 1)]);
        }
    }
    deepest
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;

    fn unit_box(x: f32) -> Aabb {
        Aabb::new(Vec3A::new(x, 0.0, 0.0), Vec3A::new(x + 1.0, 1.0, 1.0))
    }

    fn obvhs_ploc(boxes: &[Aabb]) -> Bvh2 {
        obvhs::ploc::PlocBuilder::new().build(
            obvhs::ploc::PlocSearchDistance::Medium,
            boxes,
            (0..boxes.len() as u32).collect(),
            obvhs::ploc::SortPrecision::U64,
            3,
        )
    }

    fn build_boxes(boxes: &[Aabb]) -> Bvh2 {
        build(boxes, (0..boxes.len() as u32).collect(), 14, 3)
    }

    #[test]
    fn coincident_boxes_give_a_balanced_tree() {
        let n = 20_000;
        let bvh = build_boxes(&vec![unit_box(0.0); n]);
        bvh.validate(&vec![unit_box(0.0); n], false, false);
        // A balanced tree has depth ⌈log2 n⌉ + 1 = 16; obvhs's PLOC gives a chain (~n).
        assert!(depth(&bvh) <= 17, "depth {}", depth(&bvh));
        // obvhs's tie rule makes a chain of them (a smaller set keeps its O(n²) build short).
        assert!(depth(&obvhs_ploc(&vec![unit_box(0.0); 2_000])) > 1_000);
    }

    /// Equal boxes at equal gaps: distinct, but a union with the left neighbour costs what
    /// one with the right neighbour costs. obvhs's tie rule merges only a few pairs per pass
    /// (at the row's end): about n/2 passes, O(n²) in all, though the tree is not deep.
    /// `max_depth` is one more than the number of passes, or 96 if that is more.
    #[test]
    fn an_evenly_spaced_row_takes_few_passes() {
        let row = |n: usize| -> Vec<Aabb> { (0..n).map(|i| unit_box(2.0 * i as f32)).collect() };
        let boxes = row(20_000);
        let bvh = build_boxes(&boxes);
        bvh.validate(&boxes, false, false);
        assert_eq!(bvh.max_depth, DEFAULT_MAX_STACK_DEPTH, "over 95 passes");
        assert!(depth(&bvh) <= 17, "depth {}", depth(&bvh));
        assert!(obvhs_ploc(&row(2_000)).max_depth > 500);
    }

    /// Gaps that shrink steadily along the row make every cluster prefer its right
    /// neighbour without any tie, so only the last pair agrees: the forced passes still
    /// bound the number of passes, and so the depth.
    #[test]
    fn a_chain_of_decreasing_costs_takes_few_passes() {
        let n = 2_000;
        let mut x = 0.0f64;
        let boxes: Vec<Aabb> = (0..n)
            .map(|i| {
                x += 2.0 + (n - i) as f64 * 2e-3;
                unit_box(x as f32)
            })
            .collect();
        let bvh = build_boxes(&boxes);
        bvh.validate(&boxes, false, false);
        let d = depth(&bvh);
        assert!(d <= 20, "depth {d}");
        assert_eq!(bvh.max_depth, DEFAULT_MAX_STACK_DEPTH, "over 95 passes");
        assert!(obvhs_ploc(&boxes).max_depth > 500);
    }

    #[test]
    fn distinct_boxes_give_obvhs_tree_node_for_node() {
        // Pseudo-random boxes of pseudo-random sizes: no exact cost ties.
        let mut s = 1u64;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        let boxes: Vec<Aabb> = (0..5_000)
            .map(|_| {
                let c = Vec3A::new(r(), r(), r()) * 50.0;
                let h = Vec3A::new(r(), r(), r()) + 0.01;
                Aabb::new(c - h, c + h)
            })
            .collect();
        let ours = build_boxes(&boxes);
        let theirs = obvhs_ploc(&boxes);
        assert_eq!(ours.nodes.len(), theirs.nodes.len());
        for (k, (a, b)) in ours.nodes.iter().zip(&theirs.nodes).enumerate() {
            assert_eq!(
                (a.aabb(), a.prim_count, a.first_index),
                (b.aabb(), b.prim_count, b.first_index),
                "node {k}"
            );
        }
    }

    #[test]
    fn the_same_input_gives_the_same_tree() {
        let boxes: Vec<Aabb> = (0..30_000).map(|i| unit_box((i % 7) as f32)).collect();
        let a = build_boxes(&boxes);
        let b = build_boxes(&boxes);
        assert!(a.nodes.iter().zip(&b.nodes).all(|(x, y)| {
            (x.aabb(), x.prim_count, x.first_index) == (y.aabb(), y.prim_count, y.first_index)
        }));
        a.validate(&boxes, false, false);
    }
}
