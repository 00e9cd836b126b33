//! Two-level BVH: build time and incoherent closest-hit throughput on the bundled
//! `scenes/large-room.glb` (≥ 100k triangles), with 1 and 2 threads.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;

use raymap::accel::SceneAccel;
use raymap::load::{LoadOptions, load_scene};
use raymap::math::{Ray, Vec3};
use raymap::render::PreparedScene;
use raymap::sampling::{CounterRng, Domain, sample_uniform_sphere};
use raymap::scene::Scene;

const RAYS: usize = 1 << 18;

fn large_scene() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/large-room.glb");
    load_scene(&path, &LoadOptions::default()).expect("bundled scene loads")
}

fn build(scene: &Scene) -> SceneAccel {
    PreparedScene::build_accel(scene)
}

/// Origins uniform in the scene bounds, directions uniform on the sphere.
fn incoherent_rays(scene: &Scene) -> Vec<Ray> {
    let b = scene.bounds();
    let mut rng = CounterRng::new(Domain::Misc, 42, 0, 0);
    (0..RAYS)
        .map(|_| {
            let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            Ray::new(b.min + u * b.extent(), sample_uniform_sphere(rng.next_2d()))
        })
        .collect()
}

/// Closest hits of `rays`; every hit record is kept (`black_box`), so that the timing
/// includes what a caller of a closest-hit query gets back (the triangle and barycentrics),
/// not only whether something was hit.
fn count_hits(accel: &SceneAccel, rays: &[Ray]) -> usize {
    rays.iter()
        .filter_map(|r| accel.intersect(r))
        .map(black_box)
        .count()
}

fn bench_accel(c: &mut Criterion) {
    let scene = large_scene();
    assert!(scene.triangle_count() >= 100_000);
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let mut g = c.benchmark_group(format!("accel_{threads}t"));
        g.sample_size(10);
        g.bench_function("build_large_room", |b| {
            b.iter(|| pool.install(|| black_box(build(&scene))))
        });
        let accel = build(&scene);
        let rays = incoherent_rays(&scene);
        g.throughput(Throughput::Elements(RAYS as u64));
        g.bench_function("closest_hit_incoherent", |b| {
            b.iter(|| {
                pool.install(|| {
                    rays.par_chunks(4096)
                        .map(|c| count_hits(&accel, c))
                        .sum::<usize>()
                })
            })
        });
        g.bench_function("shadow_incoherent_1m", |b| {
            b.iter(|| {
                pool.install(|| {
                    rays.par_chunks(4096)
                        .map(|c| {
                            c.iter()
                                .filter(|r| accel.occluded(&Ray::segment(r.origin, r.dir, 1.0)))
                                .count()
                        })
                        .sum::<usize>()
                })
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench_accel);
criterion_main!(benches);
