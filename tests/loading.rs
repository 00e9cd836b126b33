//! Integration tests of `raymap::load`: the shared sample files against their recorded facts,
//! every supported glTF feature on small hand-built files, and clean errors (never panics)
//! on malformed input.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use raymap::Error;
use raymap::load::{LoadOptions, load_scene};
use raymap::math::Vec3;
use raymap::scene::{Light, Scene};
use serde_json::{Value, json};

// ---------------------------------------------------------------------------------------
// Helpers: a tiny glTF builder.
// ---------------------------------------------------------------------------------------

fn base64(data: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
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

const FLOAT: u32 = 5126;
const U8: u32 = 5121;
const U16: u32 = 5123;
const U32: u32 = 5125;

/// Accumulates one binary buffer with its views and accessors.
#[derive(Default)]
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

impl Builder {
    /// Appends `bytes` (4-byte aligned) as a new buffer view; returns its index.
    fn view(&mut self, bytes: &[u8], stride: Option<usize>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()});
        if let Some(s) = stride {
            v["byteStride"] = json!(s);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    fn accessor(&mut self, a: Value) -> usize {
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    /// A VEC3 float accessor (with min/max, as POSITION requires).
    fn vec3(&mut self, p: &[[f32; 3]]) -> usize {
        let flat: Vec<f32> = p.iter().flatten().copied().collect();
        let view = self.view(&f32_bytes(&flat), None);
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for v in p {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        self.accessor(
            json!({"bufferView": view, "componentType": FLOAT, "count": p.len(),
            "type": "VEC3", "min": lo, "max": hi}),
        )
    }

    fn vec2(&mut self, p: &[[f32; 2]]) -> usize {
        let flat: Vec<f32> = p.iter().flatten().copied().collect();
        let view = self.view(&f32_bytes(&flat), None);
        self.accessor(
            json!({"bufferView": view, "componentType": FLOAT, "count": p.len(), "type": "VEC2"}),
        )
    }

    fn scalar_f32(&mut self, v: &[f32]) -> usize {
        let view = self.view(&f32_bytes(v), None);
        self.accessor(
            json!({"bufferView": view, "componentType": FLOAT, "count": v.len(), "type": "SCALAR"}),
        )
    }

    /// An index accessor of `component` type (U8, U16 or U32).
    fn indices(&mut self, idx: &[u32], component: u32) -> usize {
        let bytes: Vec<u8> = match component {
            U8 => idx.iter().map(|&i| i as u8).collect(),
            U16 => idx.iter().flat_map(|&i| (i as u16).to_le_bytes()).collect(),
            _ => idx.iter().flat_map(|&i| i.to_le_bytes()).collect(),
        };
        let view = self.view(&bytes, None);
        self.accessor(json!({"bufferView": view, "componentType": component, "count": idx.len(), "type": "SCALAR"}))
    }

    /// The complete document: `rest` plus asset, buffer (embedded as a data URI), views
    /// and accessors.
    fn gltf(&self, rest: Value) -> Value {
        let mut doc = rest;
        doc["asset"] = json!({"version": "2.0"});
        doc["buffers"] = json!([{
            "byteLength": self.bin.len(),
            "uri": format!("data:application/octet-stream;base64,{}", base64(&self.bin)),
        }]);
        doc["bufferViews"] = Value::Array(self.views.clone());
        doc["accessors"] = Value::Array(self.accessors.clone());
        doc
    }

    /// The same document as a GLB with the buffer in the binary chunk.
    fn glb(&self, rest: Value) -> Vec<u8> {
        let mut doc = self.gltf(rest);
        doc["buffers"] = json!([{"byteLength": self.bin.len()}]);
        let json = serde_json::to_vec(&doc).unwrap();
        gltf::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: 0,
            },
            json: Cow::Owned(json),
            bin: Some(Cow::Owned(self.bin.clone())),
        }
        .to_vec()
        .unwrap()
    }
}

const TRI: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

/// One mesh with one indexed triangle, on one node in one scene.
fn triangle_doc(b: &mut Builder) -> Value {
    let pos = b.vec3(&TRI);
    let idx = b.indices(&[0, 1, 2], U16);
    json!({
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "tri_node", "mesh": 0}],
        "meshes": [{"name": "tri", "primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]}],
    })
}

/// [`triangle_doc`] as a complete document, with its builder.
fn triangle_gltf() -> (Builder, Value) {
    let mut b = Builder::default();
    let rest = triangle_doc(&mut b);
    let doc = b.gltf(rest);
    (b, doc)
}

struct Files {
    dir: tempfile::TempDir,
}

impl Files {
    fn new() -> Self {
        Files {
            dir: tempfile::tempdir().unwrap(),
        }
    }

    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    fn json(&self, name: &str, doc: &Value) -> PathBuf {
        self.write(name, &serde_json::to_vec_pretty(doc).unwrap())
    }
}

fn load(path: &Path) -> raymap::Result<Scene> {
    load_scene(path, &LoadOptions::default())
}

fn load_doc(doc: &Value) -> raymap::Result<Scene> {
    let f = Files::new();
    load(&f.json("t.gltf", doc))
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-5
}

fn world_bounds(s: &Scene) -> (Vec3, Vec3) {
    (Vec3::from(s.info.bounds_min), Vec3::from(s.info.bounds_max))
}

fn message(r: raymap::Result<Scene>) -> (Error, String) {
    let e = r.expect_err("expected an error");
    let m = e.to_string();
    (e, m)
}

// ---------------------------------------------------------------------------------------
// Shared samples.
// ---------------------------------------------------------------------------------------

fn shared(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("shared")
        .join(rel)
}

fn facts_usize(f: &Value, key: &str) -> usize {
    f[key].as_u64().unwrap_or_else(|| panic!("facts key {key}")) as usize
}

#[test]
fn samples_match_facts() {
    let dir = shared("gltf-samples");
    if !dir.is_dir() {
        eprintln!("skipping: {} not found", dir.display());
        return;
    }
    let facts: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("facts.json")).unwrap()).unwrap();
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".gltf") || n.ends_with(".glb"))
        .collect();
    files.sort();
    assert!(!files.is_empty());
    for name in &files {
        let f = &facts[name.as_str()];
        assert!(f.is_object(), "{name} has no entry in facts.json");
        let s = load(&dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let i = &s.info;
        eprintln!("{name}: {}", serde_json::to_string(i).unwrap());
        // Counts over the file.
        assert_eq!(i.nodes, facts_usize(f, "nodes_total"), "{name} nodes");
        assert_eq!(i.meshes, facts_usize(f, "meshes"), "{name} meshes");
        assert_eq!(i.materials, facts_usize(f, "materials"), "{name} materials");
        assert_eq!(i.scenes, facts_usize(f, "scenes"), "{name} scenes");
        assert_eq!(
            i.scene_index,
            facts_usize(f, "default_scene"),
            "{name} scene"
        );
        assert_eq!(
            i.animations,
            facts_usize(f, "animations"),
            "{name} animations"
        );
        assert_eq!(i.channels, facts_usize(f, "channels"), "{name} channels");
        // Counts over the scene: `triangles` in the facts counts each mesh once.
        assert_eq!(
            i.mesh_instances,
            facts_usize(f, "mesh_instances"),
            "{name} instances"
        );
        assert_eq!(
            i.triangles,
            facts_usize(f, "triangles_in_scene"),
            "{name} triangles"
        );
        let mesh_tris: usize = s.meshes.iter().map(|m| m.triangles.len()).sum();
        assert_eq!(
            mesh_tris,
            facts_usize(f, "triangles"),
            "{name} mesh triangles"
        );
        // Every camera node of the scene is either loaded (perspective) or skipped.
        assert_eq!(
            i.cameras + i.skipped_cameras,
            facts_usize(f, "cameras"),
            "{name} cameras"
        );
        assert_eq!(
            i.cameras + i.skipped_cameras,
            facts_usize(f, "camera_nodes"),
            "{name} camera nodes"
        );
        let perspective = f["camera_types"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|t| t == &"perspective")
            .count();
        assert_eq!(i.cameras, perspective, "{name} perspective cameras");
        assert_eq!(s.cameras.len(), i.cameras);
        // Animation time range.
        match (&f["anim_time_range"], i.animation_time_range) {
            (Value::Null, None) => {}
            (Value::Array(r), Some([lo, hi])) => {
                let (flo, fhi) = (r[0].as_f64().unwrap() as f32, r[1].as_f64().unwrap() as f32);
                assert!(
                    (lo - flo).abs() < 1e-5 && (hi - fhi).abs() < 1e-5,
                    "{name} time range"
                );
            }
            (want, got) => panic!("{name}: time range {got:?}, facts say {want}"),
        }
        // World bounds at rest pose, to 1e-4 of the scene size.
        let bb = &f["bbox_world"];
        let corner = |k: usize| {
            Vec3::new(
                bb[k][0].as_f64().unwrap() as f32,
                bb[k][1].as_f64().unwrap() as f32,
                bb[k][2].as_f64().unwrap() as f32,
            )
        };
        let (lo, hi) = (corner(0), corner(1));
        let tol = 1e-4 * (hi - lo).length().max(1e-3);
        let (glo, ghi) = world_bounds(&s);
        assert!(
            (glo - lo).abs().max_element() <= tol,
            "{name}: min {glo} vs {lo}"
        );
        assert!(
            (ghi - hi).abs().max_element() <= tol,
            "{name}: max {ghi} vs {hi}"
        );
        // The scene-level bounds helper agrees (it is looser: transformed object boxes).
        let b = s.bounds();
        assert!(b.min.cmple(glo + tol).all() && b.max.cmpge(ghi - tol).all());
    }
}

