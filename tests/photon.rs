//! Photon tracing: emitted power per light kind, energy conservation per bounce in a closed
//! box, ray consistency, bit-identical suffix retracing and thread-count independence.

use std::f64::consts::PI;
use std::path::Path;

use glam::{Affine3A, Vec3};
use raymap::color::Rgb;
use raymap::load::{LoadOptions, load_scene};
use raymap::paths::{PathStore, RayFlags, StoredRay};
use raymap::photon::{
    PathStart, PhotonSettings, PhotonStats, emit_photon, retrace_from, trace_batch_into,
    trace_path, trace_path_into, trace_photons, trace_photons_with_stats, trace_range_into,
};
use raymap::scene::{Instance, Light, Material, Mesh, Scene};
use raymap::shading::PreparedScene;

// ---------------------------------------------------------------------------------------
// Scene helpers

fn mesh(name: &str, positions: Vec<Vec3>, triangles: Vec<[u32; 3]>, materials: Vec<u32>) -> Mesh {
    let mut m = Mesh {
        name: name.into(),
        positions,
        triangles,
        triangle_materials: materials,
        ..Default::default()
    };
    m.update_bounds();
    m
}

/// A square [-s, s]² at height `y` in the XZ plane; front face +Y when `up`.
fn quad(y: f32, s: f32, up: bool, material: u32) -> Mesh {
    let tris = if up {
        vec![[0, 1, 2], [0, 2, 3]]
    } else {
        vec![[0, 2, 1], [0, 3, 2]]
    };
    mesh(
        "quad",
        vec![
            Vec3::new(-s, y, -s),
            Vec3::new(-s, y, s),
            Vec3::new(s, y, s),
            Vec3::new(s, y, -s),
        ],
        tris,
        vec![material; 2],
    )
}

/// The closed box [-1, 1]³ with every face's front (counter-clockwise) side pointing
/// inwards; the ceiling (y = +1) uses `ceiling`, the other faces `walls`.
fn inward_box(walls: u32, ceiling: u32) -> Mesh {
    let p: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            )
        })
        .collect();
    // Outward-facing quads (as in tests/render.rs), reversed below.
    let quads = [
        ([0, 2, 3, 1], walls),
        ([4, 5, 7, 6], walls),
        ([0, 1, 5, 4], walls),
        ([2, 6, 7, 3], ceiling),
        ([0, 4, 6, 2], walls),
        ([1, 3, 7, 5], walls),
    ];
    let mut tris = Vec::new();
    let mut mats = Vec::new();
    for (q, m) in quads {
        tris.push([q[0], q[2], q[1]]);
        tris.push([q[0], q[3], q[2]]);
        mats.extend([m, m]);
    }
    mesh("box", p, tris, mats)
}

fn single(meshes: Vec<Mesh>, materials: Vec<Material>, lights: Vec<Light>) -> PreparedScene {
    let instances = (0..meshes.len())
        .map(|i| Instance::new(format!("i{i}"), i, i as u32, Affine3A::IDENTITY))
        .collect();
    PreparedScene::new(Scene {
        meshes,
        instances,
        materials,
        punctual_lights: lights,
        ..Default::default()
    })
}

fn emitter(emission: Rgb, albedo: Rgb, double_sided: bool) -> Material {
    let mut m = Material::diffuse("lamp", albedo);
    m.emission = emission;
    m.double_sided = double_sided;
    m
}

fn load(name: &str) -> PreparedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    PreparedScene::new(load_scene(&path, &LoadOptions::default()).expect("bundled scene"))
}

fn path_rays(store: &PathStore, i: u32) -> Vec<StoredRay> {
    store
        .path(i)
        .rays
        .iter()
        .map(|&k| *store.ray(k).expect("live ray"))
        .collect()
}

/// Asserts |got − want| ≤ 5 σ (+ a tiny relative slack for f32 sums).
fn assert_close(what: &str, got: f64, want: f64, sigma: f64) {
    let tol = 5.0 * sigma + 1e-4 * want.abs();
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, want {want} ± {tol}"
    );
}

/// Σ and standard error of the sum of per-path values.
fn sum_and_sigma(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let sum: f64 = values.iter().sum();
    let mean = sum / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (sum, (var * n).sqrt())
}

