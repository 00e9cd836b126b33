//! The classic photon map over photon *hits*, in two implementations behind one type.
//!
//! Every stored ray that ended on a surface (finite `length`) gives one photon: its end
//! point, its direction of travel `dir` (the incident direction is `wi = −dir`), its power
//! and its [`RayKey`]. Queries rank photons by the Euclidean distance from the query point
//! to the hit point and apply Jensen's front-side rule (a photon counts only if
//! `dir·n < 0`) during the search. Answers are ordered by `(d², key)`, so both
//! implementations ([`JensenPhotonMap`], [`KiddoPhotonMap`]) and a brute-force scan agree
//! exactly.
//!
//! The map is static: rebuild it when the store changes (keys of removed rays are not
//! filtered).

use super::jensen::Entry;
use super::{JensenPhotonMap, KiddoPhotonMap};
use crate::color::Rgb;
use crate::math::Vec3;
use crate::paths::{PathStore, RayKey};
use crate::raymap::{KnnQuery, Neighbor};

/// One photon: where a stored ray ended on a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Photon {
    /// Hit point (the ray's end), metres.
    pub position: Vec3,
    /// Unit direction of travel of the ray (incident direction `wi = −dir`).
    pub dir: Vec3,
    /// Power carried by the ray, W per channel.
    pub power: Rgb,
    /// The ray.
    pub key: RayKey,
}

/// One photon per live ray of `store` that ended on a surface (finite length), in the
/// store's iteration order.
#[must_use]
pub fn collect_photons(store: &PathStore) -> Vec<Photon> {
    store
        .rays()
        .filter_map(|(key, ray)| {
            ray.end().map(|position| Photon {
                position,
                dir: ray.dir,
                power: ray.power,
                key,
            })
        })
        .collect()
}

/// The largest squared distance `s` (m²) with `sqrt(s) ≤ max`, so that a distance computed
/// as `sqrt(d²)` satisfies `d ≤ max` exactly when `d² ≤ s` (sqrt is correctly rounded and
/// monotone). `∞` for `max = ∞`; negative for a negative `max` (nothing qualifies).
#[must_use]
pub(crate) fn squared_cap(max: f32) -> f32 {
    if max == f32::INFINITY {
        return f32::INFINITY;
    }
    if max < 0.0 {
        return -1.0;
    }
    let mut s = (max * max).min(f32::MAX);
    while s > 0.0 && s.sqrt() > max {
        s = s.next_down();
    }
    while s.next_up().is_finite() && s.next_up().sqrt() <= max {
        s = s.next_up();
    }
    s
}

/// Reusable per-query memory of the photon maps (one per thread or query stream).
#[derive(Clone, Debug)]
pub struct PhotonScratch {
    /// Jensen's candidate array / heap.
    pub(crate) heap: Vec<Entry>,
    /// kiddo candidates.
    pub(crate) cands: Vec<Entry>,
    /// kiddo: how many photons to fetch per front-side photon wanted (learnt, ≥ 1).
    pub(crate) fetch_factor: f32,
}

impl Default for PhotonScratch {
    fn default() -> Self {
        PhotonScratch {
            heap: Vec::new(),
            cands: Vec::new(),
            fetch_factor: 1.0,
        }
    }
}

impl PhotonScratch {
    /// Empty scratch memory.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }
}

/// Which photon-map implementation to build.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PhotonMapKind {
    /// kiddo's immutable kd-tree ([`KiddoPhotonMap`]); the default, being the faster of the
    /// two in `benches/baseline_query.rs` (≈10 % faster k = 50 front-side queries, ≈1.9×
    /// faster builds on ≈190k photons).
    #[default]
    Kiddo,
    /// Jensen's left-balanced heap-order kd-tree ([`JensenPhotonMap`]).
    Jensen,
}

/// A photon map of either kind; see the module docs.
#[derive(Clone, Debug)]
pub enum PhotonMap {
    /// Jensen's heap-order tree.
    Jensen(JensenPhotonMap),
    /// kiddo's tree.
    Kiddo(KiddoPhotonMap),
}

impl PhotonMap {
    /// A map of `kind` over the photons of `store` ([`collect_photons`]).
    #[must_use]
    pub fn build(store: &PathStore, kind: PhotonMapKind) -> Self {
        Self::from_photons(collect_photons(store), kind)
    }

    /// A map of `kind` over `photons`.
    #[must_use]
    pub fn from_photons(photons: Vec<Photon>, kind: PhotonMapKind) -> Self {
        match kind {
            PhotonMapKind::Jensen => PhotonMap::Jensen(JensenPhotonMap::new(photons)),
            PhotonMapKind::Kiddo => PhotonMap::Kiddo(KiddoPhotonMap::new(photons)),
        }
    }

