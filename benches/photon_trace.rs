//! Photon tracing throughput on `scenes/large-room.glb` (paths/s and rays/s) at 1 and 2
//! threads, next to the raw closest-hit throughput of the same BVH, so that
//! photon rays/s ÷ raw rays/s can be read off (target ≥ 0.7). Two raw measurements:
//! - `raw_bvh_rays`: incoherent random rays (origins uniform in the scene bounds,
//!   directions uniform on the sphere) through `scene.accel.intersect`;
//! - `raw_bvh_photon_rays`: the stored photon rays themselves replayed through
//!   `scene.accel.intersect` (the same ray distribution, so the ratio isolates the cost of
//!   the walk: surface interaction, BSDF sampling, storing).
//!
//!
//! `suffix_retrace` times what an incremental update does per reshot path: recovering the
//! surface the kept ray ended on (through the whole scene, or through the instance the
//! ray records — what [`retrace_from`] does) and the whole suffix retrace, for the first
//! ray of every 7th path (one thread).
//!
//! `cargo bench --bench photon_trace -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;

use raymap::load::{LoadOptions, load_scene};
use raymap::math::{Ray, Vec3};
use raymap::paths::PathStore;
use raymap::paths::StoredRay;
use raymap::photon::{PhotonSettings, retrace_from, trace_photons};
use raymap::render::PreparedScene;
use raymap::sampling::{CounterRng, Domain, sample_uniform_sphere};

const PATHS: u32 = 20_000;
const RAW_RAYS: usize = 100_000;
const THREADS: [usize; 2] = [1, 2];

fn scene() -> PreparedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/large-room.glb");
    let scene = load_scene(&path, &LoadOptions::default()).expect("scenes/large-room.glb");
    PreparedScene::new(scene)
}

/// Rays with origins uniform in the scene bounds and uniform random directions.
fn random_rays(scene: &PreparedScene, n: usize) -> Vec<Ray> {
    let b = scene.scene.bounds();
    let mut rng = CounterRng::new(Domain::Misc, 42, 0, 0);
    (0..n)
        .map(|_| {
            let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let o = b.min + (b.max - b.min) * u;
            Ray::new(o, sample_uniform_sphere(rng.next_2d()))
        })
        .collect()
}