// ---------------------------------------------------------------------------------------
// Emission

/// A floor, a one-sided and a double-sided area light, a point, a spot and a directional
/// light.
fn every_light_kind() -> PreparedScene {
    single(
        vec![
            quad(0.0, 2.0, true, 0),
            quad(1.5, 0.2, false, 1),
            quad(1.0, 0.1, true, 2),
        ],
        vec![
            Material::diffuse("floor", Rgb::splat(0.5)),
            emitter(Rgb::new(3.0, 2.0, 1.0), Rgb::BLACK, false),
            emitter(Rgb::new(10.0, 20.0, 30.0), Rgb::splat(0.2), true),
        ],
        vec![
            Light::Point {
                name: "p".into(),
                position: Vec3::new(0.5, 1.0, 0.0),
                intensity: Rgb::new(1.0, 1.0, 2.0),
            },
            Light::Spot {
                name: "s".into(),
                position: Vec3::new(-0.5, 1.2, 0.0),
                direction: Vec3::NEG_Y,
                intensity: Rgb::new(4.0, 3.0, 1.0),
                cos_inner: 0.95,
                cos_outer: 0.8,
            },
            Light::Directional {
                name: "d".into(),
                direction: Vec3::new(0.2, -1.0, 0.1).normalize(),
                irradiance: Rgb::new(0.3, 0.2, 0.4),
            },
        ],
    )
}

#[test]
fn mean_emitted_power_equals_total_light_power() {
    let scene = every_light_kind();
    assert_eq!(scene.lights.lights.len(), 3 + 2 + 2);
    let n = 200_000u32;
    let total = scene.lights.total_power();
    let emitted: Vec<Rgb> = (0..n)
        .map(|i| emit_photon(&scene, 3, n, i).expect("lights").power)
        .collect();
    for c in 0..3 {
        let v: Vec<f64> = emitted.iter().map(|p| f64::from(p.0[c])).collect();
        let (sum, sigma) = sum_and_sigma(&v);
        // mean of initial powers × N = Σ over the N paths.
        assert_close(&format!("channel {c}"), sum, f64::from(total.0[c]), sigma);
    }
    // The traced store reports the same emitted power on its bounce-0 rays.
    let settings = PhotonSettings {
        photons: 20_000,
        seed: 3,
        max_depth: 1,
        rr_depth: 3,
    };
    let (store, stats) = trace_photons_with_stats(&scene, &settings);
    assert_eq!(stats.rays, 20_000);
    assert_eq!(store.ray_count(), 20_000);
    let direct: f32 = (0..20_000)
        .map(|i| emit_photon(&scene, 3, 20_000, i).unwrap().power.0[1])
        .sum();
    assert!((stats.emitted_power_w.0[1] - direct).abs() < 1e-3 * direct);
}

/// Power (W, per channel 0) carried by the bounce-0 rays of `store` that end within
/// `radius` of `centre` on the floor, as per-path values.
fn landed_within(store: &PathStore, centre: Vec3, radius: f32) -> Vec<f64> {
    (0..store.path_count() as u32)
        .map(|i| {
            let r = path_rays(store, i)[0];
            match r.end() {
                Some(e) if (e - centre).length() <= radius && e.y.abs() < 1e-3 => {
                    f64::from(r.power.0[0])
                }
                _ => 0.0,
            }
        })
        .collect()
}

fn first_rays_only(photons: u32) -> PhotonSettings {
    PhotonSettings {
        photons,
        seed: 17,
        max_depth: 1,
        rr_depth: 3,
    }
}

#[test]
fn point_light_power_through_a_disc() {
    let (h, r, i) = (1.0f32, 1.0f32, 2.5f32);
    let scene = single(
        vec![quad(0.0, 50.0, true, 0)],
        vec![Material::diffuse("floor", Rgb::splat(0.5))],
        vec![Light::Point {
            name: "p".into(),
            position: Vec3::new(0.0, h, 0.0),
            intensity: Rgb::splat(i),
        }],
    );
    let store = trace_photons(&scene, &first_rays_only(100_000));
    let (sum, sigma) = sum_and_sigma(&landed_within(&store, Vec3::ZERO, r));
    let (h, r) = (f64::from(h), f64::from(r));
    let want = f64::from(i) * 2.0 * PI * (1.0 - h / (h * h + r * r).sqrt());
    assert_close("point light", sum, want, sigma);
}

