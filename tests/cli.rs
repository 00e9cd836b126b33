//! The `raymap` binary end to end: good runs, and one clear error with a non-zero exit —
//! never a panic, never a partial output file — for each kind of bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn raymap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_raymap"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn bundled(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for i in 0..4 {
            if i <= c.len() {
                s.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// A one-triangle glTF (an emissive triangle above a diffuse one) with the given node
/// matrix and optional overrides of the JSON.
fn tiny_gltf(dir: &Path, name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
    let positions: [f32; 18] = [
        0., 0., 0., 1., 0., 0., 0., 0., -1., 0., 1., 0., 0., 1., -1., 1., 1., 0.,
    ];
    let bytes: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    let mut v = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [
            {"name": "floor", "mesh": 0},
            {"name": "lamp", "mesh": 1},
            {"name": "camera", "camera": 0, "translation": [0.3, 0.5, 2.0]}
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}}],
        "materials": [
            {"name": "grey", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1], "metallicFactor": 0}},
            {"name": "light", "emissiveFactor": [1, 1, 1], "doubleSided": true, "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1]}}
        ],
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]},
            {"primitives": [{"attributes": {"POSITION": 1}, "material": 1}]}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, -1], "max": [1, 0, 0]},
            {"bufferView": 0, "byteOffset": 36, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 1, -1], "max": [1, 1, 0]}
        ],
        "bufferViews": [{"buffer": 0, "byteLength": 72}],
        "buffers": [{"byteLength": 72, "uri": format!("data:application/octet-stream;base64,{}", base64(&bytes))}]
    });
    edit(&mut v);
    let p = dir.join(name);
    std::fs::write(&p, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
    p
}

/// Asserts a user error: exit 1, one "raymap: error:" line naming `needle`, no panic.
fn assert_user_error(o: &Output, needle: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(1), "stderr: {e}");
    assert!(e.contains("raymap: error:"), "stderr: {e}");
    assert!(
        e.to_lowercase().contains(&needle.to_lowercase()),
        "expected {needle:?} in: {e}"
    );
    assert!(!e.contains("panicked"), "stderr: {e}");
}

/// Asserts a usage error: exit 2, one "raymap: error:" line naming `needle`, no panic.
fn assert_usage_error(o: &Output, needle: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "stderr: {e}");
    assert!(e.contains("raymap: error:"), "stderr: {e}");
    assert!(
        e.to_lowercase().contains(&needle.to_lowercase()),
        "expected {needle:?} in: {e}"
    );
}

fn no_files_but(dir: &Path, allowed: &[&str]) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            allowed.contains(&name.as_str()),
            "unexpected file left behind: {name}"
        );
    }
}

