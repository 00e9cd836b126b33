//! The seed corpus: the repository's scenes and animation files, the optional glTF samples
//! beside the checkout, and forms derived from them (buffers embedded, in sidecar files,
//! in a GLB container; a texture in a sidecar PNG; an animation file with its scene).

use std::path::Path;

use serde_json::{Value, json};

use crate::formats;

/// How a seed stores its data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// A .gltf file with base64 `data:` buffers.
    Embedded,
    /// A .gltf file whose buffers are .bin files beside it.
    External,
    /// A .glb container (buffer 0 in the binary chunk).
    Glb,
    /// A .gltf file with a base-colour texture in a .png file beside it.
    Textured,
    /// An animation file (`animations/*.json`) with the scene it drives.
    Animation,
}

/// Names in a seed's scene that an animation file can refer to.
#[derive(Clone, Debug, Default)]
pub struct Names {
    /// Node names.
    pub nodes: Vec<String>,
    /// Material names.
    pub materials: Vec<String>,
    /// `KHR_lights_punctual` light names.
    pub lights: Vec<String>,
    /// Names of nodes that place a camera.
    pub cameras: Vec<String>,
}

/// One seed: the files of an unmutated case.
#[derive(Clone, Debug)]
pub struct Seed {
    /// Source file and form, for reports (`cornell-box.gltf [external]`).
    pub name: String,
    /// How the seed stores its data.
    pub form: Form,
    /// File name of the scene in the case folder.
    pub scene_file: String,
    /// The scene file's bytes.
    pub scene: Vec<u8>,
    /// Files beside the scene (name, bytes).
    pub sidecars: Vec<(String, Vec<u8>)>,
    /// The animation file (name, bytes), for [`Form::Animation`].
    pub animation: Option<(String, Vec<u8>)>,
    /// The bytes of buffer 0, copied into the canary so that a read of it loads.
    pub buffer0: Vec<u8>,
    /// Names in the scene.
    pub names: Names,
}

/// Every seed, plus the images the mutators insert.
pub struct Corpus {
    /// The seeds, in a fixed order.
    pub seeds: Vec<Seed>,
    /// One line per seed source that was not found.
    pub skipped: Vec<String>,
    /// A 4 × 4 RGB PNG.
    pub small_png: Vec<u8>,
    /// A 14000 × 14000 all-zero grey PNG of some 190 KB (decodes to 196 MB).
    pub bomb_png: Vec<u8>,
}

/// The scene each bundled animation file drives (docs/animation-format.md).
const ANIMATION_SCENES: &[(&str, &str)] = &[
    ("cornell-block-slide.json", "cornell-box.gltf"),
    ("cornell-block-lift.json", "cornell-box.gltf"),
    ("glass-sphere-caustics.json", "cornell-glass.gltf"),
    ("turning-light.json", "cornell-box.gltf"),
    ("large-room-crossing.json", "large-room.glb"),
    ("furnished-door-swing.json", "furnished-room.gltf"),
    ("open-hall-crossing.json", "open-hall.gltf"),
];

/// Files of `dir` with extension `ext`, sorted by name.
fn files(dir: &Path, ext: &str) -> Vec<(String, Vec<u8>)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(ext))
        .collect();
    names.sort();
    names
        .into_iter()
        .filter_map(|n| std::fs::read(dir.join(&n)).ok().map(|b| (n, b)))
        .collect()
}