#[test]
fn cameras_sample_loads_the_perspective_camera() {
    let path = shared("gltf-samples/Cameras.gltf");
    if !path.is_file() {
        eprintln!("skipping: {} not found", path.display());
        return;
    }
    let s = load(&path).unwrap();
    assert_eq!(s.cameras.len(), 1);
    let c = &s.cameras[0];
    assert!((c.yfov - 0.7).abs() < 1e-6);
    assert_eq!(c.aspect_ratio, Some(1.0));
    assert!(close(c.position(), Vec3::new(0.5, 0.5, 3.0)));
    assert!(
        s.info.warnings.iter().any(|w| w.contains("orthographic")),
        "{:?}",
        s.info.warnings
    );
}

#[test]
fn cornell_box_reference_loads() {
    let path = shared("reference/cornell_box/scene.gltf");
    if !path.is_file() {
        eprintln!("skipping: {} not found", path.display());
        return;
    }
    let s = load(&path).unwrap();
    assert_eq!(s.info.triangles, 42);
    assert_eq!(s.cameras.len(), 1);
    assert_eq!(s.info.cameras, 1);
    assert_eq!(s.info.materials, 4);
    assert_eq!(
        s.materials.len(),
        4,
        "no primitive needs the default material"
    );
    let light = s.materials.iter().find(|m| m.name == "light").unwrap();
    assert!((light.emission.0[0] - 17.0).abs() < 1e-4);
    assert!(light.base_color.is_black());
    assert!(s.info.emissive_triangles > 0);
    assert!(s.info.warnings.is_empty(), "{:?}", s.info.warnings);
    // `info` serialises for `raymap info --json`.
    let v = serde_json::to_value(&s.info).unwrap();
    assert_eq!(v["triangles"], 42);
}

// ---------------------------------------------------------------------------------------
// Features.
// ---------------------------------------------------------------------------------------

#[test]
fn minimal_triangle_and_info() {
    let mut b = Builder::default();
    let doc = triangle_doc(&mut b);
    let s = load_doc(&b.gltf(doc)).unwrap();
    assert_eq!(s.meshes.len(), 1);
    assert_eq!(s.meshes[0].name, "tri");
    assert_eq!(s.meshes[0].triangles, vec![[0, 1, 2]]);
    assert!(s.meshes[0].normals.is_none() && s.meshes[0].uvs.is_none());
    assert_eq!(s.instances.len(), 1);
    assert_eq!(s.instances[0].name, "tri_node");
    assert_eq!(s.instances[0].node, 0);
    // No material given: glTF's default material is appended.
    assert_eq!(s.info.materials, 0);
    assert_eq!(s.materials.len(), 1);
    assert_eq!(s.materials[0], raymap::scene::Material::default());
    assert_eq!(s.meshes[0].triangle_materials, vec![0]);
    let i = &s.info;
    assert_eq!(
        (i.nodes, i.meshes, i.mesh_instances, i.triangles),
        (1, 1, 1, 1)
    );
    assert_eq!((i.scenes, i.scene_index, i.lights, i.cameras), (1, 0, 0, 0));
    assert_eq!(i.animation_time_range, None);
    assert_eq!(i.bounds_min, [0.0; 3]);
    assert_eq!(i.bounds_max, [1.0, 1.0, 0.0]);
    assert!(i.warnings.is_empty(), "{:?}", i.warnings);
    assert!(i.file.ends_with("t.gltf"));
}

#[test]
fn glb_round_trip() {
    let mut b = Builder::default();
    let doc = triangle_doc(&mut b);
    let f = Files::new();
    let s = load(&f.write("t.glb", &b.glb(doc))).unwrap();
    assert_eq!(s.info.triangles, 1);
    assert_eq!(s.meshes[0].positions[1], Vec3::X);
}

#[test]
fn external_buffer_relative_to_the_file() {
    let (b, mut doc) = triangle_gltf();
    doc["buffers"][0]["uri"] = json!("sub%20dir/data.bin");
    let f = Files::new();
    std::fs::create_dir(f.dir.path().join("sub dir")).unwrap();
    f.write("sub dir/data.bin", &b.bin);
    let s = load(&f.json("t.gltf", &doc)).unwrap();
    assert_eq!(s.info.triangles, 1);
    // Without the file: a buffer error naming the buffer.
    std::fs::remove_file(f.dir.path().join("sub dir/data.bin")).unwrap();
    let (e, m) = message(load(&f.dir.path().join("t.gltf")));
    assert!(matches!(e, Error::Buffer { index: 0, .. }), "{m}");
    assert!(m.contains("data.bin"), "{m}");
}

#[test]
fn u8_u32_indices_and_non_indexed() {
    for component in [U8, U16, U32] {
        let mut b = Builder::default();
        let pos = b.vec3(&[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ]);
        let idx = b.indices(&[0, 1, 2, 0, 2, 3], component);
        let doc = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]}]});
        let s = load_doc(&b.gltf(doc)).unwrap();
        assert_eq!(
            s.meshes[0].triangles,
            vec![[0, 1, 2], [0, 2, 3]],
            "component {component}"
        );
        assert_eq!(s.instances[0].name, "node_0");
        assert_eq!(s.meshes[0].name, "mesh_0");
    }
    let mut b = Builder::default();
    let pos = b.vec3(&[TRI, TRI.map(|p| [p[0] + 2.0, p[1], p[2]])].concat());
    let doc = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}]});
    let s = load_doc(&b.gltf(doc)).unwrap();
    assert_eq!(s.meshes[0].triangles, vec![[0, 1, 2], [3, 4, 5]]);
}

#[test]
fn interleaved_strided_view() {
    let mut b = Builder::default();
    // POSITION and NORMAL interleaved (24-byte stride), plus 8 bytes of padding per vertex.
    let mut bytes = Vec::new();
    for p in TRI {
        bytes.extend(f32_bytes(&p));
        bytes.extend(f32_bytes(&[0.0, 0.0, 2.0])); // unnormalized: the loader normalizes
        bytes.extend([0xAA; 8]);
    }
    let view = b.view(&bytes, Some(32));
    let pos = b.accessor(
        json!({"bufferView": view, "byteOffset": 0, "componentType": FLOAT,
        "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}),
    );
    let nrm = b.accessor(
        json!({"bufferView": view, "byteOffset": 12, "componentType": FLOAT,
        "count": 3, "type": "VEC3"}),
    );
    let doc = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm}}]}]});
    let s = load_doc(&b.gltf(doc)).unwrap();
    let m = &s.meshes[0];
    assert_eq!(m.positions, TRI.map(Vec3::from).to_vec());
    assert_eq!(m.normals.as_deref().unwrap(), &[Vec3::Z; 3]);
}

#[test]
fn sparse_accessors() {
    let mut b = Builder::default();
    // Dense base with one vertex replaced.
    let base_view = b.view(&f32_bytes(&TRI.concat()), None);
    let sparse_idx = b.view(&[1u8], None);
    let sparse_val = b.view(&f32_bytes(&[5.0, 0.0, 0.0]), None);
    let pos = b.accessor(
        json!({"bufferView": base_view, "componentType": FLOAT, "count": 3,
        "type": "VEC3", "min": [0, 0, 0], "max": [5, 1, 0],
        "sparse": {"count": 1, "indices": {"bufferView": sparse_idx, "componentType": U8},
                   "values": {"bufferView": sparse_val}}}),
    );
    // No base view: zeros with two vertices set.
    let idx2 = b.view(
        &[1u16, 2]
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect::<Vec<_>>(),
        None,
    );
    let val2 = b.view(&f32_bytes(&[0.0, 0.0, 3.0, 0.0, 3.0, 3.0]), None);
    let pos2 = b.accessor(json!({"componentType": FLOAT, "count": 3, "type": "VEC3",
        "min": [0, 0, 0], "max": [0, 3, 3],
        "sparse": {"count": 2, "indices": {"bufferView": idx2, "componentType": U16},
                   "values": {"bufferView": val2}}}));
    let doc = json!({"scenes": [{"nodes": [0, 1]}], "nodes": [{"mesh": 0}, {"mesh": 1}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]},
                   {"primitives": [{"attributes": {"POSITION": pos2}}]}]});
    let s = load_doc(&b.gltf(doc)).unwrap();
    assert_eq!(s.meshes[0].positions[1], Vec3::new(5.0, 0.0, 0.0));
    assert_eq!(s.meshes[0].positions[2], Vec3::Y);
    assert_eq!(
        s.meshes[1].positions,
        vec![
            Vec3::ZERO,
            Vec3::new(0.0, 0.0, 3.0),
            Vec3::new(0.0, 3.0, 3.0)
        ]
    );
}