#[test]
fn info_json_has_the_documented_keys() {
    let o = raymap(&["info", &bundled("cornell-box.gltf"), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "nodes",
        "meshes",
        "mesh_instances",
        "triangles",
        "bounds_min",
        "bounds_max",
        "materials",
        "lights",
        "cameras",
        "animations",
        "channels",
        "animation_time_range",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["triangles"], 42);
    assert_eq!(v["cameras"], 1);
    assert!(v["animation_time_range"].is_null());
}

#[test]
fn info_lists_the_animation_names() {
    let dir = tempfile::tempdir().unwrap();
    let path = tiny_gltf(dir.path(), "anim.gltf", |v| {
        let accessors = v["accessors"].as_array_mut().unwrap();
        // Key times 0 and 1 s, and two VEC3 outputs, from the position bytes.
        accessors.push(serde_json::json!({"bufferView": 0, "byteOffset": 8,
            "componentType": 5126, "count": 2, "type": "SCALAR"}));
        accessors.push(serde_json::json!({"bufferView": 0, "componentType": 5126,
            "count": 2, "type": "VEC3"}));
        v["animations"] = serde_json::json!([{"name": "slide",
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
            "samplers": [{"input": 2, "output": 3}]}]);
    });
    let o = raymap(&["info", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("animation names slide"), "{out}");
}

#[test]
fn render_writes_exr_and_png_and_a_json_summary() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["exr", "png"] {
        let out = dir.path().join(format!("img.{ext}"));
        let o = raymap(&[
            "render",
            &bundled("cornell-box.gltf"),
            "-o",
            out.to_str().unwrap(),
            "--width",
            "24",
            "--height",
            "16",
            "--spp",
            "2",
            "--quiet",
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["width"], 24);
        assert!(v["mean_luminance"].as_f64().unwrap() > 0.0);
        assert!(out.is_file());
    }
    let img = raymap::image::read_exr(&dir.path().join("img.exr")).unwrap();
    assert_eq!((img.width, img.height), (24, 16));
    no_files_but(dir.path(), &["img.exr", "img.png"]);
}

#[test]
fn missing_scene_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let o = raymap(&["render", "no/such/scene.gltf", "-o", out.to_str().unwrap()]);
    assert_user_error(&o, "no/such/scene.gltf");
    no_files_but(dir.path(), &[]);
}

#[test]
fn malformed_json() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.gltf");
    std::fs::write(&p, b"{ \"asset\": { \"version\": \"2.0\" }, ").unwrap();
    let out = dir.path().join("x.exr");
    let o = raymap(&["render", p.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_user_error(&o, "malformed");
    no_files_but(dir.path(), &["bad.gltf"]);
}

#[test]
fn buffer_view_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let p = tiny_gltf(dir.path(), "s.gltf", |v| {
        v["bufferViews"][0]["byteLength"] = 720.into()
    });
    let o = raymap(&["info", p.to_str().unwrap()]);
    assert_user_error(&o, "buffer");
}

#[test]
fn non_finite_transform() {
    let dir = tempfile::tempdir().unwrap();
    // 1e39 overflows f32 to infinity (JSON cannot hold NaN).
    let p = tiny_gltf(dir.path(), "s.gltf", |v| {
        v["nodes"][0]["translation"] = serde_json::json!([1e39, 0, 0])
    });
    let out = dir.path().join("x.png");
    let o = raymap(&["render", p.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_user_error(&o, "floor");
    no_files_but(dir.path(), &["s.gltf"]);
}

#[test]
fn zero_area_light() {
    let dir = tempfile::tempdir().unwrap();
    // Collapse the emissive triangle onto a line.
    let p = tiny_gltf(dir.path(), "s.gltf", |v| {
        v["accessors"][1]["byteOffset"] = 0.into();
        v["accessors"][1]["count"] = 3.into();
        v["meshes"][1]["primitives"][0]["indices"] = 2.into();
        v["accessors"].as_array_mut().unwrap().push(serde_json::json!({"bufferView": 1, "componentType": 5121, "count": 3, "type": "SCALAR"}));
        v["bufferViews"]
            .as_array_mut()
            .unwrap()
            .push(serde_json::json!({"buffer": 1, "byteLength": 3}));
        v["buffers"].as_array_mut().unwrap().push(serde_json::json!({"byteLength": 3, "uri": format!("data:application/octet-stream;base64,{}", base64(&[0, 1, 1]))}));
    });
    let o = raymap(&[
        "render",
        p.to_str().unwrap(),
        "-o",
        dir.path().join("x.png").to_str().unwrap(),
    ]);
    assert_user_error(&o, "zero area");
}

#[test]
fn unsupported_required_extension() {
    let dir = tempfile::tempdir().unwrap();
    let p = tiny_gltf(dir.path(), "s.gltf", |v| {
        v["extensionsUsed"] = serde_json::json!(["KHR_draco_mesh_compression"]);
        v["extensionsRequired"] = serde_json::json!(["KHR_draco_mesh_compression"]);
    });
    let o = raymap(&["info", p.to_str().unwrap()]);
    assert_user_error(&o, "KHR_draco_mesh_compression");
}

#[test]
fn unknown_flags_and_bad_values_are_usage_errors() {
    for args in [
        vec!["render", "x.gltf", "--no-such-flag"],
        vec!["render", "x.gltf", "--spp", "0"],
        vec!["render", "x.gltf", "--width", "-3"],
        vec!["render", "x.gltf", "--integrator", "magic"],
        vec!["render", "x.gltf", "--photons", "4294967295"],
        vec!["frobnicate"],
    ] {
        let o = raymap(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"));
    }
}

#[test]
fn flag_values_only_the_command_can_check_are_usage_errors_too() {
    let dir = tempfile::tempdir().unwrap();
    let scene = bundled("cornell-box.gltf");
    let anim = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("animations/cornell-block-slide.json")
        .to_string_lossy()
        .into_owned();
    let out = dir.path().join("x.png").to_string_lossy().into_owned();
    let frames = dir.path().join("f_####.png").to_string_lossy().into_owned();
    let small = [
        "--width",
        "16",
        "--spp",
        "1",
        "--photons",
        "2000",
        "--quiet",
    ];
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["render", &scene, "-o", &out, "--radius", "0"],
            "--radius",
        ),
        (
            vec!["render", &scene, "-o", &out, "--radius", "nan"],
            "--radius",
        ),
        (
            vec!["render", &scene, "-o", &out, "--exposure", "nan"],
            "--exposure",
        ),
        (
            vec!["render", &scene, "-o", &out, "--extension=-1"],
            "--extension",
        ),
        (
            vec![
                "render", &scene, "-o", &out, "--metric", "line", "--domain", "disc",
            ],
            "--domain disc",
        ),
        (
            vec![
                "render",
                &scene,
                "-o",
                &out,
                "--integrator",
                "path",
                "--radius",
                "0.1",
            ],
            "--final-gather and --radius",
        ),
        (
            vec![
                "animate",
                &scene,
                "--animation",
                &anim,
                "-o",
                &frames,
                "--frames",
                "5..2",
            ],
            "5..2",
        ),
        (
            vec![
                "bench",
                "update",
                &scene,
                "--animation",
                &anim,
                "--radius",
                "0.1",
            ],
            "do not apply",
        ),
        (
            vec![
                "bench",
                "update",
                &scene,
                "--animation",
                &anim,
                "--fps",
                "1e9",
            ],
            "more than one run plays",
        ),
        (
            vec!["bench", "queries", &scene, "--integrator", "path"],
            "do not apply",
        ),
        (vec!["compare", &out, &out, "--eps", "inf"], "--eps"),
        (
            vec!["compare", &out, &out, "--error-scale", "0"],
            "--error-scale",
        ),
    ];
    for (mut args, needle) in cases {
        if args[0] != "compare" {
            args.extend_from_slice(&small);
        }
        let o = raymap(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: {e}");
        assert!(
            e.contains("raymap: error:") && e.contains(needle),
            "{args:?}: {e}"
        );
    }
    no_files_but(dir.path(), &[]);
}

#[test]
fn unsupported_output_and_missing_directory_fail_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let o = raymap(&[
        "render",
        &bundled("cornell-box.gltf"),
        "-o",
        dir.path().join("x.jpg").to_str().unwrap(),
    ]);
    assert_user_error(&o, "x.jpg");
    let o = raymap(&[
        "render",
        &bundled("cornell-box.gltf"),
        "-o",
        dir.path().join("sub/x.png").to_str().unwrap(),
    ]);
    assert_user_error(&o, "directory");
    no_files_but(dir.path(), &[]);
}

#[test]
fn camera_index_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let o = raymap(&[
        "render",
        &bundled("cornell-box.gltf"),
        "--camera",
        "5",
        "-o",
        dir.path().join("x.png").to_str().unwrap(),
    ]);
    // A flag value the scene cannot honour is a usage error.
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "stderr: {e}");
    assert!(
        e.contains("camera 5") && e.trim_end().lines().count() == 1,
        "{e}"
    );
    no_files_but(dir.path(), &[]);
}

