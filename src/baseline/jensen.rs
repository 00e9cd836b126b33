//! Jensen's photon map: a left-balanced kd-tree stored in heap order.
//!
//! # Layout
//! Node `i` (1-based) has children `2i` and `2i + 1`; the tree is left-balanced, so the
//! array is dense (`1..=n`) and needs no child pointers. Each node is a photon; an interior
//! node also holds its split axis. Hot search data (position, direction, axis, key bits: 40 bytes)
//! is kept apart from the cold [`Photon`] records (power, key).
//!
//! # Balancing
//! As in Jensen's `balance_segment`: split the current block on the largest extent of its
//! box (ties prefer z, then y, as in the original), put the left-balanced median in place by
//! quickselect, narrow the box and recurse into both halves.
//!
//! # Query
//! Jensen's `locate_photons`: recurse into the near side of each split first and into the
//! far side only when the squared distance to the plane is within the current bound. The
//! candidates fill an array until k are found, and the first candidate after that turns it
//! into a max-heap (built lazily, once); slot 0 always holds the current bound (the
//! squared distance limit before the heap exists, the heap's maximum afterwards). The
//! front-side rule is applied during the search, so k front-side photons are returned.
//!
//! Deviations from the published code, all for exactness: a node is interior iff `2i ≤ n`
//! (the original's `index < stored/2 − 1` test skips the children of the last interior
//! nodes), a candidate that arrives when the heap is built is compared with the heap's
//! maximum before it replaces it, candidates are ordered by `(d², key)` so ties have one
//! answer, and the distance limit is inclusive.

use std::cmp::Ordering;

use super::photon_map::{Photon, PhotonScratch, squared_cap};
use crate::math::{Aabb, Vec3};
use crate::raymap::geometry::dot3;
use crate::raymap::{KnnQuery, Neighbor};

/// Hot part of a heap node: what the search touches.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Node {
    /// Photon position, metres.
    pos: Vec3,
    /// Split axis (0, 1, 2) of an interior node; unused for leaves.
    axis: u32,
    /// Unit direction of travel of the photon's ray.
    dir: Vec3,
    /// Key bits of the photon's ray (the tie-break of equal distances).
    id: u64,
}

/// A kNN candidate, ordered by squared distance then key bits.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Entry {
    /// Squared distance, m².
    pub d2: f32,
    /// Key bits (tie-break).
    pub id: u64,
    /// Heap index of the photon (or an index into the kiddo photon array).
    pub node: u32,
}

impl PartialEq for Entry {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    #[inline]
    fn cmp(&self, o: &Self) -> Ordering {
        // Squared distances are never NaN; plain comparisons are cheaper than total_cmp.
        if self.d2 < o.d2 {
            Ordering::Less
        } else if self.d2 > o.d2 {
            Ordering::Greater
        } else {
            self.id.cmp(&o.id)
        }
    }
}

/// A left-balanced kd-tree over photons in heap order (Jensen 2001); see the module docs.
#[derive(Clone, Debug, Default)]
pub struct JensenPhotonMap {
    /// Heap-ordered nodes; index 0 is unused.
    nodes: Vec<Node>,
    /// Cold records: `photons[i − 1]` belongs to node `i`.
    photons: Vec<Photon>,
}

/// The left subtree size of a left-balanced tree of `m` nodes (Jensen's median rule).
#[must_use]
fn left_size(m: usize) -> usize {
    let mut p = 1;
    while 4 * p <= m {
        p += p;
    }
    if 3 * p <= m { 2 * p - 1 } else { m - p }
}

/// The split axis of a block with box `b`: the largest extent; ties prefer z, then y.
#[must_use]
fn split_axis(b: &Aabb) -> usize {
    let e = b.max - b.min;
    if e.x > e.y && e.x > e.z {
        0
    } else if e.y > e.z {
        1
    } else {
        2
    }
}

