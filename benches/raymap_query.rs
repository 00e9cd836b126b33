//! kNN queries (k = 50) on ~200k rays of random light paths in a box room, along a
//! serpentine grid of floor points: heap vs nth-element candidates, cold vs coherent
//! queries, tangent-plane vs segment metric, with and without directional splits.
//!
//! Each iteration answers the whole grid (256 queries) on a map warmed up by one pass, so
//! the figures are steady-state query costs; the first (refining) pass is printed.
//!
//! `raymap_box`: box queries (every ray meeting a box, as the swept-box search of an
//! update makes them) on the same rays, with the map's default settings: a 1 m block's box
//! at eight places across the floor, one thread, after one lazy query per box.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use raymap::color::Rgb;
use raymap::math::{Aabb, Frame, Vec3};
use raymap::paths::{PathStore, RayFlags, StoredRay};
use raymap::raymap::{CandidateSet, KnnQuery, KnnState, Metric, RayMap, RayMapSettings};
use raymap::sampling::{CounterRng, Domain, sample_cosine_hemisphere};

const ROOM: Vec3 = Vec3::new(4.0, 3.0, 5.0);
const PATHS: usize = 40_000;
const BOUNCES: usize = 5;
const GRID: usize = 16;
const K: usize = 50;

/// Where the ray from `o` along `d` leaves the room, and the inward normal there.
fn exit(o: Vec3, d: Vec3) -> (f32, Vec3) {
    let mut best = (f32::INFINITY, Vec3::ZERO);
    for a in 0..3 {
        if d[a].abs() < 1e-12 {
            continue;
        }
        let (wall, inward) = if d[a] > 0.0 {
            (ROOM[a], -1.0)
        } else {
            (0.0, 1.0)
        };
        let t = (wall - o[a]) / d[a];
        if t < best.0 {
            let mut n = Vec3::ZERO;
            n[a] = inward;
            best = (t, n);
        }
    }
    best
}

/// Light paths from a ceiling light bouncing diffusely between the walls.
fn room_store() -> PathStore {
    let mut store = PathStore::with_capacity(PATHS, PATHS * BOUNCES);
    for p in 0..PATHS {
        let mut rng = CounterRng::new(Domain::Misc, 1, p as u64, 0);
        let mut o = Vec3::new(1.5 + rng.next_f32(), ROOM.y - 1e-4, 2.0 + rng.next_f32());
        let mut n = -Vec3::Y;
        let mut rays = Vec::with_capacity(BOUNCES);
        for _ in 0..BOUNCES {
            let d = Frame::from_normal(n)
                .to_world(sample_cosine_hemisphere(rng.next_2d()))
                .normalize();
            let (t, wall_n) = exit(o, d);
            rays.push(StoredRay {
                origin: o,
                dir: d,
                length: t,
                power: Rgb::splat(1.0 / PATHS as f32),
                path: 0,
                end_instance: 0,
                bounce: 0,
                flags: RayFlags::default(),
            });
            o = (o + d * t).clamp(Vec3::ZERO, ROOM) + wall_n * 1e-4;
            n = wall_n;
        }
        store.push_path(0, rays);
    }
    store
}

/// A serpentine grid of floor points (normal +y), neighbours one after another.
fn floor_grid() -> Vec<Vec3> {
    let mut pts = Vec::with_capacity(GRID * GRID);
    for row in 0..GRID {
        for c in 0..GRID {
            let col = if row % 2 == 0 { c } else { GRID - 1 - c };
            pts.push(Vec3::new(
                0.5 + 3.0 * col as f32 / (GRID - 1) as f32,
                0.0,
                0.5 + 4.0 * row as f32 / (GRID - 1) as f32,
            ));
        }
    }
    pts
}

/// Answers the whole grid; returns the summed k-th distances (to keep the work alive).
fn pass(
    map: &mut RayMap,
    store: &PathStore,
    pts: &[Vec3],
    metric: Metric,
    coherent: bool,
    state: &mut KnnState,
) -> f32 {
    let mut out = Vec::with_capacity(K);
    let mut sum = 0.0;
    state.reset_coherence();
    for &x in pts {
        let q = KnnQuery::surface(x, Vec3::Y, metric, K);
        if coherent {
            map.knn_coherent(store, &q, state, &mut out);
        } else {
            map.knn(store, &q, state, &mut out);
        }
        sum += out.last().map_or(0.0, |n| n.distance);
    }
    sum
}

