//! k-nearest-ray queries under three metrics, with coherent warm starts.
//!
//! # Traversal
//! Best-first: a min-queue of nodes keyed by a lower bound of the metric over the node's
//! padded box (the box distance; `∞`, i.e. skipped, when the tangent plane misses the box or
//! a front-side query meets a node whose direction bounds hold no `d·n < 0`), and a bounded
//! set of the k best candidates. The search stops when the smallest key exceeds the
//! current k-th distance. Candidates are ordered by distance, then [`tie_key`], then key
//! bits, so the answer is the unique k smallest under that order: independent of tree
//! shape, budget and warm start.
//!
//! # Why the box bound is exact
//! A node's bound is only valid if the point that realises the metric lies on the indexed
//! part of the ray, because only there is the ray referenced by the leaf holding that
//! point. That holds for the segment metric (closest point of the indexed segment) and for
//! the tangent-plane metric (crossing inside the indexed interval, by definition). For the
//! supporting-line metric it would fail for rays whose perpendicular foot lies beyond the
//! indexed part (the line passes near `x` where no leaf references the ray), so
//! [`Metric::Line`] counts only rays whose foot lies on the indexed interval; those rays
//! have line distance = segment distance, and the bound is exact again.
//!
//! With [`KnnQuery::half_space`] the metric point lies in front of the query plane (up to
//! rounding, which the box padding covers), so a node wholly behind it is skipped. With
//! [`KnnQuery::radius_extension`] a score is never below the distance from `x` to a point
//! of the indexed segment (the metric point, or one before it), so the box bound stays a
//! lower bound.
//!
//! # Candidate sets
//! [`CandidateSet::Heap`] keeps a max-heap of at most k; [`CandidateSet::NthElement`] appends
//! to a buffer of at most 2k and, when full, selects the k best with
//! `select_nth_unstable` (the "N-median" search); it also prunes before expanding a node
//! whenever it holds more than k, so both sets expand exactly the same nodes (best-first
//! search expands only nodes whose bound is below the final k-th distance).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use slotmap::Key;

use super::build::{Access, Frozen, Lazy};
use super::geometry::{Seg, SegLanes, box_behind, box_distance, dot3, plane_meets_box};
use super::key_set::KeySet;
use super::leaf_ray::LeafRay;
use super::node::NodeKind;
use super::scratch::{QueryScratch, QueryStats};
use super::{Neighbor, RayMap};
use crate::math::{Vec3, Vec4, prefetch};
use crate::paths::{PathStore, RayKey, StoredRay};

/// The distance a kNN query ranks rays by (metres).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// `|p* − x|` where the ray crosses the plane through `x` with normal `n`; only rays
    /// whose crossing lies on the indexed interval count (kNN form of the disc).
    TangentPlane,
    /// Distance from `x` to the indexed segment (kNN form of the ball / half-ball).
    Segment,
    /// Distance from `x` to the supporting line, counted only for rays whose closest line
    /// point lies on the indexed interval (this restriction keeps box pruning exact; see the
    /// module docs). The kNN form of a cylinder around each ray.
    Line,
}

/// How a kNN query keeps its k best candidates (answers are the same).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CandidateSet {
    /// A binary max-heap of at most k candidates.
    #[default]
    Heap,
    /// A buffer of at most 2k candidates pruned to k by N-th element selection.
    NthElement,
}

/// A k-nearest query. Points in metres; `normal` unit length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnnQuery {
    /// The query point.
    pub point: Vec3,
    /// Unit surface normal: the plane of [`Metric::TangentPlane`], of the front-side rule
    /// and of `half_space`; ignored when none of them applies.
    pub normal: Vec3,
    /// The ranking metric.
    pub metric: Metric,
    /// Number of neighbours wanted.
    pub k: usize,
    /// Count only rays arriving from the front, `d·normal < 0`.
    pub front_side: bool,
    /// Measure only the part of each ray on the front side of the plane through `point`
    /// with `normal` (the closed half-space `(p − point)·normal ≥ 0`): the neighbourhood
    /// becomes the half-ball of [`Domain::Hemisphere`](super::Domain::Hemisphere), and a
    /// ray wholly behind the surface, such as one leaving the far face of a thin wall,
    /// does not count. No effect on [`Metric::TangentPlane`], whose crossing lies in the
    /// plane.
    pub half_space: bool,
    /// Extend each ray past its end by the query's own radius: a ray's score becomes the
    /// smallest `r` such that the ray, extended `r` past its end, lies within `r` under the
    /// metric (for the crossing or the line's foot, the larger of its distance and how far
    /// past the end it lies), so the k-th score bounds both. The map's
    /// [`extension`](super::RayMapSettings::extension) caps the reach. A ray clipped by the
    /// map's root box counts as ending one extension before the clip.
    pub radius_extension: bool,
    /// Rays farther than this (metres) are never returned (`∞` for no limit).
    pub max_distance: f32,
}