#[test]
fn sparse_indices_must_increase() {
    let mut b = Builder::default();
    let idx = b.view(&[2u8, 1], None);
    let val = b.view(&f32_bytes(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]), None);
    let pos = b.accessor(json!({"componentType": FLOAT, "count": 3, "type": "VEC3",
        "min": [0, 0, 0], "max": [1, 1, 0],
        "sparse": {"count": 2, "indices": {"bufferView": idx, "componentType": U8},
                   "values": {"bufferView": val}}}));
    let doc = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}]});
    let (e, m) = message(load_doc(&b.gltf(doc)));
    assert!(
        matches!(e, Error::InvalidScene { .. }) && m.contains("sparse"),
        "{m}"
    );
}

#[test]
fn two_scenes_and_scene_option() {
    let mut b = Builder::default();
    let pos = b.vec3(&TRI);
    let doc = json!({
        "scene": 1,
        "scenes": [{"nodes": [0]}, {"nodes": [1, 2]}],
        "nodes": [{"name": "a", "mesh": 0}, {"name": "b", "mesh": 0, "translation": [5, 0, 0]},
                  {"name": "c", "mesh": 0, "translation": [-5, 0, 0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}],
    });
    let f = Files::new();
    let path = f.json("t.gltf", &b.gltf(doc));
    // The file's default scene.
    let s = load(&path).unwrap();
    assert_eq!(s.info.scene_index, 1);
    assert_eq!(s.info.scenes, 2);
    assert_eq!(
        s.instances
            .iter()
            .map(|i| i.name.as_str())
            .collect::<Vec<_>>(),
        ["b", "c"]
    );
    assert_eq!(s.meshes.len(), 1, "the mesh is shared");
    assert_eq!(s.info.mesh_instances, 2);
    assert_eq!(s.info.triangles, 2);
    assert_eq!(s.info.bounds_min, [-5.0, 0.0, 0.0]);
    assert_eq!(s.info.bounds_max, [6.0, 1.0, 0.0]);
    // An explicit scene.
    let s = load_scene(
        &path,
        &LoadOptions {
            scene: Some(0),
            ..LoadOptions::default()
        },
    )
    .unwrap();
    assert_eq!(s.info.scene_index, 0);
    assert_eq!(s.instances.len(), 1);
    assert_eq!(s.instances[0].name, "a");
    // A scene that does not exist: the caller's setting is the problem, not the file.
    let (e, m) = message(load_scene(
        &path,
        &LoadOptions {
            scene: Some(2),
            ..LoadOptions::default()
        },
    ));
    assert!(matches!(e, Error::InvalidSetting(_)), "{m}");
    assert!(m.contains("scene 2") && m.contains("2 scenes"), "{m}");
}

#[test]
fn trs_hierarchy() {
    let mut b = Builder::default();
    let pos = b.vec3(&TRI);
    let s2 = std::f32::consts::FRAC_1_SQRT_2;
    let doc = json!({
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"name": "parent", "translation": [10, 0, 0], "scale": [2, 2, 2], "children": [1]},
            {"name": "child", "translation": [0, 1, 0], "rotation": [0, 0, s2, s2], "mesh": 0},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}],
    });
    let s = load_doc(&b.gltf(doc)).unwrap();
    // Child: rotate 90° about Z, then +Y; parent: ×2, then +10 X.
    let inst = &s.instances[0];
    assert_eq!(inst.name, "child");
    assert_eq!(inst.node, 1);
    let w = |p: Vec3| inst.world_from_object.transform_point3(p);
    assert!(close(w(Vec3::ZERO), Vec3::new(10.0, 2.0, 0.0)));
    assert!(close(w(Vec3::X), Vec3::new(10.0, 4.0, 0.0)));
    assert!(close(w(Vec3::Y), Vec3::new(8.0, 2.0, 0.0)));
    let (lo, hi) = world_bounds(&s);
    assert!(
        close(lo, Vec3::new(8.0, 2.0, 0.0)) && close(hi, Vec3::new(10.0, 4.0, 0.0)),
        "{lo} {hi}"
    );
    // The same hierarchy with a column-major matrix on the parent.
    let doc2 = b.gltf(json!({
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"matrix": [2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 10, 0, 0, 1], "children": [1]},
            {"translation": [0, 1, 0], "rotation": [0, 0, s2, s2], "mesh": 0},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}],
    }));
    let s = load_doc(&doc2).unwrap();
    let (lo2, hi2) = world_bounds(&s);
    assert!(close(lo2, lo) && close(hi2, hi));
}

#[test]
fn morph_targets_at_default_weights() {
    let mut b = Builder::default();
    let pos = b.vec3(&TRI);
    let delta = b.vec3(&[[0.0, 0.0, 1.0]; 3]);
    let doc = json!({
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [{"mesh": 0}, {"mesh": 0, "weights": [1.0]}, {"mesh": 0, "weights": [0.5]}],
        "meshes": [{"weights": [0.5], "primitives": [{"attributes": {"POSITION": pos},
            "targets": [{"POSITION": delta}]}]}],
    });
    let s = load_doc(&b.gltf(doc)).unwrap();
    // Node 0 and 2 share the mesh at weight 0.5; node 1 gets its own at weight 1.
    assert_eq!(s.meshes.len(), 2);
    assert_eq!(s.info.meshes, 1);
    assert_eq!(s.instances[0].mesh, s.instances[2].mesh);
    let z = |i: usize| s.meshes[s.instances[i].mesh as usize].positions[0].z;
    assert_eq!((z(0), z(1), z(2)), (0.5, 1.0, 0.5));
    assert_eq!(s.info.bounds_max[2], 1.0);
}

#[test]
fn triangle_strip_and_fan() {
    for (mode, expect) in [
        (5, vec![[0, 1, 2], [1, 3, 2]]),
        (6, vec![[1, 2, 0], [2, 3, 0]]),
    ] {
        let mut b = Builder::default();
        // Strip order 0,1,2,3 = a unit square; fan order walks its outline.
        let square = if mode == 5 {
            [
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0, 1.0, 0.0],
            ]
        } else {
            [
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ]
        };
        let pos = b.vec3(&square);
        let doc = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos}, "mode": mode}]}]});
        let s = load_doc(&b.gltf(doc)).unwrap();
        let m = &s.meshes[0];
        assert_eq!(m.triangles, expect, "mode {mode}");
        // Both faces are counter-clockwise seen from +Z.
        for t in 0..m.triangles.len() {
            let [a, b, c] = m.corners(t);
            assert!((b - a).cross(c - a).z > 0.0, "mode {mode} face {t}");
        }
    }
}

#[test]
fn points_and_lines_are_skipped_with_a_warning() {
    let mut b = Builder::default();
    let pos = b.vec3(&TRI);
    let doc = json!({"scenes": [{"nodes": [0, 1]}], "nodes": [{"mesh": 0}, {"mesh": 1}],
        "meshes": [
            {"name": "mixed", "primitives": [{"attributes": {"POSITION": pos}, "mode": 0},
                                             {"attributes": {"POSITION": pos}}]},
            {"name": "lines", "primitives": [{"attributes": {"POSITION": pos}, "mode": 1}]}]});
    let s = load_doc(&b.gltf(doc)).unwrap();
    assert_eq!(s.info.triangles, 1);
    assert_eq!(
        s.instances.len(),
        1,
        "a mesh with nothing to render is not instanced"
    );
    let w = &s.info.warnings;
    assert!(
        w.iter()
            .any(|w| w.contains("`mixed`") && w.contains("primitive 0") && w.contains("POINTS")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|w| w.contains("`lines`") && w.contains("LINES")),
        "{w:?}"
    );
}

#[test]
fn degenerate_triangles_are_dropped_with_one_warning() {
    let mut b = Builder::default();
    let pos = b.vec3(&[
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [2.0, 0.0, 0.0],
    ]);
    // Good, repeated vertex, collinear, good.
    let idx = b.indices(&[0, 1, 2, 0, 0, 1, 0, 1, 3, 1, 2, 0], U16);
    let doc = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"name": "d", "primitives": [{"attributes": {"POSITION": pos}, "indices": idx}]}]});
    let s = load_doc(&b.gltf(doc)).unwrap();
    assert_eq!(s.meshes[0].triangles, vec![[0, 1, 2], [1, 2, 0]]);
    let w: Vec<_> = s
        .info
        .warnings
        .iter()
        .filter(|w| w.contains("degenerate"))
        .collect();
    assert_eq!(w.len(), 1);
    assert!(w[0].contains("`d`") && w[0].contains('2'), "{w:?}");
}

