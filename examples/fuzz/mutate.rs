//! Mutators: byte-level (bit flips, interesting bytes and words, chunk deletion,
//! duplication and insertion, splices from other seeds, number literals rewritten) and
//! structure-aware over glTF JSON, GLB containers, buffer data, images and animation files
//! (interesting numbers, index redirection, array growth, node cycles and shared children,
//! deep hierarchies, bufferless sparse accessors with huge counts, huge lengths, hostile
//! URIs, image bombs, bad keys, times and names).

use serde_json::{Map, Value, json};

use crate::formats;
use crate::rng::Rng;
use crate::seeds::{Corpus, Form, Names, Seed, push};

/// A case being built: the files, plus what was done to them.
#[derive(Clone, Debug, Default)]
pub struct Draft {
    /// File name of the scene in the case folder.
    pub scene_file: String,
    /// The scene file's bytes.
    pub scene: Vec<u8>,
    /// Files beside the scene (name, bytes).
    pub sidecars: Vec<(String, Vec<u8>)>,
    /// The animation file (name, bytes).
    pub animation: Option<(String, Vec<u8>)>,
    /// Symbolic links in the case folder (name, target).
    pub symlinks: Vec<(String, String)>,
    /// FIFOs in the case folder.
    pub fifos: Vec<String>,
    /// Subdirectories of the case folder.
    pub dirs: Vec<String>,
    /// URIs pointing outside the case folder that were put in the scene.
    pub hostile: Vec<String>,
    /// One line per mutation applied.
    pub notes: Vec<String>,
}

/// What a mutation needs besides the draft.
pub struct Env<'a> {
    /// The corpus (for splices and images).
    pub corpus: &'a Corpus,
    /// The seed being mutated.
    pub seed: &'a Seed,
    /// Absolute path of the case root, where the canaries are (`<root>/canary.bin`).
    pub root: String,
}

/// Numbers that tend to find bugs: zero, signs, powers of two and their neighbours around
/// integer widths, f32's limits, values that overflow f32.
const INTERESTING_INTS: &[i64] = &[
    0,
    1,
    -1,
    2,
    3,
    4,
    7,
    8,
    16,
    127,
    128,
    255,
    256,
    65_535,
    65_536,
    1 << 24,
    (1 << 24) + 1,
    i32::MAX as i64,
    1 << 31,
    u32::MAX as i64,
    1 << 32,
    1 << 53,
    i32::MIN as i64,
    -(u32::MAX as i64),
    123_456_789,
];

const INTERESTING_FLOATS: &[f64] = &[
    0.5,
    -0.5,
    1e-3,
    1e-10,
    1e-38,
    1e-45,
    1e10,
    1e20,
    1e38,
    3e38,
    3.402_823_5e38,
    -3e38,
    -1e38,
    1e300,
    -1e300,
    1e-300,
];

/// Number literals JSON allows but `f64`/`f32` cannot hold exactly.
const INTERESTING_LITERALS: &[&str] = &[
    "1e400",
    "-1e400",
    "1e-400",
    "18446744073709551616",
    "99999999999999999999999999",
    "-9223372036854775809",
    "-0",
    "3.4028236e38",
    "0.00000000000000000000000000000000000000000000001",
    "4294967296.5",
];

const INTERESTING_U32: &[u32] = &[
    0,
    1,
    0x7f,
    0x80,
    0xff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x7fc0_0000, // f32 NaN
    0x7f80_0000, // +inf
    0xff80_0000, // -inf
    0x7f7f_ffff, // f32::MAX
    0x0000_0001, // smallest subnormal
    0x4b80_0000, // 2^24 as f32
];

/// An interesting JSON number.
fn interesting(rng: &mut Rng) -> Value {
    if rng.chance(0.65) {
        json!(*rng.pick(INTERESTING_INTS))
    } else {
        json!(*rng.pick(INTERESTING_FLOATS))
    }
}

/// An interesting number near `v` or anywhere.
fn interesting_near(rng: &mut Rng, v: &Value) -> Value {
    let x = v.as_f64().unwrap_or(0.0);
    match rng.below(6) {
        0 => json!(x + 1.0),
        1 => json!(x - 1.0),
        2 => json!(-x),
        3 => json!(x * 1e6),
        _ => interesting(rng),
    }
}

/// An index for an array of `len` elements: in range, just past it, or far out.
fn index_value(rng: &mut Rng, len: usize) -> Value {
    let len = len as i64;
    match rng.below(9) {
        0 => json!(0),
        1 => json!((len - 1).max(0)),
        2 => json!(len),
        3 => json!(len + 1),
        4 => json!(-1),
        5 => json!(*rng.pick(&[1i64 << 31, u32::MAX as i64, 1 << 32, 1 << 24])),
        _ => json!(rng.below(len.max(1) as usize)),
    }
}

/// JSON pointer syntax for a key.
fn escape(key: &str) -> String {
    key.replace('~', "~0").replace('/', "~1")
}

/// Pointers to every value of `v` that `keep` selects (`key` is the last path segment).
fn pointers(v: &Value, keep: &dyn Fn(&str, &Value) -> bool) -> Vec<String> {
    fn walk(
        v: &Value,
        path: &mut String,
        key: &str,
        keep: &dyn Fn(&str, &Value) -> bool,
        out: &mut Vec<String>,
    ) {
        if keep(key, v) {
            out.push(path.clone());
        }
        let len = path.len();
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    path.push('/');
                    path.push_str(&escape(k));
                    walk(x, path, k, keep, out);
                    path.truncate(len);
                }
            }
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    path.push('/');
                    path.push_str(&i.to_string());
                    walk(x, path, key, keep, out);
                    path.truncate(len);
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(v, &mut String::new(), "", keep, &mut out);
    out
}

/// The length of the top-level array `key` of a glTF document.
fn count(doc: &Value, key: &str) -> usize {
    doc[key].as_array().map_or(0, Vec::len)
}

/// Keys whose value indexes a top-level glTF array, and that array.
const INDEX_KEYS: &[(&str, &str)] = &[
    ("bufferView", "bufferViews"),
    ("buffer", "buffers"),
    ("indices", "accessors"),
    ("POSITION", "accessors"),
    ("NORMAL", "accessors"),
    ("TEXCOORD_0", "accessors"),
    ("TEXCOORD_1", "accessors"),
    ("TANGENT", "accessors"),
    ("COLOR_0", "accessors"),
    ("input", "accessors"),
    ("output", "accessors"),
    ("mesh", "meshes"),
    ("material", "materials"),
    ("camera", "cameras"),
    ("source", "images"),
    ("sampler", "samplers"),
    ("index", "textures"),
    ("node", "nodes"),
    ("children", "nodes"),
    ("nodes", "nodes"),
    ("scene", "scenes"),
    ("light", "lights"),
];

/// Sets the value at `ptr`; returns a note.
fn set(doc: &mut Value, ptr: &str, value: Value) -> String {
    let note = format!("{ptr} = {value}");
    if let Some(slot) = doc.pointer_mut(ptr) {
        *slot = value;
    }
    note
}

