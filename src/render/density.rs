//! The photon maps a density-estimation render reads: the indirect map (rays of bounce ≥ 1
//! that are not caustic) and the caustic map (rays that left a specular surface with only
//! specular bounces before), each gathered by the ray map or by a photon map over the
//! rays' hit points (the baseline). The renderer lives in `density_render.rs`.

use std::sync::Arc;
use std::time::Instant;

use crate::baseline::{PhotonMap, PhotonMapKind, PhotonScratch};
use crate::color::Rgb;
use crate::estimate::{Estimator, Kernel, irradiance};
use crate::math::{Aabb, Vec3};
use crate::paths::{PathStore, RayFlags, StoredRay};
use crate::photon::{PhotonSettings, trace_photons_with_stats};
use crate::raymap::{
    Domain, KnnQuery, KnnState, Metric, Neighbor, QueryScratch, RangeQuery, RayMap, RayMapSettings,
};
use crate::render::{RenderSettings, visible_points};
use crate::scene::Camera;
use crate::shading::PreparedScene;

/// Which structure gathers the rays for density estimation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DensitySource {
    /// The ray map. The metric fixes the neighbourhood and so the estimator: tangent plane
    /// → disc, segment → half-ball on the front side, line → ball (cosine-weighted, exact
    /// for rays that cross the whole ball).
    RayMap(Metric),
    /// A photon map over the rays' hit points (classic photon mapping: a ball around the
    /// query point, disc normalisation).
    PhotonMap,
}

impl DensitySource {
    /// The ray-map metric the source ranks by (the photon map's ball is scored like a
    /// disc estimate over hit points).
    #[must_use]
    pub fn metric(self) -> Metric {
        match self {
            DensitySource::RayMap(m) => m,
            DensitySource::PhotonMap => Metric::TangentPlane,
        }
    }

    /// The estimator matching the source's neighbourhood.
    #[must_use]
    pub fn estimator(self) -> Estimator {
        match self {
            DensitySource::RayMap(Metric::TangentPlane) | DensitySource::PhotonMap => {
                Estimator::Disc
            }
            DensitySource::RayMap(Metric::Segment) => Estimator::HalfBall,
            DensitySource::RayMap(Metric::Line) => Estimator::Line,
        }
    }
}

/// The size of each density estimate's neighbourhood.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Neighbourhood {
    /// The k nearest rays (the radius adapts to the local density).
    Nearest {
        /// Neighbours per indirect estimate.
        k: usize,
        /// Neighbours per caustic estimate.
        caustic_k: usize,
    },
    /// Every ray within a fixed radius, metres.
    Radius {
        /// Radius of indirect estimates, metres.
        r: f32,
        /// Radius of caustic estimates, metres.
        caustic_r: f32,
    },
}

impl Neighbourhood {
    /// `k` nearest for indirect light and half as many (at least one) for caustics, which
    /// are sharper and deserve a smaller neighbourhood.
    #[must_use]
    pub fn nearest(k: usize) -> Self {
        Neighbourhood::Nearest {
            k,
            caustic_k: (k / 2).max(1),
        }
    }

    /// A fixed radius `r` (metres) for indirect light and half of it for caustics.
    #[must_use]
    pub fn radius(r: f32) -> Self {
        Neighbourhood::Radius {
            r,
            caustic_r: 0.5 * r,
        }
    }
}

/// Settings of a density-estimation render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DensitySettings {
    /// Photon tracing.
    pub photons: PhotonSettings,
    /// The gathering structure.
    pub source: DensitySource,
    /// Neighbourhood size of each estimate.
    pub neighbourhood: Neighbourhood,
    /// Metres rays are indexed past their end (ray map only). Extending rays lets queries
    /// near a concave corner count the rays that ended on the adjacent wall just short of
    /// the query plane; the front-side rule keeps the extended part from lighting the back
    /// of a thin wall.
    pub extension: f32,
    /// With k nearest neighbours, extend rays by each estimate's own radius instead:
    /// a ray's extension counts only as far as the k-th score, which bounds both its
    /// distance and how far past its end it is measured ([`KnnQuery::radius_extension`]);
    /// `extension` caps it. The bias at concave corners and the light leaking through
    /// thin walls then shrink with the neighbourhood. (With a fixed radius, an
    /// `extension` equal to the radius does the same.)
    pub radius_extension: bool,
    /// Gather rays per visible point (0 = direct visualization): when positive, the
    /// indirect light at the visible point is the average over cosine-distributed gather
    /// rays of the light leaving the first diffuse point each reaches (direct light by a
    /// shadow ray plus the density estimates there). Caustics are still read directly.
    pub final_gather: u32,
}

