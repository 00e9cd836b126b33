//! Every estimator on fields whose answer is known exactly, with brute-force neighbour
//! search (the ray map is checked against brute force separately).

use std::f32::consts::PI;

use raymap::color::Rgb;
use raymap::estimate::{Estimator, Kernel, fluence, irradiance};
use raymap::math::{Frame, Vec3};
use raymap::paths::{RayFlags, StoredRay};
use raymap::sampling::{CounterRng, Domain, sample_cosine_hemisphere, sample_uniform_sphere};

const HALF: f32 = 10.0; // the lit square is [-HALF, HALF]² (metres)
const HEIGHT: f32 = 3.0; // rays start this high above the plane
const RADIANCE: f32 = 2.0; // W·sr⁻¹·m⁻² incident from the whole upper hemisphere

/// The rays of a constant radiance field falling on the plane y = 0: hit points uniform on
/// the square, directions cosine-distributed, each ray starting `HEIGHT` above the plane.
fn constant_field(n: usize) -> Vec<StoredRay> {
    let e = PI * RADIANCE;
    let power = e * (2.0 * HALF).powi(2) / n as f32;
    let frame = Frame::from_normal(Vec3::Y);
    let mut rng = CounterRng::new(Domain::Misc, 77, 0, 0);
    (0..n)
        .map(|_| {
            let p = Vec3::new(
                (rng.next_f32() * 2.0 - 1.0) * HALF,
                0.0,
                (rng.next_f32() * 2.0 - 1.0) * HALF,
            );
            let wi = frame.to_world(sample_cosine_hemisphere(rng.next_2d()));
            let length = HEIGHT / wi.y.max(1e-6);
            StoredRay {
                origin: p + wi * length,
                dir: -wi,
                length,
                power: Rgb::splat(power),
                path: 0,
                end_instance: 0,
                bounce: 1,
                flags: RayFlags::default(),
            }
        })
        .collect()
}

fn disc_distance(r: &StoredRay, x: Vec3, n: Vec3) -> Option<f32> {
    let dn = r.dir.dot(n);
    if dn >= 0.0 {
        return None;
    }
    let t = (x - r.origin).dot(n) / dn;
    (0.0..=r.length)
        .contains(&t)
        .then(|| (r.at(t) - x).length())
}

fn segment_distance(r: &StoredRay, x: Vec3) -> f32 {
    let t = (x - r.origin).dot(r.dir).clamp(0.0, r.length);
    (r.at(t) - x).length()
}

/// Distance to the segment's part on the front side of the plane (the half-ball metric).
fn half_ball_distance(r: &StoredRay, x: Vec3, n: Vec3) -> f32 {
    // The segments end on the plane, so the whole segment is on the front side.
    debug_assert!((r.at(r.length) - x).dot(n).abs() < 1e-3 || (r.origin - x).dot(n) > 0.0);
    segment_distance(r, x)
}

fn line_distance(r: &StoredRay, x: Vec3) -> f32 {
    let v = x - r.origin;
    (v - r.dir * v.dot(r.dir)).length()
}

fn query_points() -> Vec<Vec3> {
    let mut pts = Vec::new();
    for i in -2..=2 {
        for j in -2..=2 {
            pts.push(Vec3::new(i as f32 * 1.2, 0.0, j as f32 * 1.2));
        }
    }
    pts
}