/// An object at `ptr` as a map (created when it is not an object).
fn object_at<'a>(doc: &'a mut Value, ptr: &str) -> Option<&'a mut Map<String, Value>> {
    let v = doc.pointer_mut(ptr)?;
    if !v.is_object() {
        *v = json!({});
    }
    v.as_object_mut()
}

/// Serialized size of `v`, bytes.
fn size_of(v: &Value) -> usize {
    serde_json::to_vec(v).map_or(0, |b| b.len())
}

/// The largest JSON file a growth mutation makes, bytes.
const MAX_GROWN_BYTES: usize = 3 << 20;

/// Chance that a size is taken from the large ones: large inputs are slow to write, parse
/// and process, so they are kept rare to keep the mean case cheap.
const LARGE_SIZE_CHANCE: f64 = 0.01;

/// A size: usually one of `common`, rarely one of `large`.
fn sized(rng: &mut Rng, common: &[usize], large: &[usize]) -> usize {
    if rng.chance(LARGE_SIZE_CHANCE) {
        *rng.pick(large)
    } else {
        *rng.pick(common)
    }
}

thread_local! {
    static GENERATING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// True while this thread runs a guarded mutation (panic hooks stay quiet then).
#[must_use]
pub fn generating() -> bool {
    GENERATING.with(std::cell::Cell::get)
}

/// Runs `f`, catching a panic (a mutation indexing a value that an earlier mutation of the
/// same case replaced): `None` then.
pub fn guarded<T>(f: impl FnOnce() -> T) -> Option<T> {
    GENERATING.with(|g| g.set(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).ok();
    GENERATING.with(|g| g.set(false));
    r
}

/// Repeats the elements of the array at `ptr` until it is `factor` times as long (capped
/// so the file stays under [`MAX_GROWN_BYTES`]).
fn grow(doc: &mut Value, ptr: &str, factor: usize) -> String {
    let Some(Value::Array(a)) = doc.pointer(ptr) else {
        return String::new();
    };
    if a.is_empty() {
        return String::new();
    }
    let per = (size_of(&Value::Array(a.clone())) / a.len()).max(1);
    // Common (small) factors stay under 2000 elements; large ones only under the byte cap.
    let cap = if factor <= 10 { 2000 } else { usize::MAX };
    let target = (a.len() * factor)
        .min(MAX_GROWN_BYTES / per)
        .min(cap)
        .max(a.len());
    let copy = a.clone();
    if let Some(Value::Array(a)) = doc.pointer_mut(ptr) {
        while a.len() < target {
            a.push(copy[a.len() % copy.len()].clone());
        }
        format!("{ptr}: grown {}x to {} elements", factor, a.len())
    } else {
        String::new()
    }
}

/// One structure-aware mutation of a glTF document; returns a note.
fn mutate_gltf(doc: &mut Value, rng: &mut Rng, corpus: &Corpus, d: &mut Draft) -> String {
    const WEIGHTS: &[u32] = &[
        14, // 0 number
        12, // 1 index
        7,  // 2 grow
        4,  // 3 shared children
        3,  // 4 cycle
        3,  // 5 deep chain
        5,  // 6 sparse
        6,  // 7 accessor
        4,  // 8 buffer view
        3,  // 9 buffer length
        4,  // 10 delete key
        4,  // 11 swap type
        3,  // 12 primitive mode
        3,  // 13 camera
        5,  // 14 transform
        3,  // 15 light
        3,  // 16 material
        3,  // 17 morph targets
        2,  // 18 required extension
        2,  // 19 scene
        4,  // 20 glTF animation
        3,  // 21 many numbers
        2,  // 22 instances
        2,  // 23 image
    ];
    match rng.weighted(WEIGHTS) {
        0 => {
            let ps = pointers(doc, &|_, v| v.is_number());
            if ps.is_empty() {
                return String::new();
            }
            let p = rng.pick(&ps).clone();
            let v = interesting_near(rng, doc.pointer(&p).unwrap_or(&Value::Null));
            format!("number {}", set(doc, &p, v))
        }
        1 => {
            let ps = pointers(doc, &|k, v| {
                v.is_number() && INDEX_KEYS.iter().any(|(key, _)| *key == k)
            });
            if ps.is_empty() {
                return String::new();
            }
            let p = rng.pick(&ps).clone();
            let key = p
                .rsplit('/')
                .find(|s| s.parse::<usize>().is_err())
                .unwrap_or("");
            let array = INDEX_KEYS
                .iter()
                .find(|(k, _)| *k == key)
                .map_or("nodes", |(_, a)| a);
            let v = index_value(rng, count(doc, array));
            format!("index {}", set(doc, &p, v))
        }
        2 => {
            let ps = pointers(doc, &|_, v| v.as_array().is_some_and(|a| !a.is_empty()));
            let named: Vec<&String> = ps
                .iter()
                .filter(|p| {
                    p.ends_with("/children")
                        || p.ends_with("/nodes")
                        || p.ends_with("/primitives")
                        || p.as_str() == "/accessors"
                        || p.as_str() == "/meshes"
                })
                .collect();
            let p = if !named.is_empty() && rng.chance(0.7) {
                (*rng.pick(&named)).clone()
            } else if ps.is_empty() {
                return String::new();
            } else {
                rng.pick(&ps).clone()
            };
            let factor = sized(rng, &[2, 3, 10], &[100, 1000, 10_000, 100_000]);
            format!("grow {}", grow(doc, &p, factor))
        }
        3 => {
            let n = count(doc, "nodes");
            if n == 0 {
                return String::new();
            }
            let child = rng.below(n);
            let parents = rng.range(1, 5);
            let mut list = Vec::new();
            for _ in 0..parents {
                let p = rng.below(n);
                list.push(p);
                if let Some(m) = object_at(doc, &format!("/nodes/{p}")) {
                    let c = m.entry("children").or_insert_with(|| json!([]));
                    if let Some(a) = c.as_array_mut() {
                        a.push(json!(child));
                    } else {
                        *c = json!([child]);
                    }
                }
            }
            format!("shared children: node {child} made a child of nodes {list:?}")
        }
        4 => {
            let n = count(doc, "nodes");
            if n == 0 {
                return String::new();
            }
            let a = rng.below(n);
            let b = if rng.chance(0.3) { a } else { rng.below(n) };
            for (p, c) in [(a, b), (b, a)] {
                if let Some(m) = object_at(doc, &format!("/nodes/{p}")) {
                    let e = m.entry("children").or_insert_with(|| json!([]));
                    if let Some(arr) = e.as_array_mut() {
                        arr.push(json!(c));
                    } else {
                        *e = json!([c]);
                    }
                }
                if a == b {
                    break;
                }
            }
            format!("cycle: nodes {a} and {b} children of each other")
        }
        5 => {
            let depth = sized(rng, &[10, 100, 1000], &[10_000, 100_000]);
            let first = count(doc, "nodes");
            let mesh = (count(doc, "meshes") > 0).then_some(0);
            for i in 0..depth {
                let mut node = json!({"translation": [0.0, 1e-3, 0.0]});
                if i + 1 < depth {
                    node["children"] = json!([first + i + 1]);
                } else if let Some(m) = mesh {
                    node["mesh"] = json!(m);
                }
                push(doc, "nodes", node);
            }
            let s = doc["scene"].as_u64().unwrap_or(0);
            if let Some(Value::Array(nodes)) = doc.pointer_mut(&format!("/scenes/{s}/nodes")) {
                nodes.push(json!(first));
            }
            format!("deep chain of {depth} nodes from node {first}")
        }
        6 => {
            let n = count(doc, "accessors");
            let views = count(doc, "bufferViews");
            if n == 0 {
                return String::new();
            }
            let a = rng.below(n);
            let huge = *rng.pick(&[1u64 << 24, (1 << 24) + 1, 1 << 31, u32::MAX as u64, 1 << 40]);
            let acc = &mut doc["accessors"][a];
            if rng.chance(0.7)
                && let Some(m) = acc.as_object_mut()
            {
                m.remove("bufferView");
            }
            acc["count"] = json!(huge);
            let sparse_count = if rng.chance(0.5) {
                huge
            } else {
                rng.range(1, 8) as u64
            };
            acc["sparse"] = json!({
                "count": sparse_count,
                "indices": {"bufferView": rng.below(views.max(1)), "componentType": *rng.pick(&[5121, 5123, 5125])},
                "values": {"bufferView": rng.below(views.max(1))},
            });
            format!("sparse: accessor {a} bufferless, count {huge}, sparse count {sparse_count}")
        }
        7 => {
            let n = count(doc, "accessors");
            if n == 0 {
                return String::new();
            }
            let a = rng.below(n);
            let (field, value) = match rng.below(8) {
                0 | 1 => ("count", interesting(rng)),
                2 => ("byteOffset", interesting(rng)),
                3 => (
                    "componentType",
                    json!(*rng.pick(&[5120, 5121, 5122, 5123, 5124, 5125, 5126, 0, 5130])),
                ),
                4 => (
                    "type",
                    json!(*rng.pick(&["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT4", "VEC5"])),
                ),
                5 => ("normalized", json!(true)),
                6 => ("max", json!([interesting(rng), 1])),
                _ => ("bufferView", index_value(rng, count(doc, "bufferViews"))),
            };
            format!(
                "accessor {}",
                set(doc, &format!("/accessors/{a}/{field}"), value)
            )
        }
        8 => {
            let n = count(doc, "bufferViews");
            if n == 0 {
                return String::new();
            }
            let v = rng.below(n);
            let (field, value) = match rng.below(4) {
                0 => ("byteOffset", interesting(rng)),
                1 => ("byteLength", interesting(rng)),
                2 => (
                    "byteStride",
                    json!(*rng.pick(&[0, 1, 3, 4, 5, 252, 256, 65_536, u32::MAX as i64])),
                ),
                _ => ("buffer", index_value(rng, count(doc, "buffers"))),
            };
            format!(
                "bufferView {}",
                set(doc, &format!("/bufferViews/{v}/{field}"), value)
            )
        }
        9 => {
            let n = count(doc, "buffers");
            if n == 0 {
                return String::new();
            }
            let b = rng.below(n);
            let len =
                json!(*rng.pick(&[0u64, 1, 1 << 31, u32::MAX as u64, 1 << 32, 1 << 40, 1 << 53]));
            format!(
                "buffer {}",
                set(doc, &format!("/buffers/{b}/byteLength"), len)
            )
        }
        10 => {
            let ps = pointers(doc, &|_, _| true);
            let ps: Vec<&String> = ps.iter().filter(|p| !p.is_empty()).collect();
            if ps.is_empty() {
                return String::new();
            }
            let p = (*rng.pick(&ps)).clone();
            let (parent, last) = p.rsplit_once('/').unwrap_or(("", ""));
            let parent = parent.to_string();
            match doc.pointer_mut(&parent) {
                Some(Value::Object(m)) => {
                    m.remove(&last.replace("~1", "/").replace("~0", "~"));
                }
                Some(Value::Array(a)) => {
                    if let Ok(i) = last.parse::<usize>()
                        && i < a.len()
                    {
                        a.remove(i);
                    }
                }
                _ => {}
            }
            format!("deleted {p}")
        }
        11 => {
            let ps = pointers(doc, &|_, v| {
                !v.is_string() || v.as_str().is_some_and(|s| s.len() < 256)
            });
            let ps: Vec<&String> = ps.iter().filter(|p| !p.is_empty()).collect();
            if ps.is_empty() {
                return String::new();
            }
            let p = (*rng.pick(&ps)).clone();
            let v = match rng.below(7) {
                0 => Value::Null,
                1 => json!(true),
                2 => json!("x"),
                3 => json!([]),
                4 => json!({}),
                5 => json!([[0]]),
                _ => json!(-1),
            };
            format!("type swap {}", set(doc, &p, v))
        }
        12 => {
            let ps = pointers(doc, &|k, v| k == "primitives" && v.is_object());
            if ps.is_empty() {
                return String::new();
            }
            let p = format!("{}/mode", rng.pick(&ps));
            format!("mode {}", set(doc, &p, json!(rng.below(9))))
        }
        13 => {
            if count(doc, "cameras") == 0 {
                push(
                    doc,
                    "cameras",
                    json!({"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.01}}),
                );
                let n = count(doc, "nodes");
                if n > 0 {
                    doc["nodes"][rng.below(n)]["camera"] = json!(0);
                }
            }
            let c = rng.below(count(doc, "cameras"));
            let field = *rng.pick(&["yfov", "aspectRatio", "znear", "zfar"]);
            let v = json!(*rng.pick(&[0.0, -1.0, 1e-38, 3.2, 7.0, 1e38, 3e38, 1e-7]));
            if rng.chance(0.15) {
                doc["cameras"][c]["type"] = json!("orthographic");
            }
            format!(
                "camera {}",
                set(doc, &format!("/cameras/{c}/perspective/{field}"), v)
            )
        }
        14 => {
            let n = count(doc, "nodes");
            if n == 0 {
                return String::new();
            }
            let i = rng.below(n);
            let big = *rng.pick(&[1e38, 3e38, -3e38, 1e20, 1e-30, 0.0]);
            let (field, v) = match rng.below(5) {
                0 => (
                    "scale",
                    json!(*rng.pick(&[
                        [0.0, 0.0, 0.0],
                        [big, big, big],
                        [-1.0, 1.0, 1.0],
                        [1e-20, 1.0, 1.0]
                    ])),
                ),
                1 => (
                    "rotation",
                    json!(*rng.pick(&[
                        [0.0, 0.0, 0.0, 0.0],
                        [big, 0.0, 0.0, 0.0],
                        [1.0, 1.0, 1.0, 1.0],
                        [1e-30, 0.0, 0.0, 1e-30]
                    ])),
                ),
                2 => ("translation", json!([big, -big, big])),
                3 => {
                    let mut m = vec![0.0; 16];
                    if rng.chance(0.5) {
                        for (k, x) in m.iter_mut().enumerate() {
                            *x = if k % 5 == 0 { big } else { 0.0 };
                        }
                        m[15] = 1.0;
                    }
                    ("matrix", json!(m))
                }
                _ => (
                    "matrix",
                    json!([
                        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, big, big, big,
                        1.0
                    ]),
                ),
            };
            format!("transform {}", set(doc, &format!("/nodes/{i}/{field}"), v))
        }
        15 => {
            let lights = &doc["extensions"]["KHR_lights_punctual"]["lights"];
            let n = lights.as_array().map_or(0, Vec::len);
            if n == 0 || rng.chance(0.3) {
                let kind = *rng.pick(&["point", "spot", "directional", "area"]);
                let light = json!({"type": kind, "intensity": interesting(rng), "color": [1.0, interesting(rng), 1.0],
                    "spot": {"innerConeAngle": *rng.pick(&[0.0, 1.0, 2.0, -1.0]), "outerConeAngle": *rng.pick(&[0.0, 0.5, 1.6, 1e38])},
                    "range": *rng.pick(&[0.0, -1.0, 1e-30])});
                if !doc["extensions"].is_object() {
                    doc["extensions"] = json!({});
                }
                let e = &mut doc["extensions"]["KHR_lights_punctual"];
                if !e.is_object() {
                    *e = json!({"lights": []});
                }
                if !e["lights"].is_array() {
                    e["lights"] = json!([]);
                }
                let idx = e["lights"].as_array().map_or(0, Vec::len);
                if let Some(a) = e["lights"].as_array_mut() {
                    a.push(light);
                }
                let nodes = count(doc, "nodes");
                if nodes > 0 {
                    let node = rng.below(nodes);
                    doc["nodes"][node]["extensions"] =
                        json!({"KHR_lights_punctual": {"light": index_value(rng, idx + 1)}});
                }
                push(doc, "extensionsUsed", json!("KHR_lights_punctual"));
                format!("light: added a {kind} light")
            } else {
                let l = rng.below(n);
                let field = *rng.pick(&["intensity", "range", "color", "type", "spot"]);
                let v = match field {
                    "color" => json!([interesting(rng), 0, -1]),
                    "type" => json!("area"),
                    "spot" => json!({"innerConeAngle": 2.0, "outerConeAngle": 0.1}),
                    _ => interesting(rng),
                };
                format!(
                    "light {}",
                    set(
                        doc,
                        &format!("/extensions/KHR_lights_punctual/lights/{l}/{field}"),
                        v
                    )
                )
            }
        }
        16 => {
            let n = count(doc, "materials");
            if n == 0 {
                return String::new();
            }
            let m = rng.below(n);
            let (p, v) = match rng.below(7) {
                0 => (
                    "emissiveFactor".to_string(),
                    json!([interesting(rng), 1e38, 0]),
                ),
                1 => (
                    "extensions/KHR_materials_emissive_strength/emissiveStrength".to_string(),
                    interesting(rng),
                ),
                2 => (
                    "pbrMetallicRoughness/baseColorFactor".to_string(),
                    json!([interesting(rng), -1.0, 3e38, 1.0]),
                ),
                3 => (
                    "pbrMetallicRoughness/metallicFactor".to_string(),
                    interesting(rng),
                ),
                4 => (
                    "pbrMetallicRoughness/roughnessFactor".to_string(),
                    interesting(rng),
                ),
                5 => (
                    "extensions/KHR_materials_transmission/transmissionFactor".to_string(),
                    interesting(rng),
                ),
                _ => (
                    "extensions/KHR_materials_ior/ior".to_string(),
                    json!(*rng.pick(&[0.0, -1.0, 1e38, 1e-38, 1.0])),
                ),
            };
            let mut ptr = format!("/materials/{m}");
            for seg in p.split('/') {
                if let Some(o) = object_at(doc, &ptr) {
                    o.entry(seg.to_string()).or_insert(Value::Null);
                }
                ptr = format!("{ptr}/{seg}");
            }
            format!("material {}", set(doc, &ptr, v))
        }
        17 => {
            let ps = pointers(doc, &|k, v| k == "primitives" && v.is_object());
            let accessors = count(doc, "accessors");
            if ps.is_empty() || accessors == 0 {
                return String::new();
            }
            let p = rng.pick(&ps).clone();
            let targets = *rng.pick(&[1, 2, 8, 64, 1000]);
            let t: Vec<Value> = (0..targets)
                .map(|_| json!({"POSITION": index_value(rng, accessors)}))
                .collect();
            set(doc, &format!("{p}/targets"), json!(t));
            let mesh = p.split('/').nth(2).unwrap_or("0").to_string();
            let w: Vec<Value> = (0..targets).map(|_| interesting(rng)).collect();
            set(doc, &format!("/meshes/{mesh}/weights"), json!(w));
            format!("morph: {p} given {targets} targets")
        }
        18 => {
            let ext = *rng.pick(&[
                "KHR_materials_transmission",
                "KHR_lights_punctual",
                "KHR_texture_transform",
                "KHR_draco_mesh_compression",
                "EXT_meshopt_compression",
                "",
            ]);
            push(doc, "extensionsRequired", json!(ext));
            format!("extensionsRequired += {ext:?}")
        }
        19 => {
            let n = count(doc, "scenes");
            match rng.below(3) {
                0 => format!("scene {}", set(doc, "/scene", index_value(rng, n))),
                1 => format!("scene {}", set(doc, "/scenes/0/nodes", json!([]))),
                _ => format!("grow {}", grow(doc, "/scenes", 3)),
            }
        }
        20 => {
            let accessors = count(doc, "accessors");
            let nodes = count(doc, "nodes");
            if accessors == 0 || nodes == 0 {
                return String::new();
            }
            let interp = *rng.pick(&["LINEAR", "STEP", "CUBICSPLINE", "SMOOTH"]);
            let path = *rng.pick(&["translation", "rotation", "scale", "weights", "pointer"]);
            let (i, o) = (rng.below(accessors), rng.below(accessors));
            let node = index_value(rng, nodes);
            let anim = json!({"name": "fuzz", "samplers": [{"input": i, "output": o, "interpolation": interp}],
                "channels": [{"sampler": 0, "target": {"node": node, "path": path}}]});
            if count(doc, "animations") > 0 && rng.chance(0.5) {
                doc["animations"][0] = anim;
            } else {
                push(doc, "animations", anim);
            }
            format!(
                "glTF animation: {path} of node {node}, input accessor {i}, output {o}, {interp}"
            )
        }
        21 => {
            let ps = pointers(doc, &|_, v| v.is_number());
            if ps.is_empty() {
                return String::new();
            }
            let n = rng.range(10, 50);
            for _ in 0..n {
                let p = rng.pick(&ps).clone();
                let v = interesting(rng);
                set(doc, &p, v);
            }
            format!("{n} numbers set to interesting values")
        }
        22 => {
            // Many instances: a node with a mesh listed many times in the scene, or a
            // parent with that node as every child.
            let nodes: Vec<usize> = doc["nodes"]
                .as_array()
                .map(|a| {
                    (0..a.len())
                        .filter(|&i| a[i].get("mesh").is_some())
                        .collect()
                })
                .unwrap_or_default();
            if nodes.is_empty() {
                return String::new();
            }
            let n = *rng.pick(&nodes);
            let times = sized(rng, &[10, 100], &[1000, 10_000, 200_000]);
            let s = doc["scene"].as_u64().unwrap_or(0);
            let scene_nodes = format!("/scenes/{s}/nodes");
            let list = vec![json!(n); times];
            if rng.chance(0.5) {
                if let Some(Value::Array(a)) = doc.pointer_mut(&scene_nodes) {
                    a.extend(list);
                }
                format!("instances: node {n} listed {times} more times in scene {s}")
            } else {
                let parent = count(doc, "nodes");
                push(doc, "nodes", json!({"children": list}));
                if let Some(Value::Array(a)) = doc.pointer_mut(&scene_nodes) {
                    a.push(json!(parent));
                }
                format!("instances: new node {parent} with node {n} as {times} children")
            }
        }
        _ => attach_image(doc, rng, corpus, d),
    }
}

/// Gives a material a base-colour texture whose image is hostile (a decompression bomb, a
/// header claiming a huge size, a damaged PNG, random bytes, a missing file).
fn attach_image(doc: &mut Value, rng: &mut Rng, corpus: &Corpus, d: &mut Draft) -> String {
    let views = count(doc, "bufferViews");
    // The bomb costs a few hundred milliseconds of decoding: rarer than the rest.
    let kind = if rng.chance(0.03) {
        rng.below(3)
    } else {
        3 + rng.below(6)
    };
    let (image, what) = match kind {
        0 | 1 => {
            d.sidecars
                .push(("bomb.png".into(), corpus.bomb_png.clone()));
            (
                json!({"uri": "bomb.png"}),
                format!("{} PNG bomb", formats::BOMB_SIZE),
            )
        }
        2 => (
            json!({"uri": formats::data_uri("image/png", &corpus.bomb_png)}),
            format!("{} PNG bomb as a data URI", formats::BOMB_SIZE),
        ),
        3 | 4 => {
            let (w, h) = *rng.pick(&[
                (100_000, 100_000),
                (0x7fff_ffff, 1),
                (1, 0x7fff_ffff),
                (65_535, 65_535),
                (0, 0),
                (0xffff_ffff, 0xffff_ffff),
            ]);
            d.sidecars
                .push(("huge.png".into(), formats::huge_header_png(w, h)));
            (
                json!({"uri": "huge.png"}),
                format!("PNG header claiming {w}x{h} RGBA16"),
            )
        }
        5 => {
            let mut png = corpus.small_png.clone();
            let ops = rng.range(1, 4);
            bytes(&mut png, rng, ops, &[], false);
            d.sidecars.push(("damaged.png".into(), png));
            (
                json!({"uri": "damaged.png"}),
                format!("4x4 PNG with {ops} byte mutations"),
            )
        }
        6 if views > 0 => {
            let v = rng.below(views);
            (
                json!({"bufferView": v, "mimeType": *rng.pick(&["image/png", "image/jpeg", "image/ktx2"])}),
                format!("bufferView {v} (geometry bytes) as an image"),
            )
        }
        7 => {
            let mut junk = b"\xff\xd8\xff\xe0\x00\x10JFIF\x00".to_vec();
            junk.extend((0..rng.range(0, 200)).map(|_| rng.next_u64() as u8));
            d.sidecars.push(("junk.jpg".into(), junk));
            (json!({"uri": "junk.jpg"}), "truncated JPEG".into())
        }
        _ => (json!({"uri": "missing.png"}), "missing file".into()),
    };
    attach_texture(doc, rng, image);
    format!("image: base-colour texture from {what}")
}

/// Adds `image` and a texture of it, and makes it the base-colour texture of a material
/// (a new one when the file has none).
fn attach_texture(doc: &mut Value, rng: &mut Rng, image: Value) {
    let img = count(doc, "images");
    push(doc, "images", image);
    let tex = count(doc, "textures");
    push(doc, "textures", json!({"source": img}));
    if count(doc, "materials") == 0 {
        push(doc, "materials", json!({}));
        let ps = pointers(doc, &|k, v| k == "primitives" && v.is_object());
        for p in ps {
            set(doc, &format!("{p}/material"), json!(0));
        }
    }
    let m = rng.below(count(doc, "materials"));
    if let Some(o) = object_at(doc, &format!("/materials/{m}")) {
        let pbr = o.entry("pbrMetallicRoughness").or_insert_with(|| json!({}));
        if !pbr.is_object() {
            *pbr = json!({});
        }
        pbr["baseColorTexture"] =
            json!({"index": tex, "texCoord": if rng.chance(0.9) { 0 } else { 1 }});
    }
}

/// Where a hostile URI points.
#[derive(Clone, Copy)]
enum Hostile {
    Parent,
    EncodedDots,
    EncodedSlash,
    Absolute,
    FileScheme,
    Symlink,
    SubdirEscape,
    EtcPasswd,
    ProcStatus,
    DevZero,
    Fifo,
}

/// A hostile URI for a file with extension `ext` (`bin` or `png`), with the links, FIFOs
/// and directories it needs.
fn hostile_uri(rng: &mut Rng, ext: &str, root: &str, d: &mut Draft) -> String {
    use Hostile::*;
    // Reading /dev/zero runs to the memory limit (over a second): far rarer.
    const KINDS: &[(Hostile, u32)] = &[
        (Parent, 40),
        (EncodedDots, 30),
        (EncodedSlash, 30),
        (Absolute, 30),
        (FileScheme, 20),
        (Symlink, 30),
        (SubdirEscape, 30),
        (EtcPasswd, 20),
        (ProcStatus, 20),
        (DevZero, 1),
        (Fifo, 10),
    ];
    let weights: Vec<u32> = KINDS.iter().map(|k| k.1).collect();
    let uri = match KINDS[rng.weighted(&weights)].0 {
        Parent => format!("../canary.{ext}"),
        EncodedDots => format!("%2e%2e/canary.{ext}"),
        EncodedSlash => format!("..%2fcanary.{ext}"),
        Absolute => format!("{root}/canary.{ext}"),
        FileScheme => format!("file://{root}/canary.{ext}"),
        Symlink => {
            let name = format!("link.{ext}");
            d.symlinks
                .push((name.clone(), format!("{root}/canary.{ext}")));
            name
        }
        SubdirEscape => {
            d.dirs.push("sub".into());
            format!("sub/../../canary.{ext}")
        }
        EtcPasswd => "/etc/passwd".into(),
        ProcStatus => "/proc/self/status".into(),
        DevZero => "/dev/zero".into(),
        Fifo => {
            let name = format!("fifo.{ext}");
            d.fifos.push(name.clone());
            name
        }
    };
    d.hostile.push(uri.clone());
    uri
}

/// Points a buffer or an image at a hostile URI.
fn mutate_hostile(doc: &mut Value, rng: &mut Rng, env: &Env<'_>, d: &mut Draft) -> String {
    let buffers = count(doc, "buffers");
    match rng.below(3) {
        0 if buffers > 0 => {
            let uri = hostile_uri(rng, "bin", &env.root, d);
            doc["buffers"][0]["uri"] = json!(uri);
            format!("hostile: buffer 0 uri = {uri:?} (the canary holds its bytes)")
        }
        1 => {
            let uri = hostile_uri(rng, "bin", &env.root, d);
            push(doc, "buffers", json!({"uri": uri, "byteLength": 1}));
            format!("hostile: extra buffer (byteLength 1) uri = {uri:?}")
        }
        _ => {
            let uri = hostile_uri(rng, "png", &env.root, d);
            attach_texture(doc, rng, json!({"uri": uri}));
            format!("hostile: base-colour texture image uri = {uri:?}")
        }
    }
}

/// Positions of `text` outside strings longer than 64 bytes (skips base64 data).
fn structural_positions(text: &[u8]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        if text[i] == b'"' {
            let start = i;
            i += 1;
            while i < text.len() && text[i] != b'"' {
                if text[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            if i - start <= 64 {
                out.extend(start..=i.min(text.len() - 1));
            }
        } else {
            out.push(i);
        }
        i += 1;
    }
    out
}

/// Start and end of each number literal of JSON `text` outside strings.
fn number_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    let mut in_string = false;
    while i < text.len() {
        let c = text[i];
        if in_string {
            if c == b'\\' {
                i += 1;
            } else if c == b'"' {
                in_string = false;
            }
            i += 1;
            continue;
        }
        if c == b'"' {
            in_string = true;
            i += 1;
            continue;
        }
        if c == b'-' || c.is_ascii_digit() {
            let start = i;
            while i < text.len()
                && matches!(text[i], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E')
            {
                i += 1;
            }
            out.push((start, i));
            continue;
        }
        i += 1;
    }
    out
}

/// `ops` byte-level mutations of `data`; `others` are splice sources; `text` limits most
/// positions to JSON structure (outside long strings).
pub fn bytes(
    data: &mut Vec<u8>,
    rng: &mut Rng,
    ops: usize,
    others: &[&[u8]],
    text: bool,
) -> Vec<String> {
    let mut notes = Vec::new();
    let structural = if text {
        structural_positions(data)
    } else {
        Vec::new()
    };
    for _ in 0..ops {
        if data.is_empty() {
            data.push(b'{');
        }
        let pos = if !structural.is_empty() && rng.chance(0.7) {
            (*rng.pick(&structural)).min(data.len() - 1)
        } else {
            rng.below(data.len())
        };
        let chunk = |rng: &mut Rng| -> usize {
            if rng.chance(0.8) {
                rng.range(1, 16)
            } else {
                rng.range(17, 4096)
            }
        };
        match rng.below(if text { 9 } else { 8 }) {
            0 => {
                let bit = rng.below(8);
                data[pos] ^= 1 << bit;
                notes.push(format!("bytes: flip bit {bit} at {pos}"));
            }
            1 => {
                let b = *rng.pick(b"\x00\xff\x7f\x80\x01\"{}[],:-.e90\\ \n");
                data[pos] = b;
                notes.push(format!("bytes: set byte {pos} to {b:#04x}"));
            }
            2 => {
                let len = chunk(rng).min(data.len() - pos);
                data.drain(pos..pos + len);
                notes.push(format!("bytes: delete {len} at {pos}"));
            }
            3 => {
                let len = chunk(rng).min(data.len() - pos);
                let copy = data[pos..pos + len].to_vec();
                let at = rng.below(data.len() + 1);
                let times = if rng.chance(0.8) { 1 } else { rng.range(2, 64) };
                for _ in 0..times {
                    data.splice(at..at, copy.iter().copied());
                }
                notes.push(format!(
                    "bytes: duplicate {len} from {pos} at {at} x{times}"
                ));
            }
            4 => {
                let len = chunk(rng);
                let ins: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
                data.splice(pos..pos, ins);
                notes.push(format!("bytes: insert {len} random at {pos}"));
            }
            5 if !others.is_empty() => {
                let other = *rng.pick(others);
                if !other.is_empty() {
                    let from = rng.below(other.len());
                    let len = chunk(rng).min(other.len() - from);
                    let piece = other[from..from + len].to_vec();
                    if rng.chance(0.5) {
                        let end = (pos + len).min(data.len());
                        data.splice(pos..end, piece);
                        notes.push(format!("bytes: splice {len} from another seed over {pos}"));
                    } else {
                        data.splice(pos..pos, piece);
                        notes.push(format!("bytes: splice {len} from another seed in at {pos}"));
                    }
                }
            }
            6 | 5 => {
                let v = *rng.pick(INTERESTING_U32);
                let at = pos.min(data.len().saturating_sub(4)) & !3;
                let end = (at + 4).min(data.len());
                data[at..end].copy_from_slice(&v.to_le_bytes()[..end - at]);
                notes.push(format!("bytes: word at {at} = {v:#010x}"));
            }
            7 => {
                let at = pos.min(data.len() - 1);
                data.truncate(at);
                notes.push(format!("bytes: truncate at {at}"));
            }
            _ => {
                let spans = number_spans(data);
                if let Some(&(s, e)) = (!spans.is_empty()).then(|| rng.pick(&spans)) {
                    let lit = *rng.pick(INTERESTING_LITERALS);
                    data.splice(s..e, lit.bytes());
                    notes.push(format!("bytes: number literal at {s} = {lit}"));
                }
            }
        }
    }
    notes
}

/// Mutations of buffer data: interesting words (NaN, infinities, huge indices), random
/// runs, truncation.
fn data_bytes(data: &mut Vec<u8>, rng: &mut Rng, may_truncate: bool) -> Vec<String> {
    let mut notes = Vec::new();
    if data.is_empty() {
        return notes;
    }
    for _ in 0..rng.range(1, 4) {
        match rng.below(if may_truncate { 4 } else { 3 }) {
            0 | 1 => {
                let words = rng.range(1, 16);
                let v = *rng.pick(INTERESTING_U32);
                let at = rng.below(data.len()) & !3;
                for w in 0..words {
                    let p = at + 4 * w * rng.range(1, 3);
                    if p + 4 <= data.len() {
                        data[p..p + 4].copy_from_slice(&v.to_le_bytes());
                    }
                }
                notes.push(format!("data: {words} words from {at} = {v:#010x}"));
            }
            2 => {
                let at = rng.below(data.len());
                let len = rng.range(1, 256).min(data.len() - at);
                for b in &mut data[at..at + len] {
                    *b = rng.next_u64() as u8;
                }
                notes.push(format!("data: {len} random bytes at {at}"));
            }
            _ => {
                let at = rng.below(data.len());
                data.truncate(at);
                notes.push(format!("data: truncated to {at} bytes"));
            }
        }
    }
    notes
}

/// Container mutations of a GLB file: header and chunk fields, truncation, extra chunks.
fn glb_container(data: &mut Vec<u8>, rng: &mut Rng) -> String {
    let json_len = data
        .get(12..16)
        .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])) as usize;
    let fields = [
        (0, "magic"),
        (4, "version"),
        (8, "length"),
        (12, "JSON chunk length"),
        (16, "JSON chunk type"),
        (20 + json_len, "BIN chunk length"),
        (24 + json_len, "BIN chunk type"),
    ];
    match rng.below(5) {
        0..=2 => {
            let (at, name) = *rng.pick(&fields);
            if at + 4 > data.len() {
                return String::new();
            }
            let old = u32::from_le_bytes([data[at], data[at + 1], data[at + 2], data[at + 3]]);
            let v = match rng.below(4) {
                0 => old.wrapping_add(1),
                1 => old.wrapping_sub(1),
                2 => old.wrapping_mul(2),
                _ => *rng.pick(INTERESTING_U32),
            };
            data[at..at + 4].copy_from_slice(&v.to_le_bytes());
            format!("glb: {name} {old} -> {v}")
        }
        3 => {
            let at = rng.below(data.len().max(1));
            data.truncate(at);
            format!("glb: truncated to {at} bytes")
        }
        _ => {
            let len = rng.range(0, 64) as u32 & !3;
            let claimed = if rng.chance(0.5) {
                len
            } else {
                *rng.pick(INTERESTING_U32)
            };
            data.extend_from_slice(&claimed.to_le_bytes());
            data.extend_from_slice(b"BIN\0");
            data.extend((0..len).map(|_| rng.next_u64() as u8));
            let total = data.len() as u32;
            if data.len() >= 12 {
                data[8..12].copy_from_slice(&total.to_le_bytes());
            }
            format!("glb: extra BIN chunk of {len} bytes claiming {claimed}")
        }
    }
}

/// Parses the draft's scene as a glTF document (JSON, or a GLB's JSON chunk).
fn parse_scene(d: &Draft) -> Option<(Value, Option<Vec<u8>>)> {
    if d.scene_file.ends_with(".glb") {
        let (json, bin) = formats::glb_unpack(&d.scene)?;
        Some((serde_json::from_slice(&json).ok()?, bin))
    } else {
        Some((serde_json::from_slice(&d.scene).ok()?, None))
    }
}

/// Writes `doc` back as the draft's scene (repacking a GLB with its binary chunk).
fn store_scene(d: &mut Draft, doc: &Value, bin: Option<Vec<u8>>, rng: &mut Rng) {
    let json = if rng.chance(0.2) {
        serde_json::to_vec_pretty(doc)
    } else {
        serde_json::to_vec(doc)
    }
    .unwrap_or_default();
    d.scene = if d.scene_file.ends_with(".glb") {
        formats::glb_pack(&json, bin.as_deref())
    } else {
        json
    };
}

/// An extreme value for an animation track of `path`.
fn extreme_value(rng: &mut Rng, path: &str) -> Value {
    let big = *rng.pick(&[1e38, 3e38, -3e38, 1e20, 0.0, -1.0, 1e-38]);
    match path {
        "rotation" => json!(*rng.pick(&[
            [0.0, 0.0, 0.0, 0.0],
            [big, 0.0, 0.0, 1.0],
            [1e-30, 0.0, 0.0, 1e-30]
        ])),
        "scale" => json!(*rng.pick(&[
            [0.0, 0.0, 0.0],
            [big, big, big],
            [-1.0, 1.0, 1.0],
            [1e-30, 1.0, 1.0]
        ])),
        "translation" | "color" | "base_color" => json!([big, -big, big]),
        _ => json!(big),
    }
}

/// One structure-aware mutation of an animation file (`names`: the scene's).
fn mutate_animation(doc: &mut Value, rng: &mut Rng, names: &Names) -> String {
    let any_name = |rng: &mut Rng| -> String {
        let all: Vec<&String> = names
            .nodes
            .iter()
            .chain(&names.lights)
            .chain(&names.materials)
            .collect();
        match rng.below(6) {
            0 => "no_such_node".into(),
            1 => String::new(),
            2 => "ñødé ✓".into(),
            3 => "n".repeat(10_000),
            _ if !all.is_empty() => (*rng.pick(&all)).clone(),
            _ => "x".into(),
        }
    };
    let keys = pointers(doc, &|k, v| k == "keys" && v.is_array());
    match rng.below(12) {
        0 | 1 => {
            let ps = pointers(doc, &|_, v| v.is_number());
            if ps.is_empty() {
                return String::new();
            }
            let p = rng.pick(&ps).clone();
            let v = interesting_near(rng, doc.pointer(&p).unwrap_or(&Value::Null));
            format!("anim number {}", set(doc, &p, v))
        }
        2 => {
            let field = *rng.pick(&["fps", "duration"]);
            let v = json!(*rng.pick(&[0.0, -1.0, 1e-38, 1e-10, 1e-3, 1e10, 1e38, 3e38]));
            format!("anim {}", set(doc, &format!("/{field}"), v))
        }
        3 if !keys.is_empty() => {
            let p = rng.pick(&keys).clone();
            let factor = sized(rng, &[2, 10, 100], &[1000, 20_000]);
            format!("anim grow {}", grow(doc, &p, factor))
        }
        4 if !keys.is_empty() => {
            let p = rng.pick(&keys).clone();
            let how = rng.below(4);
            if let Some(Value::Array(a)) = doc.pointer_mut(&p) {
                match how {
                    0 => a.reverse(),
                    1 => {
                        let t = a.first().map(|k| k["time"].clone()).unwrap_or(json!(0));
                        for k in a.iter_mut() {
                            k["time"] = t.clone();
                        }
                    }
                    2 => a.clear(),
                    _ => {
                        if let Some(k) = a.first().cloned() {
                            a.push(k);
                        }
                    }
                }
            }
            format!(
                "anim keys {p}: {}",
                [
                    "reversed",
                    "all at one time",
                    "emptied",
                    "first repeated last"
                ][how]
            )
        }
        5 => {
            let ps = pointers(doc, &|k, v| k == "value" && v.is_array());
            if ps.is_empty() {
                return String::new();
            }
            let p = rng.pick(&ps).clone();
            let how = rng.below(3);
            if let Some(v) = doc.pointer_mut(&p) {
                match how {
                    0 => {
                        if let Some(a) = v.as_array_mut() {
                            a.push(json!(1));
                        }
                    }
                    1 => {
                        if let Some(a) = v.as_array_mut() {
                            a.pop();
                        }
                    }
                    _ => *v = json!(1.0),
                }
            }
            format!(
                "anim value {p}: {}",
                ["one more element", "one element less", "a scalar"][how]
            )
        }
        6 => {
            // Rename a track's target.
            let groups: Vec<&str> = ["nodes", "lights", "materials"]
                .into_iter()
                .filter(|g| doc[*g].as_object().is_some_and(|m| !m.is_empty()))
                .collect();
            if groups.is_empty() {
                return String::new();
            }
            let g = *rng.pick(&groups);
            let new = any_name(rng);
            let shown: String = new.chars().take(24).collect();
            if let Some(m) = doc[g].as_object_mut() {
                let old: Vec<String> = m.keys().cloned().collect();
                let k = rng.pick(&old).clone();
                if let Some(v) = m.remove(&k) {
                    m.insert(new, v);
                }
                return format!("anim {g}: `{k}` renamed `{shown}`");
            }
            String::new()
        }
        7 => {
            let ps = pointers(doc, &|k, _| k == "interpolation");
            let v = json!(*rng.pick(&["step", "linear", "cubicspline", "CUBICSPLINE", "smooth"]));
            if ps.is_empty() {
                return String::new();
            }
            let p = rng.pick(&ps).clone();
            format!("anim {}", set(doc, &p, v))
        }
        8 | 9 => {
            // A track with extreme keys on a scene node, light, material or the camera.
            let (group, path, target) = match rng.below(4) {
                0 if !names.lights.is_empty() => (
                    "lights",
                    *rng.pick(&["intensity", "color"]),
                    rng.pick(&names.lights).clone(),
                ),
                1 if !names.materials.is_empty() => (
                    "materials",
                    "base_color",
                    rng.pick(&names.materials).clone(),
                ),
                2 if !names.cameras.is_empty() => {
                    ("camera", "yfov", rng.pick(&names.cameras).clone())
                }
                _ if !names.nodes.is_empty() => (
                    "nodes",
                    *rng.pick(&["translation", "rotation", "scale"]),
                    rng.pick(&names.nodes).clone(),
                ),
                _ => return String::new(),
            };
            let interp = *rng.pick(&["linear", "step", "cubicspline"]);
            let mut key = json!({"time": *rng.pick(&[0.0, 1.0, 1e38, -1.0, 1e-45]), "value": extreme_value(rng, path)});
            if interp == "cubicspline" && rng.chance(0.7) {
                key["in_tangent"] = extreme_value(rng, path);
                key["out_tangent"] = extreme_value(rng, path);
            }
            let track = json!({"interpolation": interp, "keys": [{"time": 0.0, "value": extreme_value(rng, path)}, key]});
            if group == "camera" {
                doc["camera"] = json!({"node": target, "yfov": track});
            } else {
                if !doc[group].is_object() {
                    doc[group] = json!({});
                }
                doc[group][&target] = json!({ path: track });
            }
            format!("anim: {group} `{target}` {path} track with extreme keys ({interp})")
        }
        10 => {
            let ps = pointers(doc, &|k, _| k == "in_tangent" || k == "out_tangent");
            if ps.is_empty() {
                return String::new();
            }
            let p = rng.pick(&ps).clone();
            format!("anim {}", set(doc, &p, json!([1e38])))
        }
        _ => {
            let ps = pointers(doc, &|_, _| true);
            let ps: Vec<&String> = ps.iter().filter(|p| !p.is_empty()).collect();
            if ps.is_empty() {
                return String::new();
            }
            let p = (*rng.pick(&ps)).clone();
            let v = rng
                .pick(&[Value::Null, json!("x"), json!([]), json!({}), json!(-1)])
                .clone();
            format!("anim type swap {}", set(doc, &p, v))
        }
    }
}

/// Applies a randomly chosen strategy to `d` (starting as the seed's files).
pub fn mutate(d: &mut Draft, rng: &mut Rng, env: &Env<'_>) {
    let others: Vec<&[u8]> = env
        .corpus
        .seeds
        .iter()
        .map(|s| s.scene.as_slice())
        .collect();
    let is_glb = d.scene_file.ends_with(".glb");
    // Animation seeds mostly mutate the animation file.
    if env.seed.form == Form::Animation && rng.chance(0.7) {
        let Some((name, mut text)) = d.animation.take() else {
            return;
        };
        if rng.chance(0.2) {
            let n = rng.range(1, 6);
            d.notes.extend(bytes(&mut text, rng, n, &[], true));
        } else if let Ok(mut doc) = serde_json::from_slice::<Value>(&text) {
            for _ in 0..rng.range(1, 3) {
                let note = mutate_animation(&mut doc, rng, &env.seed.names);
                if !note.is_empty() {
                    d.notes.push(note);
                }
            }
            text = serde_json::to_vec_pretty(&doc).unwrap_or_default();
        }
        d.animation = Some((name, text));
        if rng.chance(0.8) {
            return;
        }
    }
    const STRATEGIES: &[u32] = &[
        2,  // 0 none
        22, // 1 bytes of the scene file
        8,  // 2 buffer data
        5,  // 3 container (GLB)
        40, // 4 structure
        5,  // 5 structure, then bytes
        7,  // 6 hostile URI
        4,  // 7 image
    ];
    let strategy = rng.weighted(STRATEGIES);
    match strategy {
        0 => d.notes.push("unmutated".into()),
        1 => {
            let n = rng.range(1, 8);
            let notes = bytes(&mut d.scene, rng, n, &others, !is_glb);
            d.notes.extend(notes);
        }
        2 => match env.seed.form {
            Form::External if !d.sidecars.is_empty() => {
                let i = rng.below(d.sidecars.len());
                let name = d.sidecars[i].0.clone();
                let notes = data_bytes(&mut d.sidecars[i].1, rng, true);
                d.notes
                    .extend(notes.into_iter().map(|n| format!("{name}: {n}")));
            }
            _ if is_glb => {
                if let Some((json, Some(mut bin))) = formats::glb_unpack(&d.scene) {
                    let notes = data_bytes(&mut bin, rng, false);
                    d.scene = formats::glb_pack(&json, Some(&bin));
                    d.notes
                        .extend(notes.into_iter().map(|n| format!("BIN chunk: {n}")));
                }
            }
            _ => {
                if let Some((mut doc, bin)) = parse_scene(d)
                    && let Some(mut data) = doc["buffers"][0]["uri"]
                        .as_str()
                        .and_then(formats::data_uri_payload)
                {
                    let notes = data_bytes(&mut data, rng, false);
                    doc["buffers"][0]["uri"] =
                        json!(formats::data_uri("application/octet-stream", &data));
                    store_scene(d, &doc, bin, rng);
                    d.notes
                        .extend(notes.into_iter().map(|n| format!("buffer 0: {n}")));
                }
            }
        },
        3 if is_glb => {
            let note = glb_container(&mut d.scene, rng);
            d.notes.push(note);
        }
        3..=7 => {
            let Some((mut doc, bin)) = parse_scene(d) else {
                return;
            };
            match strategy {
                6 => {
                    let note = mutate_hostile(&mut doc, rng, env, d);
                    d.notes.push(note);
                }
                7 => {
                    let note = attach_image(&mut doc, rng, env.corpus, d);
                    d.notes.push(note);
                }
                _ => {
                    for _ in 0..rng.range(1, 4) {
                        let note = mutate_gltf(&mut doc, rng, env.corpus, d);
                        if !note.is_empty() {
                            d.notes.push(note);
                        }
                    }
                }
            }
            store_scene(d, &doc, bin, rng);
            if strategy == 5 {
                let n = rng.range(1, 2);
                let notes = bytes(&mut d.scene, rng, n, &others, !is_glb);
                d.notes.extend(notes);
            }
        }
        _ => {}
    }
}
