//! Integration tests of `raymap::image`: EXR/PNG output, all-or-nothing writes, and the
//! compare.py port checked against figures printed by compare.py itself.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use raymap::image::{
    Aov, Image, ImageError, ToneMap, ToneMapOptions, aov_beside, compare, compare_files, edge_band,
    read_exr, read_exr_channels, write_image,
};

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn test_image(w: usize, h: usize) -> Image {
    let mut img = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let t = (y * w + x) as f32;
            img.set(x, y, [t * 0.37, (t * 0.11).sin() * 3.0, 1.0 / (1.0 + t)]);
        }
    }
    img
}

fn bits(img: &Image) -> Vec<[u32; 3]> {
    img.pixels.iter().map(|p| p.map(f32::to_bits)).collect()
}

#[test]
fn exr_round_trip_is_bit_exact() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("round.exr");
    let mut img = test_image(37, 19); // not a multiple of any block size
    img.set(0, 0, [f32::NAN, f32::INFINITY, f32::NEG_INFINITY]);
    img.set(36, 18, [f32::MIN_POSITIVE / 8.0, -0.0, f32::MAX]);
    write_image(&p, &img, &ToneMapOptions::default()).unwrap();
    let back = read_exr(&p).unwrap();
    assert_eq!((back.width, back.height), (37, 19));
    assert_eq!(bits(&back), bits(&img));
    let (_, _, ch) = read_exr_channels(&p).unwrap();
    assert_eq!(ch.keys().collect::<Vec<_>>(), vec!["B", "G", "R"]);
    assert_eq!(names(dir.path()), vec!["round.exr"]);
}

#[test]
fn png_is_written_and_decodes() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("shot.PNG");
    let img = test_image(10, 7);
    for tone_map in [ToneMap::Clamp, ToneMap::Reinhard, ToneMap::Aces] {
        let opts = ToneMapOptions {
            exposure_ev: -1.0,
            tone_map,
        };
        write_image(&p, &img, &opts).unwrap();
        assert!(p.is_file());
        let dec = image::open(&p).unwrap().to_rgb8();
        assert_eq!(dec.dimensions(), (10, 7));
        // pixel (0, 0) is [0, 0, 1]: blue after exposure is 0.5
        let px = dec.get_pixel(0, 0).0;
        assert_eq!(px[0], 0);
        assert_eq!(px[2], opts.encode(1.0));
    }
    assert_eq!(names(dir.path()), vec!["shot.PNG"]);
}

#[test]
fn failed_writes_leave_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let img = test_image(4, 4);
    let opts = ToneMapOptions::default();

    let missing = dir.path().join("no_such_dir").join("out.exr");
    assert!(matches!(
        write_image(&missing, &img, &opts),
        Err(ImageError::Io { .. })
    ));
    let missing = dir.path().join("no_such_dir").join("out.png");
    assert!(write_image(&missing, &img, &opts).is_err());

    for name in ["out.tga", "out", "out.exr.bak"] {
        let p = dir.path().join(name);
        assert!(matches!(
            write_image(&p, &img, &opts),
            Err(ImageError::UnsupportedExtension { .. })
        ));
    }
    assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));

    // a write that fails onto an existing path keeps the old file intact
    let p = dir.path().join("keep.exr");
    write_image(&p, &img, &opts).unwrap();
    let before = std::fs::read(&p).unwrap();
    let broken = Image {
        width: 4,
        height: 4,
        pixels: vec![[1.0; 3]; 5],
    };
    assert!(write_image(&p, &broken, &opts).is_err());
    assert_eq!(std::fs::read(&p).unwrap(), before);
    assert_eq!(names(dir.path()), vec!["keep.exr"]);
}

