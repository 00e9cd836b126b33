//! Coherent k = 50 surface queries through [`NeighbourSearch`]: the photon map (Jensen's
//! heap-order tree vs kiddo), the Lastra ray cache and the ray map, on the same queries.
//!
//! Data: ≈200k rays of random light paths in the box room [0, 4] × [0, 3] × [0, 4] m
//! (a 1 m² ceiling light, diffuse bounces with albedo 0.6 and Russian roulette, a window
//! in the x = 4 wall through which rays escape). Queries: a 32 × 32 serpentine grid of
//! floor points (normal +y), k = 50, tangent-plane metric (Euclidean hit distance for the
//! photon map), front side only. One iteration = one sweep of 1024 queries.
//!
//! - `sweep/photon_map_*`: built once; the sweep only.
//! - `sweep/ray_cache`: the cache is cleared before each sweep, so every sweep pays its
//!   sphere scans (the hit rate is printed).
//! - `sweep/ray_map_warm`: the lazy tree refined by earlier sweeps; coherent kNN.
//! - `sweep/ray_map_cold`: a fresh map per sweep (root leaf + lazy splits included).
//! - `build/*`: photon-map construction.
//!
//! Printed first: the ray-map/ray-cache and Jensen/kiddo cross-checks, the ray cache's
//! hit rate, its sensitivity to `cache_radius`, and each structure's memory.
//!
//! `cargo bench --bench baseline_query -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::time::Instant;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};

use raymap::baseline::{
    NeighbourSearch, PhotonMap, PhotonMapKind, PhotonMapSearch, RayCache, RayCacheSettings,
    RayMapSearch, collect_photons,
};
use raymap::color::Rgb;
use raymap::math::{Aabb, Vec3};
use raymap::paths::{PathStore, RayFlags, StoredRay};
use raymap::raymap::{KnnQuery, Metric, Neighbor, RayMap, RayMapSettings};
use raymap::sampling::{CounterRng, Domain, sample_uniform_sphere};

const ROOM: Vec3 = Vec3::new(4.0, 3.0, 4.0);
const TARGET_RAYS: usize = 200_000;
const GRID: usize = 32;
const K: usize = 50;

fn room() -> Aabb {
    Aabb::new(Vec3::ZERO, ROOM)
}

/// Where a ray from `o` (inside the room) along `d` leaves it: distance and the inward
/// normal of the wall it hits.
fn exit(o: Vec3, d: Vec3) -> (f32, Vec3) {
    let mut best = (f32::INFINITY, Vec3::ZERO);
    for a in 0..3 {
        if d[a] == 0.0 {
            continue;
        }
        let wall = if d[a] > 0.0 { ROOM[a] } else { 0.0 };
        let t = ((wall - o[a]) / d[a]).max(0.0);
        if t < best.0 {
            let mut n = Vec3::ZERO;
            n[a] = if d[a] > 0.0 { -1.0 } else { 1.0 };
            best = (t, n);
        }
    }
    best
}

/// A cosine-distributed direction around the unit normal `n`.
fn cosine(rng: &mut CounterRng, n: Vec3) -> Vec3 {
    (n + sample_uniform_sphere(rng.next_2d())).normalize_or(n)
}

/// Light paths until the store holds at least `target` rays.
fn light_paths(target: usize) -> PathStore {
    let mut store = PathStore::with_capacity(target / 2, target + 16);
    let mut path = Vec::new();
    let mut i = 0u64;
    while store.ray_count() < target {
        let mut rng = CounterRng::new(Domain::Misc, 7, i, 0);
        i += 1;
        // Emit from the ceiling light, cosine-distributed downwards.
        let mut o = Vec3::new(1.5 + rng.next_f32(), ROOM.y, 1.5 + rng.next_f32());
        let mut d = cosine(&mut rng, -Vec3::Y);
        for bounce in 0..8 {
            let (t, n) = exit(o, d);
            let hit = o + d * t;
            // Rays through the window (x = 4, 1 < y < 2, 1 < z < 3) escape.
            let window = n.x < 0.0 && (1.0..2.0).contains(&hit.y) && (1.0..3.0).contains(&hit.z);
            path.push(StoredRay {
                origin: o,
                dir: d,
                length: if window { f32::INFINITY } else { t },
                power: Rgb::splat(1.0 / (1 + bounce) as f32),
                path: 0,
                end_instance: if window { StoredRay::ESCAPED } else { 0 },
                bounce: 0,
                flags: RayFlags::default(),
            });
            // Russian roulette with albedo 0.6.
            if window || rng.next_f32() > 0.6 {
                break;
            }
            o = hit;
            d = cosine(&mut rng, n);
        }
        store.push_path(0, path.drain(..));
    }
    store
}

/// The 32 × 32 floor grid in serpentine order (neighbouring queries are neighbours).
fn floor_queries() -> Vec<KnnQuery> {
    let step = 3.8 / (GRID - 1) as f32;
    let mut qs = Vec::with_capacity(GRID * GRID);
    for i in 0..GRID {
        for j in 0..GRID {
            let j = if i % 2 == 0 { j } else { GRID - 1 - j };
            let x = Vec3::new(0.1 + i as f32 * step, 0.0, 0.1 + j as f32 * step);
            qs.push(KnnQuery::surface(x, Vec3::Y, Metric::TangentPlane, K));
        }
    }
    qs
}