/// Places the left-balanced median of `block` at heap index `index` (position and axis
/// into `nodes`, the photon index into `order[index − 1]`) and recurses into both halves.
fn balance(
    block: &mut [(Vec3, u32)],
    index: usize,
    bounds: Aabb,
    nodes: &mut [Node],
    order: &mut [u32],
) {
    // Pick the split axis and put the median in place.
    let axis = split_axis(&bounds);
    let left = left_size(block.len());
    if block.len() > 1 {
        block.select_nth_unstable_by(left, |a, b| a.0[axis].total_cmp(&b.0[axis]));
    }
    let (pos, i) = block[left];
    nodes[index].pos = pos;
    nodes[index].axis = axis as u32;
    order[index - 1] = i;
    // Recurse into both halves with the box narrowed at the median.
    let (lo, rest) = block.split_at_mut(left);
    let hi = &mut rest[1..];
    if !lo.is_empty() {
        let mut b = bounds;
        b.max[axis] = pos[axis];
        balance(lo, 2 * index, b, nodes, order);
    }
    if !hi.is_empty() {
        let mut b = bounds;
        b.min[axis] = pos[axis];
        balance(hi, 2 * index + 1, b, nodes, order);
    }
}

impl JensenPhotonMap {
    /// Balances `photons` into heap order. O(n log n).
    #[must_use]
    pub fn new(photons: Vec<Photon>) -> Self {
        debug_assert!(photons.iter().all(|p| p.position.is_finite()));
        debug_assert!(photons.len() < u32::MAX as usize);
        let n = photons.len();
        let mut map = JensenPhotonMap {
            nodes: vec![Node::default(); n + 1],
            photons: Vec::new(),
        };
        if n == 0 {
            return map;
        }
        // Balance compact (position, index) pairs, then lay the records out in heap order.
        let mut work: Vec<(Vec3, u32)> = photons
            .iter()
            .enumerate()
            .map(|(i, p)| (p.position, i as u32))
            .collect();
        let mut order = vec![0u32; n];
        let bounds = Aabb::from_points(photons.iter().map(|p| p.position));
        balance(&mut work, 1, bounds, &mut map.nodes, &mut order);
        map.photons = order.iter().map(|&i| photons[i as usize]).collect();
        for (node, p) in map.nodes[1..].iter_mut().zip(&map.photons) {
            node.dir = p.dir;
            node.id = slotmap::Key::data(&p.key).as_ffi();
        }
        map
    }

    /// Number of photons.
    #[must_use]
    pub fn len(&self) -> usize {
        self.photons.len()
    }