#[test]
fn identical_images_compare_perfectly() {
    let img = test_image(16, 9);
    let band: Vec<bool> = (0..16 * 9).map(|i| i % 3 == 0).collect();
    let c = compare(&img, &img, Some(&band), 0.01).unwrap();
    for m in [
        c.regions.all,
        c.regions.edge.unwrap(),
        c.regions.non_edge.unwrap(),
    ] {
        assert_eq!(m.rmse, 0.0);
        assert_eq!(m.rel_mse, 0.0);
        assert_eq!(m.lum_ratio, 1.0);
    }
    assert_eq!(c.regions.all.pixels, 144);
    assert_eq!(c.regions.edge.unwrap().pixels, 48);
    assert_eq!(c.nonfinite_candidate_pixels, 0);
    let json = serde_json::to_value(c).unwrap();
    assert_eq!(json["regions"]["all"]["rmse"], 0.0);
    assert!(json["regions"]["non_edge"]["lum_candidate"].is_number());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn exr_round_trip_any_bits(w in 1usize..9, h in 1usize..9, seed in any::<u64>()) {
        let mut s = seed;
        let pixels: Vec<[f32; 3]> = (0..w * h)
            .map(|_| {
                [0; 3].map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    f32::from_bits((s >> 32) as u32)
                })
            })
            .collect();
        let img = Image::from_pixels(w, h, pixels).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.exr");
        write_image(&p, &img, &ToneMapOptions::default()).unwrap();
        let back = read_exr(&p).unwrap();
        prop_assert_eq!(bits(&back), bits(&img));
    }
}

// ---------------------------------------------------------------------------
// Against compare.py (oracle figures printed by
// `python3 shared/reference/compare.py CAND.exr REF.exr --json`, numpy 2.4, openexr 3.5)
// ---------------------------------------------------------------------------

fn cornell() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/cornell_box");
    if d.join("total.exr").is_file() && d.join("aov.exr").is_file() {
        Some(d)
    } else {
        eprintln!("skipping: {} not found", d.display());
        None
    }
}

fn close(got: f64, want: f64) {
    let tol = 1e-9 * want.abs().max(1e-12);
    assert!(
        (got - want).abs() <= tol,
        "got {got:e}, compare.py {want:e}"
    );
}

/// `[pixels, rmse, rel_mse, rel_rmse, lum_c, lum_r, lum_ratio]` as compare.py prints them.
type Oracle = (usize, [f64; 6]);

fn check(m: &raymap::image::RegionMetrics, (pixels, v): Oracle) {
    assert_eq!(m.pixels, pixels);
    close(m.rmse, v[0]);
    close(m.rel_mse, v[1]);
    close(m.rel_rmse, v[2]);
    close(m.lum_candidate, v[3]);
    close(m.lum_reference, v[4]);
    close(m.lum_ratio, v[5]);
}

#[test]
fn matches_compare_py_direct_vs_total() {
    let Some(d) = cornell() else { return };
    let r = compare_files(&d.join("direct.exr"), &d.join("total.exr"), None, 3, 0.01).unwrap();
    assert_eq!(
        r.aov.as_deref(),
        Some(aov_beside(&d.join("total.exr")).as_path())
    );
    let c = &r.comparison;
    assert_eq!(
        (c.width, c.height, c.nonfinite_candidate_pixels),
        (256, 256, 0)
    );
    #[rustfmt::skip]
    check(&c.regions.all, (65536, [0.05588933269441566, 0.09003678902572616,
        0.3000613087782665, 0.1057589401606643, 0.1382104330781865, 0.7652022919343274]));
    #[rustfmt::skip]
    check(&c.regions.edge.unwrap(), (21982, [0.04999799775189279, 0.08135371526756369,
        0.28522572686832387, 0.2408124259155235, 0.2669967653667681, 0.9019301248265098]));
    #[rustfmt::skip]
    check(&c.regions.non_edge.unwrap(), (43554, [0.058638405159946394, 0.09441919540291145,
        0.3072770661844314, 0.03759652743477655, 0.07321109532809238, 0.5135359232953602]));
    let noise = r.reference_noise.unwrap();
    close(noise.rmse, 0.0011588193887841674);
    close(noise.rel_mse, 3.722403010612949e-05);
}

#[test]
fn matches_compare_py_indirect_vs_total() {
    let Some(d) = cornell() else { return };
    let r = compare_files(&d.join("indirect.exr"), &d.join("total.exr"), None, 3, 0.01).unwrap();
    let c = &r.comparison;
    #[rustfmt::skip]
    check(&c.regions.all, (65536, [0.9173976118569713, 0.07787233288455171,
        0.2790561464733427, 0.0324514929193675, 0.1382104330781865, 0.23479770807902386]));
    #[rustfmt::skip]
    check(&c.regions.edge.unwrap(), (21982, [1.5816118524882583, 0.06806971977821573,
        0.2609017435323416, 0.02618433945352142, 0.2669967653667681, 0.09806987518201772]));
    #[rustfmt::skip]
    check(&c.regions.non_edge.unwrap(), (43554, [0.06218382354825701, 0.08281977838447084,
        0.28778425666542434, 0.03561456789494329, 0.07321109532809238, 0.4864640767268696]));
}

