//! The baselines against brute-force scans: the photon map (Jensen and kiddo) over photon
//! hits, the ray cache over ray plane crossings, cache hits on coherent query sequences,
//! LRU eviction, and the `NeighbourSearch` adapters against the direct APIs (including
//! the ray map, which a ray cache clipped to the same root box must match exactly).
//!
//! Scene: rays between random points on the walls of the box room [0, 4] × [0, 3] × [0, 4]
//! (metres), one in ten escaping through a wall; queries at random points on the walls and
//! the floor with inward normals. Everything is seeded.

use glam::Vec3;
use raymap::baseline::{
    JensenPhotonMap, KiddoPhotonMap, NeighbourSearch, PhotonMap, PhotonMapKind, PhotonMapSearch,
    PhotonScratch, RayCache, RayCacheSettings, RayMapSearch, collect_photons,
};
use raymap::color::Rgb;
use raymap::math::Aabb;
use raymap::paths::{PathStore, RayFlags, RayKey, StoredRay};
use raymap::raymap::{
    Domain, KnnQuery, KnnState, Metric, Neighbor, QueryScratch, RangeQuery, RayMap, RayMapSettings,
};
use raymap::sampling::{CounterRng, Domain as RngDomain};
use slotmap::Key;

// ---------------------------------------------------------------------------------------
// Scene and queries
// ---------------------------------------------------------------------------------------

const ROOM: Vec3 = Vec3::new(4.0, 3.0, 4.0);

fn room() -> Aabb {
    Aabb::new(Vec3::ZERO, ROOM)
}

fn rng(stream: u64) -> CounterRng {
    CounterRng::new(RngDomain::Misc, 0xba5e, stream, 0)
}

/// A point on wall `w` (0..6: x = 0, x = 4, y = 0 (floor), y = 3, z = 0, z = 4) and the
/// wall's inward unit normal.
fn on_wall(r: &mut CounterRng, w: usize) -> (Vec3, Vec3) {
    let mut p = ROOM * Vec3::new(r.next_f32(), r.next_f32(), r.next_f32());
    let axis = w / 2;
    let high = w % 2 == 1;
    p[axis] = if high { ROOM[axis] } else { 0.0 };
    let mut n = Vec3::ZERO;
    n[axis] = if high { -1.0 } else { 1.0 };
    (p, n)
}

fn ray(origin: Vec3, dir: Vec3, length: f32) -> StoredRay {
    StoredRay {
        origin,
        dir,
        length,
        power: Rgb::WHITE,
        path: 0,
        end_instance: if length.is_finite() {
            0
        } else {
            StoredRay::ESCAPED
        },
        bounce: 0,
        flags: RayFlags::default(),
    }
}

/// `n` rays in paths of up to 4: segments between points on two different walls, and
/// one in ten escaping outwards from its wall point.
fn store(n: usize, stream: u64) -> PathStore {
    let mut r = rng(stream);
    let mut s = PathStore::default();
    let mut path = Vec::new();
    for i in 0..n {
        let w = (r.next_f32() * 6.0) as usize % 6;
        let (a, na) = on_wall(&mut r, w);
        if r.next_f32() < 0.1 {
            // Escaping: any direction out of the room's side of the wall.
            let mut d = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 2.0 - 1.0;
            if d.dot(na) > 0.0 {
                d = -d;
            }
            path.push(ray(a, d.normalize(), f32::INFINITY));
        } else {
            let w2 = (w + 1 + (r.next_f32() * 5.0) as usize % 5) % 6;
            let (b, _) = on_wall(&mut r, w2);
            let len = (b - a).length();
            path.push(ray(a, (b - a) / len, len));
        }
        if path.len() == 4 || i + 1 == n {
            s.push_path(0, path.drain(..));
        }
    }
    s
}

/// Random points on the walls and (half of them) the floor, with inward normals.
fn query_points(count: usize, stream: u64) -> Vec<(Vec3, Vec3)> {
    let mut r = rng(stream);
    (0..count)
        .map(|i| {
            let w = if i % 2 == 0 {
                2
            } else {
                (r.next_f32() * 6.0) as usize % 6
            };
            on_wall(&mut r, w)
        })
        .collect()
}

fn id(k: RayKey) -> u64 {
    k.data().as_ffi()
}

// ---------------------------------------------------------------------------------------
// Oracles
// ---------------------------------------------------------------------------------------

