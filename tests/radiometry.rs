//! The reference path tracer against an independent renderer (Mitsuba 3) on the reference
//! Cornell box in `../shared/reference/cornell_box` (skipped when that folder is absent).

use std::path::{Path, PathBuf};

use raymap::image::{compare, read_exr};
use raymap::load::{LoadOptions, load_scene};
use raymap::render::{RenderSettings, render_image};
use raymap::shading::PreparedScene;

fn reference_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/cornell_box");
    if d.join("scene.gltf").is_file() && d.join("total.exr").is_file() {
        Some(d)
    } else {
        eprintln!("skipping: {} not found", d.display());
        None
    }
}

/// Mean luminance within 1 % of the reference, and relative MSE falling with the sample
/// count (by about the 1/spp of an unbiased estimator).
#[test]
fn cornell_box_converges_to_the_reference() {
    let Some(dir) = reference_dir() else { return };
    let scene = load_scene(&dir.join("scene.gltf"), &LoadOptions::default()).unwrap();
    let camera = scene.camera_or_default(None, 1.0).unwrap();
    let prepared = PreparedScene::new(scene);
    let reference = read_exr(&dir.join("total.exr")).unwrap();
    let mut errors = Vec::new();
    for spp in [4u32, 32] {
        let settings = RenderSettings {
            width: reference.width as u32,
            height: reference.height as u32,
            spp,
            seed: 1,
            max_depth: 12,
            min_scatter: 0,
        };
        let (img, stats) = render_image(&prepared, &camera, &settings, &|_| {});
        assert_eq!(stats.nonfinite_samples, 0);
        let c = compare(&img, &reference, None, 0.01).unwrap();
        let all = &c.regions.all;
        eprintln!(
            "spp {spp}: lum ratio {:.4}, rel_mse {:.5}",
            all.lum_ratio, all.rel_mse
        );
        errors.push(all.rel_mse);
        if spp == 32 {
            assert!(
                (all.lum_ratio - 1.0).abs() < 0.01,
                "mean luminance ratio {}",
                all.lum_ratio
            );
        }
    }
    assert!(
        errors[1] < errors[0] * 0.25,
        "rel_mse does not fall: {errors:?}"
    );
}

/// The indirect image (light after two or more scattering events) against the reference's
/// `indirect.exr` (= total − direct).
#[test]
fn indirect_aov_matches_the_reference_indirect_image() {
    let Some(dir) = reference_dir() else { return };
    let scene = load_scene(&dir.join("scene.gltf"), &LoadOptions::default()).unwrap();
    let camera = scene.camera_or_default(None, 1.0).unwrap();
    let prepared = PreparedScene::new(scene);
    let reference = read_exr(&dir.join("indirect.exr")).unwrap();
    let settings = RenderSettings {
        width: reference.width as u32,
        height: reference.height as u32,
        spp: 16,
        seed: 4,
        max_depth: 12,
        min_scatter: 2,
    };
    let (img, _) = render_image(&prepared, &camera, &settings, &|_| {});
    let c = compare(&img, &reference, None, 0.01).unwrap();
    eprintln!("indirect: lum ratio {:.4}", c.regions.all.lum_ratio);
    assert!(
        (c.regions.all.lum_ratio - 1.0).abs() < 0.02,
        "{}",
        c.regions.all.lum_ratio
    );
}