#[test]
fn primitives_merge_with_materials_normals_and_uvs() {
    let mut b = Builder::default();
    let pos = b.vec3(&TRI);
    let nrm = b.vec3(&[[0.0, 0.0, 1.0]; 3]);
    let uv = b.vec2(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
    let doc = json!({"scenes": [{"nodes": [0, 1]}], "nodes": [{"mesh": 0}, {"mesh": 1}],
        "materials": [{"name": "red", "pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1]}}],
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv}, "material": 0},
                            {"attributes": {"POSITION": pos, "NORMAL": nrm}}]},
            {"primitives": [{"attributes": {"POSITION": pos, "NORMAL": nrm}},
                            {"attributes": {"POSITION": pos}}]}]});
    let s = load_doc(&b.gltf(doc)).unwrap();
    let m = &s.meshes[0];
    assert_eq!(m.triangles, vec![[0, 1, 2], [3, 4, 5]]);
    // Material 0 from the file, then the default material (index 1).
    assert_eq!(m.triangle_materials, vec![0, 1]);
    assert_eq!(s.materials.len(), 2);
    assert_eq!(s.materials[1].name, "default");
    assert_eq!(m.normals.as_ref().unwrap().len(), 6);
    let uvs = m.uvs.as_ref().unwrap();
    assert_eq!(uvs[1].x, 1.0);
    assert_eq!(uvs[4].x, 0.0, "missing uvs are zero-filled");
    // A primitive without normals drops them for the whole mesh.
    assert!(s.meshes[1].normals.is_none());
    assert!(s.info.warnings.iter().any(|w| w.contains("lack normals")));
}

#[test]
fn material_parameters() {
    let mut b = Builder::default();
    let mut doc = triangle_doc(&mut b);
    doc["extensionsUsed"] = json!([
        "KHR_materials_transmission",
        "KHR_materials_ior",
        "KHR_materials_emissive_strength",
        "KHR_materials_volume"
    ]);
    doc["extensionsRequired"] = json!(["KHR_materials_volume", "KHR_materials_transmission"]);
    doc["materials"] = json!([
        {"name": "glass", "doubleSided": true,
         "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.8, 0.7, 0.5], "metallicFactor": 0.0, "roughnessFactor": 0.0},
         "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                        "KHR_materials_ior": {"ior": 1.33},
                        "KHR_materials_volume": {"thicknessFactor": 1.0}}},
        {"emissiveFactor": [1.0, 0.5, 0.25],
         "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}}},
    ]);
    doc["meshes"][0]["primitives"][0]["material"] = json!(1);
    let s = load_doc(&b.gltf(doc)).unwrap();
    let g = &s.materials[0];
    assert_eq!(g.name, "glass");
    assert_eq!(g.base_color.0, [0.9, 0.8, 0.7]);
    assert_eq!(
        (g.metallic, g.roughness, g.transmission, g.ior),
        (0.0, 0.0, 1.0, 1.33)
    );
    assert!(g.double_sided);
    let e = &s.materials[1];
    assert_eq!(e.name, "material_1");
    assert_eq!(e.emission.0, [4.0, 2.0, 1.0]);
    assert_eq!(
        (e.metallic, e.roughness, e.ior, e.transmission),
        (1.0, 1.0, 1.5, 0.0)
    );
    assert!(!e.double_sided);
    assert_eq!(s.info.emissive_triangles, 1);
    assert!(
        s.info
            .warnings
            .iter()
            .any(|w| w.contains("KHR_materials_volume"))
    );
}

#[test]
fn base_color_texture_is_decoded_to_linear() {
    let f = Files::new();
    let png = f.dir.path().join("tex.png");
    image::RgbImage::from_raw(2, 2, vec![255, 0, 0, 128, 128, 128, 0, 0, 0, 0, 255, 0])
        .unwrap()
        .save(&png)
        .unwrap();
    let mut b = Builder::default();
    let mut doc = triangle_doc(&mut b);
    let uv = b.vec2(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
    doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(uv);
    doc["meshes"][0]["primitives"][0]["material"] = json!(0);
    doc["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}},
                              {"pbrMetallicRoughness": {"baseColorTexture": {"index": 1}}}]);
    doc["textures"] = json!([{"source": 0}, {"source": 0}]);
    doc["images"] = json!([{"uri": "tex.png"}]);
    let path = f.json("t.gltf", &b.gltf(doc.clone()));
    let s = load(&path).unwrap();
    assert_eq!(s.textures.len(), 1, "one image decoded once");
    let t = &s.textures[0];
    assert_eq!((t.width, t.height), (2, 2));
    assert_eq!(t.texels[0].0, [1.0, 0.0, 0.0]);
    let grey = raymap::color::srgb_to_linear(128.0 / 255.0);
    assert!((t.texels[1].0[0] - grey).abs() < 1e-6 && (grey - 0.2158605).abs() < 1e-5);
    assert_eq!(t.texels[3].0, [0.0, 1.0, 0.0], "row-major, top row first");
    let r = s.materials[0].base_color_texture.unwrap();
    assert_eq!((r.texture, r.texcoord), (0, 0));
    assert_eq!(
        s.materials[1].base_color_texture,
        s.materials[0].base_color_texture
    );
    assert!(s.meshes[0].uvs.is_some());
    // The same image embedded in the buffer.
    let png_bytes = std::fs::read(&png).unwrap();
    let view = b.view(&png_bytes, None);
    doc["images"] = json!([{"bufferView": view, "mimeType": "image/png"}]);
    let s = load_doc(&b.gltf(doc.clone())).unwrap();
    assert_eq!(s.textures[0].texels[0].0, [1.0, 0.0, 0.0]);
    // A missing image file is a clear error naming it.
    doc["images"] = json!([{"uri": "nope.png"}]);
    let (e, m) = message(load(&f.json("t2.gltf", &b.gltf(doc))));
    assert!(matches!(e, Error::InvalidScene { .. }), "{m}");
    assert!(m.contains("image 0") && m.contains("nope.png"), "{m}");
}

#[test]
fn punctual_lights_in_world_space() {
    let mut b = Builder::default();
    let mut doc = triangle_doc(&mut b);
    let s2 = std::f32::consts::FRAC_1_SQRT_2;
    doc["extensionsUsed"] = json!(["KHR_lights_punctual"]);
    doc["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"type": "spot", "color": [1, 0.5, 0.25], "intensity": 8, "spot": {"outerConeAngle": 0.5, "innerConeAngle": 0.25}},
        {"type": "point", "intensity": 3},
        {"type": "directional", "color": [0.5, 0.5, 0.5], "intensity": 2},
        {"type": "spot", "intensity": 0, "spot": {}},
    ]}});
    doc["scenes"][0]["nodes"] = json!([0, 1]);
    doc["nodes"] = json!([
        {"name": "tri_node", "mesh": 0},
        {"name": "rig", "translation": [1, 2, 3], "scale": [2, 2, 2], "children": [2, 3, 4, 5]},
        // Rotated +90° about X: the node's −Z points along +Y.
        {"name": "spot", "translation": [0, 1, 0], "rotation": [s2, 0, 0, s2],
         "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"name": "point", "translation": [1, 0, 0], "extensions": {"KHR_lights_punctual": {"light": 1}}},
        {"name": "sun", "extensions": {"KHR_lights_punctual": {"light": 2}}},
        {"name": "dark", "extensions": {"KHR_lights_punctual": {"light": 3}}},
    ]);
    let s = load_doc(&b.gltf(doc)).unwrap();
    assert_eq!(s.info.lights, 4);
    match &s.punctual_lights[0] {
        Light::Spot {
            name,
            position,
            direction,
            intensity,
            cos_inner,
            cos_outer,
        } => {
            assert_eq!(name, "spot");
            assert!(close(*position, Vec3::new(1.0, 4.0, 3.0)), "{position}");
            assert!(close(*direction, Vec3::Y), "{direction}");
            assert_eq!(intensity.0, [8.0, 4.0, 2.0]);
            assert!((cos_inner - 0.25f32.cos()).abs() < 1e-6);
            assert!((cos_outer - 0.5f32.cos()).abs() < 1e-6);
        }
        l => panic!("{l:?}"),
    }
    match &s.punctual_lights[1] {
        Light::Point {
            name,
            position,
            intensity,
        } => {
            assert_eq!(name, "point");
            assert!(close(*position, Vec3::new(3.0, 2.0, 3.0)));
            assert_eq!(intensity.0, [3.0; 3]);
        }
        l => panic!("{l:?}"),
    }
    match &s.punctual_lights[2] {
        Light::Directional {
            direction,
            irradiance,
            ..
        } => {
            assert!(close(*direction, Vec3::NEG_Z));
            assert_eq!(irradiance.0, [1.0; 3]);
        }
        l => panic!("{l:?}"),
    }
    // glTF's defaults: inner 0, outer π/4; zero intensity is fine.
    match &s.punctual_lights[3] {
        Light::Spot {
            intensity,
            cos_inner,
            cos_outer,
            ..
        } => {
            assert!(intensity.is_black());
            assert_eq!(*cos_inner, 1.0);
            assert!((cos_outer - std::f32::consts::FRAC_PI_4.cos()).abs() < 1e-6);
        }
        l => panic!("{l:?}"),
    }
}

