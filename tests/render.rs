//! Known-answer renders of the reference path tracer, and determinism across thread counts.

use glam::{Affine3A, Vec3};
use raymap::color::Rgb;
use raymap::render::{RenderSettings, render_image};
use raymap::scene::{Camera, Instance, Light, Material, Mesh, Scene};
use raymap::shading::PreparedScene;

/// A closed axis-aligned box [-1, 1]³ with counter-clockwise faces pointing outwards.
fn cube_mesh(material: u32) -> Mesh {
    let p: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            )
        })
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut triangles = Vec::new();
    for q in quads {
        triangles.push([q[0], q[1], q[2]]);
        triangles.push([q[0], q[2], q[3]]);
    }
    let mut m = Mesh {
        name: "cube".into(),
        positions: p,
        triangle_materials: vec![material; triangles.len()],
        triangles,
        ..Default::default()
    };
    m.update_bounds();
    m
}

/// A square [-s, s]² in the XZ plane facing +Y.
fn floor_mesh(s: f32, material: u32) -> Mesh {
    let mut m = Mesh {
        name: "floor".into(),
        positions: vec![
            Vec3::new(-s, 0.0, -s),
            Vec3::new(-s, 0.0, s),
            Vec3::new(s, 0.0, s),
            Vec3::new(s, 0.0, -s),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        triangle_materials: vec![material; 2],
        ..Default::default()
    };
    m.update_bounds();
    m
}

fn camera_at(eye: Vec3, target: Vec3, yfov: f32) -> Camera {
    let back = (eye - target).normalize();
    let right = Vec3::Y.cross(back).normalize();
    let up = back.cross(right);
    Camera {
        name: "test".into(),
        world_from_camera: Affine3A::from_mat3_translation(
            glam::Mat3::from_cols(right, up, back),
            eye,
        ),
        yfov,
        aspect_ratio: None,
    }
}

fn mean(img: &raymap::image::Image) -> [f64; 3] {
    let mut m = [0.0; 3];
    for p in &img.pixels {
        for c in 0..3 {
            m[c] += f64::from(p[c]);
        }
    }
    m.map(|v| v / img.pixels.len() as f64)
}

/// Inside a closed box whose walls emit Le and reflect with albedo a, radiance is
/// Le · Σ_{k<N} a^k for paths of at most N segments — whatever the box's shape.
#[test]
fn furnace_inside_an_emitting_diffuse_box() {
    let a = 0.6f32;
    let mut mat = Material::diffuse("furnace", Rgb::splat(a));
    mat.emission = Rgb::new(1.0, 0.5, 0.25);
    mat.double_sided = true;
    let scene = Scene {
        meshes: vec![cube_mesh(0)],
        instances: vec![Instance::new("box".into(), 0, 0, Affine3A::IDENTITY)],
        materials: vec![mat],
        ..Default::default()
    };
    let prepared = PreparedScene::new(scene);
    let cam = camera_at(Vec3::new(0.2, 0.1, 0.3), Vec3::new(-1.0, -0.3, -0.5), 1.2);
    for max_depth in [1u32, 2, 5, 12] {
        let settings = RenderSettings {
            width: 24,
            height: 24,
            spp: 32,
            seed: 1,
            max_depth,
            min_scatter: 0,
        };
        let (img, stats) = render_image(&prepared, &cam, &settings, &|_| {});
        assert_eq!(stats.nonfinite_samples, 0);
        let expect: f64 = (0..max_depth).map(|k| f64::from(a).powi(k as i32)).sum();
        let m = mean(&img);
        for (c, le) in [1.0, 0.5, 0.25].iter().enumerate() {
            let want = le * expect;
            assert!(
                (m[c] - want).abs() < 0.01 * want,
                "depth {max_depth} channel {c}: {} vs {want}",
                m[c]
            );
        }
    }
}

/// A Lambertian floor under a point light, direct light only: L = ρ/π · I cos θ / d².
#[test]
fn point_light_on_a_diffuse_floor() {
    let rho = 0.5;
    let intensity = 3.0;
    let scene = Scene {
        meshes: vec![floor_mesh(50.0, 0)],
        instances: vec![Instance::new("floor".into(), 0, 0, Affine3A::IDENTITY)],
        materials: vec![Material::diffuse("grey", Rgb::splat(rho))],
        punctual_lights: vec![Light::Point {
            name: "bulb".into(),
            position: Vec3::new(0.0, 2.0, 0.0),
            intensity: Rgb::splat(intensity),
        }],
        ..Default::default()
    };
    let prepared = PreparedScene::new(scene);
    // Look straight down from beside the light at the point below it.
    let cam = camera_at(Vec3::new(0.0, 1.0, 0.001), Vec3::ZERO, 0.02);
    let settings = RenderSettings {
        width: 3,
        height: 3,
        spp: 4,
        seed: 0,
        max_depth: 2,
        min_scatter: 0,
    };
    let (img, _) = render_image(&prepared, &cam, &settings, &|_| {});
    let want = rho / std::f32::consts::PI * intensity / 4.0;
    let got = img.get(1, 1)[0];
    assert!((got - want).abs() < 2e-3 * want, "{got} vs {want}");
}

/// The same scene with 1 and 2 threads gives bit-identical images (every kind of light and
/// material present).
#[test]
fn images_do_not_depend_on_thread_count() {
    let mut glass = Material::diffuse("glass", Rgb::WHITE);
    glass.transmission = 1.0;
    let mut mirror = Material::diffuse("mirror", Rgb::splat(0.9));
    mirror.metallic = 1.0;
    let mut lamp = Material::diffuse("lamp", Rgb::BLACK);
    lamp.emission = Rgb::splat(5.0);
    let small = Affine3A::from_scale_rotation_translation(
        Vec3::splat(0.3),
        glam::Quat::from_rotation_y(0.5),
        Vec3::new(0.0, 0.3, 0.0),
    );
    let scene = Scene {
        meshes: vec![floor_mesh(3.0, 0), cube_mesh(1), cube_mesh(2), cube_mesh(3)],
        instances: vec![
            Instance::new("floor".into(), 0, 0, Affine3A::IDENTITY),
            Instance::new("glass".into(), 1, 1, small),
            Instance::new(
                "mirror".into(),
                2,
                2,
                Affine3A::from_translation(Vec3::new(1.0, 0.0, 0.0)) * small,
            ),
            Instance::new(
                "lamp".into(),
                3,
                3,
                Affine3A::from_translation(Vec3::new(0.0, 2.5, 0.0))
                    * Affine3A::from_scale(Vec3::new(0.5, 0.05, 0.5)),
            ),
        ],
        materials: vec![
            Material::diffuse("white", Rgb::splat(0.8)),
            glass,
            mirror,
            lamp,
        ],
        punctual_lights: vec![
            Light::Point {
                name: "p".into(),
                position: Vec3::new(-1.0, 1.5, 1.0),
                intensity: Rgb::new(1.0, 0.5, 0.2),
            },
            Light::Spot {
                name: "s".into(),
                position: Vec3::new(1.0, 2.0, 1.0),
                direction: Vec3::NEG_Y,
                intensity: Rgb::splat(4.0),
                cos_inner: 0.95,
                cos_outer: 0.8,
            },
            Light::Directional {
                name: "sun".into(),
                direction: Vec3::new(0.3, -1.0, 0.2).normalize(),
                irradiance: Rgb::splat(0.5),
            },
        ],
        ..Default::default()
    };
    let prepared = PreparedScene::new(scene);
    let cam = camera_at(Vec3::new(0.5, 1.5, 3.0), Vec3::new(0.3, 0.2, 0.0), 0.9);
    let settings = RenderSettings {
        width: 40,
        height: 30,
        spp: 4,
        seed: 9,
        max_depth: 8,
        min_scatter: 0,
    };
    let render = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| render_image(&prepared, &cam, &settings, &|_| {}).0)
    };
    let one = render(1);
    let two = render(2);
    let bits = |img: &raymap::image::Image| {
        img.pixels
            .iter()
            .flat_map(|p| p.map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&one), bits(&two));
    assert!(mean(&one)[0] > 0.0);
}