/// The names an animation file can use.
fn names_of(doc: &Value) -> Names {
    let strings = |v: &Value| -> Vec<String> {
        v.as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|x| x["name"].as_str().map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default()
    };
    let cameras = doc["nodes"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter(|n| n.get("camera").is_some())
                .filter_map(|n| n["name"].as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    Names {
        nodes: strings(&doc["nodes"]),
        materials: strings(&doc["materials"]),
        lights: strings(&doc["extensions"]["KHR_lights_punctual"]["lights"]),
        cameras,
    }
}

/// A glTF document's JSON: the file itself, or a GLB's JSON chunk (with the binary chunk).
fn document(file: &str, bytes: &[u8]) -> Option<(Value, Option<Vec<u8>>)> {
    if file.ends_with(".glb") {
        let (json, bin) = formats::glb_unpack(bytes)?;
        Some((serde_json::from_slice(&json).ok()?, bin))
    } else {
        Some((serde_json::from_slice(bytes).ok()?, None))
    }
}

/// The seeds derived from one scene file: buffers embedded, external and in a GLB (and,
/// with `textured`, a textured form).
fn scene_seeds(file: &str, bytes: &[u8], textured: bool, small_png: &[u8]) -> Vec<Seed> {
    let Some((doc, bin)) = document(file, bytes) else {
        return Vec::new();
    };
    let stem = file.rsplit_once('.').map_or(file, |(s, _)| s).to_string();
    let names = names_of(&doc);
    // Every buffer's bytes: the GLB chunk for a bufferless buffer 0, else its data URI.
    let buffers: Vec<Option<Vec<u8>>> = doc["buffers"]
        .as_array()
        .map(|a| {
            a.iter()
                .enumerate()
                .map(|(i, b)| match b["uri"].as_str() {
                    Some(uri) => formats::data_uri_payload(uri),
                    None if i == 0 => bin.clone(),
                    None => None,
                })
                .collect()
        })
        .unwrap_or_default();
    let buffer0 = buffers.first().cloned().flatten().unwrap_or_default();
    let seed = |form: Form, tag: &str, scene_file: String, scene: Vec<u8>, sidecars| Seed {
        name: format!("{file} [{tag}]"),
        form,
        scene_file,
        scene,
        sidecars,
        animation: None,
        buffer0: buffer0.clone(),
        names: names.clone(),
    };
    let pretty = |d: &Value| serde_json::to_vec_pretty(d).unwrap_or_default();
    let gltf_name = format!("{stem}.gltf");
    let mut out = Vec::new();
    // Buffers as data URIs.
    let mut embedded = doc.clone();
    for (i, data) in buffers.iter().enumerate() {
        if let Some(d) = data {
            embedded["buffers"][i]["uri"] = json!(formats::data_uri("application/octet-stream", d));
        }
    }
    if file.ends_with(".gltf") {
        out.push(seed(
            Form::Embedded,
            "embedded",
            file.to_string(),
            bytes.to_vec(),
            vec![],
        ));
    } else {
        out.push(seed(
            Form::Embedded,
            "embedded",
            gltf_name.clone(),
            pretty(&embedded),
            vec![],
        ));
    }
    // Buffers in sidecar files.
    let mut external = doc.clone();
    let mut sidecars = Vec::new();
    for (i, data) in buffers.iter().enumerate() {
        if let Some(d) = data {
            let name = format!("{stem}{i}.bin");
            external["buffers"][i]["uri"] = json!(name);
            sidecars.push((name, d.clone()));
        }
    }
    out.push(seed(
        Form::External,
        "external",
        gltf_name.clone(),
        pretty(&external),
        sidecars,
    ));
    // Buffer 0 in a GLB binary chunk.
    if file.ends_with(".glb") {
        out.push(seed(
            Form::Glb,
            "glb",
            file.to_string(),
            bytes.to_vec(),
            vec![],
        ));
    } else if let Some(Some(first)) = buffers.first() {
        let mut glb_doc = embedded.clone();
        if let Some(b) = glb_doc["buffers"][0].as_object_mut() {
            b.remove("uri");
        }
        let json = serde_json::to_vec(&glb_doc).unwrap_or_default();
        let glb = formats::glb_pack(&json, Some(first));
        out.push(seed(Form::Glb, "glb", format!("{stem}.glb"), glb, vec![]));
    }
    // A base-colour texture in a PNG beside the file.
    if textured && doc["materials"].as_array().is_some_and(|m| !m.is_empty()) {
        let mut t = embedded;
        let images = t["images"].as_array().map_or(0, Vec::len);
        let textures = t["textures"].as_array().map_or(0, Vec::len);
        push(&mut t, "images", json!({"uri": "texture.png"}));
        push(&mut t, "textures", json!({"source": images}));
        t["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": textures});
        out.push(seed(
            Form::Textured,
            "textured",
            gltf_name,
            pretty(&t),
            vec![("texture.png".to_string(), small_png.to_vec())],
        ));
    }
    out
}

/// Appends `item` to the top-level array `key` of `doc`, creating it if needed.
pub fn push(doc: &mut Value, key: &str, item: Value) {
    if !doc[key].is_array() {
        doc[key] = json!([]);
    }
    if let Some(a) = doc[key].as_array_mut() {
        a.push(item);
    }
}

/// Loads the corpus from the repository at `repo` and, if present, the glTF samples in
/// `samples`.
#[must_use]
pub fn load(repo: &Path, samples: Option<&Path>) -> Corpus {
    let small_png = formats::small_png(4, 4);
    let mut seeds = Vec::new();
    let mut skipped = Vec::new();
    let mut scenes = files(&repo.join("scenes"), ".gltf");
    scenes.extend(files(&repo.join("scenes"), ".glb"));
    for (name, bytes) in &scenes {
        let textured = name == "cornell-box.gltf";
        seeds.extend(scene_seeds(name, bytes, textured, &small_png));
    }
    // Animation files, each with the embedded (or GLB) form of its scene.
    for (anim, bytes) in files(&repo.join("animations"), ".json") {
        let Some((_, scene)) = ANIMATION_SCENES.iter().find(|(a, _)| *a == anim) else {
            skipped.push(format!("skipped: animations/{anim} (no known scene)"));
            continue;
        };
        let Some((_, scene_bytes)) = scenes.iter().find(|(n, _)| n == scene) else {
            skipped.push(format!(
                "skipped: animations/{anim} (scenes/{scene} missing)"
            ));
            continue;
        };
        let forms = scene_seeds(scene, scene_bytes, false, &small_png);
        let wanted = if scene.ends_with(".glb") {
            Form::Glb
        } else {
            Form::Embedded
        };
        if let Some(mut s) = forms.into_iter().find(|s| s.form == wanted) {
            s.name = format!("{anim} + {scene}");
            s.form = Form::Animation;
            s.animation = Some((anim, bytes));
            seeds.push(s);
        }
    }
    match samples {
        Some(dir) if dir.is_dir() => {
            for (name, bytes) in files(dir, ".gltf") {
                let textured = name == "Box.gltf";
                seeds.extend(scene_seeds(&name, &bytes, textured, &small_png));
            }
        }
        Some(dir) => skipped.push(format!(
            "skipped: glTF sample seeds ({} not found); using the repository's scenes and animations only",
            dir.display()
        )),
        None => {}
    }
    Corpus {
        seeds,
        skipped,
        small_png,
        bomb_png: formats::bomb_png(14_000, 14_000),
    }
}