impl KnnQuery {
    /// A surface query at `point` with unit `normal`, front side only, no distance limit.
    /// Its neighbourhood is the one the surface estimators assume for each metric: the
    /// disc for [`Metric::TangentPlane`], the half-ball for [`Metric::Segment`] (so
    /// `half_space` is set) and the ball for [`Metric::Line`].
    #[must_use]
    pub fn surface(point: Vec3, normal: Vec3, metric: Metric, k: usize) -> Self {
        KnnQuery {
            point,
            normal,
            metric,
            k,
            front_side: true,
            half_space: metric == Metric::Segment,
            radius_extension: false,
            max_distance: f32::INFINITY,
        }
    }

    /// A free-space query at `point` (segment or line metric), no distance limit.
    #[must_use]
    pub fn free(point: Vec3, metric: Metric, k: usize) -> Self {
        debug_assert!(
            metric != Metric::TangentPlane,
            "the tangent plane needs a normal"
        );
        KnnQuery {
            point,
            normal: Vec3::ZERO,
            metric,
            k,
            front_side: false,
            half_space: false,
            radius_extension: false,
            max_distance: f32::INFINITY,
        }
    }

    fn debug_check(&self) {
        debug_assert!(self.point.is_finite() && !self.max_distance.is_nan());
        if self.front_side || self.half_space || self.metric == Metric::TangentPlane {
            debug_assert!((self.normal.length() - 1.0).abs() < 1e-3, "unit normal");
        }
    }
}

/// A hash of a ray's origin and direction bits: the tie-break of equal distances. Keys
/// would break ties too, but they depend on how the store was filled (an incrementally
/// updated store reuses slots), and an answer must not: a density estimate over the same
/// rays has to come out bit for bit the same from an updated map and from a fresh one.
#[inline]
#[must_use]
pub(crate) fn tie_key(o: Vec3, d: Vec3) -> u32 {
    let mut h: u64 = 0;
    for v in [o.x, o.y, o.z, d.x, d.y, d.z] {
        h = (h ^ u64::from(v.to_bits())).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        h ^= h >> 29;
    }
    (h >> 32) as u32
}

/// A candidate: ordered by distance, then by [`tie_key`], then by key bits (a total
/// order, so answers are unique, and independent of keys but for exact collisions). 16
/// bytes, as the candidate heap moves them often, and compared as two integers: the
/// distance's bits (in the order of the distances, which are never negative) above the
/// tie key, then the key bits.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Cand {
    /// Bits of the metric distance (metres) in the high half, [`tie_key`] in the low half.
    rank: u64,
    /// The ray's key bits.
    id: u64,
}

impl Cand {
    /// A candidate at distance `d` ≥ 0 (metres; `-0.0` counts as `0.0`).
    pub(crate) fn new(d: f32, tie: u32, key: RayKey) -> Self {
        debug_assert!(d >= 0.0 || d.is_nan(), "negative distance {d}");
        // Non-negative floats order as their bits do; `+ 0.0` turns a −0 into +0.
        let bits = (d + 0.0).to_bits();
        Cand {
            rank: (u64::from(bits) << 32) | u64::from(tie),
            id: key.data().as_ffi(),
        }
    }

    /// The metric distance, metres.
    #[inline]
    pub(crate) fn d(&self) -> f32 {
        f32::from_bits((self.rank >> 32) as u32)
    }

    /// The ray.
    #[inline]
    pub(crate) fn key(&self) -> RayKey {
        RayKey::from(slotmap::KeyData::from_ffi(self.id))
    }
}

