//! Rendering by direct visualization of density estimates: a furnace with a known answer
//! for every estimator, and agreement with the independent reference.

use glam::{Affine3A, Vec3};
use raymap::color::Rgb;
use raymap::photon::PhotonSettings;
use raymap::raymap::Metric;
use raymap::render::{
    DensityMaps, DensitySettings, DensitySource, Neighbourhood, RenderSettings, render_density,
};
use raymap::scene::{Camera, Instance, Material, Mesh, Scene};
use raymap::shading::PreparedScene;

/// An icosphere of radius 1 seen from inside: every triangle emits `le` from both sides
/// and reflects with albedo `albedo`.
fn furnace(albedo: f32, le: f32) -> PreparedScene {
    let soup = obvhs::test_util::geometry::icosphere(3);
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for t in &soup {
        let base = positions.len() as u32;
        positions.extend([t.v0, t.v1, t.v2].map(Vec3::from));
        triangles.push([base, base + 1, base + 2]);
    }
    let mut mesh = Mesh {
        name: "sphere".into(),
        triangle_materials: vec![0; triangles.len()],
        positions,
        triangles,
        ..Default::default()
    };
    mesh.update_bounds();
    let mut m = Material::diffuse("furnace", Rgb::splat(albedo));
    m.emission = Rgb::splat(le);
    m.double_sided = true;
    PreparedScene::new(Scene {
        meshes: vec![mesh],
        instances: vec![Instance::new("sphere".into(), 0, 0, Affine3A::IDENTITY)],
        materials: vec![m],
        ..Default::default()
    })
}

/// Inside the furnace L = Le · Σ_{j ≤ M} a^j when photon paths hold at most M rays: emission
/// seen directly, direct light a·Le by shadow rays, and a^{b+1}·Le from the rays of each
/// bounce b = 1 … M−1.
#[test]
fn furnace_for_every_estimator() {
    let (a, le) = (0.5f32, 1.0f32);
    let scene = furnace(a, le);
    let camera = Camera {
        name: "inside".into(),
        world_from_camera: Affine3A::from_translation(Vec3::new(0.1, -0.2, 0.3)),
        yfov: 1.2,
        aspect_ratio: None,
    };
    let render = RenderSettings {
        width: 16,
        height: 16,
        spp: 2,
        seed: 3,
        max_depth: 12,
        min_scatter: 0,
    };
    let photons = PhotonSettings {
        photons: 60_000,
        seed: 3,
        max_depth: 6,
        rr_depth: 6,
    };
    let exact: f32 = (0..=photons.max_depth).map(|j| le * a.powi(j as i32)).sum();
    let knn = Neighbourhood::Nearest {
        k: 64,
        caustic_k: 16,
    };
    let radius = Neighbourhood::radius(0.1);
    let (disc, half_ball, line) = (
        DensitySource::RayMap(Metric::TangentPlane),
        DensitySource::RayMap(Metric::Segment),
        DensitySource::RayMap(Metric::Line),
    );
    let photon_map = DensitySource::PhotonMap;
    for (source, extension, neighbourhood, final_gather, radius_extension) in [
        (photon_map, 0.0, knn, 0, false),
        (disc, 0.02, knn, 0, false),
        (half_ball, 0.0, knn, 0, false),
        (line, 0.2, knn, 0, false),
        (photon_map, 0.0, radius, 0, false),
        (disc, 0.02, radius, 0, false),
        (half_ball, 0.0, radius, 0, false),
        (line, 0.3, radius, 0, false),
        (photon_map, 0.0, knn, 4, false),
        (disc, 0.02, knn, 4, false),
        (disc, 0.2, knn, 0, true),
        (half_ball, 0.2, knn, 0, true),
    ] {
        let settings = DensitySettings {
            photons,
            source,
            neighbourhood,
            extension,
            radius_extension,
            final_gather,
        };
        let mut maps = DensityMaps::build(&scene, &settings, &camera, &render);
        let img = render_density(&scene, &mut maps, &camera, &render, &|_| {});
        let mean =
            img.pixels.iter().map(|p| f64::from(p[0])).sum::<f64>() / img.pixels.len() as f64;
        let what = format!(
            "{source:?} {neighbourhood:?} final gather {final_gather} radius extension {radius_extension}"
        );
        eprintln!("{what}: {mean:.4} (exact {exact:.4})");
        assert!(
            (mean / f64::from(exact) - 1.0).abs() < 0.03,
            "{what}: {mean} vs {exact}"
        );
    }
}

