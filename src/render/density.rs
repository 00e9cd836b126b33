//! Rendering by direct visualization of a density estimate — no final gathering.
//!
//! At the first diffuse surface a camera path reaches (through any specular chain), the
//! pixel gets: emission seen on the way, direct light by shadow rays, caustics from the
//! rays that reached the point through specular surfaces only, and the remaining indirect
//! light from a density estimate over the rays of bounce ≥ 1 — gathered either by the ray
//! map (any metric) or by a photon map over the rays' hit points (the baseline).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::baseline::{PhotonMap, PhotonMapKind, PhotonScratch};
use crate::color::Rgb;
use crate::estimate::{Estimator, Kernel, irradiance};
use crate::image::Image;
use crate::math::{Vec2, Vec3};
use crate::paths::{PathStore, RayFlags, StoredRay};
use crate::photon::{PhotonSettings, trace_photons_with_stats};
use crate::raymap::{KnnQuery, KnnState, Metric, Neighbor, RayMap, RayMapSettings};
use crate::render::{
    Bsdf, PreparedScene, RenderSettings, first_diffuse_hit, sample_light, visible_points,
};
use crate::sampling::{CounterRng, Domain};
use crate::scene::Camera;

/// Which structure gathers the rays for density estimation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DensitySource {
    /// The ray map, ranking rays by `metric` (tangent plane → disc estimator, segment →
    /// half-ball, line → cylinder).
    RayMap(Metric),
    /// A photon map over the rays' hit points (classic photon mapping).
    PhotonMap,
}

/// Settings of a density-estimation render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DensitySettings {
    /// Photon tracing.
    pub photons: PhotonSettings,
    /// The gathering structure.
    pub source: DensitySource,
    /// Neighbours per indirect estimate.
    pub k: usize,
    /// Neighbours per caustic estimate.
    pub caustic_k: usize,
    /// Metres rays are indexed past their end (ray map only); a small positive value keeps
    /// rays that end exactly on the query surface whatever the rounding of their plane
    /// crossing.
    pub extension: f32,
}

/// Time spent in each phase, seconds.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct DensityStats {
    /// Photon tracing.
    pub photon_s: f64,
    /// Building the maps and refining them along the pixel centres.
    pub tree_s: f64,
    /// The parallel render (direct light and queries).
    pub render_s: f64,
    /// Photon paths traced.
    pub paths: usize,
    /// Rays in the indirect map.
    pub global_rays: usize,
    /// Rays in the caustic map.
    pub caustic_rays: usize,
}

/// One gathering structure over one set of rays.
enum Gather {
    Rays(RayMap),
    Photons(PhotonMap),
}

/// A set of rays with the structure that gathers them.
struct DensityMap {
    store: PathStore,
    gather: Gather,
    k: usize,
}

/// Per-thread query memory.
#[derive(Default)]
struct Scratch {
    knn: KnnState,
    photons: PhotonScratch,
    found: Vec<Neighbor>,
}

impl DensityMap {
    fn new(
        store: PathStore,
        settings: &DensitySettings,
        bounds: crate::math::Aabb,
        k: usize,
    ) -> Self {
        let gather = match settings.source {
            DensitySource::RayMap(_) => Gather::Rays(RayMap::new(
                &store,
                bounds,
                RayMapSettings {
                    extension: settings.extension,
                    ..RayMapSettings::DEFAULT
                },
            )),
            DensitySource::PhotonMap => {
                Gather::Photons(PhotonMap::build(&store, PhotonMapKind::default()))
            }
        };
        DensityMap { store, gather, k }
    }

    fn query(&self, x: Vec3, n: Vec3, metric: Metric) -> KnnQuery {
        KnnQuery::surface(x, n, metric, self.k)
    }

