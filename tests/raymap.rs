//! The ray map against a brute-force scan: every range domain and kNN metric, lazy vs
//! eager vs frozen, tiny memory budgets with LRU collapse, coherent warm starts,
//! insert/remove sequences, stale keys, the front-side option and ray extension.
//!
//! The oracle recomputes every predicate in f64 and classifies each ray as surely in,
//! surely out, or borderline (within a rounding-error estimate of the domain boundary);
//! only borderline rays may differ between the map and the oracle.

use std::collections::{HashMap, HashSet};

use glam::{DVec3, Vec3};
use raymap::color::Rgb;
use raymap::math::Aabb;
use raymap::paths::{PathStore, RayFlags, RayKey, StoredRay};
use raymap::raymap::{
    CandidateSet, DEFAULT_BUDGET_FACTOR, DEFAULT_BUDGET_FLOOR_BYTES, Domain, KnnQuery, KnnState,
    Metric, NODE_BYTES, Neighbor, QueryScratch, REF_BYTES, RangeQuery, RayMap, RayMapSettings,
};
use raymap::sampling::{CounterRng, Domain as RngDomain, sample_uniform_sphere};

// ---------------------------------------------------------------------------------------
// Scene generation
// ---------------------------------------------------------------------------------------

fn bounds() -> Aabb {
    Aabb::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(4.0, 3.0, 4.0))
}

fn rng(stream: u64) -> CounterRng {
    CounterRng::new(RngDomain::Misc, 0x5eed, stream, 0)
}

fn stored(origin: Vec3, dir: Vec3, length: f32) -> StoredRay {
    StoredRay {
        origin,
        dir: dir.normalize(),
        length,
        power: Rgb::WHITE,
        path: 0,
        end_instance: 0,
        bounce: 0,
        flags: RayFlags::default(),
    }
}

fn point_in(r: &mut CounterRng, b: &Aabb) -> Vec3 {
    b.min + (b.max - b.min) * Vec3::new(r.next_f32(), r.next_f32(), r.next_f32())
}

fn unit(r: &mut CounterRng) -> Vec3 {
    sample_uniform_sphere(r.next_2d())
}

/// Points the special rays are aimed at; the queries use them too.
fn hot_points() -> Vec<Vec3> {
    vec![
        Vec3::new(1.0, 0.5, 1.0),
        Vec3::new(2.0, 1.5, 2.0),
        Vec3::new(3.2, 2.1, 0.7),
        Vec3::new(0.4, 2.6, 3.5),
    ]
}

/// One random ray of a mix of kinds (ordinary, escaping, very short, grazing the axis
/// planes, through a hot point, ending short of a hot point, entering from outside).
fn random_ray(r: &mut CounterRng) -> StoredRay {
    let b = bounds();
    let hot = hot_points();
    let kind = (r.next_f32() * 10.0) as u32;
    let pick = hot[(r.next_f32() * hot.len() as f32) as usize % hot.len()];
    match kind {
        // Escaping ray.
        0 => stored(point_in(r, &b), unit(r), f32::INFINITY),
        // Very short ray.
        1 => stored(point_in(r, &b), unit(r), 1e-3 + r.next_f32() * 1e-2),
        // Grazing an axis plane (almost perpendicular to one axis).
        2 => {
            let mut d = unit(r);
            let a = (r.next_f32() * 3.0) as usize % 3;
            d[a] = (r.next_f32() - 0.5) * 2e-3;
            stored(point_in(r, &b), d, 0.5 + 2.0 * r.next_f32())
        }
        // Through a hot point.
        3 => {
            let d = unit(r);
            let back = 0.2 + r.next_f32();
            stored(pick - d * back, d, back + 0.1 + r.next_f32())
        }
        // Aimed at a hot point but ending before it (closest point beyond the end).
        4 => {
            let d = unit(r);
            let back = 0.3 + r.next_f32();
            stored(
                pick - d * back + unit(r) * 0.05,
                d,
                back * r.next_f32() * 0.9,
            )
        }
        // Entering the box from outside.
        5 => {
            let o = point_in(r, &b) + unit(r) * 3.0;
            let d = (point_in(r, &b) - o).normalize();
            stored(o, d, 2.0 + 4.0 * r.next_f32())
        }
        // Ordinary segment.
        _ => stored(point_in(r, &b), unit(r), 0.05 + 2.5 * r.next_f32()),
    }
}

/// A store of `paths` photon paths with 1..=5 random rays each.
fn random_store(seed: u64, paths: usize) -> PathStore {
    let mut store = PathStore::default();
    let mut r = rng(seed);
    for _ in 0..paths {
        let n = 1 + (r.next_f32() * 5.0) as usize;
        let rays: Vec<StoredRay> = (0..n).map(|_| random_ray(&mut r)).collect();
        store.push_path(0, rays);
    }
    store
}

fn settings(extension: f32) -> RayMapSettings {
    RayMapSettings {
        max_leaf_rays: 8,
        extension,
        ..RayMapSettings::default()
    }
}

// ---------------------------------------------------------------------------------------
// The f64 oracle
// ---------------------------------------------------------------------------------------

/// What the oracle says about one ray.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Class {
    In(f64),
    Out,
    /// Within rounding error of the boundary: either answer is right.
    Maybe(f64),
}

impl Class {
    fn distance(self) -> Option<f64> {
        match self {
            Class::In(d) | Class::Maybe(d) => Some(d),
            Class::Out => None,
        }
    }
}

/// Margin of the f32 computations, metres.
const EPS: f64 = 2e-5;

struct Ray64 {
    o: DVec3,
    d: DVec3,
    t0: f64,
    t1: f64,
}

fn ray64(map: &RayMap, ray: &StoredRay) -> Option<Ray64> {
    let (t0, t1) = map.indexed_interval(ray)?;
    Some(Ray64 {
        o: ray.origin.as_dvec3(),
        d: ray.dir.as_dvec3(),
        t0: f64::from(t0),
        t1: f64::from(t1),
    })
}

impl Ray64 {
    fn at(&self, t: f64) -> DVec3 {
        self.o + self.d * t
    }

    /// Distance from x to the segment over [ta, tb].
    fn seg_dist(&self, x: DVec3, ta: f64, tb: f64) -> f64 {
        let t = (x - self.o).dot(self.d).clamp(ta, tb);
        (self.at(t) - x).length()
    }

    /// Front-side class of the ray for normal n: Some(true) = front, None = borderline.
    fn front(&self, n: Vec3) -> Option<bool> {
        let dn = self.d.dot(n.as_dvec3());
        if dn.abs() < 1e-6 {
            None
        } else {
            Some(dn < 0.0)
        }
    }
}

/// Combines a "surely in" test and a "surely out" test into a class.
fn classify(sure_in: bool, maybe_in: bool, d: f64) -> Class {
    if sure_in {
        Class::In(d)
    } else if maybe_in {
        Class::Maybe(d)
    } else {
        Class::Out
    }
}

