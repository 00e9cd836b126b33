//! Integration tests of `raymap::anim` and the retained scene graph: the bundled scenes at
//! rest, the shared animated samples against their facts, the example animation files, and
//! clean errors naming the problem for malformed animation input.

use std::path::{Path, PathBuf};

use raymap::Error;
use raymap::anim::Animation;
use raymap::load::{LoadOptions, load_scene};
use raymap::math::{Quat, Vec3};
use raymap::scene::{ChannelPath, Light, Scene};
use serde_json::json;

fn bundled(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

fn load(path: &Path) -> Scene {
    load_scene(path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Everything the world transforms produce, as raw bits, for exact comparison.
fn placement_bits(s: &Scene) -> Vec<u32> {
    let mut bits = Vec::new();
    for i in &s.instances {
        bits.extend(i.world_from_object.to_cols_array().map(f32::to_bits));
        bits.extend(i.object_from_world.to_cols_array().map(f32::to_bits));
        bits.extend(i.normal_to_world.to_cols_array().map(f32::to_bits));
        bits.push(u32::from(i.flips_winding));
    }
    for c in &s.cameras {
        bits.extend(c.world_from_camera.to_cols_array().map(f32::to_bits));
        bits.push(c.yfov.to_bits());
    }
    for l in &s.punctual_lights {
        bits.extend(format!("{l:?}").bytes().map(u32::from));
    }
    bits
}

#[test]
fn recomputing_world_transforms_at_rest_changes_no_bit() {
    for name in ["cornell-box.gltf", "cornell-glass.gltf", "large-room.glb"] {
        let rest = load(&bundled(name));
        let mut again = rest.clone();
        again.update_world_transforms();
        assert_eq!(placement_bits(&rest), placement_bits(&again), "{name}");
        assert!(!rest.graph.nodes.is_empty());
        // Every instance, camera and light hangs on exactly one node occurrence.
        let placed: usize = rest.graph.nodes.iter().map(|n| n.instances.len()).sum();
        assert_eq!(placed, rest.instances.len(), "{name}");
        let cams: usize = rest.graph.nodes.iter().map(|n| n.cameras.len()).sum();
        assert_eq!(cams, rest.cameras.len(), "{name}");
        assert_eq!(
            rest.graph.lights.len(),
            rest.punctual_lights.len(),
            "{name}"
        );
    }
}

#[test]
fn nodes_are_found_by_name() {
    let s = load(&bundled("cornell-box.gltf"));
    let i = s.node_by_name("short_block").unwrap();
    let node = &s.graph.nodes[i];
    assert_eq!(node.instances.len(), 1);
    assert_eq!(s.instances[node.instances[0]].name, "short_block");
    let c = s.node_by_name("camera").unwrap();
    assert_eq!(s.graph.nodes[c].cameras, vec![0]);
    assert_eq!(s.node_by_name("no_such_node"), None);
}

// ---------------------------------------------------------------------------------------
// Scenes, files and messages for the tests below.
// ---------------------------------------------------------------------------------------

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("animations")
        .join(name)
}

fn shared(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("shared")
        .join(rel)
}

/// Everything an animation can change, as raw bits.
fn state_bits(s: &Scene) -> Vec<u32> {
    let mut bits = placement_bits(s);
    for m in &s.materials {
        bits.extend(m.base_color.0.map(f32::to_bits));
    }
    bits
}

/// Each example animation and the bundled scene it animates.
const EXAMPLES: [(&str, &str); 7] = [
    ("cornell-block-slide.json", "cornell-box.gltf"),
    ("cornell-block-lift.json", "cornell-box.gltf"),
    ("glass-sphere-caustics.json", "cornell-glass.gltf"),
    ("turning-light.json", "cornell-box.gltf"),
    ("large-room-crossing.json", "large-room.glb"),
    ("furnished-door-swing.json", "furnished-room.gltf"),
    ("open-hall-crossing.json", "open-hall.gltf"),
];

#[test]
fn every_bundled_animation_is_an_example() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("animations");
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut listed: Vec<String> = EXAMPLES.iter().map(|(f, _)| f.to_string()).collect();
    listed.sort();
    assert_eq!(files, listed);
}

fn base64(data: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let v = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[((v >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// A one-triangle glTF with node 0 (`mover`, the triangle) under node 1 (`base`), and one
/// animation whose only channel drives `path` of node `node` with the given keys.
fn animated_gltf(
    node: usize,
    path: &str,
    interpolation: &str,
    times: &[f32],
    values: &[f32],
    out_type: &str,
) -> Scene {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut push = |floats: &[f32]| {
        let start = bin.len();
        bin.extend(floats.iter().flat_map(|x| x.to_le_bytes()));
        views.push(json!({"buffer": 0, "byteOffset": start, "byteLength": floats.len() * 4}));
        views.len() - 1
    };
    let pos = push(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let t = push(times);
    let v = push(values);
    let per = match out_type {
        "VEC4" => 4,
        "VEC3" => 3,
        _ => 1,
    };
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [1]}],
        "nodes": [{"name": "mover", "mesh": 0}, {"name": "base", "children": [0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"byteLength": bin.len(),
                     "uri": format!("data:application/octet-stream;base64,{}", base64(&bin))}],
        "bufferViews": views,
        "accessors": [
            {"bufferView": pos, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]},
            {"bufferView": t, "componentType": 5126, "count": times.len(), "type": "SCALAR"},
            {"bufferView": v, "componentType": 5126, "count": values.len() / per, "type": out_type},
        ],
        "animations": [{"name": "wiggle",
            "channels": [{"sampler": 0, "target": {"node": node, "path": path}}],
            "samplers": [{"input": 1, "output": 2, "interpolation": interpolation}]}],
    });
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("anim.gltf");
    std::fs::write(&file, serde_json::to_vec(&doc).unwrap()).unwrap();
    load(&file)
}

fn mover_origin(s: &Scene) -> Vec3 {
    Vec3::from(s.instances[0].world_from_object.translation)
}

/// The error message of a failed result.
fn message<T: std::fmt::Debug>(r: raymap::Result<T>) -> String {
    r.expect_err("expected an error").to_string()
}

// ---------------------------------------------------------------------------------------
// glTF animations.
// ---------------------------------------------------------------------------------------

#[test]
fn gltf_linear_translation_of_a_parent_moves_the_child() {
    let s = animated_gltf(
        1,
        "translation",
        "LINEAR",
        &[0.0, 2.0],
        &[0.0, 0.0, 0.0, 4.0, 2.0, 0.0],
        "VEC3",
    );
    let a = Animation::from_gltf(&s, 0).unwrap();
    assert_eq!(a.name(), "wiggle");
    assert_eq!(a.time_range(), [0.0, 2.0]);
    assert_eq!(a.frame_rate(), None);
    let mut m = s.clone();
    a.apply(&mut m, 0.5);
    assert!(mover_origin(&m).abs_diff_eq(Vec3::new(1.0, 0.5, 0.0), 1e-6));
    a.apply(&mut m, 2.0);
    assert_eq!(mover_origin(&m), Vec3::new(4.0, 2.0, 0.0));
    // Past the end the last key holds.
    a.apply(&mut m, 7.0);
    assert_eq!(mover_origin(&m), Vec3::new(4.0, 2.0, 0.0));
}

#[test]
fn gltf_step_and_cubic_spline() {
    let s = animated_gltf(
        0,
        "translation",
        "STEP",
        &[0.0, 1.0],
        &[1.0, 0.0, 0.0, 2.0, 0.0, 0.0],
        "VEC3",
    );
    let a = Animation::from_gltf(&s, 0).unwrap();
    let mut m = s.clone();
    a.apply(&mut m, 0.99);
    assert_eq!(mover_origin(&m).x, 1.0);
    a.apply(&mut m, 1.0);
    assert_eq!(mover_origin(&m).x, 2.0);
    // Cubic spline: per key (in-tangent, value, out-tangent); 2 s interval scales tangents.
    let s = animated_gltf(
        0,
        "translation",
        "CUBICSPLINE",
        &[0.0, 2.0],
        &[
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, //
            -1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        ],
        "VEC3",
    );
    let a = Animation::from_gltf(&s, 0).unwrap();
    let mut m = s.clone();
    a.apply(&mut m, 2.0);
    assert_eq!(mover_origin(&m).x, 2.0);
    a.apply(&mut m, 1.0);
    // s = ½: ½·0 + ⅛·2·1 + ½·2 − ⅛·2·(−1) = 1.5.
    assert!(
        (mover_origin(&m).x - 1.5).abs() < 1e-6,
        "{}",
        mover_origin(&m)
    );
}

#[test]
fn gltf_rotation_slerps_the_short_way() {
    // The second key is the negated 90° rotation: still a 90° turn, not 270°.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let s = animated_gltf(
        0,
        "rotation",
        "LINEAR",
        &[0.0, 1.0],
        &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -h, -h],
        "VEC4",
    );
    let a = Animation::from_gltf(&s, 0).unwrap();
    let mut m = s.clone();
    a.apply(&mut m, 0.5);
    let x = m.instances[0].world_from_object.transform_vector3(Vec3::X);
    let expected = Quat::from_rotation_z(std::f32::consts::FRAC_PI_4) * Vec3::X;
    assert!(x.abs_diff_eq(expected, 1e-5), "{x}");
}