    /// Refines a ray map lazily around `x` (no-op for photon maps).
    fn warm(&mut self, x: Vec3, n: Vec3, metric: Metric, scratch: &mut Scratch) {
        let q = self.query(x, n, metric);
        if let Gather::Rays(map) = &mut self.gather {
            map.knn(&self.store, &q, &mut scratch.knn, &mut scratch.found);
        }
    }

    /// Irradiance at `x` (normal `n` on the side the light is gathered from), W·m⁻².
    fn irradiance(&self, x: Vec3, n: Vec3, source: DensitySource, scratch: &mut Scratch) -> Rgb {
        if self.k == 0 || self.store.ray_count() == 0 {
            return Rgb::BLACK;
        }
        let (metric, estimator) = match source {
            DensitySource::RayMap(m) => (
                m,
                match m {
                    Metric::TangentPlane => Estimator::Disc,
                    Metric::Segment => Estimator::HalfBall,
                    Metric::Line => Estimator::Line,
                },
            ),
            DensitySource::PhotonMap => (Metric::TangentPlane, Estimator::Disc),
        };
        let q = self.query(x, n, metric);
        match &self.gather {
            Gather::Rays(map) => {
                map.knn_frozen(&self.store, &q, &mut scratch.knn, &mut scratch.found)
            }
            Gather::Photons(map) => map.knn(&q, &mut scratch.photons, &mut scratch.found),
        }
        let Some(r) = scratch
            .found
            .last()
            .map(|nb| nb.distance)
            .filter(|&r| r > 0.0)
        else {
            return Rgb::BLACK;
        };
        let rays = scratch
            .found
            .iter()
            .filter_map(|nb| self.store.ray(nb.key).map(|ray| (ray, nb.distance)));
        irradiance(rays, x, n, r, estimator, Kernel::Box)
    }
}

/// The photon maps of a scene, ready for frozen (parallel) queries.
pub struct DensityMaps {
    global: DensityMap,
    caustic: DensityMap,
    settings: DensitySettings,
    stats: DensityStats,
}

fn is_caustic(r: &StoredRay) -> bool {
    r.flags.contains(RayFlags::CAUSTIC)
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
        let (store, _) = trace_photons_with_stats(scene, &settings.photons);
        let photon_s = t.elapsed().as_secs_f64();
        let mut maps = Self::from_store(scene, &store, settings, camera, render);
        maps.stats.photon_s = photon_s;
        maps
    }

    /// Builds the indirect and caustic maps from the rays of `store` (traced in `scene`;
    /// `settings.photons` is not used), copying the rays each map gathers, and refines them
    /// along the visible points of `camera`'s pixel centres.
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
        let global = store.subset(|r| r.bounce >= 1 && !is_caustic(r));
        let caustic = store.subset(is_caustic);
        let mut maps = DensityMaps {
            stats: DensityStats {
                paths: store.path_count(),
                global_rays: global.ray_count(),
                caustic_rays: caustic.ray_count(),
                ..Default::default()
            },
            global: DensityMap::new(global, settings, bounds, settings.k),
            caustic: DensityMap::new(caustic, settings, bounds, settings.caustic_k),
            settings: *settings,
        };
        // Refine the lazy trees where the camera looks, in tile order (sequentially: the
        // render then queries them read-only in parallel).
        if let DensitySource::RayMap(metric) = settings.source {
            let mut scratch = Scratch::default();
            for (_, v) in visible_points(scene, camera, render.width, render.height, render.seed) {
                let n = front_normal(v.si.ng, v.wo);
                maps.global.warm(v.si.p, n, metric, &mut scratch);
                maps.caustic.warm(v.si.p, n, metric, &mut scratch);
            }
        }
        maps.stats.tree_s = t.elapsed().as_secs_f64();
        maps
    }

    /// Time and size figures so far.
    #[must_use]
    pub fn stats(&self) -> &DensityStats {
        &self.stats
    }
}

/// `ng` flipped to the side of `wo`.
fn front_normal(ng: Vec3, wo: Vec3) -> Vec3 {
    if ng.dot(wo) >= 0.0 { ng } else { -ng }
}