/// Applies the front-side rule to a class.
fn with_front(c: Class, front: Option<bool>, enabled: bool) -> Class {
    if !enabled {
        return c;
    }
    match (front, c) {
        (_, Class::Out) | (Some(false), _) => Class::Out,
        (Some(true), c) => c,
        (None, Class::In(d) | Class::Maybe(d)) => Class::Maybe(d),
    }
}

/// The plane crossing: (distance, t-margin tolerance) if the ray is not parallel.
fn plane_crossing(r: &Ray64, x: DVec3, n: DVec3) -> Option<(f64, f64, f64)> {
    let dn = r.d.dot(n);
    if dn.abs() < 1e-12 {
        return None;
    }
    let t = (x - r.o).dot(n) / dn;
    let tol = EPS * (1.0 + t.abs()) / dn.abs() + EPS;
    Some((t, (r.at(t) - x).length(), tol))
}

fn disc_class(r: &Ray64, x: Vec3, n: Vec3, rad: f32) -> Class {
    let (x, n, rad) = (x.as_dvec3(), n.as_dvec3(), f64::from(rad));
    let Some((t, d, tol)) = plane_crossing(r, x, n) else {
        return Class::Out;
    };
    let sure = t >= r.t0 + tol && t <= r.t1 - tol && d <= rad - tol;
    let maybe = t >= r.t0 - tol && t <= r.t1 + tol && d <= rad + tol;
    classify(sure, maybe, d)
}

fn tangent_class(r: &Ray64, x: Vec3, n: Vec3) -> Class {
    disc_class(r, x, n, f32::INFINITY)
}

/// The ray's indexed interval clipped to the front half-space of the plane through x with
/// normal n shifted by `off` along n (`off > 0` shrinks it, `off < 0` grows it).
fn front_interval(r: &Ray64, x: DVec3, n: DVec3, off: f64) -> Option<(f64, f64)> {
    let a = (r.o - x).dot(n) - off;
    let b = r.d.dot(n);
    let (mut ta, mut tb) = (r.t0, r.t1);
    if b.abs() < 1e-15 {
        if a < 0.0 {
            return None;
        }
    } else if b > 0.0 {
        ta = ta.max(-a / b);
    } else {
        tb = tb.min(-a / b);
    }
    (ta <= tb).then_some((ta, tb))
}

/// Whether the segment meets the half-ball of radius `rad` shifted by `off` along n.
fn meets_half_ball(r: &Ray64, x: DVec3, n: DVec3, rad: f64, off: f64) -> bool {
    front_interval(r, x, n, off).is_some_and(|(ta, tb)| r.seg_dist(x, ta, tb) <= rad)
}

/// The segment metric measured on the front part only (`KnnQuery::half_space`).
fn front_segment_class(r: &Ray64, x: Vec3, n: Vec3) -> Class {
    let (x, n) = (x.as_dvec3(), n.as_dvec3());
    let Some((ta, tb)) = front_interval(r, x, n, 0.0).or(front_interval(r, x, n, -EPS)) else {
        return Class::Out;
    };
    let d = r.seg_dist(x, ta, tb);
    let sure = front_interval(r, x, n, EPS).is_some();
    classify(sure, true, d)
}

/// The line metric with its foot on the front part only (`KnnQuery::half_space`).
fn front_line_class(r: &Ray64, x: Vec3, n: Vec3) -> Class {
    let (x64, n64) = (x.as_dvec3(), n.as_dvec3());
    let t = (x64 - r.o).dot(r.d);
    let d = (x64 - r.at(t)).length();
    let sure =
        front_interval(r, x64, n64, EPS).is_some_and(|(ta, tb)| t >= ta + EPS && t <= tb - EPS);
    let maybe =
        front_interval(r, x64, n64, -EPS).is_some_and(|(ta, tb)| t >= ta - EPS && t <= tb + EPS);
    classify(sure, maybe, d)
}

fn hemisphere_class(r: &Ray64, x: Vec3, n: Vec3, rad: f32) -> Class {
    let (x, n, rad) = (x.as_dvec3(), n.as_dvec3(), f64::from(rad));
    // The distance is measured over the part in front of the plane.
    let Some((ta, tb)) = front_interval(r, x, n, 0.0).or(front_interval(r, x, n, -EPS)) else {
        return Class::Out;
    };
    let d = r.seg_dist(x, ta, tb);
    let sure = meets_half_ball(r, x, n, rad - EPS, EPS);
    let maybe = meets_half_ball(r, x, n, rad + EPS, -EPS);
    classify(sure, maybe, d)
}

fn sphere_class(r: &Ray64, x: Vec3, rad: f32) -> Class {
    let d = r.seg_dist(x.as_dvec3(), r.t0, r.t1);
    let rad = f64::from(rad);
    classify(d <= rad - EPS, d <= rad + EPS, d)
}

fn box_class(r: &Ray64, b: &Aabb) -> Class {
    let clip = |grow: f64| {
        let (mut t0, mut t1) = (r.t0, r.t1);
        for a in 0..3 {
            let (lo, hi) = (f64::from(b.min[a]) - grow, f64::from(b.max[a]) + grow);
            if r.d[a].abs() < 1e-12 {
                if r.o[a] < lo || r.o[a] > hi {
                    return false;
                }
                continue;
            }
            let (p, q) = ((lo - r.o[a]) / r.d[a], (hi - r.o[a]) / r.d[a]);
            t0 = t0.max(p.min(q));
            t1 = t1.min(p.max(q));
        }
        t0 <= t1
    };
    classify(clip(-EPS), clip(EPS), 0.0)
}

fn line_class(r: &Ray64, x: Vec3) -> Class {
    let x = x.as_dvec3();
    let t = (x - r.o).dot(r.d);
    let d = (x - r.o - r.d * t).length();
    let sure = t >= r.t0 + EPS && t <= r.t1 - EPS;
    let maybe = t >= r.t0 - EPS && t <= r.t1 + EPS;
    classify(sure, maybe, d)
}

fn segment_class(r: &Ray64, x: Vec3) -> Class {
    Class::In(r.seg_dist(x.as_dvec3(), r.t0, r.t1))
}

fn range_oracle(map: &RayMap, store: &PathStore, q: &RangeQuery) -> HashMap<RayKey, Class> {
    let mut out = HashMap::new();
    for (key, ray) in store.rays() {
        let Some(r) = ray64(map, ray) else { continue };
        let c = match q.domain {
            Domain::Disc { x, n, r: rad } => {
                with_front(disc_class(&r, x, n, rad), r.front(n), q.front_side)
            }
            Domain::Hemisphere { x, n, r: rad } => {
                with_front(hemisphere_class(&r, x, n, rad), r.front(n), q.front_side)
            }
            Domain::Sphere { x, r: rad } => sphere_class(&r, x, rad),
            Domain::Box { aabb } => box_class(&r, &aabb),
        };
        if c != Class::Out {
            out.insert(key, c);
        }
    }
    out
}