#[test]
fn a_light_whose_colour_times_intensity_overflows_is_refused() {
    let mut b = Builder::default();
    let mut doc = triangle_doc(&mut b);
    doc["extensionsUsed"] = json!(["KHR_lights_punctual"]);
    doc["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"name": "lamp", "type": "point", "color": [1e38, 1e38, 1e38], "intensity": 1e38},
    ]}});
    doc["scenes"][0]["nodes"] = json!([0, 1]);
    doc["nodes"] = json!([
        {"mesh": 0},
        {"extensions": {"KHR_lights_punctual": {"light": 0}}},
    ]);
    let (e, m) = message(load_doc(&b.gltf(doc)));
    assert!(matches!(e, Error::InvalidScene { .. }), "{m}");
    assert!(m.contains("lamp") && m.contains("overflows"), "{m}");
}

#[test]
fn cameras_drop_scale_and_keep_order() {
    let mut b = Builder::default();
    let mut doc = triangle_doc(&mut b);
    doc["cameras"] = json!([
        {"name": "main", "type": "perspective", "perspective": {"yfov": 0.8, "aspectRatio": 1.5, "znear": 0.1}},
        {"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}},
        {"type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}},
    ]);
    doc["scenes"][0]["nodes"] = json!([0, 1, 3]);
    doc["nodes"] = json!([
        {"mesh": 0},
        {"translation": [0, 0, 5], "scale": [3, 3, 3], "camera": 0, "children": [2]},
        {"name": "second", "translation": [0, 1, 0], "camera": 1},
        {"camera": 2},
    ]);
    let s = load_doc(&b.gltf(doc)).unwrap();
    assert_eq!(s.cameras.len(), 2);
    assert_eq!((s.info.cameras, s.info.skipped_cameras), (2, 1));
    let c = &s.cameras[0];
    assert_eq!(c.name, "main");
    assert_eq!((c.yfov, c.aspect_ratio), (0.8, Some(1.5)));
    assert!(
        c.world_from_camera
            .matrix3
            .abs_diff_eq(raymap::math::Mat3::IDENTITY.into(), 1e-6)
    );
    assert!(close(c.position(), Vec3::new(0.0, 0.0, 5.0)));
    let c = &s.cameras[1];
    assert_eq!(c.name, "second", "unnamed cameras take the node name");
    assert_eq!(c.aspect_ratio, None);
    assert!(
        close(c.position(), Vec3::new(0.0, 3.0, 5.0)),
        "parent scale moves the child"
    );
    assert!(s.info.warnings.iter().any(|w| w.contains("orthographic")));
}

#[test]
fn animations_are_counted() {
    let mut b = Builder::default();
    let mut doc = triangle_doc(&mut b);
    let t0 = b.scalar_f32(&[0.5, 1.0, 2.0]);
    let t1 = b.scalar_f32(&[0.25, 4.0]);
    let v0 = b.vec3(&[[0.0; 3], [1.0; 3], [2.0; 3]]);
    let v1 = b.vec3(&[[1.0; 3], [2.0; 3]]);
    doc["animations"] = json!([
        {"channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}},
                      {"sampler": 0, "target": {"node": 0, "path": "scale"}}],
         "samplers": [{"input": t0, "output": v0}]},
        {"channels": [{"sampler": 0, "target": {"node": 0, "path": "scale"}}],
         "samplers": [{"input": t1, "output": v1, "interpolation": "STEP"}]},
    ]);
    let s = load_doc(&b.gltf(doc)).unwrap();
    assert_eq!((s.info.animations, s.info.channels), (2, 3));
    assert_eq!(s.info.animation_time_range, Some([0.25, 4.0]));
}

// ---------------------------------------------------------------------------------------
// Errors.
// ---------------------------------------------------------------------------------------

#[test]
fn missing_file() {
    let f = Files::new();
    let path = f.dir.path().join("absent.gltf");
    let (e, m) = message(load(&path));
    assert!(matches!(e, Error::Io { .. }), "{m}");
    assert!(m.contains("absent.gltf"), "{m}");
}

#[test]
fn malformed_json() {
    let f = Files::new();
    for (i, text) in [
        r#"{"asset": {"version": "2.0"}, "nodes": [}"#,
        "",
        "not json",
        "[]",
    ]
    .iter()
    .enumerate()
    {
        let (e, m) = message(load(&f.write(&format!("bad{i}.gltf"), text.as_bytes())));
        assert!(matches!(e, Error::GltfParse { .. }), "{m}");
        assert!(m.contains(&format!("bad{i}.gltf")), "{m}");
    }
    // Every prefix of a valid file fails cleanly.
    let text = serde_json::to_vec(&triangle_gltf().1).unwrap();
    for n in (0..text.len() - 1).step_by(7) {
        let r = load(&f.write("cut.gltf", &text[..n]));
        assert!(matches!(r, Err(Error::GltfParse { .. })), "prefix {n}");
    }
}

#[test]
fn truncated_glb() {
    let mut b = Builder::default();
    let rest = triangle_doc(&mut b);
    let glb = b.glb(rest.clone());
    let f = Files::new();
    for n in [0, 5, 12, 19, 40, glb.len() - 1] {
        let (e, m) = message(load(&f.write("t.glb", &glb[..n])));
        if n == 0 {
            // An empty file is not GLB; it is (empty) JSON.
            assert!(matches!(e, Error::GltfParse { .. }), "{m}");
        } else {
            assert!(
                matches!(e, Error::GltfParse { .. }) && m.contains("GLB"),
                "{n}: {m}"
            );
        }
    }
    // A GLB whose BIN chunk is shorter than the buffer's byteLength.
    let mut doc = b.gltf(rest);
    doc["buffers"] = json!([{"byteLength": b.bin.len() + 100}]);
    let glb = gltf::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: Cow::Owned(serde_json::to_vec(&doc).unwrap()),
        bin: Some(Cow::Owned(b.bin.clone())),
    }
    .to_vec()
    .unwrap();
    let (e, m) = message(load(&f.write("short.glb", &glb)));
    assert!(matches!(e, Error::Buffer { index: 0, .. }), "{m}");
}

#[test]
fn buffer_shorter_than_byte_length() {
    let (_, mut doc) = triangle_gltf();
    doc["buffers"][0]["byteLength"] = json!(1000);
    let (e, m) = message(load_doc(&doc));
    assert!(matches!(e, Error::Buffer { index: 0, .. }), "{m}");
    assert!(m.contains("1000"), "{m}");
}

#[test]
fn buffer_view_beyond_buffer() {
    let (_, mut doc) = triangle_gltf();
    doc["bufferViews"][1]["byteOffset"] = json!(40);
    let (e, m) = message(load_doc(&doc));
    assert!(matches!(e, Error::Buffer { index: 0, .. }), "{m}");
    assert!(m.contains("bufferView 1"), "{m}");
    // Offsets that would overflow are caught too.
    doc["bufferViews"][1]["byteOffset"] = json!(u64::MAX - 2);
    let (e, _) = message(load_doc(&doc));
    assert!(matches!(e, Error::Buffer { .. }));
}

#[test]
fn accessor_out_of_range() {
    let mut b = Builder::default();
    let rest = triangle_doc(&mut b);
    let mut doc = b.gltf(rest.clone());
    doc["accessors"][0]["count"] = json!(10);
    let (e, m) = message(load_doc(&doc));
    assert!(matches!(e, Error::Buffer { index: 0, .. }), "{m}");
    assert!(
        m.contains("accessor 0") && m.contains("POSITION") && m.contains("`tri`"),
        "{m}"
    );
    // Offset past the end, stride smaller than an element, count zero.
    for (key, value) in [("byteOffset", json!(8)), ("count", json!(0))] {
        let mut d = b.gltf(rest.clone());
        d["accessors"][0][key] = value;
        assert!(load_doc(&d).is_err(), "{key}");
    }
    let mut d = b.gltf(rest.clone());
    d["bufferViews"][0]["byteStride"] = json!(4);
    let (e, m) = message(load_doc(&d));
    assert!(
        matches!(e, Error::InvalidScene { .. }) && m.contains("byteStride"),
        "{m}"
    );
    // Wrong type for POSITION.
    let mut d = b.gltf(rest.clone());
    d["accessors"][0]["type"] = json!("VEC2");
    let (e, m) = message(load_doc(&d));
    assert!(
        matches!(e, Error::InvalidScene { .. }) && m.contains("VEC3"),
        "{m}"
    );
    // Float indices.
    let mut d = b.gltf(rest.clone());
    d["accessors"][1]["componentType"] = json!(FLOAT);
    d["accessors"][1]["count"] = json!(1);
    let (e, m) = message(load_doc(&d));
    assert!(
        matches!(e, Error::InvalidScene { .. }) && m.contains("indices"),
        "{m}"
    );
}

#[test]
fn index_out_of_vertex_range() {
    let mut b = Builder::default();
    let pos = b.vec3(&TRI);
    let idx = b.indices(&[0, 1, 7], U16);
    let doc = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"name": "bad", "primitives": [{"attributes": {"POSITION": pos}},
                                                  {"attributes": {"POSITION": pos}, "indices": idx}]}]});
    let (e, m) = message(load_doc(&b.gltf(doc)));
    assert!(matches!(e, Error::InvalidScene { .. }), "{m}");
    assert!(
        m.contains("mesh 0 (`bad`) primitive 1") && m.contains("index 7"),
        "{m}"
    );
}