    /// True when the map holds no photon.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.photons.is_empty()
    }

    /// The photon at heap index `i` (`1..=len()`; the root is 1, children of `i` are `2i`
    /// and `2i + 1`).
    #[must_use]
    pub fn photon(&self, i: usize) -> &Photon {
        &self.photons[i - 1]
    }

    /// The split axis (0 = x, 1 = y, 2 = z) of the interior node at heap index `i`
    /// (`2i ≤ len()`).
    #[must_use]
    pub fn split_axis(&self, i: usize) -> usize {
        self.nodes[i].axis as usize
    }

    /// Bytes held: heap nodes (40 bytes each) plus photon records.
    #[must_use]
    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node>()
            + self.photons.len() * std::mem::size_of::<Photon>()
    }

    /// Checks the kd-tree invariant: every photon of the left (right) subtree of an
    /// interior node lies at or below (at or above) the node's position on its axis.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.len();
        for i in 1..=n {
            if 2 * i > n {
                continue;
            }
            let (axis, split) = (self.nodes[i].axis as usize, self.nodes[i].pos);
            let mut stack = vec![(2 * i, true), (2 * i + 1, false)];
            while let Some((j, left)) = stack.pop() {
                if j > n {
                    continue;
                }
                let v = self.nodes[j].pos[axis];
                if (left && v > split[axis]) || (!left && v < split[axis]) {
                    return Err(format!(
                        "node {j} on the wrong side of node {i} (axis {axis})"
                    ));
                }
                stack.extend([(2 * j, left), (2 * j + 1, left)]);
            }
        }
        Ok(())
    }

    /// The k photons nearest to `q.point` by Euclidean distance (metres), ascending by
    /// `(d², key)`, into `out` (cleared); front-side only (`dir·q.normal < 0`) when
    /// `q.front_side`, none farther than `q.max_distance`. `q.metric` is ignored.
    /// `scratch` is reusable memory for the candidate heap.
    pub fn knn(&self, q: &KnnQuery, scratch: &mut PhotonScratch, out: &mut Vec<Neighbor>) {
        let heap = &mut scratch.heap;
        out.clear();
        debug_assert!(q.point.is_finite() && !q.max_distance.is_nan());
        if q.k == 0 || self.is_empty() {
            return;
        }
        // More than n candidates can never be found.
        let k = q.k.min(self.len());
        heap.clear();
        heap.resize(
            k + 1,
            Entry {
                d2: squared_cap(q.max_distance),
                id: u64::MAX,
                node: 0,
            },
        );
        let mut np = Nearest {
            max2: heap[0].d2,
            x: q.point,
            n: q.normal,
            front: q.front_side,
            k,
            found: 0,
            got_heap: false,
            heap,
        };
        self.locate(&mut np, 1);
        let found = np.found;
        let best = &mut heap[1..=found];
        best.sort_unstable();
        out.extend(best.iter().map(|e| Neighbor {
            key: self.photons[e.node as usize - 1].key,
            distance: e.d2.sqrt(),
        }));
    }

    /// Jensen's `locate_photons` from heap index `i`.
    fn locate(&self, np: &mut Nearest<'_>, i: usize) {
        let n = self.photons.len();
        let node = &self.nodes[i];
        // Visit the near side, then the far side if the plane is within the bound.
        let left = 2 * i;
        if left <= n {
            let axis = node.axis as usize;
            let delta = np.x[axis] - node.pos[axis];
            let delta2 = delta * delta;
            if delta > 0.0 {
                if left < n {
                    self.locate(np, left + 1);
                }
                if delta2 <= np.max2 {
                    self.locate(np, left);
                }
            } else {
                self.locate(np, left);
                if left < n && delta2 <= np.max2 {
                    self.locate(np, left + 1);
                }
            }
        }
        // Offer this node's photon.
        let d2 = (node.pos - np.x).length_squared();
        if d2 <= np.max2 && !(np.front && dot3(node.dir, np.n) >= 0.0) {
            np.offer(Entry {
                d2,
                id: node.id,
                node: i as u32,
            });
        }
    }

    /// Every photon within `r` metres of `x` (the ball), front-side only
    /// (`dir·n < 0`) when `front_side`, with its distance, into `out` (cleared; unordered).
    pub fn range(&self, x: Vec3, n: Vec3, r: f32, front_side: bool, out: &mut Vec<Neighbor>) {
        out.clear();
        debug_assert!(x.is_finite() && !r.is_nan());
        if self.is_empty() {
            return;
        }
        let cap2 = squared_cap(r);
        let len = self.photons.len();
        let mut stack = vec![1usize];
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i];
            // Push the children whose side of the plane may hold a photon in the ball.
            let left = 2 * i;
            if left <= len {
                let axis = node.axis as usize;
                let delta = x[axis] - node.pos[axis];
                let near_only = delta * delta > cap2;
                if delta > 0.0 {
                    if left < len {
                        stack.push(left + 1);
                    }
                    if !near_only {
                        stack.push(left);
                    }
                } else {
                    stack.push(left);
                    if left < len && !near_only {
                        stack.push(left + 1);
                    }
                }
            }
            // Test this node's photon.
            let d2 = (node.pos - x).length_squared();
            if d2 <= cap2 && !(front_side && dot3(node.dir, n) >= 0.0) {
                out.push(Neighbor {
                    key: self.photons[i - 1].key,
                    distance: d2.sqrt(),
                });
            }
        }
    }
}

/// Jensen's `NearestPhotons`: the candidate array / lazily built max-heap (1-based) with
/// slot 0 holding the current bound.
struct Nearest<'a> {
    /// The current bound, squared metres: a copy of `heap[0].d2`.
    max2: f32,
    x: Vec3,
    n: Vec3,
    front: bool,
    k: usize,
    found: usize,
    got_heap: bool,
    heap: &'a mut Vec<Entry>,
}

impl Nearest<'_> {
    /// Offers a candidate already known to be within the bound `heap[0]` by distance.
    #[inline]
    fn offer(&mut self, e: Entry) {
        let h = &mut *self.heap;
        // Fill the array while fewer than k are known.
        if self.found < self.k {
            self.found += 1;
            h[self.found] = e;
            return;
        }
        // Build the max-heap on the first overflow.
        if !self.got_heap {
            let found = self.found;
            for start in (1..=found / 2).rev() {
                let e = h[start];
                sift_down(h, start, found, e);
            }
            self.got_heap = true;
            h[0] = h[1];
            self.max2 = h[0].d2;
        }
        // Replace the maximum if the candidate is better, then restore the heap.
        if e >= h[1] {
            return;
        }
        sift_down(h, 1, self.found, e);
        h[0] = h[1];
        self.max2 = h[0].d2;
    }
}

