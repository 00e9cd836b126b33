//! The gather radius of the updatable estimate: a function of the frame alone.
//!
//! An estimate that is updated by adding and subtracting rays needs a radius that does not
//! depend on the rays it gathers, or every changed ray would move it. The radius at a
//! point is the distance of its k-th nearest indirect ray in the photon paths of the scene
//! *as loaded* (the rest pose), under the render's metric: the kNN radius of the classic
//! estimate at rest, so frame 0 gathers the same rays, and a radius that adapts to where
//! light is dense, everywhere in space (rays crossing a query plane are counted whether
//! or not a surface was there at rest). A point of a later frame takes its radius from
//! the same rest rays, so a from-scratch render of that frame gets the same radius.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError, TryLockError};

use crate::math::{Aabb, Vec3};
use crate::paths::PathStore;
use crate::raymap::{KnnQuery, KnnState, Neighbor, RayMap, RayMapSettings};
use crate::render::is_global;

/// The rest pose's indirect rays and a lazily refined ray map over them, shared by every
/// engine of one animation (a fresh engine per frame reuses its rest rays).
#[derive(Clone, Debug)]
pub struct RestRadius(Arc<RestShared>);

/// The rest rays, read only, and their shared map, which renders refine.
#[derive(Debug)]
struct RestShared {
    store: PathStore,
    /// Bounds of the rest scene, metres.
    bounds: Aabb,
    /// The map's settings, kept for maps of a render's own ([`RestRadius::fresh_map`]).
    settings: RayMapSettings,
    map: Mutex<RayMap>,
}

/// The rest rays and a map over them, for one render: the shared map, or one of its own.
/// Any map over the same rays gives the same radii: kNN answers do not depend on how the
/// tree was refined.
#[derive(Debug)]
pub(crate) struct RestMap<'a> {
    pub store: &'a PathStore,
    pub map: &'a mut RayMap,
    /// Bounds of the rest scene, metres.
    pub bounds: Aabb,
}

impl RestRadius {
    /// Keeps the indirect rays (bounce ≥ 1, not caustic) of `store`, traced in the rest
    /// scene with bounds `bounds`, under a ray map with rays indexed `extension` metres
    /// past their ends (the render's maps' extension).
    #[must_use]
    pub fn new(store: &PathStore, bounds: Aabb, extension: f32) -> Self {
        let rays = store.subset(is_global);
        let settings = RayMapSettings {
            extension,
            ..RayMapSettings::DEFAULT
        };
        let map = RayMap::new(&rays, RayMap::root_box_for(bounds, extension), settings);
        RestRadius(Arc::new(RestShared {
            store: rays,
            bounds,
            settings,
            map: Mutex::new(map),
        }))
    }

    /// Heap bytes of the rest rays and their map (shared by every engine holding them).
    /// Waits for a render that holds the map; not to be called from inside one.
    #[must_use]
    pub fn heap_bytes(&self) -> usize {
        self.0.store.heap_bytes() + self.lock().memory_bytes()
    }

    /// The extension the rest map indexes its rays with, metres.
    #[must_use]
    pub fn extension(&self) -> f32 {
        self.0.settings.extension
    }

    /// Indirect rays kept.
    #[must_use]
    pub fn ray_count(&self) -> usize {
        self.0.store.ray_count()
    }

    /// Bytes held: the rays (slot and key) and the map.
    #[must_use]
    pub fn bytes(&self) -> usize {
        self.0.store.ray_count() * (std::mem::size_of::<crate::paths::StoredRay>() + 8)
            + self.lock().memory_bytes()
    }

    fn lock(&self) -> MutexGuard<'_, RayMap> {
        self.0.map.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The shared map, or `None` while another render holds it. A render that finds it
    /// taken uses a map of its own ([`RestRadius::fresh_map`]) instead of waiting: the
    /// holder may be its own thread, which work stealing re-entered from a parallel job.
    pub(crate) fn try_map(&self) -> Option<MutexGuard<'_, RayMap>> {
        match self.0.map.try_lock() {
            Ok(guard) => Some(guard),
            Err(TryLockError::Poisoned(e)) => Some(e.into_inner()),
            Err(TryLockError::WouldBlock) => None,
        }
    }

    /// A new lazy map over the rest rays, as [`RestRadius::new`] builds it.
    pub(crate) fn fresh_map(&self) -> RayMap {
        let root = RayMap::root_box_for(self.0.bounds, self.0.settings.extension);
        RayMap::new(&self.0.store, root, self.0.settings)
    }

    /// The rest rays with `map`, one of theirs.
    pub(crate) fn with<'a>(&'a self, map: &'a mut RayMap) -> RestMap<'a> {
        RestMap {
            store: &self.0.store,
            map,
            bounds: self.0.bounds,
        }
    }
}

impl RestMap<'_> {
    /// The cap on radii, metres: a twentieth of the rest scene's diagonal.
    pub fn radius_cap(&self) -> f32 {
        (0.05 * self.bounds.diagonal()).max(1e-6)
    }

    /// The radius at the point and normal of `q` (`q.k` = k): the k-th smallest score
    /// among the rest rays, or the cap when fewer than k score below it (frozen: the map
    /// is not refined). `state` must serve only queries of this map.
    pub fn radius(&self, q: &KnnQuery, state: &mut KnnState, found: &mut Vec<Neighbor>) -> f32 {
        let cap = self.radius_cap();
        let q = KnnQuery {
            max_distance: cap,
            ..*q
        };
        // Coherent: `state` warm-starts from the previous query's answer (the same answer
        // as a cold query; samples come in tile order, so neighbours follow each other).
        self.map.knn_coherent_frozen(self.store, &q, state, found);
        kth_or_cap(found, q.k, cap)
    }

    /// Refines the map around `points`, in parallel.
    pub fn refine_around(&mut self, points: &[Vec3]) {
        if self.store.ray_count() > 0 {
            self.map.refine_around(self.store, points);
        }
    }

    /// [`RestMap::radius`], refining the map lazily along the query.
    pub fn warm_radius(
        &mut self,
        q: &KnnQuery,
        state: &mut KnnState,
        found: &mut Vec<Neighbor>,
    ) -> f32 {
        let cap = self.radius_cap();
        let q = KnnQuery {
            max_distance: cap,
            ..*q
        };
        self.map.knn(self.store, &q, state, found);
        kth_or_cap(found, q.k, cap)
    }
}

/// The k-th answer's distance, or the cap when fewer than `k` rays lie within it.
fn kth_or_cap(found: &[Neighbor], k: usize, cap: f32) -> f32 {
    if found.len() < k {
        return cap;
    }
    found.last().map_or(cap, |nb| nb.distance)
}
