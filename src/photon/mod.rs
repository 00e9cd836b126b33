//! Photon tracing: emission from the lights and the random walk that fills a
//! [`PathStore`].
//!
//! - [`emit_photon`] picks a light in proportion to its power and samples the first ray;
//!   every photon of light `l` starts with `Φ_l / (N · p_l)` (see [`emit`] for the
//!   per-type formulas), so the expected emitted power of the N paths is the scene's total
//!   light power.
//! - [`trace_path`] follows one path (BSDF sampling in [`TransportMode::Importance`],
//!   Russian roulette) and returns its rays; [`retrace_from`] reshoots a suffix and gives
//!   exactly the rays a full retrace would (see [`trace`] for the random-stream design).
//! - [`trace_photons`] traces paths `0..N` in parallel, each rayon task a chunk of
//!   [`TRACE_CHUNK`] paths breadth first ([`trace_batch_into`], the same rays as
//!   [`trace_path`] gives path by path), and stores them in index order, so the store
//!   does not depend on the number of threads.
//!
//! [`TransportMode::Importance`]: crate::shading::TransportMode::Importance

pub mod emit;
pub mod trace;

use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::color::Rgb;
use crate::paths::{PathStore, StoredRay};
use crate::shading::PreparedScene;

pub use emit::{Emission, emit_photon};
pub use trace::{
    MAX_RAYS_PER_PATH, NO_LIGHT, PathStart, retrace_from, trace_batch_into, trace_path,
    trace_path_into, trace_range_into,
};

/// The most photon paths an [`crate::engine::Engine`] (and the command line) accepts: each
/// path keeps about 300 bytes of rays, so 100 million take some 30 GB before any ray map.
pub const MAX_PHOTONS: u32 = 100_000_000;

/// How photon paths are traced.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PhotonSettings {
    /// Number of photon paths N (each starts with `Φ_light / (N · p_light)`).
    pub photons: u32,
    /// Scene seed: path i's random numbers depend only on (seed, i, bounce).
    pub seed: u64,
    /// Maximum number of rays per path, the emitted ray included (clamped to
    /// [`MAX_RAYS_PER_PATH`]).
    pub max_depth: u32,
    /// Number of scattering events before Russian roulette may end a path: ray `b` is
    /// subject to roulette when `b ≥ rr_depth`.
    pub rr_depth: u32,
}

impl Default for PhotonSettings {
    fn default() -> Self {
        PhotonSettings {
            photons: 100_000,
            seed: 0,
            max_depth: 12,
            rr_depth: 3,
        }
    }
}

/// Paths traced per rayon task, breadth first (see [`trace_batch_into`]).
pub const TRACE_CHUNK: u32 = 256;
/// Chunks traced before their rays are moved into the store (bounds peak memory). Small,
/// because the store's appends run on one thread beside the next batch's tracing, and the
/// last batch's appends overlap nothing (docs/benchmarks.md, photon tracing, compares 16
/// with 64).
const CHUNKS_PER_BATCH: u32 = 16;

/// The traced paths of one chunk: (light, end offset into the rays) per path, and the
/// rays of all its paths back to back.
type Chunk = (Vec<(u32, usize)>, Vec<StoredRay>);

/// Traces paths `0..settings.photons` in parallel (rayon, current pool) into a new store.
/// Path `i` of the store is path index `i`; its light is [`NO_LIGHT`] (and it has no rays)
/// when the scene has no light. The store is identical for any thread count.
///
/// Paths are traced in batches of chunks; a batch's rays are moved into the store (in path
/// order, on one thread) while the next batch is traced.
#[must_use]
pub fn trace_photons(scene: &PreparedScene, settings: &PhotonSettings) -> PathStore {
    let n = settings.photons;
    let chunks = n.div_ceil(TRACE_CHUNK);
    let batch = |b: u32| -> Vec<Chunk> {
        let (first_chunk, end_chunk) = (
            b * CHUNKS_PER_BATCH,
            ((b + 1) * CHUNKS_PER_BATCH).min(chunks),
        );
        (first_chunk..end_chunk)
            .into_par_iter()
            .map(|c| {
                let (first, last) = (c * TRACE_CHUNK, ((c + 1) * TRACE_CHUNK).min(n));
                let mut ends = Vec::with_capacity((last - first) as usize);
                let mut rays = Vec::with_capacity((last - first) as usize * 4);
                trace_range_into(scene, settings, first..last, &mut ends, &mut rays);
                (ends, rays)
            })
            .collect()
    };
    let push = |store: &mut PathStore, traced: Vec<Chunk>| {
        for (ends, rays) in traced {
            let mut start = 0;
            for (light, end) in ends {
                store.push_path(light, rays[start..end].iter().copied());
                start = end;
            }
        }
    };
    let batches = chunks.div_ceil(CHUNKS_PER_BATCH);
    let mut pending = batch(0);
    // Size the store from the first batch's rays per path (+10 %), so it rarely regrows.
    let (paths0, rays0) = pending.iter().fold((0usize, 0usize), |(p, r), (e, rays)| {
        (p + e.len(), r + rays.len())
    });
    let estimate = (rays0 as f64 / paths0.max(1) as f64 * 1.1 * f64::from(n)).ceil() as usize;
    let mut store = PathStore::with_capacity(n as usize, estimate);
    for b in 1..batches {
        let previous = std::mem::take(&mut pending);
        let (next, ()) = rayon::join(|| batch(b), || push(&mut store, previous));
        pending = next;
    }
    push(&mut store, pending);
    store
}