impl PartialEq for Cand {
    fn eq(&self, o: &Self) -> bool {
        (self.rank, self.id) == (o.rank, o.id)
    }
}
impl Eq for Cand {}
impl PartialOrd for Cand {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Cand {
    #[inline]
    fn cmp(&self, o: &Self) -> Ordering {
        (self.rank, self.id).cmp(&(o.rank, o.id))
    }
}

/// A queued node, ordered so that `BinaryHeap` pops the smallest bound first.
#[derive(Clone, Copy, Debug)]
struct Queued {
    lb: f32,
    node: u32,
}

impl PartialEq for Queued {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Queued {
    fn cmp(&self, o: &Self) -> Ordering {
        o.lb.total_cmp(&self.lb).then(o.node.cmp(&self.node))
    }
}

/// Reusable state of kNN queries: node queue, candidate storage, the set of offered keys and, for
/// coherent queries, the previous answer. Once warmed up a query allocates nothing. One
/// per thread (or per coherent query stream).
#[derive(Clone, Debug, Default)]
pub struct KnnState {
    base: QueryScratch,
    queue: BinaryHeap<Queued>,
    heap: BinaryHeap<Cand>,
    buf: Vec<Cand>,
    prev: Vec<RayKey>,
    offered: KeySet,
}

impl KnnState {
    /// Empty state (it grows on first use).
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Counters of the last query.
    #[must_use]
    pub fn stats(&self) -> QueryStats {
        self.base.stats()
    }

    /// Forgets the previous answer (the next coherent query starts cold).
    pub fn reset_coherence(&mut self) {
        self.prev.clear();
    }
}

/// The bounded candidate set during one query.
struct Best<'s> {
    mode: super::CandidateSet,
    k: usize,
    /// Inclusive cap on accepted distances (max distance or warm-start bound).
    cap: f32,
    heap: &'s mut BinaryHeap<Cand>,
    buf: &'s mut Vec<Cand>,
    /// The k-th best of the nth-element buffer after its last pruning.
    kth: Option<Cand>,
}

impl Best<'_> {
    /// The current k-th candidate, if k are known.
    #[inline]
    fn kth(&self) -> Option<Cand> {
        match self.mode {
            super::CandidateSet::Heap => (self.heap.len() == self.k)
                .then(|| self.heap.peek().copied())
                .flatten(),
            super::CandidateSet::NthElement => self.kth,
        }
    }

    /// Nodes with a lower bound above this cannot hold a better ray.
    #[inline]
    fn bound(&self) -> f32 {
        self.kth().map_or(self.cap, |c| c.d().min(self.cap))
    }

    /// Offers a ray at distance `d`.
    #[inline]
    fn offer(&mut self, c: Cand) {
        if c.d() > self.cap {
            return;
        }
        match self.mode {
            super::CandidateSet::Heap => {
                if self.heap.len() < self.k {
                    self.heap.push(c);
                } else if let Some(mut top) = self.heap.peek_mut()
                    && c < *top
                {
                    *top = c;
                }
            }
            super::CandidateSet::NthElement => {
                if self.kth.is_some_and(|t| c >= t) {
                    return;
                }
                self.buf.push(c);
                if self.buf.len() >= 2 * self.k {
                    self.prune();
                }
            }
        }
    }

    /// Keeps the k best of the buffer and records the k-th.
    fn prune(&mut self) {
        let k = self.k;
        if self.buf.len() > k {
            self.buf.select_nth_unstable(k - 1);
            self.buf.truncate(k);
        }
        if self.buf.len() == k {
            self.kth = self.buf.iter().max().copied();
        }
    }

    /// Writes the answer, sorted ascending.
    fn finish(&mut self, out: &mut Vec<Neighbor>) {
        if self.mode == super::CandidateSet::Heap {
            self.buf.clear();
            self.buf.extend(self.heap.drain());
        } else if self.buf.len() > self.k {
            self.prune();
        }
        self.buf.sort_unstable();
        out.extend(self.buf.iter().map(|c| Neighbor {
            key: c.key(),
            distance: c.d(),
        }));
    }
}

impl RayMap {
    /// The k nearest rays to the query point under its metric, ascending by distance
    /// (ties by key) into `out` (cleared). Splits the leaves the query reaches as needed.
    pub fn knn(
        &mut self,
        store: &PathStore,
        q: &KnnQuery,
        state: &mut KnnState,
        out: &mut Vec<Neighbor>,
    ) {
        knn_search(&mut Lazy::begin(self), store, q, state, out, false);
    }

    /// Like [`RayMap::knn`] without modifying the map.
    pub fn knn_frozen(
        &self,
        store: &PathStore,
        q: &KnnQuery,
        state: &mut KnnState,
        out: &mut Vec<Neighbor>,
    ) {
        knn_search(&mut Frozen(self), store, q, state, out, false);
    }