fn bench_knn(c: &mut Criterion) {
    let store = room_store();
    let bounds = Aabb::new(Vec3::ZERO, ROOM);
    let pts = floor_grid();
    let mut group = c.benchmark_group("raymap_knn50");
    group.throughput(Throughput::Elements(pts.len() as u64));
    for directional in [true, false] {
        // A small extension so rays ending on the floor robustly cross its plane.
        let settings = RayMapSettings {
            enable_directional_splits: directional,
            extension: 1e-3,
            ..RayMapSettings::default()
        };
        let mut map = RayMap::new(&store, bounds, settings);
        let mut state = KnnState::new();
        // The refining first passes (one per metric).
        let t = Instant::now();
        for metric in [Metric::TangentPlane, Metric::Segment] {
            pass(&mut map, &store, &pts, metric, false, &mut state);
        }
        eprintln!(
            "rays {}, directional {directional}: first passes {:.1} ms, nodes {}, refs {}, {:.1} MB, stats {:?}",
            store.ray_count(),
            t.elapsed().as_secs_f64() * 1e3,
            map.node_count(),
            map.reference_count(),
            map.memory_bytes() as f64 / 1e6,
            map.stats()
        );
        for metric in [Metric::TangentPlane, Metric::Segment] {
            // Work counters per query (cold), for the report.
            let q = KnnQuery::surface(pts[pts.len() / 2], Vec3::Y, metric, K);
            let mut out = Vec::new();
            let (mut tested, mut scored, mut visited) = (0u64, 0u64, 0u64);
            for &x in &pts {
                map.knn(&store, &KnnQuery { point: x, ..q }, &mut state, &mut out);
                tested += u64::from(state.stats().rays_tested);
                scored += u64::from(state.stats().rays_scored);
                visited += u64::from(state.stats().nodes_visited);
            }
            let nq = pts.len() as u64;
            eprintln!(
                "  {metric:?}: {} references tested, {} rays scored, {} nodes visited per query",
                tested / nq,
                scored / nq,
                visited / nq
            );
            let sets: &[CandidateSet] = if directional {
                &[CandidateSet::Heap, CandidateSet::NthElement]
            } else {
                &[CandidateSet::Heap]
            };
            for &set in sets {
                map.set_candidate_set(set);
                for coherent in [false, true] {
                    let id = format!(
                        "{metric:?}/{set:?}/{}/{}",
                        if coherent { "coherent" } else { "cold" },
                        if directional { "dir" } else { "nodir" }
                    );
                    group.bench_function(id, |b| {
                        b.iter(|| {
                            black_box(pass(&mut map, &store, &pts, metric, coherent, &mut state))
                        });
                    });
                }
            }
            map.set_candidate_set(CandidateSet::Heap);
        }
    }
    group.finish();
}

fn bench_box(c: &mut Criterion) {
    let store = room_store();
    let bounds = Aabb::new(Vec3::ZERO, ROOM);
    let mut map = RayMap::new(&store, bounds, RayMapSettings::DEFAULT);
    let boxes: Vec<Aabb> = (0..8)
        .map(|i| {
            let lo = Vec3::new(0.3 + 0.35 * i as f32, 0.0, 1.0 + 0.3 * i as f32);
            Aabb::new(lo, lo + Vec3::ONE)
        })
        .collect();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let mut scratch = raymap::raymap::QueryScratch::new();
    let mut keys = Vec::new();
    let mut found = 0;
    one.install(|| {
        for b in &boxes {
            map.rays_in_box(&store, *b, &mut scratch, &mut keys);
            found += keys.len();
        }
    });
    eprintln!(
        "raymap_box: {} rays, {} references in {} nodes; {found} rays found in 8 boxes",
        store.ray_count(),
        map.reference_count(),
        map.node_count()
    );
    let mut group = c.benchmark_group("raymap_box");
    group.sample_size(20).throughput(Throughput::Elements(8));
    group.bench_function("rays_in_box", |b| {
        b.iter(|| {
            one.install(|| {
                let mut n = 0;
                for bx in &boxes {
                    map.rays_in_box_frozen(&store, *bx, &mut scratch, &mut keys);
                    n += keys.len();
                }
                black_box(n)
            })
        });
    });
    group.finish();
}

criterion_group!(benches, bench_knn, bench_box);
criterion_main!(benches);
