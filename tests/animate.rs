//! `raymap animate` and `raymap bench update` end to end on the bundled Cornell box with
//! the sliding-block animation: frame files and statistics, verification against a full
//! retrace, resuming, chunked runs equal to one run bit for bit, and bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn raymap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_raymap"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn root(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(rel)
        .to_string_lossy()
        .into_owned()
}

/// Small images and few photons, so that a frame takes milliseconds.
const SMALL: [&str; 9] = [
    "--width",
    "16",
    "--height",
    "12",
    "--spp",
    "1",
    "--photons",
    "2000",
    "--quiet",
];

/// `raymap animate` on the Cornell box with the sliding block, writing `out` (a pattern).
fn animate(out: &Path, extra: &[&str]) -> Output {
    animate_with(&root("animations/cornell-block-slide.json"), out, extra)
}

/// `raymap animate` on the Cornell box with the animation file `anim`.
fn animate_with(anim: &str, out: &Path, extra: &[&str]) -> Output {
    let scene = root("scenes/cornell-box.gltf");
    let out = out.to_string_lossy().into_owned();
    let mut args = vec![
        "animate",
        scene.as_str(),
        "--animation",
        anim,
        "-o",
        out.as_str(),
    ];
    args.extend_from_slice(&SMALL);
    args.extend_from_slice(extra);
    raymap(&args)
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "status {:?}, stderr: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

fn files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("readable directory")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn frame(dir: &Path, n: u32) -> PathBuf {
    dir.join(format!("f_{n:04}.exr"))
}

#[test]
fn frames_are_written_with_stats_and_verified() {
    let dir = tempfile::tempdir().unwrap();
    let stats = dir.path().join("stats.json");
    let o = animate(
        &dir.path().join("f_####.exr"),
        &[
            "--frames",
            "0..3",
            "--verify",
            "--json",
            "--stats",
            stats.to_str().unwrap(),
        ],
    );
    ok(&o);
    assert_eq!(
        files(dir.path()),
        ["f_0000.exr", "f_0001.exr", "f_0002.exr", "stats.json"]
    );
    let printed: Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    let written: Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).expect("JSON file");
    assert_eq!(printed, written);
    assert_eq!(printed["fps"], 24.0);
    assert_eq!(printed["animation_frames"], 97);
    let frames = printed["frames"].as_array().expect("frames");
    assert_eq!(frames.len(), 3);
    for (i, f) in frames.iter().enumerate() {
        for key in [
            "frame",
            "time_s",
            "update_ms",
            "render_ms",
            "affected_paths",
            "total_paths",
            "total_rays",
            "rays_removed",
            "rays_added",
            "mode",
            "output",
        ] {
            assert!(f.get(key).is_some(), "frame {i} lacks {key}: {f}");
        }
        assert_eq!(f["frame"], i);
        assert_eq!(f["verified"], true);
        assert_eq!(f["total_paths"], 2000);
        let t = f["time_s"].as_f64().unwrap();
        assert!((t - i as f64 / 24.0).abs() < 1e-6, "{t}");
    }
    assert_eq!(frames[0]["mode"], "initial");
    // The block moves between frames: some paths, not all, are reshot.
    for f in &frames[1..] {
        assert_eq!(f["mode"], "incremental");
        let affected = f["affected_paths"].as_u64().unwrap();
        assert!(affected > 0 && affected < 2000, "{f}");
        assert!(f["update"]["objects_changed"] == 1, "{f}");
    }
}