#[test]
fn gltf_key_problems_are_errors_naming_animation_and_channel() {
    // Unsorted key times: the scene loads, playing the animation does not.
    let s = animated_gltf(0, "translation", "LINEAR", &[1.0, 0.5], &[0.0; 6], "VEC3");
    let m = message(Animation::from_gltf(&s, 0));
    assert!(
        m.contains("wiggle") && m.contains("channel 0") && m.contains("strictly increase"),
        "{m}"
    );
    // Duplicate key times.
    let s = animated_gltf(0, "scale", "LINEAR", &[0.0, 0.0], &[1.0; 6], "VEC3");
    assert!(message(Animation::from_gltf(&s, 0)).contains("strictly increase"));
    // Output count does not match the input count.
    let s = animated_gltf(0, "translation", "LINEAR", &[0.0, 1.0], &[0.0; 9], "VEC3");
    let m = message(Animation::from_gltf(&s, 0));
    assert!(m.contains("expected 6"), "{m}");
    let s = animated_gltf(
        0,
        "translation",
        "CUBICSPLINE",
        &[0.0, 1.0],
        &[0.0; 6],
        "VEC3",
    );
    let m = message(Animation::from_gltf(&s, 0));
    assert!(m.contains("expected 18") && m.contains("× 3"), "{m}");
    // NaN output.
    let s = animated_gltf(
        0,
        "translation",
        "LINEAR",
        &[0.0, 1.0],
        &[0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0],
        "VEC3",
    );
    let m = message(Animation::from_gltf(&s, 0));
    assert!(
        m.contains("wiggle") && m.contains("not finite") && m.contains("translation"),
        "{m}"
    );
    // Wrong output type for the path.
    let s = animated_gltf(0, "rotation", "LINEAR", &[0.0, 1.0], &[0.0; 6], "VEC3");
    assert!(message(Animation::from_gltf(&s, 0)).contains("expected 4"));
    // Out-of-range index.
    let m = message(Animation::from_gltf(&s, 3));
    assert!(m.contains("animation 3 does not exist"), "{m}");
}