/// Places `e` at `parent` in the 1-based max-heap `h[1..=found]` and sifts it down.
#[inline(always)]
fn sift_down(h: &mut [Entry], mut parent: usize, found: usize, e: Entry) {
    let mut j = 2 * parent;
    while j <= found {
        if j < found && h[j] < h[j + 1] {
            j += 1;
        }
        if e >= h[j] {
            break;
        }
        h[parent] = h[j];
        parent = j;
        j += j;
    }
    h[parent] = e;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;
    use crate::paths::RayKey;
    use crate::raymap::Metric;
    use slotmap::KeyData;

    fn photons(n: usize) -> Vec<Photon> {
        let mut s = 0x9e37_79b9_u32;
        let mut f = move || {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            s as f32 / u32::MAX as f32
        };
        (0..n)
            .map(|i| Photon {
                position: Vec3::new(f(), f(), f()) * 4.0,
                dir: Vec3::new(f() - 0.5, f() - 0.5, f() - 0.5).normalize(),
                power: Rgb::WHITE,
                key: RayKey::from(KeyData::from_ffi((1 << 32) | (i as u64 + 1))),
            })
            .collect()
    }

    #[test]
    fn left_size_gives_a_dense_heap() {
        // A complete binary tree of m nodes: the left subtree gets the first half of the
        // last level.
        assert_eq!(left_size(1), 0);
        for m in 2..200usize {
            // Levels 0..h, with level h (the last) partly filled.
            let h = (usize::BITS - 1 - m.leading_zeros()) as usize;
            let half = 1usize << (h - 1);
            let last = m - ((1usize << h) - 1);
            assert_eq!(left_size(m), half - 1 + last.min(half), "m = {m}");
        }
    }

    #[test]
    fn balanced_tree_is_a_valid_heap_ordered_kd_tree() {
        for n in [1, 2, 3, 7, 8, 100, 1000] {
            let ph = photons(n);
            let map = JensenPhotonMap::new(ph.clone());
            assert_eq!(map.len(), n);
            map.validate().unwrap();
            let mut keys: Vec<u64> = (1..=n)
                .map(|i| slotmap::Key::data(&map.photon(i).key).as_ffi())
                .collect();
            keys.sort_unstable();
            let mut expect: Vec<u64> = ph
                .iter()
                .map(|p| slotmap::Key::data(&p.key).as_ffi())
                .collect();
            expect.sort_unstable();
            assert_eq!(keys, expect, "every photon exactly once");
        }
    }

    #[test]
    fn knn_and_range_equal_a_linear_scan() {
        let ph = photons(3000);
        let map = JensenPhotonMap::new(ph.clone());
        let (mut heap, mut out) = (PhotonScratch::new(), Vec::new());
        for (qi, x) in [
            Vec3::splat(2.0),
            Vec3::new(0.1, 3.9, 2.0),
            Vec3::new(5.0, 5.0, 5.0),
        ]
        .into_iter()
        .enumerate()
        {
            for k in [1, 10, 50] {
                let n = [Vec3::Y, -Vec3::X, Vec3::Z][qi];
                let mut q = KnnQuery::surface(x, n, Metric::TangentPlane, k);
                q.max_distance = if qi == 1 { 0.4 } else { f32::INFINITY };
                map.knn(&q, &mut heap, &mut out);
                let mut all: Vec<(f32, u64, RayKey)> = ph
                    .iter()
                    .filter(|p| p.dir.dot(n) < 0.0)
                    .map(|p| {
                        (
                            (p.position - x).length_squared(),
                            slotmap::Key::data(&p.key).as_ffi(),
                            p.key,
                        )
                    })
                    .filter(|e| e.0.sqrt() <= q.max_distance)
                    .collect();
                all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                all.truncate(k);
                let got: Vec<RayKey> = out.iter().map(|nb| nb.key).collect();
                let expect: Vec<RayKey> = all.iter().map(|e| e.2).collect();
                assert_eq!(got, expect, "query {qi}, k = {k}");
            }
            map.range(x, Vec3::Y, 0.5, true, &mut out);
            let mut got: Vec<RayKey> = out.iter().map(|nb| nb.key).collect();
            let mut expect: Vec<RayKey> = ph
                .iter()
                .filter(|p| p.dir.dot(Vec3::Y) < 0.0 && (p.position - x).length() <= 0.5)
                .map(|p| p.key)
                .collect();
            got.sort();
            expect.sort();
            assert_eq!(got, expect);
        }
    }
}