#[test]
fn chunked_and_full_retrace_runs_equal_one_run_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let (one, chunks, full) = (
        dir.path().join("one"),
        dir.path().join("chunks"),
        dir.path().join("full"),
    );
    for d in [&one, &chunks, &full] {
        std::fs::create_dir(d).unwrap();
    }
    ok(&animate(&one.join("f_####.exr"), &["--frames", "0..4"]));
    ok(&animate(&chunks.join("f_####.exr"), &["--frames", "0..2"]));
    ok(&animate(&chunks.join("f_####.exr"), &["--frames", "2..4"]));
    ok(&animate(
        &full.join("f_####.exr"),
        &["--frames", "0..4", "--full-retrace"],
    ));
    let first = std::fs::read(frame(&one, 0)).unwrap();
    for n in 0..4 {
        let a = std::fs::read(frame(&one, n)).unwrap();
        assert_eq!(a, std::fs::read(frame(&chunks, n)).unwrap(), "frame {n}");
        assert_eq!(a, std::fs::read(frame(&full, n)).unwrap(), "frame {n}");
        if n > 0 {
            assert_ne!(a, first, "frame {n} shows the block moved");
        }
    }
}

#[test]
fn existing_frames_are_skipped_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.exr");
    let args = ["--frames", "0..3", "--json"];
    ok(&animate(&pattern, &args));
    let original: Vec<Vec<u8>> = (0..3)
        .map(|n| std::fs::read(frame(dir.path(), n)).unwrap())
        .collect();
    // Frame 1 replaced by a copy of frame 0 (an image of the right size, so it stands for
    // the frame), frame 2 missing: only frame 2 is rendered again, and it is the same as
    // before although frames 0 and 1 were not.
    std::fs::write(frame(dir.path(), 1), &original[0]).unwrap();
    std::fs::remove_file(frame(dir.path(), 2)).unwrap();
    let o = animate(&pattern, &args);
    ok(&o);
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    let skipped: Vec<bool> = report["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["skipped"].as_bool().unwrap())
        .collect();
    assert_eq!(skipped, [true, true, false]);
    assert_eq!(std::fs::read(frame(dir.path(), 1)).unwrap(), original[0]);
    assert_eq!(std::fs::read(frame(dir.path(), 2)).unwrap(), original[2]);
    let o = animate(&pattern, &["--frames", "0..3", "--json", "--force"]);
    ok(&o);
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        report["frames"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| f["skipped"] == false)
    );
    for (n, bytes) in original.iter().enumerate() {
        assert_eq!(&std::fs::read(frame(dir.path(), n as u32)).unwrap(), bytes);
    }
}

