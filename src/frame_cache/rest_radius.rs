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

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::math::{Aabb, Vec3};
use crate::paths::PathStore;
use crate::raymap::{KnnQuery, KnnState, Neighbor, RayMap};
use crate::render::is_global;

/// The rest pose's indirect rays and a lazily refined ray map over them, shared by every
/// engine of one animation (a fresh engine per frame reuses its rest rays).
#[derive(Clone, Debug)]
pub struct RestRadius(Arc<Mutex<RestMap>>);

/// The rest rays and their map.
#[derive(Debug)]
pub(crate) struct RestMap {
    pub store: PathStore,
    pub map: RayMap,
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
        let map = RayMap::new(
            &rays,
            RayMap::root_box_for(bounds, extension),
            crate::raymap::RayMapSettings {
                extension,
                ..crate::raymap::RayMapSettings::DEFAULT
            },
        );
        RestRadius(Arc::new(Mutex::new(RestMap {
            store: rays,
            map,
            bounds,
        })))
    }

    /// Heap bytes of the rest rays and their map (shared by every engine holding them).
    #[must_use]
    pub fn heap_bytes(&self) -> usize {
        let rest = self.lock();
        rest.store.heap_bytes() + rest.map.memory_bytes()
    }

    /// The extension the rest map indexes its rays with, metres.
    #[must_use]
    pub fn extension(&self) -> f32 {
        self.lock().map.settings().extension
    }

    /// Indirect rays kept.
    #[must_use]
    pub fn ray_count(&self) -> usize {
        self.lock().store.ray_count()
    }

    /// Bytes held: the rays (slot and key) and the map.
    #[must_use]
    pub fn bytes(&self) -> usize {
        let m = self.lock();
        m.store.ray_count() * (std::mem::size_of::<crate::paths::StoredRay>() + 8)
            + m.map.memory_bytes()
    }

    pub(crate) fn lock(&self) -> MutexGuard<'_, RestMap> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl RestMap {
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
        self.map.knn_coherent_frozen(&self.store, &q, state, found);
        kth_or_cap(found, q.k, cap)
    }

    /// Refines the map around `points`, in parallel.
    pub fn refine_around(&mut self, points: &[Vec3]) {
        if self.store.ray_count() > 0 {
            self.map.refine_around(&self.store, points);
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
        self.map.knn(&self.store, &q, state, found);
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