/// Time spent in each phase, seconds, and sizes.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct DensityStats {
    /// Photon tracing (wall clock).
    pub photon_s: f64,
    /// Building the maps and refining them along the pixel centres (wall clock).
    pub tree_s: f64,
    /// The parallel render: direct light, queries and everything else (wall clock).
    pub render_s: f64,
    /// Summed over threads: time inside density queries and estimates, seconds.
    pub query_thread_s: f64,
    /// Summed over threads: time inside light sampling and shadow rays, seconds.
    pub direct_thread_s: f64,
    /// Summed over threads: the whole render, seconds (the two above are parts of it).
    pub render_thread_s: f64,
    /// Density estimates made (indirect and caustic, gather points included).
    pub queries: u64,
    /// Photon paths traced.
    pub paths: usize,
    /// Rays in the indirect map.
    pub global_rays: usize,
    /// Rays in the caustic map.
    pub caustic_rays: usize,
}

/// One gathering structure over one set of rays.
pub(super) enum Gather {
    Rays(Box<RayMap>),
    Photons(PhotonMap),
}

/// A set of rays with the structure that gathers them.
pub(super) struct DensityMap {
    /// The rays: a subset store, or the engine's whole store (shared) of which `gather`
    /// indexes some.
    pub(super) store: Arc<PathStore>,
    pub(super) gather: Gather,
    /// k for kNN estimates, else 0.
    pub(super) k: usize,
    /// Radius for fixed-radius estimates, metres, else 0.
    pub(super) radius: f32,
    /// The caustic map (else the indirect one).
    pub(super) caustic: bool,
    /// kNN queries extend rays by their own radius ([`DensitySettings::radius_extension`]).
    pub(super) radius_extension: bool,
}

/// Per-thread query memory.
#[derive(Default)]
pub(super) struct Scratch {
    /// Coherent kNN state for the visible points of one tile, one per map: a warm start
    /// re-scores the previous answer, which must come from the same map (the maps may
    /// share one store, see `density_cache.rs`).
    coherent: [KnnState; 2],
    /// kNN state for scattered queries (gather points).
    scattered: KnnState,
    range: QueryScratch,
    photons: PhotonScratch,
    found: Vec<Neighbor>,
}

/// Whether a query continues a coherent sequence (neighbouring visible points, in tile
/// order) or stands alone (a gather ray's hit).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum QueryOrder {
    Coherent,
    Scattered,
}

impl DensityMap {
    /// (k, radius) of the global (`caustic` false) or caustic estimate.
    pub(super) fn size(settings: &DensitySettings, caustic: bool) -> (usize, f32) {
        match (settings.neighbourhood, caustic) {
            (Neighbourhood::Nearest { k, .. }, false) => (k, 0.0),
            (Neighbourhood::Nearest { caustic_k, .. }, true) => (caustic_k, 0.0),
            (Neighbourhood::Radius { r, .. }, false) => (0, r),
            (Neighbourhood::Radius { caustic_r, .. }, true) => (0, caustic_r),
        }
    }

    /// The settings of the density ray maps: the defaults with the rays' extension.
    pub(crate) fn map_settings(extension: f32) -> RayMapSettings {
        RayMapSettings {
            extension,
            ..RayMapSettings::DEFAULT
        }
    }

    fn new(store: Arc<PathStore>, settings: &DensitySettings, bounds: Aabb, caustic: bool) -> Self {
        let (k, radius) = Self::size(settings, caustic);
        let map_settings = Self::map_settings(settings.extension);
        let gather = match settings.source {
            // Gather rays land anywhere, where a lazy tree would still be one big leaf:
            // with final gathering the whole tree is built up front.
            DensitySource::RayMap(_) if settings.final_gather > 0 => {
                Gather::Rays(Box::new(RayMap::build_eager(&store, bounds, map_settings)))
            }
            DensitySource::RayMap(_) => {
                Gather::Rays(Box::new(RayMap::new(&store, bounds, map_settings)))
            }
            DensitySource::PhotonMap => {
                Gather::Photons(PhotonMap::build(&store, PhotonMapKind::default()))
            }
        };
        DensityMap {
            store,
            gather,
            k,
            radius,
            caustic,
            radius_extension: settings.radius_extension,
        }
    }