#[test]
fn compare_reports_metrics_and_rejects_size_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.exr");
    let b = dir.path().join("b.exr");
    for (p, w) in [(&a, "16"), (&b, "8")] {
        let o = raymap(&[
            "render",
            &bundled("cornell-box.gltf"),
            "-o",
            p.to_str().unwrap(),
            "--width",
            w,
            "--height",
            "8",
            "--spp",
            "1",
            "--quiet",
        ]);
        assert!(o.status.success());
    }
    let o = raymap(&[
        "compare",
        a.to_str().unwrap(),
        a.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["regions"]["all"]["rmse"], 0.0);
    let o = raymap(&["compare", a.to_str().unwrap(), b.to_str().unwrap()]);
    assert_user_error(&o, "b.exr is 8x8");
    // The error map must not overwrite an input.
    let before = std::fs::read(&b).unwrap();
    let o = raymap(&[
        "compare",
        b.to_str().unwrap(),
        b.to_str().unwrap(),
        "--error-map",
        b.to_str().unwrap(),
    ]);
    assert_user_error(&o, "would overwrite the input");
    assert_eq!(std::fs::read(&b).unwrap(), before);
    let o = raymap(&[
        "compare",
        a.to_str().unwrap(),
        a.to_str().unwrap(),
        "--band",
        "100000",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // An AOV beside the reference is used when it fits the images, else skipped with a
    // warning; one given with --aov must fit.
    let aov = dir.path().join("aov.exr");
    let o = raymap(&[
        "render",
        &bundled("cornell-box.gltf"),
        "-o",
        aov.to_str().unwrap(),
        "--aov",
        "geometry",
        "--width",
        "16",
        "--height",
        "8",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json = |args: &[&str]| -> serde_json::Value {
        let o = raymap(args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let v = json(&[
        "compare",
        a.to_str().unwrap(),
        a.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        v["aov"].as_str().is_some_and(|p| p.ends_with("aov.exr")),
        "{v}"
    );
    assert!(v["regions"]["edge"].is_object(), "{v}");
    let (b_str, aov_str) = (b.to_str().unwrap(), aov.to_str().unwrap());
    let o = raymap(&["compare", b_str, b_str, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("found beside the reference"),
        "{}",
        stderr(&o)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["aov"].is_null() && v["regions"]["edge"].is_null(), "{v}");
    let o = raymap(&["compare", b_str, b_str, "--aov", aov_str]);
    assert_user_error(&o, "aov.exr is 16x8");
    // Nor the AOV found beside the reference.
    let before = std::fs::read(&aov).unwrap();
    let a_str = a.to_str().unwrap();
    let o = raymap(&["compare", a_str, a_str, "--error-map", aov_str]);
    assert_user_error(&o, "would overwrite the input");
    assert_eq!(std::fs::read(&aov).unwrap(), before);
}

#[test]
fn an_image_height_from_the_camera_keeps_the_height_limit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_gltf(dir.path(), "thin.gltf", |v| {
        v["cameras"][0]["perspective"]["aspectRatio"] = serde_json::json!(1e-5);
    });
    let out = dir.path().join("x.exr");
    let o = raymap(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--width",
        "16",
        "--photons",
        "100",
        "--quiet",
    ]);
    assert_usage_error(&o, "aspect ratio");
    no_files_but(dir.path(), &["thin.gltf"]);
}

#[test]
fn bench_queries_prints_every_structure_and_verifies() {
    let o = raymap(&[
        "bench",
        "queries",
        &bundled("cornell-box.gltf"),
        "--photons",
        "4000",
        "--width",
        "16",
        "--k",
        "16",
        "--verify",
        "--json",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for s in ["raymap", "photonmap", "raycache"] {
        for key in ["queries_per_s", "mean_radius", "build_ms"] {
            assert!(v["structures"][s][key].is_number(), "{s}.{key} in {v}");
        }
    }
    assert_eq!(v["photons"], 4000);
    assert_eq!(v["k"], 16);
    assert!(v["rays"].as_u64().unwrap() > 4000);
    assert_eq!(v["verify"]["mismatches"], 0);
    assert!(v["verify"]["checked"].as_u64().unwrap() > 0);
    // Same query sequence, same rays: the ray cache finds exactly the ray map's neighbours.
    assert_eq!(
        v["structures"]["raymap"]["mean_radius"],
        v["structures"]["raycache"]["mean_radius"]
    );
    // A shared option the command cannot honour is refused by name.
    let o = raymap(&[
        "bench",
        "queries",
        &bundled("cornell-box.gltf"),
        "--radius",
        "0.1",
    ]);
    assert_usage_error(&o, "--radius");
}

#[test]
fn inconsistent_density_options_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let scene = bundled("cornell-box.gltf");
    for (args, named) in [
        (
            vec!["--domain", "hemisphere", "--metric", "line"],
            "--domain",
        ),
        (vec!["--radius=-0.5"], "--radius"),
        (vec!["--radius", "nan"], "--radius"),
        (
            vec!["--integrator", "path", "--final-gather", "8"],
            "--final-gather",
        ),
    ] {
        let mut all = vec!["render", &scene, "-o", out.to_str().unwrap(), "--quiet"];
        all.extend(args.iter().copied());
        let o = raymap(&all);
        assert_usage_error(&o, named);
    }
    // Both a neighbour count and a radius, or an extension that is neither metres nor
    // `radius`: usage errors.
    let o = raymap(&["render", &scene, "--k", "8", "--radius", "0.1"]);
    assert_eq!(o.status.code(), Some(2));
    let o = raymap(&["render", &scene, "--extension", "wide"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--extension"), "{}", stderr(&o));
    no_files_but(dir.path(), &[]);
}

#[test]
fn fixed_radius_final_gather_render_writes_an_image() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fg.exr");
    let o = raymap(&[
        "render",
        &bundled("cornell-box.gltf"),
        "--width",
        "24",
        "--height",
        "24",
        "--spp",
        "1",
        "--photons",
        "3000",
        "--radius",
        "0.05",
        "--domain",
        "hemisphere",
        "--final-gather",
        "2",
        "--json",
        "--quiet",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["integrator"], "raymap");
    assert!(v["phases"]["queries"].as_u64().unwrap() > 0, "{v}");
    assert!(v["mean_luminance"].as_f64().unwrap() > 0.0, "{v}");
    no_files_but(dir.path(), &["fg.exr"]);
}

#[test]
fn negative_extension_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let o = raymap(&[
        "render",
        &bundled("cornell-box.gltf"),
        "--integrator",
        "raymap",
        "--extension=-1",
        "-o",
        dir.path().join("x.png").to_str().unwrap(),
    ]);
    assert_usage_error(&o, "--extension");
    no_files_but(dir.path(), &[]);
}

/// `--extension radius` needs density estimates to follow, and a valid radius when it
/// follows a fixed one.
#[test]
fn radius_extension_is_checked() {
    let dir = tempfile::tempdir().unwrap();
    let scene = bundled("cornell-box.gltf");
    let out = dir.path().join("x.png");
    let o = raymap(&[
        "render",
        &scene,
        "--extension",
        "radius",
        "--radius=-1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_usage_error(&o, "--radius");
    let o = raymap(&[
        "bench",
        "update",
        &scene,
        "--animation",
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("animations/cornell-block-slide.json")
            .to_string_lossy(),
        "--extension",
        "radius",
        "--json",
    ]);
    assert_usage_error(&o, "--extension radius");
    no_files_but(dir.path(), &[]);
}

/// Results that cannot be written to stdout are an exit status, not a panic: a reader that
/// went away (`| head`) ends the run quietly with 141, a full disk is an error naming
/// stdout.
#[test]
fn a_closed_or_full_stdout_is_not_a_panic() {
    let scene = bundled("cornell-box.gltf");
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = Command::new(env!("CARGO_BIN_EXE_raymap"))
        .args(["info", &scene, "--json"])
        .stdout(writer)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(141), "{}", stderr(&o));
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        eprintln!("skipping the full-disk case: no /dev/full");
        return;
    };
    let o = Command::new(env!("CARGO_BIN_EXE_raymap"))
        .args(["info", &scene])
        .stdout(full)
        .output()
        .unwrap();
    assert_user_error(&o, "writing to stdout");
}

/// `--stats` may not overwrite the scene, the animation or a frame, however the path is
/// spelt; a run refused for a bad flag leaves no directory behind.
#[test]
fn animate_outputs_do_not_overwrite_inputs_and_failed_checks_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("box.gltf");
    std::fs::copy(bundled("cornell-box.gltf"), &scene).unwrap();
    let anim = dir.path().join("slide.json");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("animations/cornell-block-slide.json"),
        &anim,
    )
    .unwrap();
    let (scene_s, anim_s) = (scene.to_str().unwrap(), anim.to_str().unwrap());
    let frames = dir.path().join("out/f_####.png");
    let small = [
        "--photons",
        "500",
        "--width",
        "8",
        "--height",
        "8",
        "--spp",
        "1",
        "--quiet",
    ];
    let animate = |extra: &[&str]| {
        let mut args = vec![
            "animate",
            scene_s,
            "--animation",
            anim_s,
            "--frames",
            "0..1",
        ];
        args.extend_from_slice(&small);
        args.extend_from_slice(extra);
        raymap(&args)
    };
    let before = (
        std::fs::read(&scene).unwrap(),
        std::fs::read(&anim).unwrap(),
    );
    let frames_s = frames.to_str().unwrap();
    for input in [scene_s, anim_s] {
        let o = animate(&["-o", frames_s, "--stats", input]);
        assert_user_error(&o, "would overwrite the input");
    }
    assert_eq!(
        (
            std::fs::read(&scene).unwrap(),
            std::fs::read(&anim).unwrap()
        ),
        before
    );
    // The frame spelt another way.
    let frame0 = dir.path().join("out/../out/f_0000.png");
    let o = animate(&["-o", frames_s, "--stats", frame0.to_str().unwrap()]);
    assert_user_error(&o, "also the output of frame 0");
    // Refused flags leave no frames directory.
    let o = animate(&["-o", frames_s, "--camera", "5"]);
    assert_usage_error(&o, "camera 5");
    let missing = dir.path().join("nodir/s.json");
    let o = animate(&["-o", frames_s, "--stats", missing.to_str().unwrap()]);
    assert_user_error(&o, "does not exist");
    no_files_but(dir.path(), &["box.gltf", "slide.json"]);
    // Stats beside the frames, in the directory the run creates, or one above it.
    let stats = dir.path().join("out/stats.json");
    let o = animate(&["-o", frames_s, "--stats", stats.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    no_files_but(&dir.path().join("out"), &["f_0000.png", "stats.json"]);
    let deep = dir.path().join("up/frames/f_####.png");
    let stats = dir.path().join("up/stats.json");
    let o = animate(&[
        "-o",
        deep.to_str().unwrap(),
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    no_files_but(&dir.path().join("up"), &["frames", "stats.json"]);
    // Stats that cannot be written are refused before the frames' directory is created.
    let fresh = dir.path().join("fresh/f_####.png");
    let o = animate(&[
        "-o",
        fresh.to_str().unwrap(),
        "--stats",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!dir.path().join("fresh").exists());
}

/// A file where an output's directory should be is named as such; an out-of-range glTF
/// scene index is a usage error; a negative count names its flag.
#[test]
fn output_under_a_file_scene_index_and_negative_counts() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("afile");
    std::fs::write(&file, b"").unwrap();
    let scene = bundled("cornell-box.gltf");
    let o = raymap(&["render", &scene, "-o", file.join("x.png").to_str().unwrap()]);
    assert_user_error(&o, "is not a directory");
    let o = raymap(&["info", &scene, "--scene", "9"]);
    assert_usage_error(&o, "scene 9 does not exist");
    let out = dir.path().join("x.png");
    for (flag, value) in [("--photons", "-5"), ("--width", "-32"), ("--spp", "65537")] {
        // Small settings, so that a flag let through would end soon, not hang the test.
        let mut args = vec!["render", &scene, "-o", out.to_str().unwrap()];
        args.extend([
            "--photons",
            "1",
            "--width",
            "1",
            "--height",
            "1",
            "--spp",
            "1",
        ]);
        args.extend([flag, value]);
        let o = raymap(&args);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {}", stderr(&o));
        assert!(stderr(&o).contains(flag), "{flag} {value}: {}", stderr(&o));
    }
    no_files_but(dir.path(), &["afile"]);
}

#[test]
fn buffers_outside_the_scene_folder_need_the_asset_root() {
    let dir = tempfile::tempdir().unwrap();
    let scene_dir = dir.path().join("scene");
    std::fs::create_dir(&scene_dir).unwrap();
    // The scene's buffer moved to a file beside the scene's folder.
    let mut bytes = Vec::new();
    let p = tiny_gltf(&scene_dir, "s.gltf", |v| {
        let uri = v["buffers"][0]["uri"].as_str().unwrap().to_owned();
        let payload = uri.split_once(";base64,").unwrap().1;
        bytes = decode_base64(payload);
        v["buffers"][0]["uri"] = "../data/s.bin".into();
    });
    std::fs::create_dir(dir.path().join("data")).unwrap();
    std::fs::write(dir.path().join("data/s.bin"), &bytes).unwrap();
    let scene = p.to_str().unwrap();
    let o = raymap(&["info", scene]);
    assert_user_error(&o, "`../data/s.bin`");
    let e = stderr(&o);
    assert!(e.contains("--asset-root") && e.contains("outside"), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
    // Named as the asset root, the folder is read: by info and by render alike.
    let root = dir.path().to_str().unwrap();
    let o = raymap(&["info", scene, "--asset-root", root, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("x.png");
    let o = raymap(&[
        "render",
        scene,
        "--asset-root",
        root,
        "--width",
        "8",
        "--spp",
        "1",
        "--photons",
        "200",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // An asset root that does not exist, and a load limit the file exceeds.
    let o = raymap(&["info", scene, "--asset-root", "/nonexistent-folder"]);
    assert!(!o.status.success() && stderr(&o).contains("asset root"));
    let o = raymap(&[
        "info",
        scene,
        "--asset-root",
        root,
        "--max-load-bytes",
        "100",
    ]);
    assert_user_error(&o, "--max-load-bytes");
    let o = raymap(&["info", scene, "--max-load-bytes", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-load-bytes"));
}

#[test]
fn a_scale_that_overflows_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = tiny_gltf(dir.path(), "s.gltf", |v| {
        v["nodes"][0]["scale"] = serde_json::json!([3e38, 3e38, 3e38])
    });
    let out = dir.path().join("x.png");
    let o = raymap(&["render", p.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_user_error(&o, "floor");
    no_files_but(dir.path(), &["s.gltf"]);
}

fn decode_base64(s: &str) -> Vec<u8> {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = Vec::new();
    let (mut acc, mut bits) = (0u32, 0);
    for c in s.bytes().filter(|&c| c != b'=') {
        let v = A.iter().position(|&a| a == c).unwrap() as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    out
}