/// `KnnQuery::radius_extension`: the smallest r such that the ray extended by r past its
/// end (one extension before the indexed interval's end) lies within r. For a point
/// metric (the crossing, the line's foot) that is the larger of its distance and its reach
/// past the end; for the segment, min over τ of max(|p(τ) − x|, τ − end) — convex in τ,
/// found here by ternary search.
fn with_reach(c: Class, r: &Ray64, q: &KnnQuery, extension: f64) -> Class {
    let (x, n) = (q.point.as_dvec3(), q.normal.as_dvec3());
    let end = r.t1 - extension;
    let score = |d: f64| -> f64 {
        match q.metric {
            Metric::TangentPlane => match plane_crossing(r, x, n) {
                Some((t, _, _)) => d.max(t - end),
                None => d,
            },
            Metric::Line => d.max((x - r.o).dot(r.d) - end),
            Metric::Segment => {
                let (ta, tb) = if q.half_space {
                    match front_interval(r, x, n, 0.0).or(front_interval(r, x, n, -EPS)) {
                        Some(i) => i,
                        None => return d,
                    }
                } else {
                    (r.t0, r.t1)
                };
                let f = |t: f64| (r.at(t) - x).length().max(t - end);
                let (mut lo, mut hi) = (ta, tb);
                for _ in 0..200 {
                    let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
                    if f(m1) <= f(m2) {
                        hi = m2;
                    } else {
                        lo = m1;
                    }
                }
                f(0.5 * (lo + hi))
            }
        }
    };
    match c {
        Class::In(d) => Class::In(score(d)),
        Class::Maybe(d) => Class::Maybe(score(d)),
        Class::Out => Class::Out,
    }
}

fn knn_oracle(map: &RayMap, store: &PathStore, q: &KnnQuery) -> HashMap<RayKey, Class> {
    let mut out = HashMap::new();
    for (key, ray) in store.rays() {
        let Some(r) = ray64(map, ray) else { continue };
        let c = match (q.metric, q.half_space) {
            (Metric::TangentPlane, _) => tangent_class(&r, q.point, q.normal),
            (Metric::Segment, false) => segment_class(&r, q.point),
            (Metric::Segment, true) => front_segment_class(&r, q.point, q.normal),
            (Metric::Line, false) => line_class(&r, q.point),
            (Metric::Line, true) => front_line_class(&r, q.point, q.normal),
        };
        let c = if q.radius_extension {
            with_reach(c, &r, q, f64::from(map.settings().extension))
        } else {
            c
        };
        let c = with_front(c, r.front(q.normal), q.front_side);
        let cap = f64::from(q.max_distance);
        let c = match c {
            Class::In(d) if d > cap + EPS => Class::Out,
            Class::In(d) if d > cap - EPS => Class::Maybe(d),
            Class::Maybe(d) if d > cap + EPS => Class::Out,
            c => c,
        };
        if c != Class::Out {
            out.insert(key, c);
        }
    }
    out
}

fn tol(d: f64) -> f64 {
    // 1e-5 relative, plus the absolute f32 rounding margin.
    1e-5 * d.max(1.0) + EPS
}

/// Checks a range answer against the oracle.
fn check_range(got: &[Neighbor], oracle: &HashMap<RayKey, Class>, what: &str) {
    let keys: HashSet<RayKey> = got.iter().map(|n| n.key).collect();
    assert_eq!(
        keys.len(),
        got.len(),
        "{what}: duplicate keys in the answer"
    );
    for n in got {
        let c = oracle.get(&n.key).copied().unwrap_or(Class::Out);
        let Some(d) = c.distance() else {
            panic!("{what}: {:?} returned but outside the domain", n.key);
        };
        assert!(
            (f64::from(n.distance) - d).abs() <= tol(d),
            "{what}: distance {} vs oracle {d}",
            n.distance
        );
    }
    for (k, c) in oracle {
        if let Class::In(d) = c {
            assert!(keys.contains(k), "{what}: missed {k:?} at distance {d}");
        }
    }
}