    /// Like [`RayMap::knn`], warm-started from the previous answer kept in `state`: the
    /// previous rays are re-scored at the new point and seeded as candidates, so when k of
    /// them are valid the k-th of their distances bounds the search from the start (a
    /// valid upper bound, since those rays exist). The answer equals a cold query.
    pub fn knn_coherent(
        &mut self,
        store: &PathStore,
        q: &KnnQuery,
        state: &mut KnnState,
        out: &mut Vec<Neighbor>,
    ) {
        knn_search(&mut Lazy::begin(self), store, q, state, out, true);
    }

    /// Like [`RayMap::knn_coherent`] without modifying the map.
    pub fn knn_coherent_frozen(
        &self,
        store: &PathStore,
        q: &KnnQuery,
        state: &mut KnnState,
        out: &mut Vec<Neighbor>,
    ) {
        knn_search(&mut Frozen(self), store, q, state, out, true);
    }

    /// The score `q` ranks `ray` by in this map (its metric distance, or with
    /// [`KnnQuery::radius_extension`] the extended score; metres), or `None` when the ray
    /// does not count for `q` (behind a front-side query, its metric point off its indexed
    /// interval, or not indexed at all). The same arithmetic as the search's own, bit for
    /// bit; `q.k` and `q.max_distance` play no part.
    #[inline]
    #[must_use]
    pub fn knn_score(&self, ray: &StoredRay, q: &KnnQuery) -> Option<f32> {
        if q.front_side && dot3(ray.dir, q.normal) >= 0.0 {
            return None;
        }
        knn_score_seg(&self.seg(ray)?, q, self.settings.extension)
    }

    /// [`RayMap::knn_score`] of a ray given as its indexed segment (`RayMap::seg`).
    #[inline]
    #[must_use]
    pub(crate) fn knn_score_of_seg(&self, seg: &Seg, q: &KnnQuery) -> Option<f32> {
        knn_score_seg(seg, q, self.settings.extension)
    }

    /// A lower bound of the metric over node `i`, or `None` when no counted ray can have
    /// its metric point in the node.
    #[inline]
    fn knn_bound(&self, i: u32, q: &KnnQuery) -> Option<f32> {
        if q.front_side && self.all_back(i, q.normal) {
            return None;
        }
        let b = self.padded(&self.arena.nodes[i as usize].bounds);
        if q.metric == Metric::TangentPlane && !plane_meets_box(q.point, q.normal, &b) {
            return None;
        }
        // A measured point lies on the front side: a box wholly behind holds none.
        if q.half_space && box_behind(q.point, q.normal, &b) {
            return None;
        }
        Some(box_distance(q.point, &b))
    }
}

/// The score of the indexed segment `s` of a ray for `q` in a map whose rays are indexed
/// `extension` metres past their ends, if the ray counts: its metric distance, or with
/// [`KnnQuery::radius_extension`] the smallest `r` such that the ray, extended by `r`
/// past its end, lies within `r` under the metric. Never below the distance from
/// `q.point` to some point of `s`, so node bounds stay valid.
#[inline(always)]
pub(crate) fn knn_score_seg(s: &Seg, q: &KnnQuery, extension: f32) -> Option<f32> {
    match q.metric {
        Metric::TangentPlane => knn_score_as::<TANGENT_PLANE>(s, q, extension, f32::INFINITY),
        Metric::Segment => knn_score_as::<SEGMENT>(s, q, extension, f32::INFINITY),
        Metric::Line => knn_score_as::<LINE>(s, q, extension, f32::INFINITY),
    }
}

/// [`Metric`] as a constant parameter, so that a leaf scan is compiled once per metric
/// with the metric's branch taken out of the loop.
const TANGENT_PLANE: u8 = 0;
const SEGMENT: u8 = 1;
const LINE: u8 = 2;