/// Closest hits of `rays` in parallel; returns the number of hits.
fn raw(scene: &PreparedScene, rays: &[Ray]) -> usize {
    rays.par_chunks(1024)
        .map(|c| {
            c.iter()
                .filter(|r| scene.accel.intersect(r).is_some())
                .count()
        })
        .sum()
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// Best-of-3 wall time of `f`.
fn best_of_3(mut f: impl FnMut()) -> Duration {
    (0..3)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .min()
        .unwrap_or_default()
}

fn bench(c: &mut Criterion) {
    let scene = scene();
    let settings = PhotonSettings {
        photons: PATHS,
        ..Default::default()
    };
    let store = trace_photons(&scene, &settings);
    let rays_per_run = store.ray_count() as u64;
    let replay: Vec<Ray> = store
        .rays()
        .map(|(_, r)| Ray::new(r.origin, r.dir))
        .collect();
    let random = random_rays(&scene, RAW_RAYS);
    let escaped = store.rays().filter(|(_, r)| !r.length.is_finite()).count();
    eprintln!(
        "large-room: {} triangles; {PATHS} paths → {rays_per_run} rays ({:.2} rays/path, \
         {:.1} % escaped); {} bytes per stored ray ({} B StoredRay)",
        scene.scene.triangle_count(),
        rays_per_run as f64 / f64::from(PATHS),
        100.0 * escaped as f64 / rays_per_run as f64,
        PathStore::bytes_per_ray(),
        std::mem::size_of::<raymap::paths::StoredRay>()
    );

    // A quick summary with the ratios, outside criterion's statistics (best of 3).
    for threads in THREADS {
        let p = pool(threads);
        let photon = best_of_3(|| {
            black_box(p.install(|| trace_photons(&scene, &settings)));
        });
        let random_t = best_of_3(|| {
            black_box(p.install(|| raw(&scene, &random)));
        });
        let replay_t = best_of_3(|| {
            black_box(p.install(|| raw(&scene, &replay)));
        });
        let photon_rays = rays_per_run as f64 / photon.as_secs_f64();
        let random_rays = RAW_RAYS as f64 / random_t.as_secs_f64();
        let replay_rays = replay.len() as f64 / replay_t.as_secs_f64();
        eprintln!(
            "{threads} thread(s): photon {:.0} paths/s, {:.3} Mrays/s | raw random {:.3} \
             Mrays/s (ratio {:.2}) | raw photon rays {:.3} Mrays/s (ratio {:.2})",
            f64::from(PATHS) / photon.as_secs_f64(),
            photon_rays * 1e-6,
            random_rays * 1e-6,
            photon_rays / random_rays,
            replay_rays * 1e-6,
            photon_rays / replay_rays
        );
    }

    let mut paths = c.benchmark_group("photon_paths");
    paths
        .sample_size(10)
        .throughput(Throughput::Elements(u64::from(PATHS)));
    for threads in THREADS {
        let p = pool(threads);
        paths.bench_with_input(BenchmarkId::from_parameter(threads), &threads, |b, _| {
            b.iter(|| black_box(p.install(|| trace_photons(&scene, &settings))));
        });
    }
    paths.finish();

    let mut rays = c.benchmark_group("photon_rays");
    rays.sample_size(10)
        .throughput(Throughput::Elements(rays_per_run));
    for threads in THREADS {
        let p = pool(threads);
        rays.bench_with_input(BenchmarkId::from_parameter(threads), &threads, |b, _| {
            b.iter(|| black_box(p.install(|| trace_photons(&scene, &settings))));
        });
    }
    rays.finish();

    // Kept first rays of every 7th path that scatters at least once.
    let kept: Vec<(u32, StoredRay)> = (0..PATHS)
        .step_by(7)
        .filter_map(|i| {
            let keys = &store.path(i).rays;
            let first = *store.ray(*keys.first()?)?;
            (keys.len() >= 2 && first.length.is_finite()).then_some((i, first))
        })
        .collect();
    eprintln!("suffix_retrace: {} kept first rays", kept.len());
    let mut suffix = c.benchmark_group("suffix_retrace");
    suffix
        .sample_size(20)
        .throughput(Throughput::Elements(kept.len() as u64));
    let one = pool(1);
    suffix.bench_function("surface_through_scene", |b| {
        b.iter(|| {
            one.install(|| {
                kept.iter()
                    .filter(|(_, r)| scene.intersect(&Ray::new(r.origin, r.dir)).is_some())
                    .count()
            })
        });
    });
    suffix.bench_function("surface_through_instance", |b| {
        b.iter(|| {
            one.install(|| {
                kept.iter()
                    .filter(|(_, r)| {
                        scene
                            .intersect_instance(r.end_instance, &Ray::new(r.origin, r.dir))
                            .is_some()
                    })
                    .count()
            })
        });
    });
    suffix.bench_function("whole_suffix", |b| {
        b.iter(|| {
            one.install(|| {
                kept.iter()
                    .map(|(i, r)| retrace_from(&scene, &settings, *i, 1, r).len())
                    .sum::<usize>()
            })
        });
    });
    suffix.finish();

    for (name, set) in [("raw_bvh_rays", &random), ("raw_bvh_photon_rays", &replay)] {
        let mut bvh = c.benchmark_group(name);
        bvh.sample_size(10)
            .throughput(Throughput::Elements(set.len() as u64));
        for threads in THREADS {
            let p = pool(threads);
            bvh.bench_with_input(BenchmarkId::from_parameter(threads), &threads, |b, _| {
                b.iter(|| black_box(p.install(|| raw(&scene, set))));
            });
        }
        bvh.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