    fn is_empty(&self) -> bool {
        (self.k == 0 && self.radius <= 0.0) || self.store.ray_count() == 0
    }

    /// The range query of a fixed-radius estimate at `x` with normal `n`.
    fn range_query(&self, x: Vec3, n: Vec3, metric: Metric) -> RangeQuery {
        let r = self.radius;
        RangeQuery::front(match metric {
            Metric::TangentPlane => Domain::Disc { x, n, r },
            Metric::Segment => Domain::Hemisphere { x, n, r },
            Metric::Line => Domain::Sphere { x, r },
        })
    }

    /// The kNN query of an estimate at `x` with normal `n`.
    fn knn_query(&self, x: Vec3, n: Vec3, metric: Metric) -> KnnQuery {
        KnnQuery {
            radius_extension: self.radius_extension,
            ..KnnQuery::surface(x, n, metric, self.k)
        }
    }

    /// Refines a ray map, in parallel, around the points `xs` (no-op for photon maps).
    fn refine_around(&mut self, xs: &[Vec3]) {
        if self.is_empty() {
            return;
        }
        if let Gather::Rays(map) = &mut self.gather {
            map.refine_around(&self.store, xs);
        }
    }

    /// Refines a ray map lazily around `x` (no-op for photon maps).
    fn warm(&mut self, x: Vec3, n: Vec3, metric: Metric, scratch: &mut Scratch) {
        if self.is_empty() {
            return;
        }
        let range = self.range_query(x, n, metric);
        let q = self.knn_query(x, n, metric);
        let Gather::Rays(map) = &mut self.gather else {
            return;
        };
        if self.k > 0 {
            let state = &mut scratch.coherent[usize::from(self.caustic)];
            map.knn_coherent(&self.store, &q, state, &mut scratch.found);
        } else {
            map.range(&self.store, &range, &mut scratch.range, &mut scratch.found);
        }
    }

    /// Irradiance at `x` (unit normal `n` on the side the light is gathered from), W·m⁻².
    pub(super) fn irradiance(
        &self,
        x: Vec3,
        n: Vec3,
        source: DensitySource,
        order: QueryOrder,
        scratch: &mut Scratch,
    ) -> Rgb {
        if self.is_empty() {
            return Rgb::BLACK;
        }
        let metric = source.metric();
        let r = if self.k > 0 {
            let q = self.knn_query(x, n, metric);
            match (&self.gather, order) {
                (Gather::Rays(map), QueryOrder::Coherent) => map.knn_coherent_frozen(
                    &self.store,
                    &q,
                    &mut scratch.coherent[usize::from(self.caustic)],
                    &mut scratch.found,
                ),
                (Gather::Rays(map), QueryOrder::Scattered) => {
                    map.knn_frozen(&self.store, &q, &mut scratch.scattered, &mut scratch.found);
                }
                (Gather::Photons(map), _) => map.knn(&q, &mut scratch.photons, &mut scratch.found),
            }
            // The k-th ray sets the radius and is left out of the sum: k rays over the
            // disc of the k-th distance overestimate a uniform density by k / (k − 1)
            // (2 % at k = 50), while the k − 1 rays strictly inside it do not.
            match scratch.found.pop() {
                Some(nb) if nb.distance > 0.0 => nb.distance,
                _ => return Rgb::BLACK,
            }
        } else {
            match &self.gather {
                Gather::Rays(map) => {
                    let q = self.range_query(x, n, metric);
                    map.range_frozen(&self.store, &q, &mut scratch.range, &mut scratch.found);
                }
                Gather::Photons(map) => map.range(x, n, self.radius, true, &mut scratch.found),
            }
            self.radius
        };
        let rays = scratch
            .found
            .iter()
            .filter_map(|nb| self.store.ray(nb.key).map(|ray| (ray, nb.distance)));
        irradiance(rays, x, n, r, source.estimator(), Kernel::Box)
    }
}