#[test]
fn non_finite_positions() {
    let mut b = Builder::default();
    let pos = b.vec3(&[[0.0, 0.0, 0.0], [f32::INFINITY, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    let doc = json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"name": "inf", "primitives": [{"attributes": {"POSITION": pos}}]}]});
    let mut doc = b.gltf(doc);
    doc["accessors"][0]["min"] = json!([0, 0, 0]);
    doc["accessors"][0]["max"] = json!([1, 1, 0]);
    let (e, m) = message(load_doc(&doc));
    assert!(matches!(e, Error::InvalidScene { .. }), "{m}");
    assert!(m.contains("`inf`") && m.contains("vertex 1"), "{m}");
}

#[test]
fn bad_node_transforms() {
    let cases = [
        json!({"matrix": [1e39, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}),
        json!({"translation": [0, 1e39, 0]}),
        json!({"scale": [0, 0, 0]}),
        json!({"scale": [1e-5, 1e-5, 1e-5]}),
        json!({"rotation": [0, 0, 0, 0]}),
        json!({"matrix": [1, 0, 0, 0.5, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}),
        json!({"matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1], "scale": [2, 2, 2]}),
    ];
    for (k, extra) in cases.iter().enumerate() {
        let (_, mut doc) = triangle_gltf();
        // The bad transform sits on the parent; the mesh node inherits it.
        doc["scenes"][0]["nodes"] = json!([1]);
        let mut parent = extra.clone();
        parent["children"] = json!([0]);
        doc["nodes"] = json!([{"name": "tri_node", "mesh": 0}, parent]);
        let (e, m) = message(load_doc(&doc));
        assert!(matches!(e, Error::InvalidScene { .. }), "case {k}: {m}");
        // The parent's own transform is refused where it is invalid in itself; a valid but
        // singular one, where the mesh node inherits it.
        assert!(
            m.contains("node 1 has") || m.contains("node 0 (`tri_node`)"),
            "case {k}: {m}"
        );
        assert!(
            [
                "non-finite",
                "singular",
                "zero length",
                "projective",
                "both a matrix"
            ]
            .iter()
            .any(|w| m.contains(w)),
            "case {k}: {m}"
        );
    }
}

#[test]
fn unsupported_required_extension() {
    let (_, mut doc) = triangle_gltf();
    doc["extensionsUsed"] = json!(["KHR_lights_punctual", "KHR_draco_mesh_compression"]);
    doc["extensionsRequired"] = json!(["KHR_lights_punctual", "KHR_draco_mesh_compression"]);
    let (e, m) = message(load_doc(&doc));
    match e {
        Error::UnsupportedExtension { extension, .. } => {
            assert_eq!(extension, "KHR_draco_mesh_compression")
        }
        e => panic!("{e}"),
    }
    assert!(m.contains("KHR_draco_mesh_compression"));
    // Used but not required: a warning, not an error.
    doc["extensionsRequired"] = json!([]);
    let s = load_doc(&doc).unwrap();
    assert!(
        s.info
            .warnings
            .iter()
            .any(|w| w.contains("KHR_draco_mesh_compression"))
    );
}

#[test]
fn invalid_indices_in_json_are_parse_errors() {
    let (_, base) = triangle_gltf();
    type Edit = fn(&mut Value);
    let edits: [(&str, Edit); 5] = [
        ("node mesh", |d| d["nodes"][0]["mesh"] = json!(9)),
        ("child", |d| d["nodes"][0]["children"] = json!([4])),
        ("POSITION", |d| {
            d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99)
        }),
        ("view buffer", |d| d["bufferViews"][0]["buffer"] = json!(3)),
        ("default scene", |d| d["scene"] = json!(2)),
    ];
    for (what, edit) in edits {
        let mut d = base.clone();
        edit(&mut d);
        let (e, m) = message(load_doc(&d));
        assert!(matches!(e, Error::GltfParse { .. }), "{what}: {m}");
    }
}

#[test]
fn node_cycles_are_rejected() {
    let (_, mut doc) = triangle_gltf();
    doc["nodes"] = json!([{"mesh": 0, "children": [1]}, {"children": [0]}]);
    let (_, m) = message(load_doc(&doc));
    assert!(m.contains("its own ancestor") && m.contains("cycle"), "{m}");
    // A cycle among nodes below the roots, too.
    doc["nodes"] = json!([{"mesh": 0, "children": [1]}, {"children": [2]}, {"children": [1]}]);
    let (_, m) = message(load_doc(&doc));
    assert!(m.contains("cycle"), "{m}");
}

#[test]
fn nodes_must_form_strict_trees() {
    let (_, mut doc) = triangle_gltf();
    // Node 2 under both 0 and 1.
    doc["nodes"] = json!([
        {"children": [2]},
        {"children": [2], "translation": [5, 0, 0]},
        {"name": "shared", "mesh": 0},
    ]);
    doc["scenes"][0]["nodes"] = json!([0, 1]);
    let (_, m) = message(load_doc(&doc));
    assert!(
        m.contains("node 2 (`shared`) is the child of 2 nodes") && m.contains("strict trees"),
        "{m}"
    );
    // A root listed twice, and a root that is also a child.
    doc["nodes"] = json!([{"children": [1]}, {"name": "shared", "mesh": 0}]);
    doc["scenes"][0]["nodes"] = json!([0, 0]);
    let (_, m) = message(load_doc(&doc));
    assert!(m.contains("node 0 is listed more than once"), "{m}");
    doc["scenes"][0]["nodes"] = json!([0, 1]);
    let (_, m) = message(load_doc(&doc));
    assert!(m.contains("also a child"), "{m}");
}

/// A graph of a few hundred bytes in which every node lists the next level's nodes as
/// children would place 2^depth instances; it is refused before anything is placed.
#[test]
fn a_node_graph_cannot_expand_exponentially() {
    let (_, mut doc) = triangle_gltf();
    let levels = 24;
    let mut nodes = Vec::new();
    for level in 0..levels {
        let children = if level + 1 < levels {
            json!([2 * (level + 1), 2 * (level + 1) + 1])
        } else {
            json!(null)
        };
        for _ in 0..2 {
            let mut n = json!({"mesh": 0});
            if !children.is_null() {
                n["children"] = children.clone();
            }
            nodes.push(n);
        }
    }
    doc["nodes"] = json!(nodes);
    doc["scenes"][0]["nodes"] = json!([0, 1]);
    let (_, m) = message(load_doc(&doc));
    assert!(m.contains("strict trees"), "{m}");
}

#[test]
fn corrupted_binary_never_panics() {
    // Flip every byte of a GLB with indices, normals, uvs, a sparse accessor and an
    // animation: each load either succeeds or fails cleanly.
    let mut b = Builder::default();
    let mut doc = triangle_doc(&mut b);
    let nrm = b.vec3(&[[0.0, 0.0, 1.0]; 3]);
    let uv = b.vec2(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
    let si = b.view(&[1u8], None);
    let sv = b.view(&f32_bytes(&[0.0, 0.0, 1.0]), None);
    let sparse = b.accessor(json!({"componentType": FLOAT, "count": 3, "type": "VEC3",
        "sparse": {"count": 1, "indices": {"bufferView": si, "componentType": U8}, "values": {"bufferView": sv}}}));
    let t = b.scalar_f32(&[0.0, 1.0]);
    let out = b.vec3(&[[0.0; 3], [1.0; 3]]);
    doc["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = json!(nrm);
    doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(uv);
    doc["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": sparse}]);
    doc["meshes"][0]["weights"] = json!([1.0]);
    doc["animations"] = json!([{"channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
        "samplers": [{"input": t, "output": out}]}]);
    let glb = b.glb(doc);
    assert!(load(&Files::new().write("ok.glb", &glb)).is_ok());
    let f = Files::new();
    let json_len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
    let bin_start = 12 + 8 + json_len + 8;
    for i in (0..bin_start).step_by(11).chain(bin_start..glb.len()) {
        for value in [0xFF, 0x00, 0x7F] {
            let mut bad = glb.clone();
            bad[i] = value;
            let _ = load(&f.write("bad.glb", &bad));
        }
    }
}

/// Every leaf of `v` except data URIs, as a JSON pointer.
fn leaf_pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => m
            .iter()
            .for_each(|(k, c)| leaf_pointers(c, format!("{at}/{k}"), out)),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, c)| leaf_pointers(c, format!("{at}/{i}"), out)),
        Value::String(s) if s.starts_with("data:") => {}
        _ => out.push(at),
    }
}