#[test]
fn constant_field_gives_the_exact_irradiance_for_every_estimator() {
    let rays = constant_field(1_500_000);
    let n = Vec3::Y;
    let r = 0.4;
    let exact = PI * RADIANCE;
    let cases: [(Estimator, Kernel, &str); 5] = [
        (Estimator::Disc, Kernel::Box, "disc"),
        (Estimator::Disc, Kernel::Epanechnikov, "disc epanechnikov"),
        (Estimator::HalfBall, Kernel::Box, "half-ball 2cos/(1+cos)"),
        (Estimator::Line, Kernel::Box, "line cos"),
        (
            Estimator::Line,
            Kernel::Epanechnikov,
            "line cos epanechnikov",
        ),
    ];
    for (est, kernel, name) in cases {
        let mut total = 0.0f64;
        let pts = query_points();
        for &x in &pts {
            let found: Vec<(&StoredRay, f32)> = rays
                .iter()
                .filter_map(|ray| {
                    let d = match est {
                        Estimator::Disc => disc_distance(ray, x, n)?,
                        Estimator::HalfBall => half_ball_distance(ray, x, n),
                        Estimator::Line => line_distance(ray, x),
                    };
                    (d <= r).then_some((ray, d))
                })
                .collect();
            total += f64::from(irradiance(found, x, n, r, est, kernel).0[0]);
        }
        let mean = total / pts.len() as f64;
        eprintln!("{name}: {mean:.4} (exact {exact:.4})");
        assert!(
            (mean / f64::from(exact) - 1.0).abs() < 0.03,
            "{name}: {mean} vs {exact}"
        );
    }
    // Without its weight the half-ball over-estimates by 3/2 (digest §2).
    let x = Vec3::ZERO;
    let unweighted: f32 = rays
        .iter()
        .filter(|ray| half_ball_distance(ray, x, n) <= r)
        .map(|ray| ray.power.0[0] / (PI * r * r))
        .sum();
    eprintln!(
        "unweighted half-ball: {unweighted:.4} = {:.3} E",
        unweighted / exact
    );
    assert!((unweighted / exact - 1.5).abs() < 0.1);
}

/// At equal k on the same field, the k-th distance under each metric relative to the disc:
/// line ≈ 1/√2 ≈ 0.707, half-ball (segments ending at the surface) ≈ √(2/3) ≈ 0.816.
#[test]
fn knn_radius_per_metric_at_equal_k() {
    let rays = constant_field(1_000_000);
    let n = Vec3::Y;
    let k = 100;
    let mut sums = [0.0f64; 3];
    let pts = query_points();
    for &x in &pts {
        let mut d: [Vec<f32>; 3] = [Vec::new(), Vec::new(), Vec::new()];
        for ray in &rays {
            if let Some(s) = disc_distance(ray, x, n) {
                d[0].push(s);
            }
            d[1].push(half_ball_distance(ray, x, n));
            d[2].push(line_distance(ray, x));
        }
        for (i, v) in d.iter_mut().enumerate() {
            let (_, kth, _) = v.select_nth_unstable_by(k - 1, f32::total_cmp);
            sums[i] += f64::from(*kth);
        }
    }
    let [disc, half, line] = sums.map(|s| s / pts.len() as f64);
    eprintln!(
        "mean kNN radius at k = {k}: disc {disc:.4} m, half-ball {half:.4} m ({:.3}), line {line:.4} m ({:.3})",
        half / disc,
        line / disc
    );
    assert!((line / disc - 0.5f64.sqrt()).abs() < 0.04);
    assert!((half / disc - (2.0f64 / 3.0).sqrt()).abs() < 0.04);
}

/// Isotropic rays of length ℓ filling a cube: fluence deep inside = N Φ ℓ / volume.
#[test]
fn track_length_fluence_in_free_space() {
    let side = 4.0f32;
    let len = 0.5f32;
    let n = 400_000;
    let mut rng = CounterRng::new(Domain::Misc, 5, 0, 0);
    let rays: Vec<StoredRay> = (0..n)
        .map(|_| StoredRay {
            origin: (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * side,
            dir: sample_uniform_sphere(rng.next_2d()),
            length: len,
            power: Rgb::splat(1.0),
            path: 0,
            end_instance: StoredRay::ESCAPED,
            bounce: 0,
            flags: RayFlags::default(),
        })
        .collect();
    let exact = n as f32 * len / side.powi(3);
    let mut total = 0.0;
    let pts = [
        Vec3::ZERO,
        Vec3::new(0.5, -0.3, 0.2),
        Vec3::new(-0.4, 0.4, -0.5),
    ];
    for x in pts {
        total += fluence(rays.iter(), x, 0.3).0[0];
    }
    let mean = total / pts.len() as f32;
    assert!((mean / exact - 1.0).abs() < 0.03, "{mean} vs {exact}");
}
