//! Photon tracing throughput on `scenes/large-room.glb` (paths/s and rays/s) at 1 and 2
//! threads, next to the raw closest-hit throughput of the same BVH, so that
//! photon rays/s ÷ raw rays/s can be read off (target ≥ 0.7). Two raw measurements:
//! - `raw_bvh_rays`: incoherent random rays (origins uniform in the scene bounds,
//!   directions uniform on the sphere) through `scene.accel.intersect`;
//! - `raw_bvh_photon_rays`: the stored photon rays themselves replayed through
//!   `scene.accel.intersect` in path order (the same ray distribution, so the ratio
//!   isolates the cost of the walk: surface interaction, BSDF sampling, storing). Path
//!   order is the most cache-friendly order for these rays (each starts where the one
//!   before ended); the summary also replays them in the tracer's own order (breadth first
//!   per chunk of paths, see `trace_batch_into`).
//!
//! A photon run is timed until its store is returned; freeing the store afterwards is not
//! timed (criterion's `iter_batched` with one run per batch, so that no earlier store is
//! still held while a run is timed).
//!
//! `suffix_retrace` times what an incremental update does per reshot path: recovering the
//! surface the kept ray ended on (through the whole scene, or through the instance the
//! ray records — what [`retrace_from`] does) and the whole suffix retrace, path by path
//! or breadth first in one batch (reshooting traces its suffixes breadth first too, in
//! batches of 128), for the first ray of every 7th path (one thread).
//!
//! `cargo bench --bench photon_trace -- --warm-up-time 1 --measurement-time 3`

use std::any::Any;
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;

use raymap::load::{LoadOptions, load_scene};
use raymap::math::{Ray, Vec3};
use raymap::paths::PathStore;
use raymap::paths::StoredRay;
use raymap::photon::{
    PathStart, PhotonSettings, TRACE_CHUNK, retrace_from, trace_batch_into, trace_photons,
};
use raymap::sampling::{CounterRng, Domain, sample_uniform_sphere};
use raymap::shading::PreparedScene;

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

/// Closest hits of `rays` in parallel; returns the number of hits. Every hit record is
/// kept (`black_box`): a closest-hit query returns the triangle and barycentrics, and a
/// benchmark that only asks whether something was hit lets the compiler skip part of it.
fn raw(scene: &PreparedScene, rays: &[Ray]) -> usize {
    rays.par_chunks(1024)
        .map(|c| {
            c.iter()
                .filter_map(|r| scene.accel.intersect(r))
                .map(black_box)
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

/// Rounds of the summary's interleaved timings.
const SUMMARY_ROUNDS: usize = 7;

/// What a timed run hands back, dropped after its timing stops.
type Output = Box<dyn Any>;

/// Best wall times of each of `runs` over [`SUMMARY_ROUNDS`] rounds, the runs taking turns
/// within a round so that a slow spell of the machine hits them alike. A run's output is
/// dropped outside its timing, as in the criterion groups: freeing a
/// store is not tracing it.
fn interleaved_best<const N: usize>(runs: &mut [&mut dyn FnMut() -> Output; N]) -> [Duration; N] {
    let mut best = [Duration::MAX; N];
    for _ in 0..SUMMARY_ROUNDS {
        for (run, b) in runs.iter_mut().zip(&mut best) {
            let t = Instant::now();
            let output = black_box(run());
            *b = (*b).min(t.elapsed());
            drop(output);
        }
    }
    best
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
    // The same rays in the order the tracer traces them: chunk by chunk, within a chunk
    // bounce by bounce, within a bounce by path.
    let mut in_trace_order: Vec<&StoredRay> = store.rays().map(|(_, r)| r).collect();
    in_trace_order.sort_by_key(|r| (r.path / TRACE_CHUNK, r.bounce, r.path));
    let replay_trace_order: Vec<Ray> = in_trace_order
        .iter()
        .map(|r| Ray::new(r.origin, r.dir))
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

    // A quick summary with the ratios, outside criterion's statistics (best of
    // SUMMARY_ROUNDS interleaved runs each).
    for threads in THREADS {
        let p = pool(threads);
        let [photon, random_t, replay_t, trace_order_t] = interleaved_best(&mut [
            &mut || Box::new(p.install(|| trace_photons(&scene, &settings))),
            &mut || Box::new(p.install(|| raw(&scene, &random))),
            &mut || Box::new(p.install(|| raw(&scene, &replay))),
            &mut || Box::new(p.install(|| raw(&scene, &replay_trace_order))),
        ]);
        let photon_rays = rays_per_run as f64 / photon.as_secs_f64();
        let rate = |rays: usize, t: Duration| rays as f64 / t.as_secs_f64();
        let random_rays = rate(random.len(), random_t);
        let replay_rays = rate(replay.len(), replay_t);
        let trace_order_rays = rate(replay_trace_order.len(), trace_order_t);
        eprintln!(
            "{threads} thread(s): photon {:.0} paths/s, {:.3} Mrays/s | raw random {:.3} \
             Mrays/s (ratio {:.2}) | raw photon rays in path order {:.3} Mrays/s (ratio \
             {:.2}), in trace order {:.3} Mrays/s (ratio {:.2})",
            f64::from(PATHS) / photon.as_secs_f64(),
            photon_rays * 1e-6,
            random_rays * 1e-6,
            photon_rays / random_rays,
            replay_rays * 1e-6,
            photon_rays / replay_rays,
            trace_order_rays * 1e-6,
            photon_rays / trace_order_rays
        );
    }

    let mut paths = c.benchmark_group("photon_paths");
    paths
        .sample_size(10)
        .throughput(Throughput::Elements(u64::from(PATHS)));
    for threads in THREADS {
        let p = pool(threads);
        paths.bench_with_input(BenchmarkId::from_parameter(threads), &threads, |b, _| {
            b.iter_batched(
                || (),
                |()| p.install(|| trace_photons(&scene, &settings)),
                BatchSize::PerIteration,
            );
        });
    }
    paths.finish();

    let mut rays = c.benchmark_group("photon_rays");
    rays.sample_size(10)
        .throughput(Throughput::Elements(rays_per_run));
    for threads in THREADS {
        let p = pool(threads);
        rays.bench_with_input(BenchmarkId::from_parameter(threads), &threads, |b, _| {
            b.iter_batched(
                || (),
                |()| p.install(|| trace_photons(&scene, &settings)),
                BatchSize::PerIteration,
            );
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
                    .filter_map(|(_, r)| scene.intersect(&Ray::new(r.origin, r.dir)))
                    .map(black_box)
                    .count()
            })
        });
    });
    suffix.bench_function("surface_through_instance", |b| {
        b.iter(|| {
            one.install(|| {
                kept.iter()
                    .filter_map(|(_, r)| {
                        scene.intersect_instance(r.end_instance, &Ray::new(r.origin, r.dir))
                    })
                    .map(black_box)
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
    let starts: Vec<PathStart> = kept
        .iter()
        .map(|&(index, prefix)| PathStart::Resume {
            index,
            from_bounce: 1,
            prefix,
        })
        .collect();
    suffix.bench_function("whole_suffix_breadth_first", |b| {
        b.iter(|| {
            one.install(|| {
                let (mut ends, mut rays) = (Vec::new(), Vec::new());
                trace_batch_into(&scene, &settings, &starts, &mut ends, &mut rays);
                rays.len()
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
