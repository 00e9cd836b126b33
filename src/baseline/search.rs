//! One query interface over the ray map, the photon map and the ray cache.

use super::{PhotonMap, PhotonMapKind, PhotonScratch, RayCache};
use crate::math::Vec3;
use crate::paths::PathStore;
use crate::raymap::{Domain, KnnQuery, KnnState, Neighbor, QueryScratch, RangeQuery, RayMap};

/// A proximity-query structure over the rays of a [`PathStore`].
///
/// `store` must be the store the structure was built over. Points are in metres, normals
/// unit length; results carry ray keys and metric distances in metres. Implementations
/// may refine or cache internally (hence `&mut self`), but answers never depend on that
/// state.
pub trait NeighbourSearch {
    /// A short human-readable name ("ray map", "photon map (jensen)", …).
    fn name(&self) -> &'static str;

    /// The `q.k` nearest neighbours of `q.point`, ascending by distance (ties by key),
    /// into `out` (cleared). Ray structures rank rays by `q.metric`; the photon map ranks
    /// photon hits by Euclidean distance and ignores `q.metric`. `q.front_side` and
    /// `q.max_distance` (metres, inclusive) apply to all.
    fn knn(&mut self, store: &PathStore, q: &KnnQuery, out: &mut Vec<Neighbor>);

    /// Everything within `r` metres of `x` for a surface with unit normal `n`, into `out`
    /// (cleared; unordered): for ray structures the rays crossing the disc of radius `r`
    /// in the tangent plane (distance `|p* − x|`), for the photon map the photon hits in
    /// the ball of radius `r` (Jensen's gather region). Front-side only (`d·n < 0`) when
    /// `front_side`.
    fn range_disc(
        &mut self,
        store: &PathStore,
        x: Vec3,
        n: Vec3,
        r: f32,
        front_side: bool,
        out: &mut Vec<Neighbor>,
    );

    /// Bytes held by the structure's own data (its own accounting; see each type).
    fn memory_bytes(&self) -> usize;
}

/// A [`RayMap`] with the per-stream query state the trait needs.
#[derive(Clone, Debug)]
pub struct RayMapSearch {
    /// The map (queries refine it lazily).
    pub map: RayMap,
    /// Warm-start kNN queries from the previous answer ([`RayMap::knn_coherent`]); off by
    /// default, because re-scoring the previous rays from the store costs more than the
    /// warm bound saves (measured on `raymap bench queries`). Answers are the same either
    /// way.
    pub coherent: bool,
    state: KnnState,
    scratch: QueryScratch,
}

impl RayMapSearch {
    /// Wraps `map`, with cold (not warm-started) kNN queries.
    #[must_use]
    pub fn new(map: RayMap) -> Self {
        RayMapSearch {
            map,
            coherent: false,
            state: KnnState::new(),
            scratch: QueryScratch::new(),
        }
    }

    /// The kNN state (counters of the last query).
    #[must_use]
    pub fn knn_state(&self) -> &KnnState {
        &self.state
    }
}

impl NeighbourSearch for RayMapSearch {
    fn name(&self) -> &'static str {
        "ray map"
    }

    fn knn(&mut self, store: &PathStore, q: &KnnQuery, out: &mut Vec<Neighbor>) {
        if self.coherent {
            self.map.knn_coherent(store, q, &mut self.state, out);
        } else {
            self.map.knn(store, q, &mut self.state, out);
        }
    }

    fn range_disc(
        &mut self,
        store: &PathStore,
        x: Vec3,
        n: Vec3,
        r: f32,
        front_side: bool,
        out: &mut Vec<Neighbor>,
    ) {
        let q = RangeQuery {
            domain: Domain::Disc { x, n, r },
            front_side,
        };
        self.map.range(store, &q, &mut self.scratch, out);
    }

    fn memory_bytes(&self) -> usize {
        self.map.memory_bytes()
    }
}

/// A [`PhotonMap`] with its query scratch memory.
#[derive(Clone, Debug)]
pub struct PhotonMapSearch {
    /// The map.
    pub map: PhotonMap,
    scratch: PhotonScratch,
}

impl PhotonMapSearch {
    /// Wraps `map`.
    #[must_use]
    pub fn new(map: PhotonMap) -> Self {
        PhotonMapSearch {
            map,
            scratch: PhotonScratch::new(),
        }
    }

    /// A map of `kind` over the photon hits of `store`.
    #[must_use]
    pub fn build(store: &PathStore, kind: PhotonMapKind) -> Self {
        Self::new(PhotonMap::build(store, kind))
    }
}

impl NeighbourSearch for PhotonMapSearch {
    fn name(&self) -> &'static str {
        match self.map.kind() {
            PhotonMapKind::Jensen => "photon map (jensen)",
            PhotonMapKind::Kiddo => "photon map (kiddo)",
        }
    }

    fn knn(&mut self, _store: &PathStore, q: &KnnQuery, out: &mut Vec<Neighbor>) {
        self.map.knn(q, &mut self.scratch, out);
    }

    fn range_disc(
        &mut self,
        _store: &PathStore,
        x: Vec3,
        n: Vec3,
        r: f32,
        front_side: bool,
        out: &mut Vec<Neighbor>,
    ) {
        self.map.range(x, n, r, front_side, out);
    }

    fn memory_bytes(&self) -> usize {
        self.map.memory_bytes()
    }
}

impl NeighbourSearch for RayCache {
    fn name(&self) -> &'static str {
        "ray cache"
    }

    fn knn(&mut self, store: &PathStore, q: &KnnQuery, out: &mut Vec<Neighbor>) {
        RayCache::knn(self, store, q, out);
    }

    fn range_disc(
        &mut self,
        store: &PathStore,
        x: Vec3,
        n: Vec3,
        r: f32,
        front_side: bool,
        out: &mut Vec<Neighbor>,
    ) {
        RayCache::range_disc(self, store, x, n, r, front_side, out);
    }

    fn memory_bytes(&self) -> usize {
        RayCache::memory_bytes(self)
    }
}