/// [`trace_photons`] with statistics (timed over the whole call).
#[must_use]
pub fn trace_photons_with_stats(
    scene: &PreparedScene,
    settings: &PhotonSettings,
) -> (PathStore, PhotonStats) {
    let t0 = Instant::now();
    let store = trace_photons(scene, settings);
    let stats = PhotonStats::from_store(&store, settings, t0.elapsed());
    (store, stats)
}

/// Summary of a photon-tracing run (JSON field names carry their units).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PhotonStats {
    /// Photon paths traced.
    pub paths: u64,
    /// Rays stored over all paths.
    pub rays: u64,
    /// Mean rays per path.
    pub rays_per_path: f64,
    /// Paths whose last ray escaped the scene.
    pub escaped_paths: u64,
    /// `escaped_paths / paths`.
    pub escaped_fraction: f64,
    /// Paths that reached `max_depth` rays without escaping.
    pub max_depth_paths: u64,
    /// Sum of the powers of the emitted (bounce-0) rays, W per channel; ≈ the scene's total
    /// light power.
    pub emitted_power_w: Rgb,
    /// Wall-clock time of the trace, milliseconds.
    pub trace_ms: f64,
    /// Paths per second.
    pub paths_per_s: f64,
    /// Rays per second.
    pub rays_per_s: f64,
    /// `size_of::<StoredRay>()`, bytes.
    pub stored_ray_bytes: usize,
    /// [`PathStore::bytes_per_ray`]: approximate heap bytes per stored ray.
    pub bytes_per_ray: usize,
}