/// [`knn_score_seg`] for the metric `M` (`q.metric` must be it), or `None` early, before
/// the square root, for a disc or (unextended) segment score whose square exceeds
/// `reject`: made by [`reject_above`] from a bound, it drops only rays scoring above that
/// bound (`∞` drops none). A score it returns does not depend on `reject`.
#[inline(always)]
fn knn_score_as<const M: u8>(s: &Seg, q: &KnnQuery, extension: f32, reject: f32) -> Option<f32> {
    let metric = match M {
        TANGENT_PLANE => Metric::TangentPlane,
        SEGMENT => Metric::Segment,
        _ => Metric::Line,
    };
    debug_assert_eq!(metric, q.metric);
    if q.front_side && dot3(s.d, q.normal) >= 0.0 {
        return None;
    }
    let x = q.point;
    // The ray's end, one extension before the indexed end.
    let end = s.t1 - extension;
    match metric {
        // The crossing (or the line's foot) is one point: it is reached once the
        // extension covers it.
        Metric::TangentPlane | Metric::Line => {
            let (d, t) = match metric {
                Metric::TangentPlane => {
                    let (d2, t) = s.plane_crossing_squared(x, q.normal)?;
                    // The score is never below the crossing's distance.
                    if d2 > reject {
                        return None;
                    }
                    (d2.sqrt(), t)
                }
                _ if q.half_space => s.front_part(x, q.normal)?.line_foot(x)?,
                _ => s.line_foot(x)?,
            };
            Some(if q.radius_extension {
                d.max(t - end)
            } else {
                d
            })
        }
        Metric::Segment => {
            let f = if q.half_space {
                s.front_part(x, q.normal)?
            } else {
                *s
            };
            let (d2, t) = f.closest_squared(x);
            if !q.radius_extension && d2 > reject {
                return None;
            }
            let d = d2.sqrt();
            if !q.radius_extension || t - end <= d {
                return Some(d);
            }
            // The closest point lies farther past the end than from `x`: the best point
            // within reach sits before it, where its distance from `x` equals its reach
            // past the end, `(h² + u²) / 2u` for a ray whose foot lies `u` past the end
            // and `h` from `x` — or at the front part's start, if that comes later.
            let foot = dot3(x - s.o, s.d);
            let u = foot - end;
            let perp = s.at(foot) - x;
            Some(((dot3(perp, perp) + u * u) / (2.0 * u)).max(f.t0 - end))
        }
    }
}

/// Starts loading the first references of a queued leaf, which the search is likely to
/// scan soon: leaf arrays are scattered over the heap and their first lines otherwise miss
/// the cache when the scan begins.
#[inline(always)]
fn prefetch_leaf(kind: &NodeKind) {
    if let NodeKind::Leaf { refs, .. } = kind {
        prefetch(refs.as_ptr(), 4);
    }
}

/// What scanning one leaf needs of the search.
struct LeafScan<'a, 's> {
    q: &'a KnnQuery,
    extension: f32,
    store: &'a PathStore,
    check_store: bool,
    best: &'a mut Best<'s>,
    offered: &'a mut KeySet,
    stats: &'a mut QueryStats,
}

impl LeafScan<'_, '_> {
    /// Scores the leaf's copies under metric `M`; only a ray that beats the k-th is
    /// checked for repeats. Surface queries of the disc and half-ball metrics first reject
    /// four references at a time (see [`four_rejected`]).
    #[inline(always)]
    fn run<const M: u8>(&mut self, refs: &[LeafRay]) {
        let mut bound = self.best.bound();
        let mut reject = reject_above(bound);
        if !four_at_a_time::<M>(self.q) {
            for r in refs {
                self.consider::<M>(r, &mut bound, &mut reject);
            }
            return;
        }
        let (blocks, rest) = refs.as_chunks::<4>();
        for block in blocks {
            let mut pass = !four_rejected::<M>(block, self.q, reject) & 0b1111;
            // In order, each against the bound as it tightens: what the plain loop does
            // with the references the block test let through, and it drops none that the
            // plain loop would keep.
            while pass != 0 {
                let lane = pass.trailing_zeros() as usize;
                pass &= pass - 1;
                self.consider::<M>(&block[lane], &mut bound, &mut reject);
            }
        }
        for r in rest {
            self.consider::<M>(r, &mut bound, &mut reject);
        }
    }

    /// Scores one reference and offers it if it beats the k-th (`bound`, and `reject`
    /// from it, are updated then).
    #[inline(always)]
    fn consider<const M: u8>(&mut self, r: &LeafRay, bound: &mut f32, reject: &mut f32) {
        let Some(d) = knn_score_as::<M>(&r.seg, self.q, self.extension, *reject) else {
            return;
        };
        if d > *bound
            || (self.check_store && self.store.ray(r.key).is_none())
            || !self.offered.insert(r.key)
        {
            return;
        }
        self.stats.rays_scored += 1;
        self.best
            .offer(Cand::new(d, tie_key(r.seg.o, r.seg.d), r.key));
        *bound = self.best.bound();
        *reject = reject_above(*bound);
    }
}

/// True when the leaf scans of `q` under metric `M` first test references four at a
/// time: surface queries (front side only) of the disc, and of the half-ball segment
/// metric, without radius extension.
#[inline(always)]
fn four_at_a_time<const M: u8>(q: &KnnQuery) -> bool {
    q.front_side
        && !q.radius_extension
        && match M {
            TANGENT_PLANE => true,
            SEGMENT => q.half_space,
            _ => false,
        }
}