#[test]
fn gltf_weights_channels_are_skipped_with_a_warning() {
    let s = animated_gltf(0, "weights", "LINEAR", &[0.0, 1.0], &[0.0, 1.0], "SCALAR");
    let a = Animation::from_gltf(&s, 0).unwrap();
    assert_eq!(a.track_count(), 0);
    assert!(a.warnings()[0].contains("weights"), "{:?}", a.warnings());
}

#[test]
fn shared_animated_samples_reproduce_their_keys() {
    let dir = shared("gltf-samples");
    if !dir.is_dir() {
        eprintln!("skipping: {} not found", dir.display());
        return;
    }
    let facts: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("facts.json")).unwrap()).unwrap();
    let mut checked = 0;
    for (file, f) in facts.as_object().unwrap() {
        let scene = load(&dir.join(file));
        assert_eq!(
            scene.animations.len() as u64,
            f["animations"].as_u64().unwrap()
        );
        for (ai, range) in f["anim_time_range_per_animation"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
        {
            let a = Animation::from_gltf(&scene, ai).unwrap_or_else(|e| panic!("{file}: {e}"));
            let [t0, t1] = a.time_range();
            assert!(
                (t0 - range[0].as_f64().unwrap() as f32).abs() < 1e-4,
                "{file}"
            );
            assert!(
                (t1 - range[1].as_f64().unwrap() as f32).abs() < 1e-4,
                "{file}"
            );
            // Sampling at every key time reproduces the key.
            for ch in &scene.animations[ai].channels {
                let node = scene.graph.occurrences(ch.node).next().unwrap();
                for (k, &t) in ch.times.iter().enumerate() {
                    let mut s = scene.clone();
                    a.apply(&mut s, t);
                    let (tr, rot, sc) = s.graph.nodes[node].local.to_trs();
                    let key = &ch.values[k * ch.components..(k + 1) * ch.components];
                    match ch.path {
                        ChannelPath::Translation => assert_eq!(tr.to_array(), key, "{file}"),
                        ChannelPath::Scale => assert_eq!(sc.to_array(), key, "{file}"),
                        ChannelPath::Rotation => {
                            let q = Quat::from_slice(key).normalize();
                            assert!(rot.dot(q).abs() > 1.0 - 1e-6, "{file} key {k}");
                        }
                        ChannelPath::Weights => {}
                    }
                    checked += 1;
                }
            }
            // Between keys, the world moves continuously and stays finite.
            let mut s = scene.clone();
            a.apply(&mut s, 0.5 * (t0 + t1));
            assert!(s.instances.iter().all(|i| i.world_from_object.is_finite()));
        }
    }
    assert!(checked > 0);
}