/// Checks a kNN answer against the oracle (same distances; keys may differ only by ties).
fn check_knn(got: &[Neighbor], oracle: &HashMap<RayKey, Class>, k: usize, what: &str) {
    assert!(
        got.windows(2).all(|w| w[0].distance <= w[1].distance),
        "{what}: not sorted"
    );
    let keys: HashSet<RayKey> = got.iter().map(|n| n.key).collect();
    assert_eq!(keys.len(), got.len(), "{what}: duplicate keys");
    for n in got {
        let c = oracle.get(&n.key).copied().unwrap_or(Class::Out);
        let Some(d) = c.distance() else {
            panic!("{what}: {:?} returned but not a valid neighbour", n.key);
        };
        assert!(
            (f64::from(n.distance) - d).abs() <= tol(d),
            "{what}: {} vs {d}",
            n.distance
        );
    }
    let mut sure: Vec<f64> = oracle
        .values()
        .filter_map(|c| if let Class::In(d) = c { Some(*d) } else { None })
        .collect();
    let mut any: Vec<f64> = oracle.values().filter_map(|c| c.distance()).collect();
    sure.sort_by(f64::total_cmp);
    any.sort_by(f64::total_cmp);
    assert!(
        got.len() <= k && got.len() >= k.min(sure.len()),
        "{what}: {} answers",
        got.len()
    );
    assert!(got.len() <= any.len());
    for (i, n) in got.iter().enumerate() {
        let d = f64::from(n.distance);
        assert!(
            d >= any[i] - tol(any[i]),
            "{what}: rank {i} distance {d} below {}",
            any[i]
        );
        if let Some(&s) = sure.get(i) {
            assert!(d <= s + tol(s), "{what}: rank {i} distance {d} above {s}");
        }
    }
    // Any surely valid ray clearly closer than the k-th answer must be in the answer.
    if let Some(last) = got.last() {
        let kth = f64::from(last.distance);
        for (key, c) in oracle {
            if let Class::In(d) = c
                && *d < kth - tol(kth)
            {
                assert!(
                    keys.contains(key),
                    "{what}: missed {key:?} at {d} < k-th {kth}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Query generation
// ---------------------------------------------------------------------------------------

fn random_normal(r: &mut CounterRng) -> Vec3 {
    if r.next_f32() < 0.5 {
        let axes = [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z];
        axes[(r.next_f32() * 6.0) as usize % 6]
    } else {
        unit(r)
    }
}

fn query_point(r: &mut CounterRng) -> Vec3 {
    if r.next_f32() < 0.3 {
        let hot = hot_points();
        hot[(r.next_f32() * hot.len() as f32) as usize % hot.len()]
    } else {
        point_in(r, &bounds())
    }
}

fn random_range_query(r: &mut CounterRng, i: usize) -> RangeQuery {
    let x = query_point(r);
    let n = random_normal(r);
    let rad = 0.05 + 0.6 * r.next_f32();
    let domain = match i % 4 {
        0 => Domain::Disc { x, n, r: rad },
        1 => Domain::Hemisphere { x, n, r: rad },
        2 => Domain::Sphere { x, r: rad },
        _ => {
            let h = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 0.6;
            Domain::Box {
                aabb: Aabb::new(x - h, x + h),
            }
        }
    };
    RangeQuery {
        domain,
        front_side: (i / 4) % 2 == 1,
    }
}

fn random_knn_query(r: &mut CounterRng, i: usize) -> KnnQuery {
    let metric = [Metric::TangentPlane, Metric::Segment, Metric::Line][i % 3];
    let k = [1, 5, 17, 40][(i / 3) % 4];
    KnnQuery {
        point: query_point(r),
        normal: random_normal(r),
        metric,
        k,
        front_side: (i / 12).is_multiple_of(2),
        half_space: (i / 6) % 3 == 1,
        radius_extension: (i / 4) % 3 == 2,
        max_distance: if i.is_multiple_of(7) {
            0.4
        } else {
            f32::INFINITY
        },
    }
}

/// A range answer as a sorted key list (for exact comparisons between map variants).
fn key_set(v: &[Neighbor]) -> Vec<(RayKey, u32)> {
    let mut k: Vec<(RayKey, u32)> = v.iter().map(|n| (n.key, n.distance.to_bits())).collect();
    k.sort_unstable();
    k
}

// ---------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------

#[test]
fn range_queries_match_brute_force() {
    for (seed, extension) in [(1, 0.0), (2, 0.3)] {
        let store = random_store(seed, 900);
        let mut map = RayMap::new(&store, bounds(), settings(extension));
        let (mut scratch, mut out) = (QueryScratch::new(), Vec::new());
        let mut r = rng(100 + seed);
        for i in 0..160 {
            let q = random_range_query(&mut r, i);
            map.range(&store, &q, &mut scratch, &mut out);
            check_range(
                &out,
                &range_oracle(&map, &store, &q),
                &format!("ext {extension} query {i} {q:?}"),
            );
        }
        map.validate(&store).unwrap();
        assert!(map.node_count() > 50, "queries refined the tree");
    }
}

#[test]
fn box_key_query_equals_box_domain() {
    let store = random_store(3, 600);
    let mut map = RayMap::new(&store, bounds(), settings(0.0));
    let (mut scratch, mut out, mut keys) = (QueryScratch::new(), Vec::new(), Vec::new());
    let mut r = rng(7);
    for _ in 0..30 {
        let x = point_in(&mut r, &bounds());
        let aabb = Aabb::new(x - Vec3::splat(0.3), x + Vec3::splat(0.5));
        map.rays_in_box(&store, aabb, &mut scratch, &mut keys);
        let q = RangeQuery::new(Domain::Box { aabb });
        map.range_frozen(&store, &q, &mut scratch, &mut out);
        let mut a: Vec<RayKey> = out.iter().map(|n| n.key).collect();
        a.sort_unstable();
        keys.sort_unstable();
        assert_eq!(a, keys);
        check_range(&out, &range_oracle(&map, &store, &q), "box");
    }
}

#[test]
fn box_candidates_are_the_live_answers_plus_removed_keys_only() {
    // Rays removed from the store only (the map is not told): the candidates, once the
    // removed keys are dropped, are exactly the box query's answer; nothing else creeps in.
    let mut store = random_store(21, 4000);
    // A lazy map whose box queries split leaves from 1,024 references on, and an eager
    // one: answers are gathered from many leaves.
    let fine = RayMapSettings {
        max_leaf_rays: 1,
        ..settings(0.0)
    };
    let lazy = RayMap::new(&store, bounds(), fine);
    let eager = RayMap::build_eager(&store, bounds(), settings(0.0));
    let mut removed = HashSet::new();
    for p in (0..4000).step_by(4) {
        removed.extend(store.truncate_path(p, 1).into_iter().map(|(k, _)| k));
    }
    assert!(!removed.is_empty());
    for mut map in [lazy, eager] {
        box_candidates_check(&mut map, &store, &removed);
        assert!(map.leaf_count() > 4, "{} leaves", map.leaf_count());
    }
}

fn box_candidates_check(map: &mut RayMap, store: &PathStore, removed: &HashSet<RayKey>) {
    let (mut scratch, mut keys, mut candidates) = (QueryScratch::new(), Vec::new(), Vec::new());
    let mut r = rng(22);
    let mut stale_seen = 0;
    for i in 0..40 {
        let x = point_in(&mut r, &bounds());
        let half = if i % 3 == 0 {
            1.5
        } else {
            0.2 + 0.3 * r.next_f32()
        };
        let aabb = Aabb::new(x - Vec3::splat(half), x + Vec3::splat(half));
        map.box_candidates(store, aabb, i % 2 == 0, &mut scratch, &mut candidates);
        let unique: HashSet<RayKey> = candidates.iter().copied().collect();
        assert_eq!(unique.len(), candidates.len(), "box {i}: each ray once");
        let (mut live, stale): (Vec<RayKey>, Vec<RayKey>) =
            candidates.iter().partition(|&&k| store.ray(k).is_some());
        assert!(stale.iter().all(|k| removed.contains(k)), "box {i}");
        stale_seen += stale.len();
        map.rays_in_box_frozen(store, aabb, &mut scratch, &mut keys);
        live.sort_unstable();
        keys.sort_unstable();
        assert_eq!(live, keys, "box {i}");
        // Every answer inside the box (or within rounding of its faces), none missed.
        let oracle = range_oracle(map, store, &RangeQuery::new(Domain::Box { aabb }));
        let found: HashSet<RayKey> = keys.iter().copied().collect();
        assert!(keys.iter().all(|k| oracle.contains_key(k)), "box {i}");
        assert!(
            oracle
                .iter()
                .all(|(k, c)| !matches!(c, Class::In(_)) || found.contains(k)),
            "box {i}: a ray inside the box was missed"
        );
    }
    assert!(stale_seen > 0, "the untold removals were met");
    map.validate(store).unwrap();
}

#[test]
fn box_queries_split_only_leaves_whose_rays_mostly_miss_the_box() {
    // Every ray passes through the middle of the room: a box there meets all of them and
    // splitting would only copy rays into both children; a small box in a corner meets
    // almost none, and the leaves it reaches are split. Answers match the oracle either way.
    let b = bounds();
    let centre = b.center();
    let mut store = PathStore::default();
    let mut r = rng(23);
    for _ in 0..3000 {
        let d = unit(&mut r);
        store.push_path(0, [stored(centre - d * 1.4, d, 2.8)]);
    }
    // Box queries split leaves of more than 1024 leaves' worth of references only.
    let fine = RayMapSettings {
        max_leaf_rays: 2,
        ..settings(0.0)
    };
    let middle = Aabb::new(centre - Vec3::splat(0.3), centre + Vec3::splat(0.3));
    let corner = Aabb::new(b.min, b.min + Vec3::splat(0.3));
    let (mut scratch, mut keys) = (QueryScratch::new(), Vec::new());
    for (aabb, splits) in [(middle, false), (corner, true)] {
        let mut map = RayMap::new(&store, b, fine);
        map.rays_in_box(&store, aabb, &mut scratch, &mut keys);
        assert_eq!(map.leaf_count() > 1, splits, "box {aabb:?}");
        let oracle = range_oracle(&map, &store, &RangeQuery::new(Domain::Box { aabb }));
        assert_eq!(keys.len(), oracle.len(), "box {aabb:?}");
        assert!(keys.iter().all(|k| oracle.contains_key(k)));
        map.validate(&store).unwrap();
    }
}

#[test]
fn box_queries_report_rays_on_the_root_faces_once() {
    // Rays lying in the root box's faces and on the planes through its middle, where the
    // leaves meet, besides random ones; boxes touching those faces or holding all.
    let b = bounds();
    let mut store = random_store(11, 300);
    let mut r = rng(12);
    let mut face_rays = Vec::new();
    for i in 0..200 {
        let u = point_in(&mut r, &b);
        let (o, d) = match i % 6 {
            0 => (Vec3::new(u.x, b.max.y, u.z), Vec3::X),
            1 => (Vec3::new(b.max.x, u.y, u.z), Vec3::Z),
            2 => (Vec3::new(u.x, u.y, b.max.z), -Vec3::Y),
            3 => (Vec3::new(u.x, b.min.y, u.z), -Vec3::Z),
            4 => (Vec3::new(2.0, u.y, u.z), Vec3::Y),
            _ => (Vec3::new(u.x, 1.5, u.z), Vec3::new(1.0, 0.0, 1.0)),
        };
        face_rays.push(stored(o, d, 0.5 + r.next_f32()));
    }
    store.push_path(0, face_rays);
    let lazy = RayMap::new(&store, b, settings(0.0));
    let eager = RayMap::build_eager(&store, b, settings(0.0));
    let (mut scratch, mut out, mut keys) = (QueryScratch::new(), Vec::new(), Vec::new());
    let mut boxes = vec![
        b,
        Aabb::new(b.min, b.max * 0.5),
        Aabb::new(b.max * 0.5, b.max),
    ];
    for _ in 0..20 {
        let x = point_in(&mut r, &b);
        boxes.push(Aabb::new(x - Vec3::splat(0.4), x + Vec3::splat(0.7)));
    }
    for mut map in [lazy, eager] {
        for aabb in &boxes {
            map.rays_in_box(&store, *aabb, &mut scratch, &mut keys);
            let q = RangeQuery::new(Domain::Box { aabb: *aabb });
            map.range_frozen(&store, &q, &mut scratch, &mut out);
            let mut a: Vec<RayKey> = out.iter().map(|n| n.key).collect();
            a.sort_unstable();
            keys.sort_unstable();
            assert_eq!(a, keys, "box {aabb:?}: each ray once, none missed");
            check_range(&out, &range_oracle(&map, &store, &q), "box");
        }
        map.validate(&store).unwrap();
    }
}

#[test]
fn knn_matches_brute_force_for_every_metric() {
    for (seed, extension) in [(4, 0.0), (5, 0.3)] {
        let store = random_store(seed, 900);
        for set in [CandidateSet::Heap, CandidateSet::NthElement] {
            let s = RayMapSettings {
                candidate_set: set,
                ..settings(extension)
            };
            let mut map = RayMap::new(&store, bounds(), s);
            let (mut state, mut out) = (KnnState::new(), Vec::new());
            let mut r = rng(200 + seed);
            for i in 0..144 {
                let q = random_knn_query(&mut r, i);
                map.knn(&store, &q, &mut state, &mut out);
                let what = format!("ext {extension} {set:?} query {i} {q:?}");
                check_knn(&out, &knn_oracle(&map, &store, &q), q.k, &what);
            }
            map.validate(&store).unwrap();
        }
    }
}

#[test]
fn heap_and_nth_element_give_identical_answers() {
    let store = random_store(6, 700);
    let mut a = RayMap::new(&store, bounds(), settings(0.0));
    let mut b = RayMap::new(
        &store,
        bounds(),
        RayMapSettings {
            candidate_set: CandidateSet::NthElement,
            ..settings(0.0)
        },
    );
    let (mut sa, mut sb, mut oa, mut ob) =
        (KnnState::new(), KnnState::new(), Vec::new(), Vec::new());
    let mut r = rng(8);
    for i in 0..96 {
        let q = random_knn_query(&mut r, i);
        a.knn(&store, &q, &mut sa, &mut oa);
        b.knn(&store, &q, &mut sb, &mut ob);
        assert_eq!(oa, ob, "query {i}");
    }
}

#[test]
fn lazy_eager_and_frozen_agree_exactly() {
    let store = random_store(9, 800);
    let s = settings(0.1);
    let mut lazy = RayMap::new(&store, bounds(), s);
    let eager = RayMap::build_eager(&store, bounds(), s);
    let untouched = RayMap::new(&store, bounds(), s);
    eager.validate(&store).unwrap();
    assert!(eager.node_count() > 100);
    let (mut st, mut sc) = (KnnState::new(), QueryScratch::new());
    let (mut o1, mut o2, mut o3, mut o4) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut r = rng(10);
    for i in 0..120 {
        let q = random_knn_query(&mut r, i);
        lazy.knn(&store, &q, &mut st, &mut o1);
        eager.knn_frozen(&store, &q, &mut st, &mut o2);
        lazy.knn_frozen(&store, &q, &mut st, &mut o3);
        untouched.knn_frozen(&store, &q, &mut st, &mut o4);
        assert_eq!(o1, o2, "lazy vs eager, query {i}");
        assert_eq!(o1, o3, "lazy vs frozen, query {i}");
        assert_eq!(o1, o4, "lazy vs root-only, query {i}");
        let rq = random_range_query(&mut r, i);
        lazy.range(&store, &rq, &mut sc, &mut o1);
        eager.range_frozen(&store, &rq, &mut sc, &mut o2);
        lazy.range_frozen(&store, &rq, &mut sc, &mut o3);
        assert_eq!(key_set(&o1), key_set(&o2), "range lazy vs eager, query {i}");
        assert_eq!(
            key_set(&o1),
            key_set(&o3),
            "range lazy vs frozen, query {i}"
        );
    }
    lazy.validate(&store).unwrap();
    // Queries confined to one corner refine only that region.
    let mut corner = RayMap::new(&store, bounds(), s);
    for i in 0..10 {
        let x = Vec3::new(0.3, 0.2 + 0.05 * i as f32, 0.3);
        let q = KnnQuery::surface(x, Vec3::Y, Metric::Segment, 10);
        corner.knn(&store, &q, &mut st, &mut o1);
    }
    corner.validate(&store).unwrap();
    assert!(
        corner.node_count() * 4 < eager.node_count(),
        "lazy {} vs eager {} nodes",
        corner.node_count(),
        eager.node_count()
    );
}

#[test]
fn tiny_budget_gives_identical_answers_and_stays_within_it() {
    let store = random_store(11, 800);
    let root_bytes = NODE_BYTES + store.ray_count() * REF_BYTES;
    // Room for a few dozen nodes and their duplicated references beyond the root leaf.
    let budget = root_bytes + 60 * NODE_BYTES + 1500 * REF_BYTES;
    let limited = RayMapSettings {
        memory_budget_bytes: Some(budget),
        ..settings(0.0)
    };
    let mut small = RayMap::new(&store, bounds(), limited);
    let mut free = RayMap::new(&store, bounds(), settings(0.0));
    let (mut s1, mut s2, mut o1, mut o2) =
        (KnnState::new(), KnnState::new(), Vec::new(), Vec::new());
    let (mut sc, mut r1, mut r2) = (QueryScratch::new(), Vec::new(), Vec::new());
    // Queries cycle between far-apart corners so old regions must be collapsed.
    let corners = [
        Vec3::new(0.3, 0.3, 0.3),
        Vec3::new(3.7, 2.7, 3.7),
        Vec3::new(0.3, 2.7, 3.7),
        Vec3::new(3.7, 0.3, 0.3),
        Vec3::new(2.0, 1.5, 2.0),
    ];
    let mut r = rng(12);
    for i in 0..300 {
        let c = corners[(i / 3) % corners.len()];
        let mut q = random_knn_query(&mut r, i);
        q.point = c + unit(&mut r) * 0.2;
        small.knn(&store, &q, &mut s1, &mut o1);
        free.knn(&store, &q, &mut s2, &mut o2);
        assert_eq!(o1, o2, "query {i}");
        assert!(
            small.memory_bytes() <= budget,
            "query {i}: {} > {budget}",
            small.memory_bytes()
        );
        if i % 4 == 0 {
            let mut rq = random_range_query(&mut r, i);
            if let Domain::Sphere { x, .. }
            | Domain::Disc { x, .. }
            | Domain::Hemisphere { x, .. } = &mut rq.domain
            {
                *x = c;
            }
            small.range(&store, &rq, &mut sc, &mut r1);
            free.range(&store, &rq, &mut sc, &mut r2);
            assert_eq!(key_set(&r1), key_set(&r2), "range query {i}");
            assert!(small.memory_bytes() <= budget);
        }
        small.validate(&store).unwrap();
    }
    let stats = small.stats();
    assert!(stats.collapses > 10, "LRU collapses happened: {stats:?}");
    assert!(free.node_count() > small.node_count());
    assert!(free.memory_bytes() > 2 * budget, "the budget binds");
}

#[test]
fn budget_below_the_root_means_no_splits() {
    let store = random_store(13, 300);
    let s = RayMapSettings {
        memory_budget_bytes: Some(100),
        ..settings(0.0)
    };
    let mut map = RayMap::new(&store, bounds(), s);
    let (mut st, mut out) = (KnnState::new(), Vec::new());
    let mut r = rng(14);
    for i in 0..24 {
        let q = random_knn_query(&mut r, i);
        map.knn(&store, &q, &mut st, &mut out);
        check_knn(&out, &knn_oracle(&map, &store, &q), q.k, "root only");
    }
    assert_eq!(map.node_count(), 1);
    assert_eq!(map.leaf_count(), 1);
    map.validate(&store).unwrap();
}

#[test]
fn coherent_knn_equals_cold_along_a_path() {
    let store = random_store(15, 900);
    for set in [CandidateSet::Heap, CandidateSet::NthElement] {
        let s = RayMapSettings {
            candidate_set: set,
            ..settings(0.0)
        };
        let mut map = RayMap::new(&store, bounds(), s);
        for (metric, normal) in [
            (Metric::TangentPlane, Vec3::Y),
            (Metric::Segment, Vec3::Y),
            (Metric::Line, Vec3::X),
        ] {
            let (mut warm, mut cold, mut frozen) =
                (KnnState::new(), KnnState::new(), KnnState::new());
            let (mut ow, mut oc, mut of) = (Vec::new(), Vec::new(), Vec::new());
            let mut warm_tests = 0;
            let mut cold_tests = 0;
            for step in 0..120 {
                // A serpentine path of nearby points on the plane y = 1.
                let (row, col) = (step / 12, step % 12);
                let col = if row % 2 == 0 { col } else { 11 - col };
                let x = Vec3::new(0.5 + 0.05 * col as f32, 1.0, 0.5 + 0.05 * row as f32);
                let q = KnnQuery::surface(x, normal, metric, 20);
                map.knn_coherent(&store, &q, &mut warm, &mut ow);
                warm_tests += warm.stats().rays_tested;
                map.knn(&store, &q, &mut cold, &mut oc);
                cold_tests += cold.stats().rays_tested;
                map.knn_coherent_frozen(&store, &q, &mut frozen, &mut of);
                assert_eq!(ow, oc, "{set:?} {metric:?} step {step}");
                assert_eq!(of, oc, "{set:?} {metric:?} frozen step {step}");
            }
            eprintln!("{set:?} {metric:?}: rays tested warm {warm_tests}, cold {cold_tests}");
        }
    }
}

#[test]
fn insert_and_remove_match_brute_force_over_the_current_store() {
    for budget in [None, Some(40_000)] {
        let mut store = random_store(16, 300);
        let s = RayMapSettings {
            memory_budget_bytes: budget,
            ..settings(0.2)
        };
        let mut map = RayMap::new(&store, bounds(), s);
        let (mut st, mut sc, mut out) = (KnnState::new(), QueryScratch::new(), Vec::new());
        let mut r = rng(17);
        for step in 0..120 {
            match step % 3 {
                // Cut a random path and regrow it.
                0 | 1 => {
                    let p = (r.next_f32() * store.path_count() as f32) as u32
                        % store.path_count() as u32;
                    let from = (r.next_f32() * 3.0) as usize;
                    for (key, ray) in store.truncate_path(p, from) {
                        map.remove(&ray, key);
                        map.validate(&store).unwrap();
                    }
                    let fresh: Vec<StoredRay> = (0..(r.next_f32() * 4.0) as usize)
                        .map(|_| random_ray(&mut r))
                        .collect();
                    for key in store.append_rays(p, fresh) {
                        map.insert(&store, key);
                    }
                    map.validate(&store).unwrap();
                }
                // Add a whole new path.
                _ => {
                    let fresh: Vec<StoredRay> = (0..3).map(|_| random_ray(&mut r)).collect();
                    let p = store.push_path(0, fresh);
                    for key in store.path(p).rays.clone() {
                        map.insert(&store, key);
                    }
                    map.validate(&store).unwrap();
                }
            }
            // Query after every mutation step.
            let q = random_knn_query(&mut r, step);
            map.knn(&store, &q, &mut st, &mut out);
            check_knn(
                &out,
                &knn_oracle(&map, &store, &q),
                q.k,
                &format!("step {step}"),
            );
            let rq = random_range_query(&mut r, step);
            map.range(&store, &rq, &mut sc, &mut out);
            check_range(
                &out,
                &range_oracle(&map, &store, &rq),
                &format!("range step {step}"),
            );
            map.validate(&store).unwrap();
            if let Some(b) = budget {
                let floor = NODE_BYTES + map.reference_count().min(store.ray_count()) * REF_BYTES;
                assert!(map.memory_bytes() <= b.max(floor));
            }
        }
    }
}

#[test]
fn stale_keys_are_skipped() {
    // Removals the map is told of (a patch), then removals from the store only: every
    // query must skip the untold stale keys, whose slots new rays reuse.
    let mut store = random_store(18, 400);
    let mut map = RayMap::new(&store, bounds(), settings(0.0));
    let (mut st, mut sc, mut out, mut keys) =
        (KnnState::new(), QueryScratch::new(), Vec::new(), Vec::new());
    let mut r = rng(19);
    for i in 0..20 {
        map.knn(&store, &random_knn_query(&mut r, i), &mut st, &mut out);
    }
    let (mut gone, mut added) = (Vec::new(), Vec::new());
    for p in 0..100 {
        gone.extend(store.truncate_path(p, 1));
        let fresh: Vec<StoredRay> = (0..3).map(|_| random_ray(&mut r)).collect();
        added.extend(store.append_rays(p, fresh));
    }
    map.patch(&store, &gone, &added);
    map.validate(&store).unwrap();
    for p in 100..300 {
        store.truncate_path(p, 0);
    }
    let fresh: Vec<StoredRay> = (0..150).map(|_| random_ray(&mut r)).collect();
    let p = store.push_path(0, fresh);
    for key in store.path(p).rays.clone() {
        map.insert(&store, key);
    }
    map.validate(&store).unwrap();
    let mut scan = Vec::new();
    for i in 0..60 {
        let q = random_knn_query(&mut r, i);
        map.knn(&store, &q, &mut st, &mut out);
        check_knn(
            &out,
            &knn_oracle(&map, &store, &q),
            q.k,
            &format!("stale {i}"),
        );
        map.knn_brute_force(&store, &q, &mut scan);
        assert_eq!(out, scan, "stale {i}: the scan of live rays");
        let rq = random_range_query(&mut r, i);
        map.range(&store, &rq, &mut sc, &mut out);
        check_range(
            &out,
            &range_oracle(&map, &store, &rq),
            &format!("range {i}"),
        );
        let x = point_in(&mut r, &bounds());
        let aabb = Aabb::new(x - Vec3::splat(0.3), x + Vec3::splat(0.4));
        map.rays_in_box(&store, aabb, &mut sc, &mut keys);
        let oracle = range_oracle(&map, &store, &RangeQuery::new(Domain::Box { aabb }));
        assert_eq!(keys.len(), oracle.len(), "box {i}: each live ray once");
        assert!(keys.iter().all(|k| oracle.contains_key(k)), "box {i}");
    }
    map.validate(&store).unwrap();
}

#[test]
fn front_side_counts_only_arriving_rays_and_directional_nodes_appear() {
    let store = random_store(20, 1500);
    let mut with = RayMap::new(&store, bounds(), settings(0.0));
    let mut without = RayMap::new(
        &store,
        bounds(),
        RayMapSettings {
            enable_directional_splits: false,
            ..settings(0.0)
        },
    );
    let (mut st, mut out, mut out2) = (KnnState::new(), Vec::new(), Vec::new());
    let (mut tested_with, mut tested_without) = (0u64, 0u64);
    let mut r = rng(21);
    for _ in 0..80 {
        let x = point_in(&mut r, &bounds());
        let n = [Vec3::Y, -Vec3::Y, Vec3::X, -Vec3::Z][(r.next_f32() * 4.0) as usize % 4];
        let q = KnnQuery::surface(x, n, Metric::TangentPlane, 30);
        with.knn(&store, &q, &mut st, &mut out);
        tested_with += u64::from(st.stats().rays_tested);
        without.knn(&store, &q, &mut st, &mut out2);
        tested_without += u64::from(st.stats().rays_tested);
        assert_eq!(out, out2);
        for nb in &out {
            let ray = store.ray(nb.key).unwrap();
            assert!(ray.dir.dot(n) < 0.0, "front side only");
        }
    }
    assert!(with.stats().directional_splits > 0, "{:?}", with.stats());
    assert_eq!(without.stats().directional_splits, 0);
    with.validate(&store).unwrap();
    eprintln!(
        "front-side kNN rays tested: {tested_with} with directional splits, {tested_without} without"
    );
    assert!(
        tested_with < tested_without,
        "directional splits cull back-facing rays"
    );
}

#[test]
fn extension_counts_crossings_past_the_end() {
    let mut store = PathStore::default();
    // A ray falling towards the floor y = 0 that ends 0.1 m above it (on a ledge, say).
    let ray = stored(Vec3::new(1.0, 1.0, 1.0), -Vec3::Y, 0.9);
    store.push_path(0, [ray]);
    let x = Vec3::new(1.05, 0.0, 1.0);
    let q = RangeQuery::front(Domain::Disc {
        x,
        n: Vec3::Y,
        r: 0.1,
    });
    let (mut sc, mut out) = (QueryScratch::new(), Vec::new());
    for (extension, expect) in [(0.0, 0), (0.05, 0), (0.1, 1), (0.3, 1)] {
        let mut map = RayMap::new(&store, bounds(), settings(extension));
        map.range(&store, &q, &mut sc, &mut out);
        assert_eq!(out.len(), expect, "extension {extension}");
        if let Some(nb) = out.first() {
            assert!((nb.distance - 0.05).abs() < 1e-5);
        }
        let kq = KnnQuery::surface(x, Vec3::Y, Metric::TangentPlane, 3);
        let mut st = KnnState::new();
        map.knn(&store, &kq, &mut st, &mut out);
        assert_eq!(out.len(), expect, "kNN, extension {extension}");
    }
}

#[test]
fn escaping_rays_are_clipped_to_the_bounds() {
    let mut store = PathStore::default();
    let ray = stored(Vec3::new(1.0, 1.0, 1.0), Vec3::X, f32::INFINITY);
    store.push_path(0, [ray]);
    let mut map = RayMap::new(&store, bounds(), settings(0.0));
    assert_eq!(map.indexed_interval(&ray), Some((0.0, 3.0)));
    let (mut sc, mut out) = (QueryScratch::new(), Vec::new());
    let inside = RangeQuery::new(Domain::Sphere {
        x: Vec3::new(3.9, 1.1, 1.0),
        r: 0.2,
    });
    map.range(&store, &inside, &mut sc, &mut out);
    assert_eq!(out.len(), 1);
    assert!((out[0].distance - 0.1).abs() < 1e-5);
    // Beyond the root box the ray is not indexed.
    let beyond = RangeQuery::new(Domain::Sphere {
        x: Vec3::new(5.0, 1.0, 1.0),
        r: 0.5,
    });
    map.range(&store, &beyond, &mut sc, &mut out);
    assert!(out.is_empty());
}

#[test]
fn memory_accounting_and_counts() {
    let store = random_store(22, 500);
    let map = RayMap::build_eager(&store, bounds(), settings(0.0));
    assert_eq!(
        map.memory_bytes(),
        map.node_count() * NODE_BYTES + map.reference_count() * REF_BYTES
    );
    assert_eq!(map.leaf_count() * 2 - 1, map.node_count());
    assert!(
        map.reference_count() >= store.ray_count() - 50,
        "rays outside the box are not indexed"
    );
    map.validate(&store).unwrap();
}

#[test]
fn identical_rays_settle_instead_of_splitting_forever() {
    let mut store = PathStore::default();
    let ray = stored(Vec3::new(1.0, 1.0, 1.0), Vec3::new(1.0, 0.2, 0.1), 0.5);
    store.push_path(0, vec![ray; 100]);
    let mut map = RayMap::new(&store, bounds(), settings(0.0));
    let (mut st, mut out) = (KnnState::new(), Vec::new());
    for _ in 0..3 {
        map.knn(
            &store,
            &KnnQuery::free(Vec3::new(1.2, 1.0, 1.0), Metric::Segment, 10),
            &mut st,
            &mut out,
        );
        assert_eq!(out.len(), 10);
    }
    map.validate(&store).unwrap();
    assert!(map.node_count() < 200, "{} nodes", map.node_count());
}

// ---------------------------------------------------------------------------------------
// Runaway refinement: long rays across a huge box
// ---------------------------------------------------------------------------------------

/// The small region where the rays of [`huge_box_store`] gather (a Cornell box's size).
fn cluster() -> Aabb {
    Aabb::new(Vec3::new(-0.28, 0.0, -0.56), Vec3::new(0.28, 0.55, 0.0))
}

/// A box a thousand times larger than the cluster, which sits at its front (as when a
/// Cornell box's back wall is scaled 1000×).
fn huge_box() -> Aabb {
    Aabb::new(
        Vec3::new(-280.0, -1.0, -560.0),
        Vec3::new(280.0, 550.0, 1.0),
    )
}

/// Rays like a photon map of that scene: long rays crossing the whole box nearly along x
/// through the cluster (slightly tilted, so that they straddle almost every plane across
/// a long leaf), rays from the cluster to the far wall and back, and short rays bouncing
/// inside the cluster.
fn huge_box_store(seed: u64, rays: usize) -> PathStore {
    let (c, far) = (cluster(), huge_box());
    let mut r = rng(seed);
    let mut store = PathStore::default();
    for i in 0..rays {
        let p = point_in(&mut r, &c);
        let ray = match i % 10 {
            0..=3 => {
                let tilt = Vec3::new(0.0, r.next_f32() - 0.5, r.next_f32() - 0.5) * 1e-2;
                let d = Vec3::X + tilt;
                stored(p - d * 280.0, d, 560.0)
            }
            4 | 5 => {
                let wall = Vec3::new(
                    far.min.x + (far.max.x - far.min.x) * r.next_f32(),
                    far.max.y * r.next_f32(),
                    far.min.z + 0.5,
                );
                if i % 2 == 0 {
                    stored(p, wall - p, (wall - p).length())
                } else {
                    stored(wall, p - wall, (p - wall).length())
                }
            }
            _ => {
                let q = point_in(&mut r, &c);
                stored(p, q - p, (q - p).length())
            }
        };
        store.push_path(0, [ray]);
    }
    store
}

#[test]
fn long_rays_in_a_huge_box_stay_under_the_ceiling() {
    // Splits that keep nearly every reference in both children used to be taken down to
    // the depth limit here: the references grew exponentially with depth.
    let store = huge_box_store(41, 4000);
    let n = store.ray_count();
    let root_bytes = NODE_BYTES + n * REF_BYTES;
    let ceiling = DEFAULT_BUDGET_FACTOR * root_bytes;
    let unlimited = RayMapSettings {
        memory_budget_bytes: Some(usize::MAX),
        ..RayMapSettings::DEFAULT
    };
    // The split rule alone keeps a fully refined map far below the proportional ceiling.
    let eager = RayMap::build_eager(&store, huge_box(), unlimited);
    eprintln!(
        "eager: {:.1} references per ray, {} nodes, {:?}",
        eager.reference_count() as f64 / n as f64,
        eager.node_count(),
        eager.stats()
    );
    assert!(
        eager.memory_bytes() <= ceiling / 4,
        "{} bytes",
        eager.memory_bytes()
    );
    eager.validate(&store).unwrap();
    // Without it (any split that separates one reference taken), the references run away;
    // the ceiling then binds and the map stays under it.
    let old_rule = RayMapSettings {
        max_child_fraction: 1.0,
        ..unlimited
    };
    let runaway = RayMap::build_eager(&store, huge_box(), old_rule);
    eprintln!(
        "old rule: {:.1} references per ray, {} nodes",
        runaway.reference_count() as f64 / n as f64,
        runaway.node_count()
    );
    assert!(
        runaway.memory_bytes() > 2 * ceiling,
        "{} bytes",
        runaway.memory_bytes()
    );
    let capped = RayMapSettings {
        memory_budget_bytes: Some(ceiling),
        ..old_rule
    };
    // The default budget is the ceiling, or the floor above it for a map this small.
    let default = RayMap::new(&store, huge_box(), RayMapSettings::DEFAULT);
    assert_eq!(
        default.memory_budget_bytes(),
        ceiling.max(DEFAULT_BUDGET_FLOOR_BYTES)
    );
    // Lazy queries where the rays gather and on the far wall: each map answers exactly
    // like a linear scan over every ray (the f64 oracle's tolerances are made for a room,
    // not for rays starting 280 m away), and the capped one stays under the ceiling.
    let mut maps = [
        RayMap::new(&store, huge_box(), RayMapSettings::DEFAULT),
        RayMap::new(&store, huge_box(), capped),
    ];
    let (mut st, mut out, mut want) = (KnnState::new(), Vec::new(), Vec::new());
    let mut r = rng(43);
    for i in 0..48 {
        let (x, n) = if i % 4 == 3 {
            let far = huge_box();
            let x = Vec3::new(
                far.min.x + (far.max.x - far.min.x) * r.next_f32(),
                far.max.y * r.next_f32(),
                far.min.z + 0.5,
            );
            (x, Vec3::Z)
        } else {
            (point_in(&mut r, &cluster()), unit(&mut r))
        };
        let metric = [Metric::TangentPlane, Metric::Segment, Metric::Line][i % 3];
        let q = KnnQuery::surface(x, n, metric, 50);
        for (m, map) in maps.iter_mut().enumerate() {
            map.knn(&store, &q, &mut st, &mut out);
            map.knn_brute_force(&store, &q, &mut want);
            assert_eq!(out, want, "map {m} query {i}");
        }
        assert!(
            maps[1].memory_bytes() <= ceiling,
            "query {i}: {} bytes",
            maps[1].memory_bytes()
        );
    }
    for map in &maps {
        assert!(map.memory_bytes() <= map.memory_budget_bytes());
        map.validate(&store).unwrap();
    }
    // The capped map's eager refinement stops at the ceiling too.
    let capped_eager = RayMap::build_eager(&store, huge_box(), capped);
    assert!(capped_eager.memory_bytes() <= ceiling);
    assert!(capped_eager.stats().budget_refusals > 0);
    capped_eager.validate(&store).unwrap();
}