#[test]
fn matches_compare_py_band_and_eps_options() {
    let Some(d) = cornell() else { return };
    let (cand, refr) = (d.join("indirect.exr"), d.join("total.exr"));
    // --band 0
    let r = compare_files(&cand, &refr, None, 0, 0.01).unwrap();
    assert_eq!(r.comparison.regions.edge.unwrap().pixels, 8093);
    assert_eq!(r.comparison.regions.non_edge.unwrap().pixels, 57443);
    // --band 5 --eps 0.001
    let r = compare_files(&cand, &refr, Some(&d.join("aov.exr")), 5, 0.001).unwrap();
    let c = &r.comparison;
    assert_eq!(c.regions.edge.unwrap().pixels, 28712);
    #[rustfmt::skip]
    check(&c.regions.edge.unwrap(), (28712, [1.3840755826085698, 0.11628762004953708,
        0.3410097066793511, 0.028006803510261573, 0.21839285934927943, 0.12824047266797223]));
    #[rustfmt::skip]
    check(&c.regions.non_edge.unwrap(), (36824, [0.0646104754378981, 0.16310072920290103,
        0.40385731292487576, 0.03591705674497714, 0.075691482852909, 0.47451913202406976]));
    close(c.regions.all.rel_mse, 0.14259142149398704);
}

#[test]
fn matches_compare_py_total_vs_itself() {
    let Some(d) = cornell() else { return };
    let t = d.join("total.exr");
    let r = compare_files(&t, &t, None, 3, 0.01).unwrap();
    let c = &r.comparison;
    for m in [
        c.regions.all,
        c.regions.edge.unwrap(),
        c.regions.non_edge.unwrap(),
    ] {
        assert_eq!(m.rmse, 0.0);
        assert_eq!(m.rel_mse, 0.0);
        assert_eq!(m.lum_ratio, 1.0);
    }
    close(c.regions.all.lum_reference, 0.1382104330781865);
}

#[test]
fn rewritten_reference_compares_equal_and_keeps_band() {
    let Some(d) = cornell() else { return };
    let total = read_exr(&d.join("total.exr")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mine.exr");
    write_image(&p, &total, &ToneMapOptions::default()).unwrap();
    let r = compare_files(&p, &d.join("total.exr"), None, 3, 0.01).unwrap();
    assert_eq!(r.comparison.regions.all.rmse, 0.0);
    // the edge band as compare.py builds it: 21982 of 65536 pixels at band 3
    let aov = Aov::read(&d.join("aov.exr")).unwrap();
    let band = edge_band(&aov, 3);
    assert_eq!(band.iter().filter(|&&b| b).count(), 21982);
    // and a PNG preview of it is written
    let png = dir.path().join("mine.png");
    write_image(&png, &total, &ToneMapOptions::default()).unwrap();
    assert_eq!(
        image::open(&png).unwrap().to_rgb8().dimensions(),
        (256, 256)
    );
}

/// Our geometry AOV of the reference scene gives nearly the reference's own edge band
/// (`../shared/reference`, skipped when absent).
#[test]
fn geometry_aov_reproduces_the_reference_edge_band() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/cornell_box");
    if !dir.join("aov.exr").is_file() {
        eprintln!("skipping: {} not found", dir.display());
        return;
    }
    let reference = raymap::image::Aov::read(&dir.join("aov.exr")).unwrap();
    let scene = raymap::load::load_scene(&dir.join("scene.gltf"), &Default::default()).unwrap();
    let camera = scene.camera_or_default(None, 1.0).unwrap();
    let scene = raymap::shading::PreparedScene::new(scene);
    let (w, h) = (reference.width, reference.height);
    let ours = raymap::render::geometry_aov(&scene, &camera, w as u32, h as u32);
    let ours = raymap::image::Aov::from_channels(Path::new("ours"), w, h, ours).unwrap();
    let a = raymap::image::edge_band(&reference, 3);
    let b = raymap::image::edge_band(&ours, 3);
    let both = a.iter().zip(&b).filter(|(x, y)| **x && **y).count();
    let either = a.iter().zip(&b).filter(|(x, y)| **x || **y).count();
    let iou = both as f64 / either as f64;
    eprintln!(
        "edge band: reference {} px, ours {} px, intersection over union {iou:.3}",
        a.iter().filter(|x| **x).count(),
        b.iter().filter(|x| **x).count()
    );
    assert!(iou > 0.9, "intersection over union {iou}");
}