/// One sweep through the trait; returns a checksum of the k-th distances.
fn sweep(
    s: &mut dyn NeighbourSearch,
    store: &PathStore,
    qs: &[KnnQuery],
    out: &mut Vec<Neighbor>,
) -> f32 {
    let mut sum = 0.0;
    for q in qs {
        s.knn(store, black_box(q), out);
        sum += out.last().map_or(0.0, |nb| nb.distance);
    }
    sum
}

fn cache_settings() -> RayCacheSettings {
    RayCacheSettings {
        clip: Some(room()),
        ..RayCacheSettings::default()
    }
}

fn bench(c: &mut Criterion) {
    let store = light_paths(TARGET_RAYS);
    let qs = floor_queries();
    let photons = collect_photons(&store);
    let mut out = Vec::new();

    // Set up every structure and check the ray structures agree on one sweep.
    let mut jensen = PhotonMapSearch::build(&store, PhotonMapKind::Jensen);
    let mut kiddo = PhotonMapSearch::build(&store, PhotonMapKind::Kiddo);
    let mut cache = RayCache::new(cache_settings());
    let mut map = RayMapSearch::new(RayMap::new(&store, room(), RayMapSettings::default()));
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let t = Instant::now();
    for q in &qs {
        map.knn(&store, q, &mut a);
        cache.knn(&store, q, &mut b);
        assert_eq!(a, b, "ray map and ray cache disagree");
        jensen.knn(&store, q, &mut a);
        kiddo.knn(&store, q, &mut b);
        assert_eq!(a, b, "photon maps disagree");
    }
    eprintln!(
        "{} rays, {} paths, {} photons; cross-check sweep {:.2} s",
        store.ray_count(),
        store.path_count(),
        photons.len(),
        t.elapsed().as_secs_f64()
    );
    cache.clear();
    cache.reset_stats();
    sweep(&mut cache, &store, &qs, &mut out);
    let st = cache.stats();
    eprintln!(
        "ray cache sweep: hit rate {:.1} % ({} of {} queries), {} spheres created ({} grows), \
         {} evictions, {:.0} rays tested per query, {:.1} M rays scanned",
        100.0 * st.hit_rate(),
        st.hits,
        st.queries,
        st.spheres_created,
        st.grows,
        st.evictions,
        st.rays_tested as f64 / st.queries as f64,
        st.rays_scanned as f64 * 1e-6
    );
    // Cache radius sensitivity (one cold sweep each, outside criterion).
    for cache_radius in [0.1, 0.25, 0.5] {
        let mut c = RayCache::new(RayCacheSettings {
            cache_radius,
            ..cache_settings()
        });
        let t = Instant::now();
        sweep(&mut c, &store, &qs, &mut out);
        let st = c.stats();
        eprintln!(
            "ray cache, cache_radius {cache_radius} m: sweep {:.0} ms, hit rate {:.1} %, \
             {:.0} rays tested per query",
            t.elapsed().as_secs_f64() * 1e3,
            100.0 * st.hit_rate(),
            st.rays_tested as f64 / st.queries as f64
        );
    }
    for s in [&jensen as &dyn NeighbourSearch, &kiddo, &cache, &map] {
        eprintln!("{:>20}: {:.1} MB", s.name(), s.memory_bytes() as f64 * 1e-6);
    }

    let mut g = c.benchmark_group("sweep");
    g.throughput(Throughput::Elements(qs.len() as u64));
    g.sample_size(10);
    g.bench_function("photon_map_jensen", |bch| {
        bch.iter(|| sweep(&mut jensen, &store, &qs, &mut out))
    });
    g.bench_function("photon_map_kiddo", |bch| {
        bch.iter(|| sweep(&mut kiddo, &store, &qs, &mut out))
    });
    g.bench_function("ray_cache", |bch| {
        bch.iter(|| {
            cache.clear();
            sweep(&mut cache, &store, &qs, &mut out)
        })
    });
    g.bench_function("ray_map_warm", |bch| {
        bch.iter(|| sweep(&mut map, &store, &qs, &mut out))
    });
    g.bench_function("ray_map_cold", |bch| {
        bch.iter_batched(
            || RayMapSearch::new(RayMap::new(&store, room(), RayMapSettings::default())),
            |mut m| sweep(&mut m, &store, &qs, &mut out),
            BatchSize::LargeInput,
        )
    });
    g.finish();

    let mut g = c.benchmark_group("build");
    g.throughput(Throughput::Elements(photons.len() as u64));
    g.sample_size(10);
    for kind in [PhotonMapKind::Jensen, PhotonMapKind::Kiddo] {
        g.bench_function(format!("photon_map_{kind:?}").to_lowercase(), |bch| {
            bch.iter_batched(
                || photons.clone(),
                |p| PhotonMap::from_photons(p, kind),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