    /// The implementation.
    #[must_use]
    pub fn kind(&self) -> PhotonMapKind {
        match self {
            PhotonMap::Jensen(_) => PhotonMapKind::Jensen,
            PhotonMap::Kiddo(_) => PhotonMapKind::Kiddo,
        }
    }

    /// Number of photons.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            PhotonMap::Jensen(m) => m.len(),
            PhotonMap::Kiddo(m) => m.len(),
        }
    }

    /// True when the map holds no photon.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Approximate bytes held by the map.
    #[must_use]
    pub fn memory_bytes(&self) -> usize {
        match self {
            PhotonMap::Jensen(m) => m.memory_bytes(),
            PhotonMap::Kiddo(m) => m.memory_bytes(),
        }
    }

    /// The k photons nearest to `q.point` by Euclidean distance to the hit point (metres),
    /// ascending by `(d², key)`, into `out` (cleared): front-side only (`dir·q.normal < 0`)
    /// when `q.front_side`, none farther than `q.max_distance` (inclusive). `q.metric` is
    /// ignored (a photon map has one metric).
    pub fn knn(&self, q: &KnnQuery, scratch: &mut PhotonScratch, out: &mut Vec<Neighbor>) {
        match self {
            PhotonMap::Jensen(m) => m.knn(q, scratch, out),
            PhotonMap::Kiddo(m) => m.knn(q, scratch, out),
        }
    }

    /// Every photon within `r` metres of `x` (the ball, Jensen's gather region),
    /// front-side only (`dir·n < 0`, `n` unit) when `front_side`, with its distance, into
    /// `out` (cleared; unordered).
    pub fn range(&self, x: Vec3, n: Vec3, r: f32, front_side: bool, out: &mut Vec<Neighbor>) {
        match self {
            PhotonMap::Jensen(m) => m.range(x, n, r, front_side, out),
            PhotonMap::Kiddo(m) => m.range(x, n, r, front_side, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paths::{RayFlags, StoredRay};
    use crate::raymap::Metric;

    #[test]
    fn squared_cap_is_exact_against_sqrt() {
        for max in [0.0f32, 1e-6, 0.1, 0.3, 1.0, 2.5, 7.77, 1e10] {
            let s = squared_cap(max);
            assert!(s.sqrt() <= max);
            assert!(s.next_up().sqrt() > max);
        }
        assert_eq!(squared_cap(f32::INFINITY), f32::INFINITY);
        assert!(squared_cap(-1.0) < 0.0);
    }

    #[test]
    fn photons_come_from_rays_that_ended_on_a_surface() {
        let mut store = PathStore::default();
        let ray = |o: Vec3, length: f32| StoredRay {
            origin: o,
            dir: -Vec3::Y,
            length,
            power: Rgb::new(1.0, 2.0, 3.0),
            path: 0,
            end_instance: 0,
            bounce: 0,
            flags: RayFlags::default(),
        };
        store.push_path(0, [ray(Vec3::Y, 1.0), ray(Vec3::ZERO, f32::INFINITY)]);
        let ph = collect_photons(&store);
        assert_eq!(ph.len(), 1);
        assert_eq!(ph[0].position, Vec3::ZERO);
        assert_eq!(ph[0].power, Rgb::new(1.0, 2.0, 3.0));
        // Both kinds find it from above (front side) and not from below.
        for kind in [PhotonMapKind::Jensen, PhotonMapKind::Kiddo] {
            let map = PhotonMap::build(&store, kind);
            assert_eq!(map.kind(), kind);
            let (mut s, mut out) = (PhotonScratch::new(), Vec::new());
            let q = KnnQuery::surface(Vec3::X * 0.5, Vec3::Y, Metric::TangentPlane, 3);
            map.knn(&q, &mut s, &mut out);
            assert_eq!(out.len(), 1);
            assert!((out[0].distance - 0.5).abs() < 1e-6);
            let q = KnnQuery::surface(Vec3::X * 0.5, -Vec3::Y, Metric::TangentPlane, 3);
            map.knn(&q, &mut s, &mut out);
            assert!(out.is_empty());
            map.range(Vec3::ZERO, Vec3::Y, 0.1, true, &mut out);
            assert_eq!(out.len(), 1);
            // "All of them" does not allocate k slots.
            let q = KnnQuery::surface(Vec3::ZERO, Vec3::Y, Metric::TangentPlane, usize::MAX);
            map.knn(&q, &mut s, &mut out);
            assert_eq!(out.len(), 1);
        }
    }
}