/// Lane `i` of the result is set when reference `i` of `block` certainly scores `None`
/// under [`knn_score_as`] with `reject` (for a query that [`four_at_a_time`] accepts):
/// the same arithmetic, operation for operation, four lanes at once, so a lane is rejected
/// only where the score itself would be. Lanes left clear are scored one by one.
#[inline(always)]
fn four_rejected<const M: u8>(block: &[LeafRay; 4], q: &KnnQuery, reject: f32) -> u32 {
    let SegLanes {
        o: [ox, oy, oz],
        d: [dx, dy, dz],
        t0,
        t1,
    } = SegLanes::new(block.each_ref().map(|r| &r.seg));
    let (x, n) = (q.point, q.normal);
    let (xx, xy, xz) = (Vec4::splat(x.x), Vec4::splat(x.y), Vec4::splat(x.z));
    let (nx, ny, nz) = (Vec4::splat(n.x), Vec4::splat(n.y), Vec4::splat(n.z));
    // The front-side rule: `d·n ≥ 0` scores `None` (a NaN is left to the score).
    let dn = dx * nx + dy * ny + dz * nz;
    let mut out = dn.cmpge(Vec4::ZERO);
    let t = if M == TANGENT_PLANE {
        // `Seg::plane_crossing_squared`: the crossing must lie on the interval.
        let t = ((xx - ox) * nx + (xy - oy) * ny + (xz - oz) * nz) / dn;
        out |= t.cmplt(t0) | t.cmpgt(t1);
        t
    } else {
        // `Seg::front_part` (here `d·n < 0`, so it ends where the ray crosses the plane),
        // then `Seg::closest_squared` on it.
        let a = (ox - xx) * nx + (oy - xy) * ny + (oz - xz) * nz;
        let tb = t1.min(-a / dn);
        out |= t0.cmpgt(tb);
        let f = (xx - ox) * dx + (xy - oy) * dy + (xz - oz) * dz;
        f.max(t0).min(tb)
    };
    let (px, py, pz) = (ox + dx * t - xx, oy + dy * t - xy, oz + dz * t - xz);
    let d2 = px * px + py * py + pz * pz;
    out |= d2.cmpgt(Vec4::splat(reject));
    out.bitmask()
}

/// A squared distance above which a ray's distance is certainly above `bound`: `bound²`
/// with a margin of 2⁻²⁰ that covers the rounding of the square and of the square root.
#[inline(always)]
fn reject_above(bound: f32) -> f32 {
    bound * bound * (1.0 + 1.0 / 1_048_576.0)
}

/// The best-first kNN traversal shared by every mode.
///
/// Candidates are scored on the leaves' segment copies, and the store is consulted for the
/// final answer only: a stale key (a ray removed from the store but not from the map)
/// taking part in the search can only make the answer contain it, so an answer free of
/// stale keys is exact, and one holding any is recomputed checking every candidate.
fn knn_search<A: Access>(
    acc: &mut A,
    store: &PathStore,
    q: &KnnQuery,
    state: &mut KnnState,
    out: &mut Vec<Neighbor>,
    coherent: bool,
) {
    q.debug_check();
    out.clear();
    if q.k == 0 {
        state.base.begin();
        state.prev.clear();
        return;
    }
    knn_pass(acc, store, q, state, out, coherent, false);
    if acc.map().may_hold_stale_keys(store) && out.iter().any(|nb| store.ray(nb.key).is_none()) {
        out.clear();
        knn_pass(acc, store, q, state, out, coherent, true);
    }
    if coherent {
        state.prev.clear();
        state.prev.extend(out.iter().map(|nb| nb.key));
    }
}