#[test]
fn density_renders_do_not_depend_on_thread_count() {
    let scene = furnace(0.6, 1.0);
    let camera = Camera {
        name: "inside".into(),
        world_from_camera: Affine3A::from_translation(Vec3::new(0.0, 0.1, 0.2)),
        yfov: 1.0,
        aspect_ratio: None,
    };
    let render = RenderSettings {
        width: 12,
        height: 10,
        spp: 2,
        seed: 1,
        max_depth: 8,
        min_scatter: 0,
    };
    let settings = DensitySettings {
        photons: PhotonSettings {
            photons: 20_000,
            seed: 1,
            max_depth: 5,
            rr_depth: 2,
        },
        source: DensitySource::RayMap(Metric::Segment),
        neighbourhood: Neighbourhood::Nearest {
            k: 32,
            caustic_k: 8,
        },
        extension: 1e-3,
        radius_extension: false,
        final_gather: 2,
    };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut maps = DensityMaps::build(&scene, &settings, &camera, &render);
            render_density(&scene, &mut maps, &camera, &render, &|_| {})
        })
    };
    let bits = |img: &raymap::image::Image| {
        img.pixels
            .iter()
            .flat_map(|p| p.map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&run(1)), bits(&run(2)));
}

/// `radius_extension` reaches the queries: over the same maps it changes the image when
/// rays are indexed past their ends, and changes nothing when they are not (a ray's reach
/// past its end is then never positive).
#[test]
fn radius_extension_changes_only_what_the_extension_reaches() {
    // The Cornell box: its concave corners put crossings past the rays' ends.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.gltf");
    let rest = raymap::load::load_scene(&path, &Default::default()).unwrap();
    let camera = rest.camera_or_default(None, 1.0).unwrap();
    let scene = PreparedScene::new(rest);
    let render = RenderSettings {
        width: 16,
        height: 16,
        spp: 1,
        seed: 1,
        max_depth: 8,
        min_scatter: 0,
    };
    let image = |metric, extension, radius_extension| {
        let settings = DensitySettings {
            photons: PhotonSettings {
                photons: 20_000,
                seed: 1,
                max_depth: 5,
                rr_depth: 2,
            },
            source: DensitySource::RayMap(metric),
            neighbourhood: Neighbourhood::Nearest {
                k: 64,
                caustic_k: 8,
            },
            extension,
            radius_extension,
            final_gather: 0,
        };
        let mut maps = DensityMaps::build(&scene, &settings, &camera, &render);
        let img = render_density(&scene, &mut maps, &camera, &render, &|_| {});
        img.pixels
            .iter()
            .flat_map(|p| p.map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    for metric in [Metric::TangentPlane, Metric::Segment] {
        assert_ne!(
            image(metric, 0.05, false),
            image(metric, 0.05, true),
            "{metric:?}"
        );
        assert_eq!(
            image(metric, 0.0, false),
            image(metric, 0.0, true),
            "{metric:?}"
        );
    }
}

/// The reference Cornell box (`../shared/reference`, skipped when absent): the ray-map
/// renders (disc and half-ball estimators) and the photon-map render land within 3 % of
/// the reference's mean luminance.
#[test]
fn cornell_box_mean_luminance_within_three_percent() {
    let dir =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/cornell_box");
    if !dir.join("total.exr").is_file() {
        eprintln!("skipping: {} not found", dir.display());
        return;
    }
    let scene = raymap::load::load_scene(&dir.join("scene.gltf"), &Default::default()).unwrap();
    let camera = scene.camera_or_default(None, 1.0).unwrap();
    let scene = PreparedScene::new(scene);
    let reference = raymap::image::read_exr(&dir.join("total.exr")).unwrap();
    let render = RenderSettings {
        width: 256,
        height: 256,
        spp: 1,
        seed: 2,
        max_depth: 12,
        min_scatter: 0,
    };
    for source in [
        DensitySource::RayMap(Metric::TangentPlane),
        DensitySource::RayMap(Metric::Segment),
        DensitySource::PhotonMap,
    ] {
        let settings = DensitySettings {
            photons: PhotonSettings {
                photons: 100_000,
                seed: 2,
                ..Default::default()
            },
            source,
            neighbourhood: Neighbourhood::Nearest {
                k: 32,
                caustic_k: 16,
            },
            extension: 1e-4,
            radius_extension: false,
            final_gather: 0,
        };
        let mut maps = DensityMaps::build(&scene, &settings, &camera, &render);
        let img = render_density(&scene, &mut maps, &camera, &render, &|_| {});
        let c = raymap::image::compare(&img, &reference, None, 0.01).unwrap();
        eprintln!(
            "{source:?}: mean luminance ratio {:.4}",
            c.regions.all.lum_ratio
        );
        assert!(
            (c.regions.all.lum_ratio - 1.0).abs() < 0.03,
            "{source:?}: {}",
            c.regions.all.lum_ratio
        );
    }
}
