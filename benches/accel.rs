//! Two-level BVH: build time and incoherent closest-hit throughput on the bundled
//! `scenes/large-room.glb` (≥ 100k triangles), with 1 and 2 threads; and build times of
//! generated inputs with coincident instances and repeated triangles next to distinct ones.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;

use glam::Affine3A;
use obvhs::BvhBuildParams;
use raymap::accel::{MeshBvh, SceneAccel};
use raymap::load::{LoadOptions, load_scene};
use raymap::math::{Ray, Vec3};
use raymap::sampling::{CounterRng, Domain, sample_uniform_sphere};
use raymap::scene::Scene;
use raymap::shading::PreparedScene;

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

/// A unit cube of 12 triangles.
fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let p = (0..8)
        .map(|c| Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, (c >> 2) as f32))
        .collect();
    let t = vec![
        [0, 1, 3],
        [0, 3, 2],
        [4, 6, 7],
        [4, 7, 5],
        [0, 4, 5],
        [0, 5, 1],
        [2, 3, 7],
        [2, 7, 6],
        [0, 2, 6],
        [0, 6, 4],
        [1, 5, 7],
        [1, 7, 3],
    ];
    (p, t)
}

/// `n` triangles of up to 1 m in a 100 m cube; with `repeat`, every 10th is one and the
/// same triangle (10 % duplicates, all coincident).
fn triangle_soup(n: usize, repeat: bool) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut rng = CounterRng::new(Domain::Misc, 7, 0, 0);
    let mut v = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
    let mut positions = Vec::with_capacity(3 * n);
    let mut triangles = Vec::with_capacity(n);
    for i in 0..n {
        if repeat && i % 10 == 0 && i > 0 {
            triangles.push(triangles[0]);
            continue;
        }
        let c = v() * 100.0;
        let base = positions.len() as u32;
        positions.extend([c + v(), c + v(), c + v()]);
        triangles.push([base, base + 1, base + 2]);
    }
    (positions, triangles)
}

/// Builds whose obvhs PLOC was quadratic: 100,000 instances at one place and 1,000,000
/// triangles of which 100,000 coincide, each next to the same count of distinct ones.
fn bench_coincident_builds(c: &mut Criterion) {
    const INSTANCES: usize = 100_000;
    const TRIANGLES: usize = 1_000_000;
    let (p, t) = cube();
    let mut rng = CounterRng::new(Domain::Misc, 5, 0, 0);
    let spread: Vec<Affine3A> = (0..INSTANCES)
        .map(|_| {
            let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            Affine3A::from_translation(u * 200.0)
        })
        .collect();
    let mut g = c.benchmark_group("accel_build_coincident");
    g.sample_size(10);
    g.throughput(Throughput::Elements(INSTANCES as u64));
    for (name, identical) in [("instances_distinct", false), ("instances_identical", true)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let xf = |i: usize| {
                    if identical {
                        Affine3A::IDENTITY
                    } else {
                        spread[i]
                    }
                };
                black_box(SceneAccel::new(
                    [(p.as_slice(), t.as_slice())],
                    (0..INSTANCES).map(|i| (0, xf(i))),
                ))
            })
        });
    }
    g.throughput(Throughput::Elements(TRIANGLES as u64));
    for (name, repeat) in [
        ("triangles_distinct", false),
        ("triangles_10pct_duplicates", true),
    ] {
        let (positions, triangles) = triangle_soup(TRIANGLES, repeat);
        g.bench_function(name, |b| {
            b.iter(|| {
                black_box(MeshBvh::new(
                    &positions,
                    &triangles,
                    BvhBuildParams::medium_build(),
                ))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_accel, bench_coincident_builds);
criterion_main!(benches);