#[test]
fn mutated_json_fields_never_panic() {
    // A document touching every loader path: texture, lights, cameras, sparse, morph, animation.
    let mut b = Builder::default();
    let mut doc = triangle_doc(&mut b);
    let nrm = b.vec3(&[[0.0, 0.0, 1.0]; 3]);
    let uv = b.vec2(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
    let si = b.view(&[1u8], None);
    let sv = b.view(&f32_bytes(&[0.0, 0.0, 1.0]), None);
    let sparse = b.accessor(json!({"bufferView": 0, "componentType": FLOAT, "count": 3, "type": "VEC3",
        "sparse": {"count": 1, "indices": {"bufferView": si, "componentType": U8}, "values": {"bufferView": sv}}}));
    let t = b.scalar_f32(&[0.0, 1.0]);
    let out = b.vec3(&[[0.0; 3], [1.0; 3]]);
    let mut png = Vec::new();
    image::RgbImage::from_raw(1, 1, vec![10, 20, 30])
        .unwrap()
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let img = b.view(&png, None);
    let prim = &mut doc["meshes"][0]["primitives"][0];
    prim["attributes"]["NORMAL"] = json!(nrm);
    prim["attributes"]["TEXCOORD_0"] = json!(uv);
    prim["targets"] = json!([{"POSITION": sparse}]);
    prim["material"] = json!(0);
    doc["meshes"][0]["weights"] = json!([0.5]);
    doc["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}},
        "emissiveFactor": [1, 1, 1]}]);
    doc["textures"] = json!([{"source": 0}]);
    doc["images"] = json!([{"bufferView": img, "mimeType": "image/png"}]);
    doc["cameras"] = json!([{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}]);
    doc["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"type": "spot", "spot": {"outerConeAngle": 0.5}}, {"type": "point"}]}});
    doc["scenes"][0]["nodes"] = json!([0, 1]);
    doc["nodes"] = json!([
        {"name": "tri_node", "mesh": 0, "children": [2]},
        {"camera": 0, "translation": [0, 0, 3], "extensions": {"KHR_lights_punctual": {"light": 1}}},
        {"rotation": [0, 0, 0, 1], "scale": [1, 1, 1], "extensions": {"KHR_lights_punctual": {"light": 0}}},
    ]);
    doc["animations"] = json!([{"channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
        "samplers": [{"input": t, "output": out}]}]);
    let full = b.gltf(doc);
    let f = Files::new();
    let path = f.dir.path().join("m.gltf");
    let s = load(&f.json("m.gltf", &full)).unwrap();
    assert_eq!(
        (s.cameras.len(), s.punctual_lights.len(), s.textures.len()),
        (1, 2, 1)
    );
    // Replace each leaf in turn by values that break indices, sizes, types and numbers.
    let mut leaves = Vec::new();
    leaf_pointers(&full, String::new(), &mut leaves);
    let replacements = [
        json!(0),
        json!(1),
        json!(5),
        json!(-1),
        json!(4294967295u64),
        json!(1e39),
        json!("x"),
        Value::Null,
        json!([]),
    ];
    let mut failures = 0;
    for p in &leaves {
        for r in &replacements {
            let mut d = full.clone();
            *d.pointer_mut(p).unwrap() = r.clone();
            std::fs::write(&path, serde_json::to_vec(&d).unwrap()).unwrap();
            failures += usize::from(load(&path).is_err());
        }
    }
    assert!(failures > 0 && leaves.len() > 50, "{} leaves", leaves.len());
}

// ---------------------------------------------------------------------------------------
// Hostile input: resource limits, file access, overflowing transforms.
// ---------------------------------------------------------------------------------------

/// Loads `path` on a thread and fails the test when it takes more than `seconds` (a hang
/// must fail the test, not stall the suite).
fn load_within(path: &Path, opts: LoadOptions, seconds: u64) -> raymap::Result<Scene> {
    let (tx, rx) = std::sync::mpsc::channel();
    let path = path.to_path_buf();
    std::thread::spawn(move || {
        let _ = tx.send(load_scene(&path, &opts));
    });
    rx.recv_timeout(std::time::Duration::from_secs(seconds))
        .expect("the load did not finish in time")
}

#[test]
fn a_scale_that_overflows_is_refused() {
    let (_, mut doc) = triangle_gltf();
    for scale in [3e38f32, 1e20] {
        doc["nodes"][0]["scale"] = json!([scale, scale, scale]);
        let (e, m) = message(load_doc(&doc));
        assert!(matches!(e, Error::InvalidScene { .. }), "{m}");
        assert!(m.contains("tri_node") && m.contains("too large"), "{m}");
    }
    // A finite determinant with positions beyond what f32 arithmetic can square.
    doc["nodes"][0]["scale"] = json!([1e10, 1e10, 1e-10]);
    let (_, m) = message(load_doc(&doc));
    assert!(m.contains("tri_node") && m.contains("beyond"), "{m}");
    doc["nodes"][0]["scale"] = json!([1.0, 1.0, 1.0]);
    doc["nodes"][0]["translation"] = json!([1e30, 0.0, 0.0]);
    let (_, m) = message(load_doc(&doc));
    assert!(m.contains("from the origin"), "{m}");
    // Large but sane scenes still load.
    doc["nodes"][0]["translation"] = json!([1e8, 0.0, 0.0]);
    doc["nodes"][0]["scale"] = json!([1e6, 1e6, 1e6]);
    let s = load_doc(&doc).unwrap();
    assert!(s.info.bounds_max.iter().all(|v| v.is_finite()));
}

/// One bufferless sparse accessor of `count` VEC3 elements, used as POSITION by
/// `primitives` primitives of one mesh.
fn shared_sparse_doc(count: usize, primitives: usize) -> Value {
    let mut b = Builder::default();
    let sparse_idx = b.view(&[1u8], None);
    let sparse_val = b.view(&f32_bytes(&[1.0, 0.0, 0.0]), None);
    let pos = b.accessor(
        json!({"componentType": FLOAT, "count": count, "type": "VEC3",
        "min": [0, 0, 0], "max": [1, 0, 0],
        "sparse": {"count": 1, "indices": {"bufferView": sparse_idx, "componentType": U8},
                   "values": {"bufferView": sparse_val}}}),
    );
    let prims: Vec<Value> = (0..primitives)
        .map(|_| json!({"attributes": {"POSITION": pos}}))
        .collect();
    b.gltf(json!({
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": prims}],
    }))
}

#[test]
fn decoded_bytes_are_limited_per_file() {
    // Each decode is small; their sum is over the limit.
    let doc = shared_sparse_doc(1 << 16, 30);
    let f = Files::new();
    let path = f.json("t.gltf", &doc);
    let opts = LoadOptions {
        limits: raymap::load::LoadLimits {
            max_decoded_bytes: 8 << 20,
            ..Default::default()
        },
        ..Default::default()
    };
    let (e, m) = message(load_scene(&path, &opts));
    assert!(matches!(e, Error::InvalidScene { .. }), "{m}");
    assert!(
        m.contains("accessor 0") && m.contains("--max-load-bytes"),
        "{m}"
    );
    // Within the limit, the same file loads.
    let opts = LoadOptions {
        limits: raymap::load::LoadLimits {
            max_decoded_bytes: 128 << 20,
            ..Default::default()
        },
        ..Default::default()
    };
    load_scene(&path, &opts).unwrap();
    // With the default limits, one accessor of 2^28 elements is refused before it is
    // allocated (3 GiB of positions from a few hundred bytes).
    let doc = shared_sparse_doc(1 << 28, 1);
    let path = f.json("big.gltf", &doc);
    let (_, m) = message(load_within(&path, LoadOptions::default(), 10));
    assert!(m.contains("load limit"), "{m}");
}