#[test]
fn spot_light_power_through_a_disc_follows_the_falloff() {
    let (h, i, ci, co) = (1.0f32, 4.0f32, 0.95f32, 0.8f32);
    let scene = single(
        vec![quad(0.0, 50.0, true, 0)],
        vec![Material::diffuse("floor", Rgb::splat(0.5))],
        vec![Light::Spot {
            name: "s".into(),
            position: Vec3::new(0.0, h, 0.0),
            direction: Vec3::NEG_Y,
            intensity: Rgb::splat(i),
            cos_inner: ci,
            cos_outer: co,
        }],
    );
    let store = trace_photons(&scene, &first_rays_only(100_000));
    // Everything lands on the floor.
    let all = landed_within(&store, Vec3::ZERO, 1e3);
    let (sum, sigma) = sum_and_sigma(&all);
    assert_close(
        "spot total",
        sum,
        f64::from(scene.lights.total_power().0[0]),
        sigma,
    );
    // A disc whose edge cuts through the falloff ring: 2π I ∫_{cos_r}^1 falloff dcos.
    for r in [0.2f32, 0.5, 0.65] {
        let cos_r = f64::from(h) / f64::from(h * h + r * r).sqrt();
        let steps = 100_000;
        let integral: f64 = (0..steps)
            .map(|k| {
                let c = cos_r + (1.0 - cos_r) * (k as f64 + 0.5) / steps as f64;
                f64::from(Light::spot_falloff(c as f32, ci, co)) * (1.0 - cos_r) / steps as f64
            })
            .sum();
        let want = f64::from(i) * 2.0 * PI * integral;
        let (sum, sigma) = sum_and_sigma(&landed_within(&store, Vec3::ZERO, r));
        assert_close(&format!("spot disc r={r}"), sum, want, sigma);
    }
}

#[test]
fn directional_light_covers_the_scene_and_lands_e_a_cos() {
    let e = 2.0f32;
    let dir = Vec3::new(0.3, -1.0, 0.2).normalize();
    let scene = single(
        vec![quad(0.0, 1.0, true, 0)],
        vec![Material::diffuse("black floor", Rgb::BLACK)],
        vec![Light::Directional {
            name: "sun".into(),
            direction: dir,
            irradiance: Rgb::splat(e),
        }],
    );
    let settings = PhotonSettings {
        max_depth: 4,
        ..first_rays_only(100_000)
    };
    let (store, stats) = trace_photons_with_stats(&scene, &settings);
    let (centre, radius) = (scene.lights.scene_center, scene.lights.scene_radius);
    let mut landed = Vec::new();
    for i in 0..store.path_count() as u32 {
        let rays = path_rays(&store, i);
        // Black floor: every path is one ray, on the floor or escaping.
        assert_eq!(rays.len(), 1);
        let r = rays[0];
        assert_eq!(r.dir, dir);
        assert!((r.origin - centre).length() >= radius);
        if r.length.is_finite() {
            assert_eq!(r.end_instance, 0);
            landed.push(f64::from(r.power.0[0]));
        } else {
            assert_eq!(r.end_instance, StoredRay::ESCAPED);
            landed.push(0.0);
        }
    }
    let (sum, sigma) = sum_and_sigma(&landed);
    let want = f64::from(e) * 4.0 * f64::from(-dir.y);
    assert_close("directional on floor", sum, want, sigma);
    // Total emitted power E π R², and the escaped fraction is the rest.
    let total = f64::from(stats.emitted_power_w.0[0]);
    assert!((total - f64::from(e) * PI * f64::from(radius).powi(2)).abs() < 1e-3 * total);
    let hit_fraction = 4.0 * f64::from(-dir.y) / (PI * f64::from(radius).powi(2));
    assert!((stats.escaped_fraction - (1.0 - hit_fraction)).abs() < 0.01);
}