// ---------------------------------------------------------------------------------------
// Example animation files.
// ---------------------------------------------------------------------------------------

#[test]
fn example_animations_load_and_stay_inside_the_room() {
    for (file, scene_file) in EXAMPLES {
        let rest = load(&bundled(scene_file));
        let a =
            Animation::load_file(&example(file), &rest).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(a.track_count() > 0, "{file}");
        let frames = a.frame_count().unwrap();
        assert!(frames > 24, "{file}: {frames} frames");
        let room = rest.bounds();
        let mut moved_any = false;
        let mut s = rest.clone();
        for f in 0..frames {
            a.apply(&mut s, a.frame_time(f).unwrap());
            for (i, (now, then)) in s.instances.iter().zip(&rest.instances).enumerate() {
                if now.world_from_object == then.world_from_object {
                    continue;
                }
                moved_any = true;
                let mesh = &s.meshes[now.mesh as usize];
                for &p in &mesh.positions {
                    let w = now.world_from_object.transform_point3(p);
                    assert!(
                        room.min.cmple(w + 1e-5).all() && room.max.cmpge(w - 1e-5).all(),
                        "{file}: frame {f}: instance {i} ({}) leaves the room at {w}",
                        now.name
                    );
                }
            }
        }
        assert!(moved_any, "{file} moves nothing");
    }
}

#[test]
fn a_frame_applied_alone_equals_the_frames_applied_in_turn() {
    for (file, scene_file) in EXAMPLES {
        let rest = load(&bundled(scene_file));
        let a = Animation::load_file(&example(file), &rest).unwrap();
        let last = (a.frame_count().unwrap() - 1).min(57);
        let mut sequential = rest.clone();
        for f in 0..=last {
            sequential.apply_frame(&a, f);
        }
        let mut alone = rest.clone();
        alone.apply_frame(&a, last);
        assert_eq!(state_bits(&sequential), state_bits(&alone), "{file}");
        // And that frame differs from the rest pose.
        assert_ne!(state_bits(&rest), state_bits(&alone), "{file}");
    }
}

trait ApplyFrame {
    fn apply_frame(&mut self, a: &Animation, frame: u32);
}

impl ApplyFrame for Scene {
    fn apply_frame(&mut self, a: &Animation, frame: u32) {
        a.apply(self, a.frame_time(frame).unwrap());
    }
}

#[test]
fn example_camera_and_material_tracks_take_effect() {
    let rest = load(&bundled("large-room.glb"));
    let a = Animation::load_file(&example("large-room-crossing.json"), &rest).unwrap();
    let mut s = rest.clone();
    a.apply(&mut s, 6.0);
    assert!((s.cameras[0].yfov - 0.8).abs() < 1e-6);
    a.apply(&mut s, 3.0);
    let m = s.materials.iter().find(|m| m.name == "crossing").unwrap();
    assert_eq!(m.base_color.0, [0.3, 0.6, 0.9]);
}

// ---------------------------------------------------------------------------------------
// Animation-file errors.
// ---------------------------------------------------------------------------------------

/// The error of `text` as an animation file of the Cornell box.
fn file_error(text: &str) -> String {
    let scene = load(&bundled("cornell-box.gltf"));
    message(Animation::from_json(text, Path::new("bad.json"), &scene))
}