/// CRC-32 (IEEE) of `bytes`, as PNG chunks carry it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// A PNG whose header claims `width × height` grey texels and whose data is cut short: a
/// decoder that trusted the header would allocate the whole image first.
fn png_claiming(width: u32, height: u32) -> Vec<u8> {
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let chunk = |png: &mut Vec<u8>, kind: &[u8], data: &[u8]| {
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        png.extend_from_slice(&body);
        png.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    chunk(&mut png, b"IHDR", &ihdr);
    // A zlib stream of a few zero rows.
    chunk(&mut png, b"IDAT", &[0x78, 0x9c, 0x63, 0x60, 0x00, 0x00]);
    chunk(&mut png, b"IEND", &[]);
    png
}

fn textured_doc(images: Value) -> (Builder, Value) {
    let mut b = Builder::default();
    let mut doc = triangle_doc(&mut b);
    let uv = b.vec2(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
    doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(uv);
    doc["meshes"][0]["primitives"][0]["material"] = json!(0);
    doc["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
    doc["textures"] = json!([{"source": 0}]);
    doc["images"] = images;
    (b, doc)
}

#[test]
fn texture_sizes_are_checked_before_decoding() {
    let f = Files::new();
    // 13,000² texels claimed by a file of a hundred bytes.
    f.write("bomb.png", &png_claiming(13_000, 13_000));
    let (b, doc) = textured_doc(json!([{"uri": "bomb.png"}]));
    let path = f.json("t.gltf", &b.gltf(doc));
    let (_, m) = message(load_within(&path, LoadOptions::default(), 10));
    assert!(
        m.contains("13000 × 13000") && m.contains("--max-texels"),
        "{m}"
    );
    // A real image over a lowered limit, and the byte budget spent by its texels.
    let png = f.dir.path().join("real.png");
    image::GrayImage::new(300, 200).save(&png).unwrap();
    let (b, doc) = textured_doc(json!([{"uri": "real.png"}]));
    let path = f.json("r.gltf", &b.gltf(doc));
    let limits = |max_texels, max_decoded_bytes| LoadOptions {
        limits: raymap::load::LoadLimits {
            max_texels,
            max_decoded_bytes,
            ..Default::default()
        },
        ..Default::default()
    };
    let (_, m) = message(load_scene(&path, &limits(50_000, 1 << 30)));
    assert!(m.contains("60000 texels"), "{m}");
    let (_, m) = message(load_scene(&path, &limits(1 << 26, 300 * 200 * 12)));
    assert!(m.contains("--max-load-bytes"), "{m}");
    let s = load_scene(&path, &limits(60_000, 1 << 20)).unwrap();
    assert_eq!((s.textures[0].width, s.textures[0].height), (300, 200));
    // An undecodable image gives a one-line error.
    f.write("junk.png", b"\x89PNG\r\n\x1a\nnot really");
    let (b, doc) = textured_doc(json!([{"uri": "junk.png"}]));
    let path = f.json("j.gltf", &b.gltf(doc));
    let (_, m) = message(load(&path));
    assert!(m.contains("junk.png") || m.contains("image 0"), "{m}");
    assert!(!m.contains('\n'), "{m:?}");
}

#[test]
fn instances_and_triangles_are_limited() {
    let (_, mut doc) = triangle_gltf();
    let nodes: Vec<Value> = (0..10)
        .map(|i| json!({"mesh": 0, "translation": [i, 0, 0]}))
        .collect();
    doc["nodes"] = json!(nodes);
    doc["scenes"][0]["nodes"] = json!((0..10).collect::<Vec<_>>());
    let f = Files::new();
    let path = f.json("t.gltf", &doc);
    let with = |max_instances, max_triangles| LoadOptions {
        limits: raymap::load::LoadLimits {
            max_instances,
            max_triangles,
            ..Default::default()
        },
        ..Default::default()
    };
    assert_eq!(load_scene(&path, &with(10, 1)).unwrap().instances.len(), 10);
    let (_, m) = message(load_scene(&path, &with(9, 1)));
    assert!(
        m.contains("more than 9 mesh instances") && m.contains("--max-instances"),
        "{m}"
    );
    let (_, m) = message(load_scene(&path, &with(10, 0)));
    assert!(m.contains("--max-triangles"), "{m}");
}

/// A scene in `dir/scene/` whose buffer 0 is the file `uri` names, and the file it would
/// read: `dir/secret.bin` outside the scene's folder holds the triangle's buffer.
struct Outside {
    dir: tempfile::TempDir,
    doc: Value,
    bin: Vec<u8>,
}

impl Outside {
    fn new() -> Self {
        let (b, doc) = triangle_gltf();
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("scene")).unwrap();
        std::fs::write(dir.path().join("secret.bin"), &b.bin).unwrap();
        Outside {
            dir,
            doc,
            bin: b.bin,
        }
    }

    fn scene_dir(&self) -> PathBuf {
        self.dir.path().join("scene")
    }

    /// Writes the scene with buffer 0 at `uri`, and loads it with `opts`.
    fn load(&self, uri: &str, opts: LoadOptions) -> raymap::Result<Scene> {
        let mut doc = self.doc.clone();
        doc["buffers"][0]["uri"] = json!(uri);
        let path = self.scene_dir().join("t.gltf");
        std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
        load_within(&path, opts, 10)
    }
}

#[test]
fn only_files_inside_the_scene_folder_are_read() {
    let o = Outside::new();
    let secret = o.dir.path().join("secret.bin");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&secret, o.scene_dir().join("link.bin")).unwrap();
    let absolute = secret.display().to_string();
    let file_uri = format!("file://{absolute}");
    let mut hostile = vec![
        "../secret.bin",
        "%2e%2e/secret.bin",
        "..%2Fsecret.bin",
        "sub/../../secret.bin",
        absolute.as_str(),
        file_uri.as_str(),
        "/etc/passwd",
        "/proc/self/status",
        "/dev/zero",
    ];
    if cfg!(unix) {
        hostile.push("link.bin");
    }
    for uri in hostile {
        let (e, m) = message(o.load(uri, LoadOptions::default()));
        assert!(matches!(e, Error::Buffer { .. }), "{uri}: {m}");
        assert!(
            m.contains(&format!("`{uri}`")),
            "the error names the URI: {m}"
        );
        assert!(m.contains("--asset-root"), "and the option: {m}");
    }
    // Inside the folder, by a relative path through a subfolder, it loads.
    std::fs::create_dir(o.scene_dir().join("sub")).unwrap();
    std::fs::write(o.scene_dir().join("sub/in.bin"), &o.bin).unwrap();
    assert!(o.load("sub/../sub/in.bin", LoadOptions::default()).is_ok());
    // --asset-root allows the folder it names, relative URIs only.
    let wide = LoadOptions {
        asset_root: Some(o.dir.path().to_path_buf()),
        ..Default::default()
    };
    assert!(o.load("../secret.bin", wide.clone()).is_ok());
    assert!(o.load("link.bin", wide.clone()).is_ok() || !cfg!(unix));
    let (_, m) = message(o.load(&absolute, wide.clone()));
    assert!(m.contains("absolute"), "{m}");
    let (_, m) = message(o.load("/etc/passwd", wide));
    assert!(m.contains("absolute"), "{m}");
}

#[cfg(unix)]
#[test]
fn special_files_are_not_read() {
    let o = Outside::new();
    let fifo = o.scene_dir().join("fifo.bin");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if made.is_ok_and(|s| s.success()) {
        let (_, m) = message(o.load("fifo.bin", LoadOptions::default()));
        assert!(m.contains("not a regular file"), "{m}");
    } else {
        println!("skipped: mkfifo is not available");
    }
    std::fs::create_dir(o.scene_dir().join("folder.bin")).unwrap();
    let (_, m) = message(o.load("folder.bin", LoadOptions::default()));
    assert!(m.contains("not a regular file"), "{m}");
    // /dev/zero through a symbolic link is outside the folder.
    std::os::unix::fs::symlink("/dev/zero", o.scene_dir().join("zero.bin")).unwrap();
    let (_, m) = message(o.load("zero.bin", LoadOptions::default()));
    assert!(m.contains("outside"), "{m}");
    // The scene file itself must be a regular file.
    let (_, m) = message(load_within(
        Path::new("/dev/zero"),
        LoadOptions::default(),
        10,
    ));
    assert!(m.contains("not a regular file"), "{m}");
}

#[test]
fn placed_emitters_are_limited() {
    let (_, mut doc) = triangle_gltf();
    doc["materials"] = json!([{"emissiveFactor": [1, 1, 1]}]);
    doc["meshes"][0]["primitives"][0]["material"] = json!(0);
    let nodes: Vec<Value> = (0..10)
        .map(|i| json!({"mesh": 0, "translation": [i, 0, 0]}))
        .collect();
    doc["nodes"] = json!(nodes);
    doc["scenes"][0]["nodes"] = json!((0..10).collect::<Vec<_>>());
    let f = Files::new();
    let path = f.json("t.gltf", &doc);
    let with = |max_emissive_triangles| LoadOptions {
        limits: raymap::load::LoadLimits {
            max_emissive_triangles,
            ..Default::default()
        },
        ..Default::default()
    };
    assert_eq!(
        load_scene(&path, &with(10))
            .unwrap()
            .info
            .emissive_triangles,
        10
    );
    let (_, m) = message(load_scene(&path, &with(9)));
    assert!(m.contains("--max-emissive-triangles"), "{m}");
}

/// The loader and the engine measure a placement by the same rule: what one loads, the
/// other accepts, and a mesh whose rotated box leaves the span is refused by both.
#[test]
fn the_loader_and_the_engine_agree_on_placements() {
    for (size, loads) in [(6e8f32, true), (9e8, false)] {
        let mut b = Builder::default();
        let mut doc = triangle_doc(&mut b);
        let pos = b.vec3(&[[0.0, 0.0, 0.0], [size, 0.0, 0.0], [0.0, size, 0.0]]);
        doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(pos);
        let (s, c) = (
            std::f32::consts::FRAC_PI_8.sin(),
            std::f32::consts::FRAC_PI_8.cos(),
        );
        doc["nodes"][0]["rotation"] = json!([0.0, 0.0, s, c]);
        let loaded = load_doc(&b.gltf(doc));
        assert_eq!(loaded.is_ok(), loads, "{size}: {:?}", loaded.err());
        if let Ok(scene) = loaded {
            let settings = raymap::EngineSettings {
                photons: raymap::photon::PhotonSettings {
                    photons: 10,
                    ..Default::default()
                },
                ..Default::default()
            };
            assert!(raymap::Engine::new(scene, settings).is_ok());
        }
    }
}