/// Photon hits ranked by `(d², key)`: the k nearest front-side ones within `max`.
fn brute_photons(store: &PathStore, q: &KnnQuery) -> Vec<Neighbor> {
    let mut all: Vec<(f32, RayKey)> = store
        .rays()
        .filter_map(|(k, r)| {
            let p = r.origin + r.dir * r.length;
            if !r.length.is_finite() || (q.front_side && r.dir.dot(q.normal) >= 0.0) {
                return None;
            }
            let d2 = (p - q.point).length_squared();
            (d2.sqrt() <= q.max_distance).then_some((d2, k))
        })
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(id(a.1).cmp(&id(b.1))));
    all.truncate(q.k);
    all.into_iter()
        .map(|(d2, key)| Neighbor {
            key,
            distance: d2.sqrt(),
        })
        .collect()
}

/// Where the ray crosses the plane through `x` with normal `n`, within `[0, length]`, as
/// the distance from `x`.
fn plane_crossing(r: &StoredRay, x: Vec3, n: Vec3) -> Option<f32> {
    let dn = r.dir.dot(n);
    if dn == 0.0 {
        return None;
    }
    let t = (x - r.origin).dot(n) / dn;
    (t >= 0.0 && t <= r.length).then(|| (r.origin + r.dir * t - x).length())
}

/// Rays by tangent-plane distance, front side only: all of them, sorted by
/// `(distance, key)`.
fn brute_crossings(store: &PathStore, x: Vec3, n: Vec3) -> Vec<Neighbor> {
    let mut all: Vec<Neighbor> = store
        .rays()
        .filter(|(_, r)| r.dir.dot(n) < 0.0)
        .filter_map(|(key, r)| plane_crossing(r, x, n).map(|distance| Neighbor { key, distance }))
        .collect();
    all.sort_by(|a, b| {
        a.distance
            .total_cmp(&b.distance)
            .then(id(a.key).cmp(&id(b.key)))
    });
    all
}

fn sorted_keys(v: &[Neighbor]) -> Vec<u64> {
    let mut k: Vec<u64> = v.iter().map(|nb| id(nb.key)).collect();
    k.sort_unstable();
    k
}

// ---------------------------------------------------------------------------------------
// Photon map
// ---------------------------------------------------------------------------------------

#[test]
fn photon_map_knn_equals_brute_force_over_hits() {
    let s = store(20_000, 1);
    let maps = [
        PhotonMap::build(&s, PhotonMapKind::Jensen),
        PhotonMap::build(&s, PhotonMapKind::Kiddo),
    ];
    assert_eq!(maps[0].len(), collect_photons(&s).len());
    let (mut scratch, mut out) = (PhotonScratch::new(), Vec::new());
    for (qi, (x, n)) in query_points(40, 2).into_iter().enumerate() {
        for k in [1, 10, 50] {
            let mut q = KnnQuery::surface(x, n, Metric::TangentPlane, k);
            // Every fourth query with a distance limit, every fifth without the side rule.
            if qi % 4 == 1 {
                q.max_distance = 0.08;
            }
            if qi % 5 == 2 {
                q.front_side = false;
            }
            let expect = brute_photons(&s, &q);
            for map in &maps {
                map.knn(&q, &mut scratch, &mut out);
                assert_eq!(out, expect, "{:?}, query {qi}, k = {k}", map.kind());
            }
            if q.max_distance.is_infinite() {
                assert_eq!(expect.len(), k, "k front-side photons, not fewer");
            }
        }
    }
}

#[test]
fn photon_map_range_equals_brute_force_ball() {
    let s = store(20_000, 3);
    let maps = [
        PhotonMap::build(&s, PhotonMapKind::Jensen),
        PhotonMap::build(&s, PhotonMapKind::Kiddo),
    ];
    let mut out = Vec::new();
    for (x, n) in query_points(30, 4) {
        for front in [true, false] {
            let r = 0.15;
            let q = KnnQuery {
                front_side: front,
                max_distance: r,
                ..KnnQuery::surface(x, n, Metric::TangentPlane, usize::MAX)
            };
            let expect = brute_photons(&s, &q);
            for map in &maps {
                map.range(x, n, r, front, &mut out);
                assert_eq!(sorted_keys(&out), sorted_keys(&expect), "{:?}", map.kind());
            }
        }
    }
}

#[test]
fn jensen_map_is_a_dense_heap_order_kd_tree() {
    let s = store(5_000, 5);
    let map = JensenPhotonMap::new(collect_photons(&s));
    map.validate().unwrap();
    // Heap order: the root's axis is the largest extent of the photon box (x or z here).
    assert_ne!(map.split_axis(1), 1);
    let kiddo = KiddoPhotonMap::new(collect_photons(&s));
    assert_eq!(map.len(), kiddo.len());
    assert!(map.memory_bytes() > 0 && kiddo.memory_bytes() > 0);
}

