//! The two-level BVH against brute force: closest hit, shadow rays, box overlap, moving
//! instances, and watertightness on closed meshes.

use std::collections::HashMap;

use glam::{Affine3A, Quat, Vec3, Vec3A};
use raymap::accel::{SceneAccel, triangle_overlaps_box};
use raymap::math::{Aabb, Ray};
use raymap::sampling::{CounterRng, Domain, sample_uniform_sphere};

/// An indexed mesh from a triangle soup, merging bit-identical vertices.
fn indexed(tris: &[obvhs::triangle::Triangle]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut map: HashMap<[u32; 3], u32> = HashMap::new();
    let mut positions = Vec::new();
    let mut out = Vec::new();
    for t in tris {
        let idx = [t.v0, t.v1, t.v2].map(|v| {
            let key = [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
            *map.entry(key).or_insert_with(|| {
                positions.push(Vec3::from(v));
                (positions.len() - 1) as u32
            })
        });
        out.push(idx);
    }
    (positions, out)
}

fn icosphere(subdivisions: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    indexed(&obvhs::test_util::geometry::icosphere(subdivisions))
}

/// Double-precision Möller–Trumbore: (t, barycentric margin) of the closest hit.
fn brute_force(ray: &Ray, world: &[(u32, u32, [Vec3; 3])]) -> Option<(f64, u32, u32, f64)> {
    let o = ray.origin.as_dvec3();
    let d = ray.dir.as_dvec3();
    let mut best: Option<(f64, u32, u32, f64)> = None;
    for &(inst, tri, [a, b, c]) in world {
        let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
        let e1 = b - a;
        let e2 = c - a;
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-300 {
            continue;
        }
        let s = o - a;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        let t = e2.dot(q) / det;
        let margin = u.min(v).min(1.0 - u - v);
        if margin >= -1e-9 && t > 0.0 && t <= f64::from(ray.t_max) && best.is_none_or(|b| t < b.0) {
            best = Some((t, inst, tri, margin));
        }
    }
    best
}

struct TestScene {
    meshes: Vec<(Vec<Vec3>, Vec<[u32; 3]>)>,
    instances: Vec<(u32, Affine3A)>,
}

impl TestScene {
    fn random(seed: u64) -> Self {
        let mut rng = CounterRng::new(Domain::Misc, seed, 0, 0);
        let sphere = icosphere(2);
        // A random triangle soup.
        let mut soup_p = Vec::new();
        let mut soup_t = Vec::new();
        for i in 0..200u32 {
            let c = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0;
            for _ in 0..3 {
                soup_p.push(
                    c + (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 0.4,
                );
            }
            soup_t.push([3 * i, 3 * i + 1, 3 * i + 2]);
        }
        let meshes = vec![sphere, (soup_p, soup_t)];
        let mut instances = Vec::new();
        for i in 0..12 {
            let scale = Vec3::new(
                0.3 + rng.next_f32(),
                0.3 + rng.next_f32(),
                if i % 5 == 0 {
                    -0.5
                } else {
                    0.5 + rng.next_f32()
                },
            );
            let rot =
                Quat::from_axis_angle(sample_uniform_sphere(rng.next_2d()), rng.next_f32() * 6.0);
            let t = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 6.0;
            instances.push((
                i % 2,
                Affine3A::from_scale_rotation_translation(scale, rot, t),
            ));
        }
        TestScene { meshes, instances }
    }

    fn accel(&self) -> SceneAccel {
        SceneAccel::new(
            self.meshes
                .iter()
                .map(|(p, t)| (p.as_slice(), t.as_slice())),
            self.instances.iter().copied(),
        )
    }

    fn world_triangles(&self) -> Vec<(u32, u32, [Vec3; 3])> {
        let mut out = Vec::new();
        for (i, (m, xf)) in self.instances.iter().enumerate() {
            let (p, t) = &self.meshes[*m as usize];
            for (k, tri) in t.iter().enumerate() {
                out.push((
                    i as u32,
                    k as u32,
                    tri.map(|v| xf.transform_point3(p[v as usize])),
                ));
            }
        }
        out
    }
}

fn random_rays(seed: u64, n: usize, t_max: f32) -> Vec<Ray> {
    let mut rng = CounterRng::new(Domain::Misc, seed, 1, 0);
    (0..n)
        .map(|_| {
            // From anywhere in a 10 m cube towards the central 4 m, so most rays hit.
            let o = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 10.0;
            let target = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 4.0;
            Ray::segment(
                o,
                (target - o).normalize_or(sample_uniform_sphere(rng.next_2d())),
                t_max,
            )
        })
        .collect()
}

fn check_against_brute_force(accel: &SceneAccel, scene: &TestScene, rays: &[Ray]) {
    let world = scene.world_triangles();
    let mut hits = 0;
    for (k, ray) in rays.iter().enumerate() {
        let got = accel.intersect(ray);
        let want = brute_force(ray, &world);
        match (got, want) {
            (Some(h), Some((t, inst, tri, _))) => {
                hits += 1;
                assert!(
                    (f64::from(h.t) - t).abs() <= 1e-4 * t.max(1.0),
                    "ray {k}: t {} vs {t}",
                    h.t
                );
                if (h.instance, h.triangle) != (inst, tri) {
                    // Only acceptable when both candidates sit at the same distance.
                    let other = world
                        .iter()
                        .find(|w| (w.0, w.1) == (h.instance, h.triangle))
                        .unwrap();
                    let alone = brute_force(ray, std::slice::from_ref(other)).unwrap();
                    assert!(
                        (alone.0 - t).abs() <= 1e-4 * t.max(1.0),
                        "ray {k}: wrong triangle"
                    );
                }
            }
            (None, Some((_, _, _, margin))) => {
                assert!(margin < 1e-5, "ray {k} missed a hit well inside a triangle");
            }
            (Some(h), None) => panic!("ray {k}: spurious hit at t = {}", h.t),
            (None, None) => {}
        }
        // A shadow ray towards the closest hit is free; one past it is blocked.
        if let Some(h) = got {
            let short = Ray::segment(ray.origin, ray.dir, h.t * 0.999);
            let long = Ray::segment(ray.origin, ray.dir, h.t * 1.001);
            assert!(!accel.occluded(&short) || accel.intersect(&short).is_some());
            assert!(accel.occluded(&long), "ray {k}: shadow ray missed the hit");
        } else {
            assert!(!accel.occluded(ray));
        }
    }
    assert!(hits > rays.len() / 10, "test scene too sparse: {hits} hits");
}

#[test]
fn closest_hit_and_shadow_rays_match_brute_force() {
    let scene = TestScene::random(1);
    let accel = scene.accel();
    accel.validate();
    check_against_brute_force(&accel, &scene, &random_rays(2, 3000, f32::INFINITY));
    check_against_brute_force(&accel, &scene, &random_rays(3, 1000, 2.0));
}

#[test]
fn moving_instances_updates_only_the_top_level_and_matches_a_rebuild() {
    let mut scene = TestScene::random(4);
    let mut accel = scene.accel();
    let mut rng = CounterRng::new(Domain::Misc, 5, 0, 0);
    for step in 0..20 {
        let i = (rng.next_u64() % scene.instances.len() as u64) as usize;
        let delta = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 2.0;
        let xf = Affine3A::from_translation(delta)
            * scene.instances[i].1
            * Affine3A::from_rotation_y(0.3);
        scene.instances[i].1 = xf;
        accel.set_instance_transform(i, xf);
        accel.validate();
        if step % 5 == 4 {
            check_against_brute_force(&accel, &scene, &random_rays(6 + step, 500, f32::INFINITY));
        }
    }
}

#[test]
fn box_overlap_matches_brute_force() {
    let scene = TestScene::random(7);
    let accel = scene.accel();
    let world = scene.world_triangles();
    let mut rng = CounterRng::new(Domain::Misc, 8, 0, 0);
    let mut total = 0;
    for _ in 0..200 {
        let c = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 6.0;
        let h = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 0.8;
        let q = Aabb::new(c - h, c + h);
        let mut got = Vec::new();
        accel.overlap_box(&q, |i, t| got.push((i, t)));
        got.sort_unstable();
        let before = got.len();
        got.dedup();
        assert_eq!(before, got.len(), "a triangle was reported twice");
        let mut want: Vec<(u32, u32)> = world
            .iter()
            .filter(|w| triangle_overlaps_box(w.2, &q))
            .map(|w| (w.0, w.1))
            .collect();
        want.sort_unstable();
        assert_eq!(got, want);
        total += want.len();
    }
    assert!(total > 100);
}

/// Coincident instances and repeated triangles (the inputs that made the BVH builds
/// quadratic) still give the brute-force answers: closest hits, shadow rays and box
/// overlaps, with ties among coincident instances going to the lowest index.
#[test]
fn coincident_instances_and_repeated_triangles_match_brute_force() {
    let mut rng = CounterRng::new(Domain::Misc, 11, 0, 0);
    // A mesh of 200 copies of one triangle, 10 copies of another and 40 distinct ones.
    let mut p = vec![
        Vec3::new(-1.5, -0.2, -1.5),
        Vec3::new(1.5, 0.1, -1.0),
        Vec3::new(0.0, 0.3, 1.5),
        Vec3::new(-1.0, 1.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(0.0, 1.2, 1.0),
    ];
    let mut t = vec![[0, 1, 2]; 200];
    t.extend([[3, 4, 5]; 10]);
    for _ in 0..40 {
        let c = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 3.0;
        let base = p.len() as u32;
        for _ in 0..3 {
            p.push(c + (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 0.6);
        }
        t.push([base, base + 1, base + 2]);
    }
    // Interleave the copies with the distinct triangles.
    t.rotate_left(105);
    let sphere = icosphere(1);
    // Instances 5..305 all in one place; a few others around them.
    let stack = Affine3A::from_rotation_translation(Quat::from_rotation_z(0.3), Vec3::Y * 0.2);
    let mut instances: Vec<(u32, Affine3A)> = (0..5)
        .map(|i| {
            (
                1,
                Affine3A::from_translation(Vec3::new(i as f32 - 2.0, -1.5, 0.5)),
            )
        })
        .collect();
    instances.extend((0..300).map(|_| (0, stack)));
    instances.extend((0..5).map(|i| {
        (
            1,
            Affine3A::from_translation(Vec3::new(i as f32 - 2.0, 1.5, -0.5)),
        )
    }));
    let scene = TestScene {
        meshes: vec![(p, t), sphere],
        instances,
    };
    let accel = scene.accel();
    accel.validate();
    let rays = random_rays(12, 600, f32::INFINITY);
    check_against_brute_force(&accel, &scene, &rays);
    let mut on_stack = 0;
    for ray in &rays {
        if let Some(h) = accel.intersect(ray)
            && (5..305).contains(&h.instance)
        {
            assert_eq!(h.instance, 5, "a tie among coincident instances");
            on_stack += 1;
        }
    }
    assert!(
        on_stack > 50,
        "{on_stack} rays end on the coincident instances"
    );

    let world = scene.world_triangles();
    for _ in 0..20 {
        let c = (Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) - 0.5) * 4.0;
        let h = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 0.5;
        let q = Aabb::new(c - h, c + h);
        let mut got = Vec::new();
        accel.overlap_box(&q, |i, t| got.push((i, t)));
        got.sort_unstable();
        let mut want: Vec<(u32, u32)> = world
            .iter()
            .filter(|w| triangle_overlaps_box(w.2, &q))
            .map(|w| (w.0, w.1))
            .collect();
        want.sort_unstable();
        assert_eq!(got, want);
    }
}

/// Rays aimed exactly at the vertices and edge points of a closed mesh, from inside and
/// outside, must all hit it. obvhs's own triangle test is counted for comparison.
#[test]
fn closed_mesh_is_watertight_at_vertices_and_edges() {
    let (p, t) = icosphere(3);
    let xf = Affine3A::from_scale_rotation_translation(
        Vec3::splat(1.3),
        Quat::from_rotation_x(0.4),
        Vec3::new(0.2, 0.1, -0.3),
    );
    let accel = SceneAccel::new([(p.as_slice(), t.as_slice())], [(0, xf)]);
    let mut targets: Vec<Vec3> = p.iter().map(|&v| xf.transform_point3(v)).collect();
    for tri in &t {
        let [a, b, _] = tri.map(|i| xf.transform_point3(p[i as usize]));
        targets.push(a.lerp(b, 0.5));
        targets.push(a.lerp(b, 0.25));
    }
    let centre = xf.transform_point3(Vec3::ZERO);
    let mut rng = CounterRng::new(Domain::Misc, 10, 0, 0);
    let mut leaks = 0;
    let mut obvhs_leaks = 0;
    let world: Vec<obvhs::triangle::Triangle> = t
        .iter()
        .map(|tri| {
            let [v0, v1, v2] = tri.map(|i| Vec3A::from(xf.transform_point3(p[i as usize])));
            obvhs::triangle::Triangle { v0, v1, v2 }
        })
        .collect();
    for target in &targets {
        for inside in [true, false] {
            let jitter = sample_uniform_sphere(rng.next_2d());
            // From outside, aim only at points facing the origin: a ray that merely grazes
            // the silhouette may legitimately miss.
            let outward = (*target - centre).normalize();
            let origin = if inside {
                centre + jitter * 0.5
            } else {
                *target + (outward + jitter * 0.5).normalize() * 3.0
            };
            let dir = (*target - origin).normalize();
            let ray = Ray::new(origin, dir);
            if accel.intersect(&ray).is_none() {
                leaks += 1;
            }
            let oray = obvhs::ray::Ray::new_inf(origin.into(), dir.into());
            if world.iter().all(|w| !w.intersect(&oray).is_finite()) {
                obvhs_leaks += 1;
            }
        }
    }
    eprintln!(
        "{} rays through vertices/edges: raymap leaks {leaks}, obvhs Triangle::intersect leaks {obvhs_leaks}",
        targets.len() * 2
    );
    assert_eq!(leaks, 0);
}

/// Rays along the axes, with −0.0 direction components (as `-Vec3::Y` has), must hit a flat
/// floor under them: obvhs's traversal would miss them if given the −0.0 as is.
#[test]
fn axis_aligned_rays_with_negative_zero_components_hit() {
    let positions = vec![
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(-1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, -1.0),
    ];
    let tris = vec![[0, 1, 2], [0, 2, 3]];
    let accel = SceneAccel::new(
        [(positions.as_slice(), tris.as_slice())],
        [(0, Affine3A::IDENTITY)],
    );
    for (o, d) in [
        (Vec3::new(0.2, 1.0, -0.3), -Vec3::Y),
        (Vec3::new(0.2, 1.0, -0.3), Vec3::new(0.0, -1.0, 0.0)),
        (Vec3::new(0.2, -1.0, 0.3), Vec3::Y),
        (Vec3::new(0.2, -1.0, 0.3), Vec3::new(-0.0, 1.0, -0.0)),
    ] {
        let hit = accel.intersect(&Ray::new(o, d));
        assert!(
            hit.is_some_and(|h| (h.t - 1.0).abs() < 1e-5),
            "{o} {d}: {hit:?}"
        );
        assert!(accel.occluded(&Ray::segment(o, d, 2.0)), "{o} {d}");
    }
}
