//! The indirect and caustic ray maps kept between renders of a changing scene: the ray
//! map as an incremental illumination cache.
//!
//! A render by the ray map spends most of its set-up refining two lazy trees (one over
//! the rays of bounce ≥ 1 that are not caustic, one over the caustic rays) along the
//! camera's visible points. An [`crate::Engine`] keeps both trees over its own store
//! between frames and patches them with the rays each update replaced
//! ([`RayMap::patch_rays`]), so the next render reuses the refinement. Answers — and so
//! images — equal those of maps built afresh over the same rays: the trees index exactly
//! the rays a fresh subset would, over the same root box, and kNN answers are ordered
//! without reference to keys (see `raymap/knn.rs`).

use std::sync::Arc;
use std::time::Instant;

use super::density::{DensityMap, DensityMaps, DensityStats, Gather, is_caustic, is_global};
use crate::math::Aabb;
use crate::paths::{PathStore, RayKey, StoredRay};
use crate::raymap::{RayMap, RayMapSettings};
use crate::render::{DensitySettings, DensitySource, Neighbourhood, RenderSettings};
use crate::scene::Camera;
use crate::shading::PreparedScene;

/// The two density ray maps over a store's rays (keys of that store), and the root box
/// and extension they were built for.
#[derive(Debug)]
pub struct DensityCache {
    global: RayMap,
    caustic: RayMap,
}

impl DensityCache {
    /// Unrefined maps over the indirect and caustic rays of `store`, rooted at
    /// `RayMap::root_box_for(scene_bounds, extension)` as a fresh render's are.
    #[must_use]
    pub fn new(store: &PathStore, scene_bounds: Aabb, extension: f32) -> Self {
        let root = RayMap::root_box_for(scene_bounds, extension);
        // Kept and patched between frames: leaves keep room to grow in.
        let settings = RayMapSettings {
            reserve_leaf_growth: true,
            ..DensityMap::map_settings(extension)
        };
        DensityCache {
            global: RayMap::new_filtered(store, root, settings, is_global),
            caustic: RayMap::new_filtered(store, root, settings, is_caustic),
        }
    }

    /// True when a fresh render of a scene with bounds `scene_bounds` would build maps with
    /// the same root box and extension (else the cache must be rebuilt to stay exact).
    #[must_use]
    pub fn fits(&self, scene_bounds: Aabb, extension: f32) -> bool {
        let settings = self.global.settings();
        settings.extension.to_bits() == extension.to_bits()
            && self.global.bounds() == RayMap::root_box_for(scene_bounds, extension)
    }

    /// True when renders with `settings` can use the cache: the ray map with k nearest
    /// neighbours and no final gathering (other settings build their maps per render).
    #[must_use]
    pub fn serves(settings: &DensitySettings) -> bool {
        matches!(settings.source, DensitySource::RayMap(_))
            && matches!(settings.neighbourhood, Neighbourhood::Nearest { .. })
            && settings.final_gather == 0
    }

    /// Drops every stale reference [`DensityCache::patch`] left with `lazy`, for renders
    /// that query the maps by kNN (an answer meeting a stale key is computed twice).
    pub fn drop_stale(&mut self, store: &PathStore) {
        self.global.set_lazy_leaf_removals(store, false);
    }

    /// The indirect map (rays of bounce ≥ 1 that are not caustic) and the caustic map.
    #[must_use]
    pub fn maps(&self) -> (&RayMap, &RayMap) {
        (&self.global, &self.caustic)
    }

    /// [`DensityCache::maps`], mutable for lazily refining queries.
    pub fn maps_mut(&mut self) -> (&mut RayMap, &mut RayMap) {
        (&mut self.global, &mut self.caustic)
    }

    /// Takes out the rays `removed` (keys with their old values) and puts in the rays
    /// `added` (keys with their values, as `store` holds them), each into the map whose
    /// rays it belongs to. With `lazy` the indirect map leaves removed rays in its leaves
    /// as stale references for a while ([`crate::raymap::RayMapSettings::lazy_leaf_removals`]):
    /// for renders that query it by range only (the rest-radius estimate), where filtering
    /// every leaf a removed ray reaches costs a pass over most of a refined map.
    pub fn patch(
        &mut self,
        store: &PathStore,
        removed: &[(RayKey, StoredRay)],
        added: &[(RayKey, StoredRay)],
        lazy: bool,
    ) {
        self.global.set_lazy_leaf_removals(store, lazy);
        for (map, keep) in [
            (&mut self.global, is_global as fn(&StoredRay) -> bool),
            (&mut self.caustic, is_caustic),
        ] {
            let pick = |rays: &[(RayKey, StoredRay)]| -> Vec<(RayKey, StoredRay)> {
                rays.iter().filter(|(_, r)| keep(r)).copied().collect()
            };
            map.patch_rays(store, &pick(removed), &pick(added));
        }
    }
}

impl DensityMaps {
    /// The maps of a render from `cache` over `store` (the engine's rays, shared), refined
    /// further along `camera`'s visible points; [`DensityMaps::into_cache`] hands the maps
    /// back. `settings` must be ones the cache [`DensityCache::serves`].
    #[must_use]
    pub fn from_cache(
        scene: &PreparedScene,
        store: Arc<PathStore>,
        cache: DensityCache,
        settings: &DensitySettings,
        camera: &Camera,
        render: &RenderSettings,
    ) -> Self {
        debug_assert!(DensityCache::serves(settings));
        let t = Instant::now();
        let map = |gather: RayMap, caustic: bool| {
            let (k, radius) = DensityMap::size(settings, caustic);
            DensityMap {
                store: Arc::clone(&store),
                gather: Gather::Rays(Box::new(gather)),
                k,
                radius,
                caustic,
                radius_extension: settings.radius_extension,
            }
        };
        let (global_rays, caustic_rays) = store.rays().fold((0, 0), |(g, c), (_, r)| {
            (
                g + usize::from(is_global(r)),
                c + usize::from(is_caustic(r)),
            )
        });
        let mut maps = DensityMaps {
            stats: DensityStats {
                paths: store.path_count(),
                global_rays,
                caustic_rays,
                ..Default::default()
            },
            global: map(cache.global, false),
            caustic: map(cache.caustic, true),
            settings: *settings,
        };
        maps.refine_along(scene, camera, render);
        maps.stats.tree_s = t.elapsed().as_secs_f64();
        maps
    }

    /// The ray maps back as a cache, if both are ray maps.
    #[must_use]
    pub fn into_cache(self) -> Option<DensityCache> {
        match (self.global.gather, self.caustic.gather) {
            (Gather::Rays(global), Gather::Rays(caustic)) => Some(DensityCache {
                global: *global,
                caustic: *caustic,
            }),
            _ => None,
        }
    }
}