// ---------------------------------------------------------------------------------------
// Ray cache
// ---------------------------------------------------------------------------------------

#[test]
fn ray_cache_knn_and_range_equal_brute_force_crossings() {
    let s = store(20_000, 6);
    let mut cache = RayCache::new(RayCacheSettings {
        cache_radius: 0.1,
        ..RayCacheSettings::default()
    });
    let mut out = Vec::new();
    for (qi, (x, n)) in query_points(40, 7).into_iter().enumerate() {
        let all = brute_crossings(&s, x, n);
        for k in [1, 10, 50] {
            let mut q = KnnQuery::surface(x, n, Metric::TangentPlane, k);
            if qi % 4 == 3 {
                q.max_distance = 0.05;
            }
            cache.knn(&s, &q, &mut out);
            let expect: Vec<Neighbor> = all
                .iter()
                .filter(|nb| nb.distance <= q.max_distance)
                .take(k)
                .copied()
                .collect();
            assert_eq!(out, expect, "query {qi}, k = {k}");
            if q.max_distance.is_infinite() {
                assert_eq!(out.len(), k);
            }
        }
        for r in [0.02, 0.1, 0.4] {
            cache.range_disc(&s, x, n, r, true, &mut out);
            let expect: Vec<Neighbor> = all.iter().filter(|nb| nb.distance <= r).copied().collect();
            assert_eq!(
                sorted_keys(&out),
                sorted_keys(&expect),
                "query {qi}, r = {r}"
            );
        }
    }
    assert!(cache.sphere_count() <= 64);
}

#[test]
fn coherent_queries_hit_the_cache_and_stay_exact() {
    let s = store(20_000, 8);
    let mut cache = RayCache::new(RayCacheSettings {
        cache_radius: 0.25,
        ..RayCacheSettings::default()
    });
    let mut out = Vec::new();
    // A walk across the floor in 2 cm steps.
    let steps = 150;
    for i in 0..steps {
        let t = i as f32 / steps as f32;
        let x = Vec3::new(0.5 + 3.0 * t, 0.0, 1.0 + t);
        let q = KnnQuery::surface(x, Vec3::Y, Metric::TangentPlane, 10);
        cache.knn(&s, &q, &mut out);
        let expect: Vec<Neighbor> = brute_crossings(&s, x, Vec3::Y)
            .into_iter()
            .take(10)
            .collect();
        assert_eq!(out, expect, "step {i}");
        cache.range_disc(&s, x, Vec3::Y, 0.05, true, &mut out);
        let expect: Vec<Neighbor> = brute_crossings(&s, x, Vec3::Y)
            .into_iter()
            .filter(|nb| nb.distance <= 0.05)
            .collect();
        assert_eq!(sorted_keys(&out), sorted_keys(&expect), "step {i}");
    }
    let st = cache.stats();
    eprintln!("coherent walk: {st:?}");
    assert_eq!(st.queries, 2 * steps as u64);
    assert!(
        st.hit_rate() > 0.8,
        "coherent walk should mostly hit: {st:?}"
    );
    assert_eq!(st.queries - st.hits, st.spheres_created - st.grows);
}

#[test]
fn tiny_lru_cache_and_other_metrics_stay_exact() {
    let s = store(8_000, 9);
    let mut cache = RayCache::new(RayCacheSettings {
        capacity: 2,
        cache_radius: 0.05,
        margin: 0.0,
        ..RayCacheSettings::default()
    });
    let mut out = Vec::new();
    for (i, (x, n)) in query_points(30, 10).into_iter().enumerate() {
        // Segment metric over [0, length] (∞ for escaping rays), front side; every other
        // query over the whole segment, the others over its part in front of the surface
        // (the half-ball).
        let half_space = i % 2 == 0;
        let q = KnnQuery {
            half_space,
            ..KnnQuery::surface(x, n, Metric::Segment, 10)
        };
        cache.knn(&s, &q, &mut out);
        let mut all: Vec<(f32, u64)> = s
            .rays()
            .filter(|(_, r)| r.dir.dot(n) < 0.0)
            .filter_map(|(k, r)| {
                let mut end = r.length;
                if half_space {
                    // Moving towards the surface: the front part ends at the crossing.
                    let a = (r.origin - x).dot(n);
                    if a < 0.0 {
                        return None;
                    }
                    end = end.min(-a / r.dir.dot(n));
                }
                let t = (x - r.origin).dot(r.dir).clamp(0.0, end);
                Some(((r.origin + r.dir * t - x).length(), id(k)))
            })
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let got: Vec<(f32, u64)> = out.iter().map(|nb| (nb.distance, id(nb.key))).collect();
        assert_eq!(
            got,
            all[..10].to_vec(),
            "query {i}, half space {half_space}"
        );
        assert!(cache.sphere_count() <= 2);
    }
    assert!(cache.stats().evictions > 0);
}

