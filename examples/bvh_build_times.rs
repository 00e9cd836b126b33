//! Wall-clock build times of the two BVH levels on generated inputs, including the
//! degenerate ones (coincident instances, repeated triangles, evenly spaced rows), and the
//! large room's build time and closest-hit throughput (one thread) with a hash of every
//! hit, so that two versions of the builder can be compared for speed and for identical
//! hits. Uses only the public API, so it runs against older versions of `src/` too.
//!
//!     cargo run --release --example bvh_build_times -- [KIND N]...
//!
//! KIND: `instances-identical`, `instances-row`, `instances-random`, `triangles-repeated`,
//! `triangles-random`, `triangles-10pct-duplicates`, or `room` (N = trace rounds).
//! Without arguments, a default set. Each figure is the best of three builds.

use std::path::Path;
use std::time::Instant;

use glam::{Affine3A, Vec3};
use obvhs::BvhBuildParams;
use raymap::accel::{MeshBvh, SceneAccel};
use raymap::load::{LoadOptions, load_scene};
use raymap::math::Ray;
use raymap::sampling::{CounterRng, Domain, sample_uniform_sphere};
use raymap::shading::PreparedScene;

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

/// Best of three runs of `f`, in seconds.
fn best_of_three(mut f: impl FnMut()) -> f64 {
    (0..3)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn instances(kind: &str, n: usize) -> f64 {
    let (p, t) = cube();
    let mut rng = CounterRng::new(Domain::Misc, 5, 0, 0);
    let xfs: Vec<Affine3A> = (0..n)
        .map(|i| match kind {
            "instances-identical" => Affine3A::IDENTITY,
            "instances-row" => Affine3A::from_translation(Vec3::X * 2.0 * i as f32),
            _ => {
                let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                Affine3A::from_translation(u * 200.0)
            }
        })
        .collect();
    best_of_three(|| {
        let accel = SceneAccel::new([(p.as_slice(), t.as_slice())], xfs.iter().map(|&x| (0, x)));
        std::hint::black_box(accel);
    })
}

fn triangles(kind: &str, n: usize) -> f64 {
    let mut rng = CounterRng::new(Domain::Misc, 7, 0, 0);
    let mut v = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
    let mut positions = Vec::with_capacity(3 * n);
    let mut tris: Vec<[u32; 3]> = Vec::with_capacity(n);
    for i in 0..n {
        let copy = match kind {
            "triangles-repeated" => i > 0,
            "triangles-10pct-duplicates" => i > 0 && i % 10 == 0,
            _ => false,
        };
        if copy {
            tris.push(tris[0]);
            continue;
        }
        let c = v() * 100.0;
        let base = positions.len() as u32;
        positions.extend([c + v(), c + v(), c + v()]);
        tris.push([base, base + 1, base + 2]);
    }
    best_of_three(|| {
        let mesh = MeshBvh::new(&positions, &tris, BvhBuildParams::medium_build());
        std::hint::black_box(mesh);
    })
}

fn room(rounds: usize) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/large-room.glb");
    let scene = load_scene(&path, &LoadOptions::default()).expect("bundled scene loads");
    let build = best_of_three(|| {
        std::hint::black_box(PreparedScene::build_accel(&scene));
    });
    let accel = PreparedScene::build_accel(&scene);
    let b = scene.bounds();
    let mut rng = CounterRng::new(Domain::Misc, 42, 0, 0);
    let rays: Vec<Ray> = (0..1 << 18)
        .map(|_| {
            let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            Ray::new(b.min + u * b.extent(), sample_uniform_sphere(rng.next_2d()))
        })
        .collect();
    // FNV-1a over every hit's bits.
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut hits = 0;
    for h in rays.iter().filter_map(|r| accel.intersect(r)) {
        hits += 1;
        for x in [
            h.t.to_bits(),
            h.instance,
            h.triangle,
            h.b1.to_bits(),
            h.b2.to_bits(),
        ] {
            hash = (hash ^ u64::from(x)).wrapping_mul(0x100_0000_01b3);
        }
    }
    let mut best = f64::INFINITY;
    for _ in 0..rounds.max(1) {
        let t = Instant::now();
        let n = rays.iter().filter_map(|r| accel.intersect(r)).count();
        best = best.min(t.elapsed().as_secs_f64());
        assert_eq!(n, hits);
    }
    println!(
        "room: build {:.1} ms, closest hit {:.2} Mrays/s (1 thread, best of {rounds}), {hits} hits, hash {hash:016x}",
        build * 1e3,
        rays.len() as f64 / best / 1e6
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let default = [
        "instances-random 100000",
        "instances-identical 16000",
        "instances-identical 100000",
        "instances-row 16000",
        "triangles-repeated 16000",
        "triangles-random 1000000",
        "triangles-10pct-duplicates 1000000",
        "room 3",
    ];
    let runs: Vec<(String, usize)> = if args.is_empty() {
        default
            .iter()
            .map(|s| {
                let (k, n) = s.split_once(' ').expect("pair");
                (k.to_string(), n.parse().expect("count"))
            })
            .collect()
    } else {
        args.chunks(2)
            .map(|c| {
                (
                    c[0].clone(),
                    c.get(1).and_then(|n| n.parse().ok()).unwrap_or(1),
                )
            })
            .collect()
    };
    for (kind, n) in runs {
        match kind.as_str() {
            "room" => room(n),
            k if k.starts_with("instances-") => println!("{k} {n}: {:.3} s", instances(k, n)),
            k if k.starts_with("triangles-") => println!("{k} {n}: {:.3} s", triangles(k, n)),
            k => eprintln!("unknown kind {k}"),
        }
    }
}