fn translation_track(keys: &str) -> String {
    format!(r#"{{"fps": 24, "nodes": {{"short_block": {{"translation": {{"keys": [{keys}]}}}}}}}}"#)
}

#[test]
fn file_errors_name_the_problem_and_the_file() {
    let cases: Vec<(String, &[&str])> = vec![
        (
            r#"{"fps": 24, "nodes": {"shortblock": {"translation": {"keys": [{"time": 0, "value": [0, 0, 0]}]}}}}"#.into(),
            &["unknown node `shortblock`", "`short_block`"],
        ),
        (
            r#"{"fps": 24, "nodes": {"tall_blok": {}}}"#.into(),
            &["nodes.tall_blok", "unknown node `tall_blok`"],
        ),
        (
            r#"{"fps": 24, "lights": {"lamp": {"intensity": {"keys": [{"time": 0, "value": 1}]}}}}"#.into(),
            &["unknown light `lamp`"],
        ),
        (
            r#"{"fps": 24, "materials": {"chrome": {"base_color": {"keys": [{"time": 0, "value": [1, 1, 1]}]}}}}"#.into(),
            &["unknown material `chrome`", "`white`"],
        ),
        (
            r#"{"fps": 24, "camera": {"index": 3, "yfov": {"keys": [{"time": 0, "value": 1}]}}}"#.into(),
            &["camera 3 does not exist"],
        ),
        (
            r#"{"fps": 24, "camera": {"node": "floor", "yfov": {"keys": [{"time": 0, "value": 1}]}}}"#.into(),
            &["holds no perspective camera"],
        ),
        (
            translation_track(r#"{"time": 1, "value": [0, 0, 0]}, {"time": 0.5, "value": [0, 0, 0]}"#),
            &["nodes.short_block.translation", "key 1", "strictly increase"],
        ),
        (
            translation_track(r#"{"time": 1, "value": [0, 0, 0]}, {"time": 1, "value": [0, 0, 0]}"#),
            &["duplicates"],
        ),
        (
            translation_track(r#"{"time": 0, "value": [0, 0]}"#),
            &["key 0", "value has 2 numbers, expected 3"],
        ),
        (
            translation_track(r#"{"time": 0, "value": [0, 1e39, 0]}"#),
            &["key 0", "not finite"],
        ),
        (
            translation_track(r#"{"time": 1e39, "value": [0, 0, 0]}"#),
            &["time", "not a finite"],
        ),
        (
            translation_track(r#"{"time": 0, "value": [0, NaN, 0]}"#),
            &["malformed animation file"],
        ),
        (
            // serde_json would keep the second entry and drop the first one's track.
            r#"{"fps": 24, "nodes": {"short_block": {"translation": {"keys": [{"time": 0, "value": [0, 0, 0]}]}}, "short_block": {}}}"#.into(),
            &["malformed animation file", "\"short_block\" is given twice"],
        ),
        (
            translation_track(r#"{"time": 0, "value": [0, 0, 0], "out_tangent": [0, 0, 0]}"#),
            &["tangents are only used"],
        ),
        (
            translation_track(r#"{"time": 0, "value": "abc"}"#),
            &["expected a key value: a number or a list of numbers"],
        ),
        (
            translation_track(r#"{"time": 0, "value": [0, null, 0]}"#),
            &["expected a key value: a number or a list of numbers"],
        ),
        (
            r#"{"fps": 0, "nodes": {}}"#.into(),
            &["fps must be a positive number, got 0"],
        ),
        (r#"{"fps": -24}"#.into(), &["fps must be a positive number"]),
        (r#"{"nodes": {}}"#.into(), &["missing field `fps`"]),
        (
            r#"{"fps": 24, "duration": 0}"#.into(),
            &["duration must be a positive"],
        ),
        (r#"{"fps": 24,"#.into(), &["malformed animation file"]),
        (
            r#"{"fps": 24, "nodes": {"short_block": {"translate": {"keys": []}}}}"#.into(),
            &["unknown field `translate`"],
        ),
        (
            r#"{"fps": 24, "nodes": {"short_block": {"translation": {"keys": []}}}}"#.into(),
            &["no keys"],
        ),
        (
            r#"{"fps": 24, "nodes": {"short_block": {"rotation": {"keys": [{"time": 0, "value": [0, 0, 0, 0]}]}}}}"#.into(),
            &["not a valid quaternion"],
        ),
        (
            r#"{"fps": 24, "nodes": {"camera": {"translation": {"keys": [{"time": 0, "value": [0, 0, 0]}]}}},
                "camera": {"translation": {"keys": [{"time": 0, "value": [0, 0, 0]}]}}}"#.into(),
            &["drive the same property"],
        ),
        (
            r#"{"fps": 24, "camera": {"node": "camera", "index": 0}}"#.into(),
            &["not both"],
        ),
    ];
    for (text, needles) in &cases {
        let m = file_error(text);
        assert!(m.starts_with("bad.json: "), "{m}");
        assert!(!m.contains('\n'), "one line: {m}");
        for n in *needles {
            assert!(m.contains(n), "`{n}` not in: {m}");
        }
    }
}

#[test]
fn missing_animation_file_is_an_io_error() {
    let scene = load(&bundled("cornell-box.gltf"));
    let path = Path::new("animations/does-not-exist.json");
    let e = Animation::load_file(path, &scene).unwrap_err();
    assert!(matches!(e, Error::Io { .. }), "{e}");
    assert!(e.to_string().contains("does-not-exist.json"), "{e}");
}

#[test]
fn file_tracks_drive_lights_and_the_camera() {
    // A scene with a spot light under a node, built as a glTF file.
    let doc = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "spot", "color": [1.0, 0.5, 0.25], "intensity": 2.0,
             "spot": {"outerConeAngle": 0.5}}]}},
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [
            {"name": "lamp", "translation": [0, 2, 0],
             "extensions": {"KHR_lights_punctual": {"light": 0}}},
            {"name": "eye", "camera": 0,
             "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 1, 5, 1]},
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1}}],
    });
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("lamp.gltf");
    std::fs::write(&file, serde_json::to_vec(&doc).unwrap()).unwrap();
    let rest = load(&file);
    // At rest, recomputing reproduces the loaded light and camera exactly.
    let mut again = rest.clone();
    again.update_world_transforms();
    assert_eq!(placement_bits(&rest), placement_bits(&again));
    // The camera node is given by a matrix: its translation track decomposes it.
    let text = r#"{"fps": 10, "duration": 2,
        "lights": {"lamp": {"intensity": {"interpolation": "step",
                                          "keys": [{"time": 0, "value": 2}, {"time": 1, "value": 4}]}}},
        "nodes": {"lamp": {"rotation": {"keys": [{"time": 0, "value": [0, 0, 0, 1]},
                                                 {"time": 2, "value": [0.7071068, 0, 0, 0.7071068]}]}}},
        "camera": {"index": 0,
                   "translation": {"keys": [{"time": 0, "value": [0, 1, 5]}, {"time": 2, "value": [0, 1, 3]}]},
                   "yfov": {"interpolation": "cubicspline",
                            "keys": [{"time": 0, "value": 0.7}, {"time": 2, "value": 0.5}]}}}"#;
    let a = Animation::from_json(text, Path::new("lamp.json"), &rest).unwrap();
    assert_eq!(a.frame_count(), Some(21));
    let mut s = rest.clone();
    a.apply(&mut s, 2.0);
    let Light::Spot {
        direction,
        intensity,
        ..
    } = &s.punctual_lights[0]
    else {
        panic!("not a spot light");
    };
    // Colour stays (1, 0.5, 0.25); intensity 4. A +90° turn about X points −Z at +Y.
    assert_eq!(intensity.0, [4.0, 2.0, 1.0]);
    assert!(direction.abs_diff_eq(Vec3::Y, 1e-6), "{direction}");
    assert!((s.cameras[0].position() - Vec3::new(0.0, 1.0, 3.0)).length() < 1e-6);
    assert!((s.cameras[0].yfov - 0.5).abs() < 1e-6);
    a.apply(&mut s, 0.5);
    let Light::Spot { intensity, .. } = &s.punctual_lights[0] else {
        panic!("not a spot light");
    };
    assert_eq!(intensity.0, [2.0, 1.0, 0.5]);
    // Zero tangents ease: halfway in time is halfway in value.
    a.apply(&mut s, 1.0);
    assert!((s.cameras[0].yfov - 0.6).abs() < 1e-6);
}

/// A UTF-8 byte-order mark before the JSON, as some editors write, is accepted.
#[test]
fn a_byte_order_mark_is_accepted() {
    let scene = load(&bundled("cornell-box.gltf"));
    let text = format!(
        "\u{feff}{}",
        translation_track(r#"{"time": 0, "value": [0, 0, 0]}"#)
    );
    let a = Animation::from_json(&text, Path::new("bom.json"), &scene).unwrap();
    assert_eq!(a.track_count(), 1);
}