/// One best-first search into `out`; `check_store` rejects stale keys as they are met.
fn knn_pass<A: Access>(
    acc: &mut A,
    store: &PathStore,
    q: &KnnQuery,
    state: &mut KnnState,
    out: &mut Vec<Neighbor>,
    coherent: bool,
    check_store: bool,
) {
    let KnnState {
        base,
        queue,
        heap,
        buf,
        prev,
        offered,
    } = state;
    base.begin();
    queue.clear();
    heap.clear();
    buf.clear();
    offered.clear();
    let mut best = Best {
        mode: acc.map().settings.candidate_set,
        k: q.k,
        cap: q.max_distance,
        heap,
        buf,
        kth: None,
    };
    // Seed the previous answer, re-scored at the new point.
    if coherent {
        for &key in prev.iter() {
            if let Some(ray) = store.ray(key)
                && let Some(d) = acc.map().knn_score(ray, q)
                && offered.insert(key)
            {
                best.offer(Cand::new(d, tie_key(ray.origin, ray.dir), key));
            }
        }
        if best.mode == super::CandidateSet::NthElement {
            best.prune();
        }
    }
    // Best-first traversal. A child whose bound is no larger than any queued one is the
    // node the queue would hand out next: it is taken directly, skipping a push and a pop
    // on every level of the descent (the order, and so the work, is that of the queue).
    let mut next = acc.map().knn_bound(0, q).map(|lb| Queued { lb, node: 0 });
    while let Some(Queued { lb, node }) = next.take().or_else(|| queue.pop()) {
        // Before expanding, tighten a stale nth-element bound (keeps expansions minimal).
        if lb <= best.bound() && best.buf.len() > best.k {
            best.prune();
        }
        if lb > best.bound() {
            break;
        }
        acc.enter(store, node, &mut base.stats);
        let map = acc.map();
        let n = &map.arena.nodes[node as usize];
        match &n.kind {
            NodeKind::Leaf { refs, .. } => {
                base.stats.rays_tested += refs.len() as u32;
                let mut scan = LeafScan {
                    q,
                    extension: map.settings.extension,
                    store,
                    check_store,
                    best: &mut best,
                    offered,
                    stats: &mut base.stats,
                };
                match q.metric {
                    Metric::TangentPlane => scan.run::<TANGENT_PLANE>(refs),
                    Metric::Segment => scan.run::<SEGMENT>(refs),
                    Metric::Line => scan.run::<LINE>(refs),
                }
            }
            NodeKind::Spatial { children, .. } | NodeKind::Directional { children, .. } => {
                let bound = best.bound();
                for c in [*children, *children + 1] {
                    if let Some(lb) = map.knn_bound(c, q)
                        && lb <= bound
                    {
                        prefetch_leaf(&map.arena.nodes[c as usize].kind);
                        let child = Queued { lb, node: c };
                        // `Queued` orders the smallest bound greatest.
                        match next {
                            Some(held) if child > held => {
                                queue.push(held);
                                next = Some(child);
                            }
                            Some(_) => queue.push(child),
                            None => next = Some(child),
                        }
                    }
                }
                if let Some(held) = next
                    && queue.peek().is_some_and(|top| *top > held)
                {
                    queue.push(held);
                    next = None;
                }
            }
            NodeKind::Free => debug_assert!(false, "free node reached"),
        }
    }
    best.finish(out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use slotmap::KeyData;

    fn key(i: u64) -> RayKey {
        RayKey::from(KeyData::from_ffi((1 << 32) | i))
    }

    #[test]
    fn four_at_a_time_rejects_exactly_the_rays_the_score_rejects() {
        use crate::sampling::{CounterRng, Domain};
        let mut rng = CounterRng::new(Domain::Misc, 11, 0, 0);
        let mut v = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0;
        let mut counts = [0usize; 2];
        for i in 0..6_000 {
            let metric = [Metric::TangentPlane, Metric::Segment][i % 2];
            let q = KnnQuery::surface(v() * 0.5, v().normalize_or(Vec3::Y), metric, 8);
            let applies = |q: &KnnQuery| match metric {
                Metric::TangentPlane => four_at_a_time::<TANGENT_PLANE>(q),
                _ => four_at_a_time::<SEGMENT>(q),
            };
            assert!(applies(&q));
            // Not for queries the block test does not model.
            assert!(!applies(&KnnQuery {
                radius_extension: true,
                ..q
            }));
            assert!(!applies(&KnnQuery {
                front_side: false,
                ..q
            }));
            let block: [LeafRay; 4] = std::array::from_fn(|j| LeafRay {
                seg: Seg {
                    o: v(),
                    // Some rays along the plane, and some starting past their end.
                    d: if (i + j) % 13 == 0 {
                        q.normal.any_orthonormal_vector()
                    } else {
                        v().normalize_or(Vec3::X)
                    },
                    t0: if (i + j) % 11 == 0 { 0.4 } else { 0.0 },
                    t1: 0.2 + ((i + j) % 7) as f32 * 0.3,
                },
                key: key(j as u64),
            });
            let bound = [0.05, 0.3, 1.0, f32::INFINITY][(i / 2) % 4];
            let reject = reject_above(bound);
            let (mask, scores) = match metric {
                Metric::TangentPlane => (
                    four_rejected::<TANGENT_PLANE>(&block, &q, reject),
                    block.map(|r| knn_score_as::<TANGENT_PLANE>(&r.seg, &q, 0.0, reject)),
                ),
                _ => (
                    four_rejected::<SEGMENT>(&block, &q, reject),
                    block.map(|r| knn_score_as::<SEGMENT>(&r.seg, &q, 0.0, reject)),
                ),
            };
            for (lane, score) in scores.iter().enumerate() {
                let rejected = mask & (1 << lane) != 0;
                assert_eq!(
                    rejected,
                    score.is_none(),
                    "query {i} lane {lane}: {score:?}"
                );
                counts[usize::from(rejected)] += 1;
            }
        }
        assert!(
            counts[0] > 1000 && counts[1] > 1000,
            "{counts:?} kept / rejected"
        );
    }

    #[test]
    fn early_rejection_keeps_every_score_below_the_bound_bit_for_bit() {
        use crate::sampling::{CounterRng, Domain};
        let mut rng = CounterRng::new(Domain::Misc, 9, 0, 0);
        let mut v = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0;
        let (mut kept, mut rejected) = (0, 0);
        for i in 0..20_000 {
            let s = Seg {
                o: v(),
                d: v().normalize_or(Vec3::X),
                t0: 0.0,
                t1: 0.5 + (i % 7) as f32 * 0.3,
            };
            let metric = [Metric::TangentPlane, Metric::Segment, Metric::Line][i % 3];
            let mut q = KnnQuery::surface(v() * 0.5, v().normalize_or(Vec3::Y), metric, 8);
            q.front_side = i % 5 != 0;
            q.half_space = metric == Metric::Segment && i % 4 != 0;
            q.radius_extension = i % 7 == 1;
            let bound = [0.05, 0.3, 1.0, f32::INFINITY][i % 4];
            let reject = reject_above(bound);
            let (full, early) = match metric {
                Metric::TangentPlane => (
                    knn_score_as::<TANGENT_PLANE>(&s, &q, 0.0, f32::INFINITY),
                    knn_score_as::<TANGENT_PLANE>(&s, &q, 0.0, reject),
                ),
                Metric::Segment => (
                    knn_score_as::<SEGMENT>(&s, &q, 0.0, f32::INFINITY),
                    knn_score_as::<SEGMENT>(&s, &q, 0.0, reject),
                ),
                Metric::Line => (
                    knn_score_as::<LINE>(&s, &q, 0.0, f32::INFINITY),
                    knn_score_as::<LINE>(&s, &q, 0.0, reject),
                ),
            };
            match (full, early) {
                (Some(a), Some(b)) => assert_eq!(a.to_bits(), b.to_bits()),
                (Some(a), None) => {
                    assert!(a > bound, "{a} rejected below {bound}");
                    rejected += 1;
                }
                (None, None) => {}
                (None, Some(b)) => panic!("{b} scored for a ray that does not count"),
            }
            kept += usize::from(early.is_some());
        }
        assert!(
            kept > 1000 && rejected > 1000,
            "{kept} kept, {rejected} rejected"
        );
    }

    #[test]
    fn heap_and_nth_element_keep_the_same_k_best() {
        // Distances with ties: both sets must return the k smallest by (distance, key).
        let ds: Vec<f32> = (0..200).map(|i| ((i * 37) % 23) as f32 * 0.5).collect();
        let mut answers = Vec::new();
        for mode in [CandidateSet::Heap, CandidateSet::NthElement] {
            let (mut heap, mut buf) = (BinaryHeap::new(), Vec::new());
            let mut best = Best {
                mode,
                k: 7,
                cap: f32::INFINITY,
                heap: &mut heap,
                buf: &mut buf,
                kth: None,
            };
            for (i, &d) in ds.iter().enumerate() {
                best.offer(Cand::new(d, 0, key(i as u64 + 1)));
            }
            let mut out = Vec::new();
            best.finish(&mut out);
            answers.push(out);
        }
        assert_eq!(answers[0], answers[1]);
        let mut all: Vec<Cand> = ds
            .iter()
            .enumerate()
            .map(|(i, &d)| Cand::new(d, 0, key(i as u64 + 1)))
            .collect();
        all.sort();
        let expect: Vec<RayKey> = all[..7].iter().map(|c| c.key()).collect();
        let got: Vec<RayKey> = answers[0].iter().map(|n| n.key).collect();
        assert_eq!(got, expect);
    }
}