impl PhotonStats {
    /// Statistics of `store` (traced with `settings`) that took `elapsed`.
    #[must_use]
    pub fn from_store(store: &PathStore, settings: &PhotonSettings, elapsed: Duration) -> Self {
        let paths = store.path_count() as u64;
        let rays = store.ray_count() as u64;
        let limit = settings.max_depth.min(MAX_RAYS_PER_PATH) as usize;
        let (mut escaped, mut at_limit) = (0u64, 0u64);
        let mut emitted = [0.0f64; 3];
        for p in store.paths() {
            if let Some(r) = p.rays.first().and_then(|&k| store.ray(k)) {
                for (e, c) in emitted.iter_mut().zip(r.power.0) {
                    *e += f64::from(c);
                }
            }
            match p.rays.last().and_then(|&k| store.ray(k)) {
                Some(r) if !r.length.is_finite() => escaped += 1,
                Some(_) if p.rays.len() >= limit => at_limit += 1,
                _ => {}
            }
        }
        let secs = elapsed.as_secs_f64();
        let per_s = |x: u64| if secs > 0.0 { x as f64 / secs } else { 0.0 };
        let frac = |x: u64| {
            if paths > 0 {
                x as f64 / paths as f64
            } else {
                0.0
            }
        };
        PhotonStats {
            paths,
            rays,
            rays_per_path: frac(rays),
            escaped_paths: escaped,
            escaped_fraction: frac(escaped),
            max_depth_paths: at_limit,
            emitted_power_w: Rgb(emitted.map(|e| e as f32)),
            trace_ms: secs * 1e3,
            paths_per_s: per_s(paths),
            rays_per_s: per_s(rays),
            stored_ray_bytes: std::mem::size_of::<StoredRay>(),
            bytes_per_ray: PathStore::bytes_per_ray(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Affine3A, Vec3};
    use crate::scene::{Instance, Light, Material, Mesh, Scene};

    fn quad(y: f32, s: f32, up: bool, material: u32) -> Mesh {
        let mut tris = vec![[0, 1, 2], [0, 2, 3]];
        if !up {
            tris = tris.into_iter().map(|[a, b, c]| [a, c, b]).collect();
        }
        let mut m = Mesh {
            name: "quad".into(),
            positions: vec![
                Vec3::new(-s, y, -s),
                Vec3::new(-s, y, s),
                Vec3::new(s, y, s),
                Vec3::new(s, y, -s),
            ],
            triangle_materials: vec![material; 2],
            triangles: tris,
            ..Default::default()
        };
        m.update_bounds();
        m
    }

    /// Every light kind, and a floor.
    fn scene() -> PreparedScene {
        let mut lamp = Material::diffuse("lamp", Rgb::BLACK);
        lamp.emission = Rgb::new(3.0, 2.0, 1.0);
        let mut panel = lamp.clone();
        panel.double_sided = true;
        panel.emission = Rgb::new(30.0, 20.0, 10.0);
        let scene = Scene {
            meshes: vec![
                quad(0.0, 2.0, true, 0),
                quad(1.5, 0.2, false, 1),
                quad(1.0, 0.1, true, 2),
            ],
            instances: (0..3)
                .map(|i| Instance::new(format!("i{i}"), i, i as u32, Affine3A::IDENTITY))
                .collect(),
            materials: vec![Material::diffuse("floor", Rgb::splat(0.5)), lamp, panel],
            punctual_lights: vec![
                Light::Point {
                    name: "p".into(),
                    position: Vec3::new(0.5, 1.0, 0.0),
                    intensity: Rgb::new(1.0, 1.0, 2.0),
                },
                Light::Spot {
                    name: "s".into(),
                    position: Vec3::new(-0.5, 1.2, 0.0),
                    direction: Vec3::NEG_Y,
                    intensity: Rgb::splat(4.0),
                    cos_inner: 0.95,
                    cos_outer: 0.8,
                },
                Light::Directional {
                    name: "d".into(),
                    direction: Vec3::new(0.2, -1.0, 0.1).normalize(),
                    irradiance: Rgb::splat(0.3),
                },
            ],
            ..Default::default()
        };
        PreparedScene::new(scene)
    }

    #[test]
    fn per_photon_power_is_light_power_over_n_p() {
        let s = scene();
        let n = 1000;
        for i in 0..2000 {
            let e = emit_photon(&s, 5, n, i).unwrap();
            let l = e.light as usize;
            let p = s.lights.distribution.pmf(l) as f32;
            let want = s.lights.powers[l] / (n as f32 * p);
            for c in 0..3 {
                assert!((e.power.0[c] - want.0[c]).abs() <= 1e-5 * want.0[c].max(1e-6));
            }
            assert!((e.dir.length() - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn emission_geometry_per_light_kind() {
        let s = scene();
        let mut back_faces = 0;
        let mut panel = 0;
        for i in 0..4000 {
            let e = emit_photon(&s, 1, 4000, i).unwrap();
            match s.lights.lights[e.light as usize] {
                crate::scene::LightRef::Punctual(0) => {
                    assert_eq!(e.origin, Vec3::new(0.5, 1.0, 0.0));
                }
                crate::scene::LightRef::Punctual(1) => {
                    assert!(e.dir.dot(Vec3::NEG_Y) >= 0.8 - 1e-5);
                }
                crate::scene::LightRef::Punctual(_) => {
                    let c = s.lights.scene_center;
                    let r = s.lights.scene_radius;
                    assert!((e.origin - c).length() >= r);
                    // On the disc of radius R perpendicular to the direction.
                    let rel = e.origin - c + e.dir * (emit::DIRECTIONAL_DISC_DISTANCE * r);
                    assert!(rel.dot(e.dir).abs() < 1e-4 && rel.length() <= r * 1.0001);
                }
                crate::scene::LightRef::Area { instance: 1, .. } => {
                    // One-sided, facing down, emitted below its plane.
                    assert!(e.dir.y < 0.0 && e.origin.y < 1.5);
                }
                crate::scene::LightRef::Area { .. } => {
                    panel += 1;
                    if e.dir.y < 0.0 {
                        back_faces += 1;
                        assert!(e.origin.y < 1.0);
                    } else {
                        assert!(e.origin.y > 1.0);
                    }
                }
            }
        }
        let f = f64::from(back_faces) / f64::from(panel);
        assert!(
            panel > 500 && (f - 0.5).abs() < 0.07,
            "{back_faces}/{panel}"
        );
    }

    #[test]
    fn retrace_of_an_emitted_prefix_continues_the_path() {
        let s = scene();
        let settings = PhotonSettings {
            photons: 500,
            seed: 9,
            max_depth: 6,
            rr_depth: 1,
        };
        for i in 0..500 {
            let (_, rays) = trace_path(&s, &settings, i);
            for cut in 1..rays.len() {
                let suffix = retrace_from(&s, &settings, i, cut as u32, &rays[cut - 1]);
                assert_eq!(suffix.as_slice(), &rays[cut..]);
            }
            if let Some(last) = rays.last() {
                let more = retrace_from(&s, &settings, i, rays.len() as u32, last);
                // The walk stopped there (escape, absorption, roulette or max_depth).
                assert!(more.is_empty());
            }
        }
    }

    #[test]
    fn no_lights_gives_empty_paths() {
        let s = PreparedScene::new(Scene::default());
        let settings = PhotonSettings {
            photons: 10,
            ..Default::default()
        };
        let store = trace_photons(&s, &settings);
        assert_eq!(store.path_count(), 10);
        assert_eq!(store.ray_count(), 0);
        assert_eq!(store.path(3).light, NO_LIGHT);
    }
}