/// The photon maps of a scene, ready for frozen (parallel) queries.
pub struct DensityMaps {
    pub(super) global: DensityMap,
    pub(super) caustic: DensityMap,
    pub(super) settings: DensitySettings,
    pub(super) stats: DensityStats,
}

/// Rays of the caustic map: they left a specular surface.
#[must_use]
pub fn is_caustic(r: &StoredRay) -> bool {
    r.flags.contains(RayFlags::CAUSTIC)
}

/// Rays of the indirect map: scattered at least once, not caustic.
#[must_use]
pub fn is_global(r: &StoredRay) -> bool {
    r.bounce >= 1 && !is_caustic(r)
}

impl DensityMaps {
    /// Traces the photons of `scene` and builds the indirect (bounce ≥ 1, not caustic) and
    /// caustic maps, refined along the visible points of `camera`'s pixel centres.
    #[must_use]
    pub fn build(
        scene: &PreparedScene,
        settings: &DensitySettings,
        camera: &Camera,
        render: &RenderSettings,
    ) -> Self {
        let t = Instant::now();
        let (store, pstats) = trace_photons_with_stats(scene, &settings.photons);
        let photon_s = t.elapsed().as_secs_f64();
        let mut maps = Self::from_store(scene, &store, settings, camera, render);
        maps.stats.photon_s = photon_s;
        maps.stats.paths = pstats.paths as usize;
        maps
    }

    /// Builds the maps over the rays of an existing photon `store` (traced in `scene` with
    /// `settings.photons`), refined along the visible points of `camera`'s pixel centres.
    #[must_use]
    pub fn from_store(
        scene: &PreparedScene,
        store: &PathStore,
        settings: &DensitySettings,
        camera: &Camera,
        render: &RenderSettings,
    ) -> Self {
        let t = Instant::now();
        let bounds = RayMap::root_box_for(scene.scene.bounds(), settings.extension);
        let global = store.subset(is_global);
        let caustic = store.subset(is_caustic);
        let mut maps = DensityMaps {
            stats: DensityStats {
                paths: store.path_count(),
                global_rays: global.ray_count(),
                caustic_rays: caustic.ray_count(),
                ..Default::default()
            },
            global: DensityMap::new(Arc::new(global), settings, bounds, false),
            caustic: DensityMap::new(Arc::new(caustic), settings, bounds, true),
            settings: *settings,
        };
        maps.refine_along(scene, camera, render);
        maps.stats.tree_s = t.elapsed().as_secs_f64();
        maps
    }

    /// Refines the lazy trees where the camera looks: the leaves holding visible points
    /// level by level in parallel, then the rest a kNN query there reaches, one query at a
    /// time in tile order (the render then queries the trees read-only in parallel). Gather points are not known in
    /// advance, which is why final gathering builds its trees eagerly instead.
    pub(super) fn refine_along(
        &mut self,
        scene: &PreparedScene,
        camera: &Camera,
        render: &RenderSettings,
    ) {
        if let DensitySource::RayMap(metric) = self.settings.source {
            let mut scratch = Scratch::default();
            let points = visible_points(scene, camera, render.width, render.height, render.seed);
            // Every other pixel in each direction: the leaves a pixel's query splits serve
            // its neighbours too, so a quarter of the queries refines nearly the same tree.
            let sparse = || points.iter().filter(|((x, y), _)| x % 2 == 0 && y % 2 == 0);
            // First the leaves holding those points, in parallel; then the queries split,
            // one at a time, what else they reach.
            let xs: Vec<Vec3> = sparse().map(|(_, v)| v.si.p).collect();
            self.global.refine_around(&xs);
            self.caustic.refine_around(&xs);
            for (_, v) in sparse() {
                let n = front_normal(v.si.ng, v.wo);
                self.global.warm(v.si.p, n, metric, &mut scratch);
                self.caustic.warm(v.si.p, n, metric, &mut scratch);
            }
        }
    }

    /// Time and size figures so far.
    #[must_use]
    pub fn stats(&self) -> &DensityStats {
        &self.stats
    }

    /// The settings the maps were built with.
    #[must_use]
    pub fn settings(&self) -> &DensitySettings {
        &self.settings
    }
}

/// `ng` flipped to the side of `wo`.
#[must_use]
pub fn front_normal(ng: Vec3, wo: Vec3) -> Vec3 {
    if ng.dot(wo) >= 0.0 { ng } else { -ng }
}