#[test]
fn an_existing_frame_is_skipped_only_if_this_run_could_have_written_it() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.png");
    ok(&animate(&pattern, &["--frames", "0..1"]));
    let written = dir.path().join("f_0000.png");
    let good = std::fs::read(&written).unwrap();
    // The same run skips it; a run of another size, or over a file that is no image, stops
    // before rendering anything and leaves the file as it was.
    let o = animate(&pattern, &["--frames", "0..2"]);
    ok(&o);
    assert_eq!(std::fs::read(&written).unwrap(), good);
    std::fs::remove_file(dir.path().join("f_0001.png")).unwrap();
    let other = dir.path().join("other.png");
    ok(&raymap(&[
        "render",
        &root("scenes/cornell-box.gltf"),
        "-o",
        other.to_str().unwrap(),
        "--width",
        "8",
        "--height",
        "8",
        "--spp",
        "1",
        "--photons",
        "1000",
        "--quiet",
    ]));
    std::fs::rename(&other, &written).unwrap();
    let o = animate(&pattern, &["--frames", "0..2"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("8x8 pixels, not 16x12"), "{err}");
    std::fs::write(&written, b"not an image").unwrap();
    let o = animate(&pattern, &["--frames", "0..2"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("frame 0 exists but is not a readable image"),
        "{err}"
    );
    assert_eq!(files(dir.path()), ["f_0000.png"]);
    // --force renders it again.
    ok(&animate(&pattern, &["--frames", "0..1", "--force"]));
    assert_eq!(std::fs::read(&written).unwrap(), good);
}

#[test]
fn bad_input_is_one_line_with_its_exit_status_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("f_####.png");
    let bad_anim = dir.path().join("bad.json");
    std::fs::write(
        &bad_anim,
        r#"{"fps": 24, "nodes": {"no_such_block": {"translation": {"keys": [{"time": 0, "value": [0, 0, 0]}]}}}}"#,
    )
    .unwrap();
    // A file where the frames' directory would go.
    let file_as_dir = dir.path().join("bad.json").join("f_####.png");
    let single = dir.path().join("single.png");
    let bad = bad_anim.to_string_lossy().into_owned();
    let in_dir = dir.path().join("d_##").join("x.png");
    let stats_on_frame = dir.path().join("f_0001.png");
    let stats_on_frame = stats_on_frame.to_string_lossy().into_owned();
    // (output, flags, expected text, exit status): 1 when a file or output path is the
    // problem, 2 when the flags are.
    let cases: Vec<(&Path, Vec<&str>, &str, i32)> = vec![
        (&pattern, vec!["--frames", "5..2"], "5..2", 2),
        (&pattern, vec!["--frames", "0..500"], "97 frames", 2),
        (&pattern, vec!["--frames", "x..3"], "frame number", 2),
        (&pattern, vec!["--fps", "0"], "--fps", 2),
        (&pattern, vec!["--fps", "1e30"], "lower --fps", 2),
        (&pattern, vec!["--fps", "1e7"], "more than one run plays", 2),
        (
            &pattern,
            vec!["--integrator", "path"],
            "--integrator raymap",
            2,
        ),
        (
            &file_as_dir,
            vec!["--frames", "0..2"],
            "is not a directory",
            1,
        ),
        (&single, vec!["--frames", "0..2"], "`#`", 1),
        (&in_dir, vec!["--frames", "0..2"], "not in a directory", 1),
        (
            &pattern,
            vec!["--frames", "0..2", "--stats", &stats_on_frame],
            "also the output of frame 1",
            1,
        ),
    ];
    for (out, extra, needle, code) in cases {
        let o = animate(out, &extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{extra:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert_eq!(files(dir.path()), ["bad.json"], "{extra:?} wrote files");
    }
    let o = animate_with(&bad, &pattern, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no_such_block") && err.contains("short_block"),
        "{err}"
    );
    assert_eq!(files(dir.path()), ["bad.json"]);
    // A pose that cannot be traced at frame 1 stops the run before frame 0 is written,
    // with or without incremental updates.
    let overflow = dir.path().join("overflow.json");
    std::fs::write(
        &overflow,
        r#"{"fps": 24, "nodes": {"short_block": {"scale": {"keys": [{"time": 0, "value": [1, 1, 1]}, {"time": 1, "value": [1e30, 1e30, 1e30]}]}}}}"#,
    )
    .unwrap();
    let overflow = overflow.to_string_lossy().into_owned();
    for extra in [
        &["--frames", "0..2"][..],
        &["--frames", "0..2", "--full-retrace"],
    ] {
        let o = animate_with(&overflow, &pattern, extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
        assert!(
            err.contains("frame 1") && err.contains("short_block") && err.contains("overflows"),
            "{extra:?}: {err}"
        );
        assert_eq!(
            files(dir.path()),
            ["bad.json", "overflow.json"],
            "{extra:?}"
        );
    }
    // Without an animation file the scene's own animation is used; the box has none.
    let scene = root("scenes/cornell-box.gltf");
    let mut args = vec!["animate", scene.as_str()];
    args.extend_from_slice(&SMALL);
    let o = raymap(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no glTF animation"), "{err}");
}

#[test]
fn bench_update_json_has_per_frame_timings_medians_and_tails() {
    let (scene, anim) = (
        root("scenes/cornell-box.gltf"),
        root("animations/cornell-block-slide.json"),
    );
    let o = raymap(&[
        "bench",
        "update",
        scene.as_str(),
        "--animation",
        anim.as_str(),
        "--frames",
        "3..6",
        "--photons",
        "2000",
        "--quiet",
        "--json",
    ]);
    ok(&o);
    let report: Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    for key in [
        "median_ratio",
        "median_incremental_ms",
        "median_full_ms",
        "median_affected_fraction",
        "median_search_fraction_of_full",
        "median_suffix_ms",
        "median_incremental_over_suffix",
        "init_ms",
        "photons",
    ] {
        assert!(report[key].is_number(), "{key}: {report}");
    }
    assert_eq!(report["all_equal"], true);
    // The engine's bytes after the last frame: a store slot is at least a ray.
    let memory = &report["memory"];
    assert!(memory["stored_rays"].as_u64().unwrap() > 2000, "{memory}");
    assert!(
        memory["store_bytes_per_ray"].as_f64().unwrap() >= 40.0,
        "{memory}"
    );
    assert!(
        memory["ray_map_bytes_per_ray"].as_f64().unwrap() > 0.0,
        "{memory}"
    );
    assert!(memory["scratch_bytes"].is_u64(), "{memory}");
    let frames = report["frames"].as_array().expect("frames");
    // Frame 3 initialises; 4 and 5 are timed.
    assert_eq!(frames.len(), 2);
    // The first edit apart, the tails of the later frames' updates: here frame 5 alone.
    assert_eq!(report["first_edit_ms"], frames[0]["incremental_ms"]);
    let tails = &report["incremental_tails"];
    assert_eq!(tails["frames"], 1, "{tails}");
    for key in ["p50_ms", "p95_ms", "p99_ms", "max_ms"] {
        assert_eq!(tails[key], frames[1]["incremental_ms"], "{key}: {tails}");
    }
    assert_eq!(report["full_tails"]["frames"], 2);
    for (f, n) in frames.iter().zip(4..) {
        assert_eq!(f["frame"], n);
        for key in [
            "incremental_ms",
            "full_ms",
            "trace_ms",
            "map_build_ms",
            "search_ms",
            "search_fraction_of_full",
            "affected_fraction",
            "suffix_ms",
            "incremental_over_suffix",
        ] {
            assert!(f[key].as_f64().is_some_and(|v| v >= 0.0), "{key}: {f}");
        }
        assert_eq!(f["total_paths"], 2000);
        let affected = f["affected_paths"].as_u64().unwrap();
        assert!(affected > 0 && affected < 2000, "{f}");
        // The suffixes timed alone are the update's: every path the slide cut lost a ray.
        assert_eq!(f["suffix_paths"], affected, "{f}");
        assert_eq!(f["store_equal"], true);
    }
    // One frame has nothing to compare against.
    let o = raymap(&[
        "bench",
        "update",
        scene.as_str(),
        "--animation",
        anim.as_str(),
        "--frames",
        "3..4",
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least two frames"));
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

/// A diffuse triangle under an emissive one, with a glTF animation `lift` that raises
/// the emissive triangle 10 cm over one second.
fn gltf_with_animation(dir: &Path) -> PathBuf {
    let floats: [f32; 26] = [
        0., 0., 0., 1., 0., 0., 0., 0., -1., // floor
        0., 1., 0., 0., 1., -1., 1., 1., 0., // lamp
        0., 1., // key times, s
        0., 0., 0., 0., 0.1, 0., // lamp translations, m
    ];
    let bytes: Vec<u8> = floats.iter().flat_map(|f| f.to_le_bytes()).collect();
    let v = serde_json::json!({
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
        "animations": [{
            "name": "lift",
            "samplers": [{"input": 2, "output": 3, "interpolation": "LINEAR"}],
            "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}}]
        }],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, -1], "max": [1, 0, 0]},
            {"bufferView": 0, "byteOffset": 36, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 1, -1], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
            {"bufferView": 2, "componentType": 5126, "count": 2, "type": "VEC3"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteLength": 72},
            {"buffer": 0, "byteOffset": 72, "byteLength": 8},
            {"buffer": 0, "byteOffset": 80, "byteLength": 24}
        ],
        "buffers": [{"byteLength": 104, "uri": format!("data:application/octet-stream;base64,{}", base64(&bytes))}]
    });
    let p = dir.join("lift.gltf");
    std::fs::write(&p, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
    p
}

#[test]
fn gltf_animations_play_at_the_given_frame_rate() {
    let dir = tempfile::tempdir().unwrap();
    let scene = gltf_with_animation(dir.path());
    let scene = scene.to_str().unwrap();
    let out = dir.path().join("l_##.exr");
    let out = out.to_str().unwrap();
    let mut args = vec!["animate", scene, "-o", out];
    args.extend_from_slice(&SMALL);
    // glTF animations carry no frame rate.
    let o = raymap(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--fps") && err.contains("lift"), "{err}");
    assert_eq!(files(dir.path()), ["lift.gltf"]);
    // At 2 fps the one-second animation has frames 0, 1 and 2.
    args.extend_from_slice(&["--fps", "2", "--verify", "--json"]);
    let o = raymap(&args);
    ok(&o);
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["animation"], "lift");
    assert_eq!(report["animation_frames"], 3);
    let frames = report["frames"].as_array().unwrap();
    let times: Vec<f64> = frames
        .iter()
        .map(|f| f["time_s"].as_f64().unwrap())
        .collect();
    assert_eq!(times, [0.0, 0.5, 1.0]);
    for f in &frames[1..] {
        assert_eq!(f["edits"], 1, "{f}");
        assert_eq!(f["verified"], true, "{f}");
    }
    assert_eq!(
        files(dir.path()),
        ["l_00.exr", "l_01.exr", "l_02.exr", "lift.gltf"]
    );
    // A rate is reported as given, not as the binary fraction it is stored as.
    let mut args = vec![
        "animate", scene, "-o", out, "--fps", "2.2", "--frames", "0..9",
    ];
    args.extend_from_slice(&SMALL);
    let o = raymap(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("has 3 frames (0..3) at 2.2 fps"), "{err}");
}

/// The updatable estimate on every bundled animation: each incremental frame equals a
/// render from scratch bit for bit (`--verify` compares paths and image), and runs in
/// chunks or on one thread write the same files as one run.
#[test]
fn rest_radius_frames_equal_renders_from_scratch_on_every_bundled_animation() {
    let cases = [
        (
            "scenes/cornell-box.gltf",
            "animations/cornell-block-slide.json",
            "20..24",
        ),
        (
            "scenes/cornell-box.gltf",
            "animations/cornell-block-lift.json",
            "40..44",
        ),
        (
            "scenes/cornell-glass.gltf",
            "animations/glass-sphere-caustics.json",
            "30..34",
        ),
        (
            "scenes/cornell-box.gltf",
            "animations/turning-light.json",
            "0..4",
        ),
        (
            "scenes/large-room.glb",
            "animations/large-room-crossing.json",
            "60..64",
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (i, (scene, anim, frames)) in cases.into_iter().enumerate() {
        let (a, b) = frames.split_once("..").unwrap();
        let (a, b): (u32, u32) = (a.parse().unwrap(), b.parse().unwrap());
        let mid = (a + 1).to_string();
        let run = |name: &str, range: &str, extra: &[&str]| {
            let out = dir.path().join(format!("{i}-{name}"));
            std::fs::create_dir_all(&out).unwrap();
            let pattern = out.join("f_####.exr").to_string_lossy().into_owned();
            let (scene, anim) = (root(scene), root(anim));
            let mut args = vec![
                "animate",
                &scene,
                "--animation",
                &anim,
                "-o",
                &pattern,
                "--frames",
                range,
                "--estimate",
                "rest-radius",
                "--k",
                "8",
            ];
            args.extend_from_slice(&SMALL);
            args.extend_from_slice(extra);
            ok(&raymap(&args));
            out
        };
        let one = run("one", frames, &["--verify"]);
        let chunks = run("chunks", &format!("{a}..{mid}"), &[]);
        run("chunks", &format!("{mid}..{b}"), &[]);
        let single = run("single", frames, &["--threads", "1"]);
        let full = run("full", frames, &["--full-retrace"]);
        for n in a..b {
            let want = std::fs::read(frame(&one, n)).unwrap();
            for other in [&chunks, &single, &full] {
                assert_eq!(
                    want,
                    std::fs::read(frame(other, n)).unwrap(),
                    "{anim} frame {n}"
                );
            }
        }
    }
}