// ---------------------------------------------------------------------------------------
// The query trait
// ---------------------------------------------------------------------------------------

#[test]
fn trait_adapters_agree_with_direct_apis() {
    let s = store(20_000, 11);
    let settings = RayMapSettings::default();
    let mut direct_map = RayMap::new(&s, room(), settings);
    let (mut state, mut scratch) = (KnnState::new(), QueryScratch::new());
    let mut direct_cache = RayCache::default();
    let direct_photons = [
        PhotonMap::build(&s, PhotonMapKind::Jensen),
        PhotonMap::build(&s, PhotonMapKind::Kiddo),
    ];
    let mut ps = PhotonScratch::new();
    let mut searches: Vec<Box<dyn NeighbourSearch>> = vec![
        Box::new(RayMapSearch::new(RayMap::new(&s, room(), settings))),
        Box::new(RayCache::default()),
        Box::new(PhotonMapSearch::build(&s, PhotonMapKind::Jensen)),
        Box::new(PhotonMapSearch::build(&s, PhotonMapKind::Kiddo)),
    ];
    let names: Vec<&str> = searches.iter().map(|x| x.name()).collect();
    assert_eq!(
        names,
        [
            "ray map",
            "ray cache",
            "photon map (jensen)",
            "photon map (kiddo)"
        ]
    );
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for (x, n) in query_points(20, 12) {
        let q = KnnQuery::surface(x, n, Metric::TangentPlane, 20);
        for (i, search) in searches.iter_mut().enumerate() {
            search.knn(&s, &q, &mut a);
            search.range_disc(&s, x, n, 0.1, true, &mut b);
            let (mut a2, mut b2) = (Vec::new(), Vec::new());
            match i {
                0 => {
                    direct_map.knn(&s, &q, &mut state, &mut a2);
                    let rq = RangeQuery::front(Domain::Disc { x, n, r: 0.1 });
                    direct_map.range(&s, &rq, &mut scratch, &mut b2);
                }
                1 => {
                    direct_cache.knn(&s, &q, &mut a2);
                    direct_cache.range_disc(&s, x, n, 0.1, true, &mut b2);
                }
                _ => {
                    let m = &direct_photons[i - 2];
                    m.knn(&q, &mut ps, &mut a2);
                    m.range(x, n, 0.1, true, &mut b2);
                }
            }
            assert_eq!(a, a2, "{} knn", names[i]);
            assert_eq!(a.len(), 20);
            assert!(!b.is_empty() || i >= 2, "{} range finds rays", names[i]);
            assert_eq!(sorted_keys(&b), sorted_keys(&b2), "{} range", names[i]);
        }
    }
    assert!(searches.iter().all(|x| x.memory_bytes() > 0));
}

#[test]
fn ray_cache_clipped_to_the_root_box_matches_the_ray_map() {
    // With the map's root box and extension, the cache indexes exactly what the map
    // indexes, so both give the same answers (and the same distances, bit for bit).
    let s = store(20_000, 13);
    for extension in [0.0, 0.2] {
        let settings = RayMapSettings {
            extension,
            ..RayMapSettings::default()
        };
        let mut map = RayMapSearch::new(RayMap::new(&s, room(), settings));
        let mut cache = RayCache::new(RayCacheSettings {
            extension,
            clip: Some(room()),
            ..RayCacheSettings::default()
        });
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (x, n) in query_points(30, 14) {
            for metric in [Metric::TangentPlane, Metric::Segment, Metric::Line] {
                let q = KnnQuery::surface(x, n, metric, 50);
                map.knn(&s, &q, &mut a);
                cache.knn(&s, &q, &mut b);
                assert_eq!(a, b, "{metric:?}, extension {extension}");
            }
            map.range_disc(&s, x, n, 0.1, true, &mut a);
            cache.range_disc(&s, x, n, 0.1, true, &mut b);
            assert_eq!(sorted_keys(&a), sorted_keys(&b));
        }
    }
}
