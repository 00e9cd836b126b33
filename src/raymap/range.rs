//! Fixed-radius range queries over discs, half-balls and balls.
//!
//! A depth-first traversal prunes a node when its padded box cannot hold a point of the
//! domain (box distance > r, the plane misses the box, the box is behind the half-ball) or,
//! for front-side queries, when its direction bounds hold no `d·n < 0`. Rays met in
//! several leaves are reported once (per-query stamps, consulted only for rays in the
//! domain). Box queries live in `box_query.rs`.

use super::build::{Access, Frozen, Lazy};
use super::geometry::{Seg, box_behind, box_distance, dot3, plane_meets_box};
use super::scratch::QueryScratch;
use super::{Neighbor, RayMap};
use crate::math::{Aabb, Vec3};
use crate::paths::{PathStore, RayKey};

/// The region of a range query. Points and radii in metres, normals unit length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Domain {
    /// The disc of radius `r` around `x` in the plane with normal `n`: rays whose plane
    /// crossing `t* = ((x − o)·n)/(d·n)` lies on the indexed interval with
    /// `|p* − x| ≤ r`. Result distance: `|p* − x|`.
    Disc {
        /// Centre.
        x: Vec3,
        /// Unit normal of the plane.
        n: Vec3,
        /// Radius.
        r: f32,
    },
    /// The half-ball `{|p − x| ≤ r, (p − x)·n ≥ 0}`: rays whose indexed segment meets it.
    /// Result distance: from `x` to the part of the segment in front of the plane, as the
    /// half-ball kNN query (`KnnQuery::half_space`) measures it.
    Hemisphere {
        /// Centre.
        x: Vec3,
        /// Unit normal pointing into the half-ball.
        n: Vec3,
        /// Radius.
        r: f32,
    },
    /// The ball of radius `r` around `x` (also for points in free space): rays whose
    /// indexed segment comes within `r`. Result distance: the segment distance.
    Sphere {
        /// Centre.
        x: Vec3,
        /// Radius.
        r: f32,
    },
    /// Every ray whose indexed segment meets the closed box (used by invalidation).
    /// Result distance: 0. The front-side option does not apply.
    Box {
        /// The box.
        aabb: Aabb,
    },
}

/// A range query: a domain and the front-side option.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeQuery {
    /// The region.
    pub domain: Domain,
    /// For `Disc` and `Hemisphere`: count only rays arriving from the front, `d·n < 0`.
    /// Ignored by `Sphere` and `Box`.
    pub front_side: bool,
}

impl RangeQuery {
    /// A query over `domain` with the front-side option off.
    #[must_use]
    pub fn new(domain: Domain) -> Self {
        RangeQuery {
            domain,
            front_side: false,
        }
    }

    /// A surface query over `domain` counting only front-side rays (`d·n < 0`).
    #[must_use]
    pub fn front(domain: Domain) -> Self {
        RangeQuery {
            domain,
            front_side: true,
        }
    }

    /// The normal the front-side rule uses, if it applies.
    fn front_normal(&self) -> Option<Vec3> {
        match self.domain {
            Domain::Disc { n, .. } | Domain::Hemisphere { n, .. } if self.front_side => Some(n),
            _ => None,
        }
    }

    fn debug_check(&self) {
        match self.domain {
            Domain::Disc { x, n, r } | Domain::Hemisphere { x, n, r } => {
                debug_assert!(x.is_finite() && r >= 0.0 && (n.length() - 1.0).abs() < 1e-3);
            }
            Domain::Sphere { x, r } => debug_assert!(x.is_finite() && r >= 0.0),
            Domain::Box { aabb } => debug_assert!(!aabb.min.is_nan() && !aabb.max.is_nan()),
        }
    }
}

impl RayMap {
    /// Every ray in the query's domain, with its metric distance, into `out` (cleared;
    /// unordered). Splits the leaves the query reaches as needed.
    pub fn range(
        &mut self,
        store: &PathStore,
        q: &RangeQuery,
        scratch: &mut QueryScratch,
        out: &mut Vec<Neighbor>,
    ) {
        out.clear();
        range_search(
            &mut Lazy::begin(self),
            store,
            q,
            scratch,
            |key, distance| {
                out.push(Neighbor { key, distance });
            },
        );
    }

    /// Like [`RayMap::range`] without modifying the map (unsplit leaves are scanned).
    pub fn range_frozen(
        &self,
        store: &PathStore,
        q: &RangeQuery,
        scratch: &mut QueryScratch,
        out: &mut Vec<Neighbor>,
    ) {
        out.clear();
        range_search(&mut Frozen(self), store, q, scratch, |key, distance| {
            out.push(Neighbor { key, distance });
        });
    }

    /// True when node `i`'s padded box may hold a point of the domain that a counted ray
    /// passes through.
    fn range_may_hold(&self, i: u32, q: &RangeQuery) -> bool {
        if let Some(n) = q.front_normal()
            && self.all_back(i, n)
        {
            return false;
        }
        let b = self.padded(&self.arena.nodes[i as usize].bounds);
        match q.domain {
            Domain::Disc { x, n, r } => box_distance(x, &b) <= r && plane_meets_box(x, n, &b),
            Domain::Hemisphere { x, n, r } => box_distance(x, &b) <= r && !box_behind(x, n, &b),
            Domain::Sphere { x, r } => box_distance(x, &b) <= r,
            Domain::Box { aabb } => b.overlaps(&aabb),
        }
    }
}

/// The distance of the ray with indexed segment `s` if it is in the domain.
#[inline(always)]
fn range_score_seg(s: &Seg, q: &RangeQuery) -> Option<f32> {
    if let Some(n) = q.front_normal()
        && dot3(s.d, n) >= 0.0
    {
        return None;
    }
    match q.domain {
        Domain::Disc { x, n, r } => s.plane_distance(x, n).filter(|&d| d <= r),
        Domain::Hemisphere { x, n, r } => s
            .front_part(x, n)
            .map(|f| f.segment_distance(x))
            .filter(|&d| d <= r),
        Domain::Sphere { x, r } => Some(s.segment_distance(x)).filter(|&d| d <= r),
        Domain::Box { aabb } => s.overlaps(&aabb).then_some(0.0),
    }
}

/// The depth-first range traversal shared by the lazy and frozen modes; calls `emit` once
/// per ray in the domain with its distance.
pub(crate) fn range_search<A: Access>(
    acc: &mut A,
    store: &PathStore,
    q: &RangeQuery,
    scratch: &mut QueryScratch,
    mut emit: impl FnMut(RayKey, f32),
) {
    q.debug_check();
    scratch.begin();
    if acc.map().range_may_hold(0, q) {
        scratch.stack.push(0);
    }
    while let Some(i) = scratch.stack.pop() {
        acc.enter(store, i, &mut scratch.stats);
        let map = acc.map();
        let node = &map.arena.nodes[i as usize];
        if let Some(c) = node.children() {
            for child in [c, c + 1] {
                if map.range_may_hold(child, q) {
                    scratch.stack.push(child);
                }
            }
            continue;
        }
        let super::node::NodeKind::Leaf { refs, .. } = &node.kind else {
            continue;
        };
        // Test the copies; report each live ray in the domain once.
        scratch.stats.rays_tested += refs.len() as u32;
        for r in refs {
            let Some(distance) = range_score_seg(&r.seg, q) else {
                continue;
            };
            if scratch.seen(r.key) || store.ray(r.key).is_none() {
                continue;
            }
            scratch.mark(r.key);
            scratch.stats.rays_scored += 1;
            emit(r.key, distance);
        }
    }
}