/// Renders `scene` by direct visualization of `maps`. Pixel samples are seeded per
/// (seed, pixel, sample) and tiles are independent, so the image does not depend on the
/// thread count.
#[must_use]
pub fn render_density(
    scene: &PreparedScene,
    maps: &mut DensityMaps,
    camera: &Camera,
    settings: &RenderSettings,
    progress: &(dyn Fn(u64) + Sync),
) -> Image {
    let start = Instant::now();
    let (w, h) = (settings.width, settings.height);
    let done = AtomicU64::new(0);
    let maps_ref = &*maps;
    let rows: Vec<Vec<[f32; 3]>> = (0..h)
        .into_par_iter()
        .map_init(Scratch::default, |scratch, y| {
            let row: Vec<[f32; 3]> = (0..w)
                .map(|x| {
                    let pixel = u64::from(y) * u64::from(w) + u64::from(x);
                    let mut sum = Rgb::BLACK;
                    for s in 0..settings.spp {
                        let mut rng = CounterRng::new(Domain::Pixel, settings.seed, pixel, s);
                        let film = Vec2::new(x as f32, y as f32) + rng.next_2d();
                        let l = sample_radiance(
                            scene,
                            maps_ref,
                            camera.generate_ray(film, w, h),
                            settings,
                            &mut rng,
                            scratch,
                        );
                        if l.is_finite() {
                            sum += l;
                        }
                    }
                    (sum / settings.spp as f32).0
                })
                .collect();
            progress(done.fetch_add(u64::from(w), Ordering::Relaxed) + u64::from(w));
            row
        })
        .collect();
    let mut image = Image::new(w as usize, h as usize);
    for (y, row) in rows.into_iter().enumerate() {
        for (x, p) in row.into_iter().enumerate() {
            image.set(x, y, p);
        }
    }
    maps.stats.render_s = start.elapsed().as_secs_f64();
    image
}

/// Radiance along one camera ray, W·sr⁻¹·m⁻².
fn sample_radiance(
    scene: &PreparedScene,
    maps: &DensityMaps,
    ray: crate::math::Ray,
    settings: &RenderSettings,
    rng: &mut CounterRng,
    scratch: &mut Scratch,
) -> Rgb {
    // Scattering events so far: the specular chain, then the visible point itself.
    let min = settings.min_scatter;
    let (vp, emitted) =
        first_diffuse_hit(scene, ray, settings.max_depth.saturating_sub(1), min, rng);
    let Some(vp) = vp else {
        return emitted;
    };
    let material = &scene.scene.materials[vp.si.material as usize];
    let bsdf = Bsdf::new(&scene.scene, material, &vp.si);
    let mut l = emitted;
    // Direct light by a shadow ray (light sampling only: emission found by BSDF sampling
    // belongs to the photon estimates' bounce-0 rays, which are left out of the maps).
    let direct_counted = vp.specular_bounces + 1 >= min;
    if let Some(ls) =
        sample_light(scene, vp.si.p, rng.next_f32(), rng.next_2d()).filter(|_| direct_counted)
    {
        let f = bsdf.eval(vp.wo, ls.wi);
        let cos = bsdf.side_normal(vp.wo).dot(ls.wi);
        if !f.is_black() && cos > 0.0 && scene.unoccluded(vp.si.p, vp.si.ng, &ls) {
            l += vp.throughput * f * ls.li * (cos / ls.pdf);
        }
    }
    // Caustics and indirect light from the density estimates (Lambertian lobe: f is the
    // same for every incident direction on the front side).
    let n = front_normal(vp.si.ng, vp.wo);
    let f = bsdf.eval(vp.wo, vp.wo);
    let e = maps
        .global
        .irradiance(vp.si.p, n, maps.settings.source, scratch)
        + maps
            .caustic
            .irradiance(vp.si.p, n, maps.settings.source, scratch);
    l + vp.throughput * f * e
}