#[test]
fn area_light_emits_cosine_distributed_from_its_front_face() {
    // A one-sided emitter facing down over a floor: directions are cos-distributed about
    // −Y, so P(cos θ > c) = 1 − c².
    let scene = single(
        vec![quad(0.0, 50.0, true, 0), quad(1.0, 0.25, false, 1)],
        vec![
            Material::diffuse("floor", Rgb::splat(0.5)),
            emitter(Rgb::splat(5.0), Rgb::BLACK, false),
        ],
        vec![],
    );
    let n = 50_000u32;
    let mut above = [0u32; 3];
    for i in 0..n {
        let e = emit_photon(&scene, 2, n, i).unwrap();
        let cos = -e.dir.y;
        assert!(cos >= 0.0 && e.origin.y < 1.0 && e.origin.x.abs() <= 0.25);
        for (k, c) in [0.25f32, 0.5, 0.75].iter().enumerate() {
            above[k] += u32::from(cos > *c);
        }
    }
    for (k, c) in [0.25f64, 0.5, 0.75].iter().enumerate() {
        let p = 1.0 - c * c;
        let f = f64::from(above[k]) / f64::from(n);
        assert!(
            (f - p).abs() < 5.0 * (p * (1.0 - p) / f64::from(n)).sqrt(),
            "{c}: {f}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Energy conservation

/// In a closed box whose every surface (the emitting ceiling included) has albedo ρ, the
/// bounce-b rays carry Φ ρ^b in expectation, per channel, with Russian roulette on.
#[test]
fn closed_diffuse_box_carries_rho_to_the_b_per_bounce() {
    let rho = Rgb::new(0.5, 0.6, 0.7);
    let mut scene = Scene {
        meshes: vec![inward_box(0, 1)],
        instances: vec![Instance::new(
            "box".into(),
            0,
            0,
            Affine3A::from_scale(Vec3::new(1.5, 1.0, 2.0)),
        )],
        materials: vec![
            Material::diffuse("walls", rho),
            emitter(Rgb::new(1.0, 0.5, 0.25), rho, false),
        ],
        ..Default::default()
    };
    scene.meshes[0].update_bounds();
    let scene = PreparedScene::new(scene);
    let phi = scene.lights.total_power();
    let settings = PhotonSettings {
        photons: 200_000,
        seed: 5,
        max_depth: 12,
        rr_depth: 1,
    };
    let (store, stats) = trace_photons_with_stats(&scene, &settings);
    // The box is closed: no photon may leave it (see `closed_box_never_leaks`).
    assert_eq!(stats.escaped_paths, 0, "escaped {}", stats.escaped_paths);
    let bounces = 5;
    // per_path[b][c][i]: power of path i's bounce-b ray (0 when it has none).
    let mut per_path = vec![vec![vec![0.0f64; store.path_count()]; 3]; bounces];
    for i in 0..store.path_count() as u32 {
        for r in path_rays(&store, i) {
            assert!(!r.length.is_finite() || r.end_instance == 0);
            let b = r.bounce as usize;
            if b < bounces {
                for (channel, power) in per_path[b].iter_mut().zip(r.power.0) {
                    channel[i as usize] = f64::from(power);
                }
            }
        }
    }
    for (b, channels) in per_path.iter().enumerate() {
        for (c, values) in channels.iter().enumerate() {
            let (sum, sigma) = sum_and_sigma(values);
            let want = f64::from(phi.0[c]) * f64::from(rho.0[c]).powi(b as i32);
            if b == 0 {
                // Every photon reaches a wall, with exactly Φ / N.
                assert!((sum - want).abs() < 1e-4 * want, "bounce 0 channel {c}");
            }
            assert_close(&format!("bounce {b} channel {c}"), sum, want, sigma);
        }
    }
}

/// obvhs 0.4's `CwBvhNode::intersect_ray` clamps the entry distance of every child box to
/// `EPSILON = 1e-4` (object-space ray units), so without care a triangle closer than that
/// along the ray is never tested, and a photon that scatters within ~1e-4 m of a corner
/// (its origin pushed 1e-4 m off the wall by `offset_origin`) flies through the adjacent
/// wall. The mesh BVH starts its traversal behind the origin to avoid this.
#[test]
fn closed_box_never_leaks() {
    let scene = PreparedScene::new(Scene {
        meshes: vec![inward_box(0, 1)],
        instances: vec![Instance::new("box".into(), 0, 0, Affine3A::IDENTITY)],
        materials: vec![
            Material::diffuse("walls", Rgb::splat(0.5)),
            emitter(Rgb::WHITE, Rgb::splat(0.5), false),
        ],
        ..Default::default()
    });
    // Minimal reproduction: 3.3e-5 m from the x = 1 wall, heading into it (hit at t ≈ 6e-5).
    let ray = raymap::math::Ray::new(
        Vec3::new(0.999_967_4, 0.273_231_6, -0.999_95),
        Vec3::new(0.553_398_4, -0.433_084_3, 0.711_469),
    );
    assert!(
        scene.accel.intersect(&ray).is_some(),
        "BVH misses a hit at t ≈ 6e-5"
    );
    let settings = PhotonSettings {
        photons: 200_000,
        seed: 5,
        max_depth: 12,
        rr_depth: 1,
    };
    let (_, stats) = trace_photons_with_stats(&scene, &settings);
    assert_eq!(stats.escaped_paths, 0);
}

/// A white box without roulette: every path runs to max_depth with constant power.
#[test]
fn white_box_without_roulette_keeps_every_path_to_max_depth() {
    let scene = PreparedScene::new(Scene {
        meshes: vec![inward_box(0, 1)],
        instances: vec![Instance::new("box".into(), 0, 0, Affine3A::IDENTITY)],
        materials: vec![
            Material::diffuse("walls", Rgb::WHITE),
            emitter(Rgb::WHITE, Rgb::WHITE, false),
        ],
        ..Default::default()
    });
    let settings = PhotonSettings {
        photons: 500,
        seed: 1,
        max_depth: 7,
        rr_depth: 7,
    };
    let (store, stats) = trace_photons_with_stats(&scene, &settings);
    assert_eq!(stats.max_depth_paths, 500);
    assert_eq!(stats.rays, 500 * 7);
    assert!((stats.rays_per_path - 7.0).abs() < 1e-12);
    for i in 0..500 {
        let rays = path_rays(&store, i);
        assert!(rays.iter().all(|r| r.power == rays[0].power));
    }
}

// ---------------------------------------------------------------------------------------
// Ray consistency and flags

fn check_consistency(scene: &PreparedScene, store: &PathStore, settings: &PhotonSettings) {
    for i in 0..store.path_count() as u32 {
        let rays = path_rays(store, i);
        assert!(rays.len() <= settings.max_depth as usize);
        for (b, r) in rays.iter().enumerate() {
            assert_eq!(r.bounce as usize, b);
            assert_eq!(r.path, i);
            assert!((r.dir.length() - 1.0).abs() < 1e-5, "unit direction");
            assert!(r.length > 0.0, "positive length");
            assert!(r.power.is_finite() && r.power.max_channel() > 0.0);
            if r.flags.contains(RayFlags::CAUSTIC) || r.flags.contains(RayFlags::TRANSMITTED) {
                assert!(r.flags.contains(RayFlags::AFTER_SPECULAR));
            }
            if b == 0 {
                assert_eq!(r.flags, RayFlags::default());
            } else {
                let prev = &rays[b - 1];
                let end = prev.end().expect("only the last ray may escape");
                // The next ray starts at the previous end, pushed off the surface by
                // `offset_origin` (1e-4 m at these coordinates) — plus rounding.
                let offset = 1e-4f32.max(end.abs().max_element() * 2e-6);
                let gap = (r.origin - end).length();
                assert!(gap <= offset + 1e-5, "path {i} ray {b}: gap {gap}");
                // CAUSTIC: all scattering specular so far, and at least one.
                let caustic_before = b == 1 || prev.flags.contains(RayFlags::CAUSTIC);
                assert_eq!(
                    r.flags.contains(RayFlags::CAUSTIC),
                    caustic_before && r.flags.contains(RayFlags::AFTER_SPECULAR)
                );
            }
            if b + 1 < rays.len() {
                // The end instance is where the next ray starts from.
                assert_ne!(r.end_instance, StoredRay::ESCAPED);
                assert!((r.end_instance as usize) < scene.scene.instances.len());
            }
        }
    }
}

#[test]
fn rays_are_consistent_in_the_glass_cornell_box() {
    let scene = load("cornell-glass.gltf");
    let settings = PhotonSettings {
        photons: 20_000,
        seed: 2,
        ..Default::default()
    };
    let store = trace_photons(&scene, &settings);
    check_consistency(&scene, &store, &settings);
    let count = |f: RayFlags| store.rays().filter(|(_, r)| r.flags.contains(f)).count();
    // Glass sphere and mirror: caustic, transmitted and plain specular rays all occur.
    assert!(count(RayFlags::CAUSTIC) > 100);
    assert!(count(RayFlags::TRANSMITTED) > 100);
    assert!(count(RayFlags::AFTER_SPECULAR) > count(RayFlags::CAUSTIC));
}

#[test]
fn rays_are_consistent_in_the_plain_cornell_box() {
    let scene = load("cornell-box.gltf");
    let settings = PhotonSettings {
        photons: 20_000,
        seed: 4,
        ..Default::default()
    };
    let (store, stats) = trace_photons_with_stats(&scene, &settings);
    check_consistency(&scene, &store, &settings);
    assert_eq!(store.rays().filter(|(_, r)| r.flags.0 != 0).count(), 0);
    let total = scene.lights.total_power();
    for c in 0..3 {
        let e = stats.emitted_power_w.0[c];
        assert!((e - total.0[c]).abs() < 1e-3 * total.0[c]);
    }
}

#[test]
fn mirror_and_glass_set_the_specular_flags() {
    // Point light above a mirror floor: ray 1 left a specular lobe as the first scattering.
    let mut mirror = Material::diffuse("mirror", Rgb::splat(0.9));
    mirror.metallic = 1.0;
    let mut glass = Material::diffuse("glass", Rgb::WHITE);
    glass.transmission = 1.0;
    let scene = single(
        vec![quad(0.0, 50.0, true, 0), quad(-1.0, 50.0, true, 1)],
        vec![glass, mirror],
        vec![Light::Point {
            name: "p".into(),
            position: Vec3::new(0.0, 1.0, 0.0),
            intensity: Rgb::WHITE,
        }],
    );
    let settings = PhotonSettings {
        photons: 2000,
        seed: 8,
        max_depth: 3,
        rr_depth: 10,
    };
    let store = trace_photons(&scene, &settings);
    let mut transmitted = 0;
    for i in 0..2000 {
        let rays = path_rays(&store, i);
        if rays.len() > 1 && rays[0].dir.y < 0.0 {
            // Ray 0 hits the glass sheet; ray 1 is reflected up or refracted down.
            let r = rays[1];
            assert!(
                r.flags
                    .contains(RayFlags::AFTER_SPECULAR.with(RayFlags::CAUSTIC))
            );
            if r.dir.y < 0.0 {
                transmitted += 1;
                assert!(r.flags.contains(RayFlags::TRANSMITTED));
                // Then the mirror reflects it straight back up: still a caustic chain.
                if let Some(r2) = rays.get(2) {
                    assert!(r2.dir.y > 0.0 && r2.flags.contains(RayFlags::CAUSTIC));
                    assert!(!r2.flags.contains(RayFlags::TRANSMITTED));
                }
            } else {
                assert!(!r.flags.contains(RayFlags::TRANSMITTED));
            }
        }
    }
    assert!(transmitted > 500);
}

// ---------------------------------------------------------------------------------------
// Determinism and retracing

#[test]
fn retraced_suffixes_are_bit_identical() {
    let scene = load("cornell-glass.gltf");
    let settings = PhotonSettings {
        photons: 4000,
        seed: 77,
        ..Default::default()
    };
    let mut cuts = 0;
    let mut pick = raymap::sampling::CounterRng::new(raymap::sampling::Domain::Misc, 1, 0, 0);
    for _ in 0..600 {
        let i = (pick.next_f32() * 4000.0) as u32;
        let (light, rays) = trace_path(&scene, &settings, i);
        assert_ne!(light, raymap::photon::NO_LIGHT);
        // Every cut point of the path, so long paths are covered too.
        for cut in 1..=rays.len() {
            let suffix = retrace_from(&scene, &settings, i, cut as u32, &rays[cut - 1]);
            let mut joined: Vec<StoredRay> = rays[..cut].to_vec();
            joined.extend(suffix);
            assert_eq!(joined.len(), rays.len(), "path {i} cut {cut}");
            for (a, b) in joined.iter().zip(&rays) {
                assert_eq!(a.to_bits(), b.to_bits(), "path {i} cut {cut}");
            }
            cuts += 1;
        }
    }
    assert!(cuts > 1500);
}

#[test]
fn the_hit_instance_alone_gives_the_scene_hit_bit_for_bit() {
    // Suffix retracing recovers the surface a kept ray ended on from that instance alone.
    let scene = load("large-room.glb");
    let settings = PhotonSettings {
        photons: 3000,
        ..Default::default()
    };
    let store = trace_photons(&scene, &settings);
    let mut hits = 0;
    for (_, r) in store.rays().filter(|(_, r)| r.length.is_finite()) {
        let ray = raymap::math::Ray::new(r.origin, r.dir);
        let (h, si) = scene
            .intersect(&ray)
            .expect("a stored ray with a length hits");
        assert_eq!(h.instance, r.end_instance);
        let (hi, sii) = scene
            .intersect_instance(r.end_instance, &ray)
            .expect("its instance");
        assert_eq!(
            (h.t.to_bits(), h.triangle, h.b1.to_bits(), h.b2.to_bits()),
            (
                hi.t.to_bits(),
                hi.triangle,
                hi.b1.to_bits(),
                hi.b2.to_bits()
            )
        );
        assert_eq!(
            (si.p, si.ng, si.ns, si.uv, si.material),
            (sii.p, sii.ng, sii.ns, sii.uv, sii.material)
        );
        hits += 1;
    }
    assert!(hits > 8000, "{hits} rays checked");
    let outside = scene.scene.instances.len() as u32;
    let r = store.rays().next().expect("rays").1;
    assert!(
        scene
            .intersect_instance(outside, &raymap::math::Ray::new(r.origin, r.dir))
            .is_none()
    );
}

fn store_bits(store: &PathStore) -> Vec<(u32, Vec<[u32; 14]>)> {
    (0..store.path_count() as u32)
        .map(|i| {
            (
                store.path(i).light,
                path_rays(store, i).iter().map(StoredRay::to_bits).collect(),
            )
        })
        .collect()
}

#[test]
fn store_does_not_depend_on_the_thread_count() {
    let scene = load("cornell-glass.gltf");
    let settings = PhotonSettings {
        photons: 20_000,
        seed: 123,
        ..Default::default()
    };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| trace_photons(&scene, &settings))
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.path_count(), 20_000);
    assert_eq!(one.ray_count(), two.ray_count());
    assert_eq!(store_bits(&one), store_bits(&two));
    // Same keys too (insertion order is the path order).
    for i in 0..20_000 {
        assert_eq!(one.path(i).rays, two.path(i).rays);
    }
    // Tracing a path alone gives exactly its stored rays.
    for i in (0..20_000).step_by(97) {
        let (light, rays) = trace_path(&scene, &settings, i);
        assert_eq!(light, one.path(i).light);
        let alone: Vec<_> = rays.iter().map(StoredRay::to_bits).collect();
        assert_eq!(alone, store_bits(&one)[i as usize].1);
    }
}

#[test]
fn breadth_first_batches_equal_path_by_path_tracing() {
    // `trace_photons` traces chunks of paths breadth first; every path must come out as
    // tracing it alone gives, in place, with its light and end offset.
    let (glass, room) = (load("cornell-glass.gltf"), load("large-room.glb"));
    for (name, scene, max_depth) in [
        ("cornell-glass.gltf", &glass, 12),
        ("large-room.glb", &room, 12),
        ("large-room.glb", &room, 1),
        ("large-room.glb", &room, 0),
    ] {
        let settings = PhotonSettings {
            photons: 5000,
            seed: 9,
            max_depth,
            ..Default::default()
        };
        for range in [0..1, 0..256, 1000..1333, 4990..5000] {
            // Something already in `out`: offsets are absolute, earlier rays untouched.
            let (_, before) = trace_path(scene, &settings, 4321);
            let mut out = before.clone();
            let mut ends = Vec::new();
            trace_range_into(scene, &settings, range.clone(), &mut ends, &mut out);
            assert_eq!(ends.len(), range.len());
            let mut want = before.clone();
            let mut want_ends = Vec::new();
            for i in range.clone() {
                let light = trace_path_into(scene, &settings, i, &mut want);
                want_ends.push((light, want.len()));
            }
            assert_eq!(ends, want_ends, "{name} depth {max_depth} paths {range:?}");
            let bits = |r: &[StoredRay]| r.iter().map(StoredRay::to_bits).collect::<Vec<_>>();
            assert_eq!(
                bits(&out),
                bits(&want),
                "{name} depth {max_depth} paths {range:?}"
            );
        }
    }
}

#[test]
fn resumed_batches_equal_suffix_retracing() {
    // Reshooting traces many suffixes (and some whole paths) in one breadth-first batch.
    let scene = load("cornell-glass.gltf");
    let settings = PhotonSettings {
        photons: 3000,
        seed: 31,
        ..Default::default()
    };
    let mut starts = Vec::new();
    let mut want = Vec::new();
    let mut want_ends = Vec::new();
    for i in (0..3000).step_by(5) {
        let (light, rays) = trace_path(&scene, &settings, i);
        // Cut every path somewhere (bounce 0: traced anew), after its last ray too.
        let cut = (i as usize / 5) % (rays.len() + 2);
        if cut == 0 {
            starts.push(PathStart::Emit(i));
            want.extend_from_slice(&rays);
            want_ends.push((light, want.len()));
        } else {
            let prefix = rays[(cut - 1).min(rays.len() - 1)];
            let from_bounce = u32::from(prefix.bounce) + 1;
            starts.push(PathStart::Resume {
                index: i,
                from_bounce,
                prefix,
            });
            want.extend(retrace_from(&scene, &settings, i, from_bounce, &prefix));
            want_ends.push((raymap::photon::NO_LIGHT, want.len()));
        }
    }
    let (mut ends, mut out) = (Vec::new(), Vec::new());
    trace_batch_into(&scene, &settings, &starts, &mut ends, &mut out);
    assert_eq!(ends, want_ends);
    let bits = |r: &[StoredRay]| r.iter().map(StoredRay::to_bits).collect::<Vec<_>>();
    assert_eq!(bits(&out), bits(&want));
    assert!(out.len() > 600, "{} rays", out.len());
}

#[test]
fn path_geometry_does_not_depend_on_the_photon_count() {
    // Only the 1/N power scale changes with N; directions, hits and lengths do not.
    let scene = load("cornell-box.gltf");
    let a = PhotonSettings {
        photons: 1000,
        seed: 6,
        ..Default::default()
    };
    let b = PhotonSettings { photons: 3000, ..a };
    for i in 0..1000 {
        let (la, ra) = trace_path(&scene, &a, i);
        let (lb, rb) = trace_path(&scene, &b, i);
        assert_eq!(la, lb);
        assert_eq!(ra.len(), rb.len());
        for (x, y) in ra.iter().zip(&rb) {
            assert_eq!(
                (x.origin, x.dir, x.length, x.flags),
                (y.origin, y.dir, y.length, y.flags)
            );
            let ratio = x.power.0[0] / y.power.0[0];
            assert!((ratio - 3.0).abs() < 1e-4);
        }
    }
}

#[test]
fn stats_report_sizes() {
    let scene = load("cornell-box.gltf");
    let settings = PhotonSettings {
        photons: 2000,
        ..Default::default()
    };
    let (store, stats): (PathStore, PhotonStats) = trace_photons_with_stats(&scene, &settings);
    assert_eq!(stats.paths, 2000);
    assert_eq!(stats.rays as usize, store.ray_count());
    assert_eq!(stats.stored_ray_bytes, std::mem::size_of::<StoredRay>());
    assert_eq!(stats.bytes_per_ray, PathStore::bytes_per_ray());
    assert!(stats.rays_per_path >= 1.0 && stats.trace_ms > 0.0);
    let json = serde_json::to_value(&stats).unwrap();
    assert!(json.get("trace_ms").is_some() && json.get("escaped_fraction").is_some());
}
