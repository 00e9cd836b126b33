//! Animation files (`animations/*.json`, schema in docs/animation-format.md): parsed with
//! serde_json, then resolved against a scene and validated.

use std::collections::BTreeMap;
use std::fmt;
use std::marker::PhantomData;
use std::path::Path;

use serde::Deserialize;
use serde::de::{Error as _, MapAccess, Visitor};

use super::Animation;
use super::curve::Curve;
use super::target::{
    Target, Track, camera_named, camera_nodes, lights_named, materials_named, nodes_named,
};
use crate::error::{Error, Result};
use crate::scene::{Interpolation, Scene};

/// The whole file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AnimationFile {
    /// Free text for people; ignored.
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
    #[serde(default)]
    name: Option<String>,
    /// Frames per second.
    fps: f64,
    /// Length, seconds (default: the last key time).
    #[serde(default)]
    duration: Option<f64>,
    #[serde(default, deserialize_with = "unique_keys")]
    nodes: BTreeMap<String, NodeTracks>,
    #[serde(default, deserialize_with = "unique_keys")]
    lights: BTreeMap<String, LightTracks>,
    #[serde(default, deserialize_with = "unique_keys")]
    materials: BTreeMap<String, MaterialTracks>,
    #[serde(default)]
    camera: Option<CameraTracks>,
}

/// Deserializes a JSON object of named tracks, refusing a name given twice (serde_json
/// would keep the last one and silently drop the first's tracks).
fn unique_keys<'de, D, T>(d: D) -> std::result::Result<BTreeMap<String, T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    struct Named<T>(PhantomData<T>);
    impl<'de, T: Deserialize<'de>> Visitor<'de> for Named<T> {
        type Value = BTreeMap<String, T>;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("an object of tracks by name")
        }
        fn visit_map<A: MapAccess<'de>>(
            self,
            mut map: A,
        ) -> std::result::Result<Self::Value, A::Error> {
            let mut out = BTreeMap::new();
            while let Some((name, tracks)) = map.next_entry::<String, T>()? {
                if out.contains_key(&name) {
                    return Err(A::Error::custom(format!("{name:?} is given twice")));
                }
                out.insert(name, tracks);
            }
            Ok(out)
        }
    }
    d.deserialize_map(Named(PhantomData))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeTracks {
    #[serde(default)]
    translation: Option<TrackDoc>,
    #[serde(default)]
    rotation: Option<TrackDoc>,
    #[serde(default)]
    scale: Option<TrackDoc>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LightTracks {
    #[serde(default)]
    color: Option<TrackDoc>,
    #[serde(default)]
    intensity: Option<TrackDoc>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialTracks {
    #[serde(default)]
    base_color: Option<TrackDoc>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraTracks {
    /// The camera's node name.
    #[serde(default)]
    node: Option<String>,
    /// Index into the scene's cameras (default 0 when `node` is absent).
    #[serde(default)]
    index: Option<usize>,
    #[serde(default)]
    translation: Option<TrackDoc>,
    #[serde(default)]
    rotation: Option<TrackDoc>,
    #[serde(default)]
    yfov: Option<TrackDoc>,
}

#[derive(Deserialize, Default, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum InterpolationDoc {
    #[default]
    #[serde(alias = "LINEAR")]
    Linear,
    #[serde(alias = "STEP")]
    Step,
    #[serde(alias = "CUBICSPLINE")]
    Cubicspline,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrackDoc {
    #[serde(default)]
    interpolation: InterpolationDoc,
    keys: Vec<KeyDoc>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct KeyDoc {
    /// Seconds.
    time: f64,
    value: ValueDoc,
    #[serde(default)]
    in_tangent: Option<ValueDoc>,
    #[serde(default)]
    out_tangent: Option<ValueDoc>,
}

/// A number, or a list of numbers.
enum ValueDoc {
    Number(f64),
    List(Vec<f64>),
}

/// By hand rather than `untagged`, whose error names the Rust type instead of saying what
/// a value must be.
impl<'de> Deserialize<'de> for ValueDoc {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = ValueDoc;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a key value: a number or a list of numbers")
            }
            fn visit_f64<E>(self, v: f64) -> std::result::Result<ValueDoc, E> {
                Ok(ValueDoc::Number(v))
            }
            fn visit_i64<E>(self, v: i64) -> std::result::Result<ValueDoc, E> {
                Ok(ValueDoc::Number(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> std::result::Result<ValueDoc, E> {
                Ok(ValueDoc::Number(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<ValueDoc, A::Error> {
                let mut v = Vec::with_capacity(seq.size_hint().unwrap_or(4));
                while let Some(x) = seq.next_element::<ValueDoc>()? {
                    match x {
                        ValueDoc::Number(x) => v.push(x),
                        ValueDoc::List(_) => {
                            return Err(serde::de::Error::custom(
                                "a key value's list holds numbers, not lists",
                            ));
                        }
                    }
                }
                Ok(ValueDoc::List(v))
            }
        }
        d.deserialize_any(Visitor)
    }
}

impl ValueDoc {
    fn numbers(&self) -> &[f64] {
        match self {
            ValueDoc::Number(x) => std::slice::from_ref(x),
            ValueDoc::List(v) => v,
        }
    }
}

/// Builds a node target from the node occurrences it drives.
type MakeTarget = fn(Vec<usize>) -> Target;

/// What a value's numbers mean, for messages.
fn components(target: &Target) -> &'static str {
    match target {
        Target::Translation(_) | Target::Scale(_) => "x, y, z",
        Target::Rotation(_) => "a quaternion x, y, z, w",
        Target::LightColor(_) | Target::BaseColor(_) => "r, g, b",
        Target::LightIntensity(_) => "one intensity",
        Target::CameraYfov(_) => "one angle in radians",
    }
}

/// `x` in single precision, if finite there.
fn finite_f32(x: f64) -> Option<f32> {
    let y = x as f32;
    y.is_finite().then_some(y)
}

/// Converts one track's keys into a validated curve for `target`.
fn curve(doc: &TrackDoc, target: &Target) -> std::result::Result<Curve, String> {
    let width = target.width();
    let interpolation = match doc.interpolation {
        InterpolationDoc::Linear => Interpolation::Linear,
        InterpolationDoc::Step => Interpolation::Step,
        InterpolationDoc::Cubicspline => Interpolation::CubicSpline,
    };
    let cubic = interpolation == Interpolation::CubicSpline;
    let mut times = Vec::with_capacity(doc.keys.len());
    let mut values = Vec::with_capacity(doc.keys.len() * width * if cubic { 3 } else { 1 });
    for (k, key) in doc.keys.iter().enumerate() {
        times.push(finite_f32(key.time).ok_or_else(|| {
            format!(
                "key {k}: time {} is not a finite number of seconds",
                key.time
            )
        })?);
        // Read one value (or tangent) of `width` finite numbers.
        let mut push = |what: &str, v: Option<&ValueDoc>| -> std::result::Result<(), String> {
            let Some(v) = v else {
                values.extend(std::iter::repeat_n(0.0, width));
                return Ok(());
            };
            let n = v.numbers();
            if n.len() != width {
                return Err(format!(
                    "key {k}: {what} has {} number{}, expected {width} ({})",
                    n.len(),
                    if n.len() == 1 { "" } else { "s" },
                    components(target)
                ));
            }
            for &x in n {
                values.push(finite_f32(x).ok_or_else(|| {
                    format!("key {k}: {what} {x} is not finite (in single precision)")
                })?);
            }
            Ok(())
        };
        if cubic {
            push("in_tangent", key.in_tangent.as_ref())?;
            push("value", Some(&key.value))?;
            push("out_tangent", key.out_tangent.as_ref())?;
        } else {
            if key.in_tangent.is_some() || key.out_tangent.is_some() {
                return Err(format!(
                    "key {k}: tangents are only used with \"interpolation\": \"cubicspline\""
                ));
            }
            push("value", Some(&key.value))?;
        }
    }
    let mut c = Curve::new(interpolation, times, values, width)?;
    if matches!(target, Target::Rotation(_)) {
        c.normalize_rotation_keys()?;
    }
    Ok(c)
}

/// Parses `text` (the content of `path`) and resolves it against `scene`.
pub(crate) fn from_json(text: &str, path: &Path, scene: &Scene) -> Result<Animation> {
    let err = |what: String| Error::Animation {
        path: path.to_path_buf(),
        what,
    };
    // A byte-order mark, as some editors write, is not JSON.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let doc: AnimationFile =
        serde_json::from_str(text).map_err(|e| err(format!("malformed animation file: {e}")))?;
    // Check the frame rate and duration.
    let fps = finite_f32(doc.fps)
        .filter(|&f| f > 0.0)
        .ok_or_else(|| err(format!("fps must be a positive number, got {}", doc.fps)))?;
    let duration = match doc.duration {
        None => None,
        Some(d) => Some(finite_f32(d).filter(|&d| d > 0.0).ok_or_else(|| {
            err(format!(
                "duration must be a positive number of seconds, got {d}"
            ))
        })?),
    };
    // Resolve every track's target, then its keys.
    let mut tracks = Vec::new();
    let mut add = |label: String, target: Target, doc: &TrackDoc| -> Result<()> {
        let curve = curve(doc, &target).map_err(|m| err(format!("{label}: {m}")))?;
        tracks.push(Track {
            label,
            target,
            curve,
        });
        Ok(())
    };
    // A name is checked even when it carries no track, so typos never pass silently.
    for (name, t) in &doc.nodes {
        let nodes = nodes_named(scene, name).map_err(|m| err(format!("nodes.{name}: {m}")))?;
        let props: [(&str, &Option<TrackDoc>, MakeTarget); 3] = [
            ("translation", &t.translation, Target::Translation),
            ("rotation", &t.rotation, Target::Rotation),
            ("scale", &t.scale, Target::Scale),
        ];
        for (prop, track, make) in props {
            if let Some(track) = track {
                add(format!("nodes.{name}.{prop}"), make(nodes.clone()), track)?;
            }
        }
    }
    for (name, t) in &doc.lights {
        let lights = lights_named(scene, name).map_err(|m| err(format!("lights.{name}: {m}")))?;
        if let Some(track) = &t.color {
            let target = Target::LightColor(lights.clone());
            add(format!("lights.{name}.color"), target, track)?;
        }
        if let Some(track) = &t.intensity {
            let target = Target::LightIntensity(lights);
            add(format!("lights.{name}.intensity"), target, track)?;
        }
    }
    for (name, t) in &doc.materials {
        let materials =
            materials_named(scene, name).map_err(|m| err(format!("materials.{name}: {m}")))?;
        if let Some(track) = &t.base_color {
            let target = Target::BaseColor(materials);
            add(format!("materials.{name}.base_color"), target, track)?;
        }
    }
    if let Some(cam) = &doc.camera {
        // Find the camera and the node that places it.
        let resolved = match (&cam.node, cam.index) {
            (Some(_), Some(_)) => Err("give the camera by `node` or by `index`, not both".into()),
            (Some(name), None) => {
                camera_named(scene, name).and_then(|c| Ok((c, camera_nodes(scene, c)?)))
            }
            (None, index) => {
                let c = index.unwrap_or(0);
                camera_nodes(scene, c).map(|n| (c, n))
            }
        };
        let (camera, nodes) = resolved.map_err(|m: String| err(format!("camera: {m}")))?;
        if let Some(track) = &cam.translation {
            let target = Target::Translation(nodes.clone());
            add("camera.translation".into(), target, track)?;
        }
        if let Some(track) = &cam.rotation {
            add("camera.rotation".into(), Target::Rotation(nodes), track)?;
        }
        if let Some(track) = &cam.yfov {
            add("camera.yfov".into(), Target::CameraYfov(camera), track)?;
        }
    }
    // Span 0 to the duration, or to the last key.
    let end = duration.unwrap_or_else(|| {
        tracks
            .iter()
            .map(|t| t.curve.time_range()[1])
            .fold(0.0, f32::max)
    });
    let name = doc.name.unwrap_or_else(|| {
        path.file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned())
    });
    Animation::new(path, name, tracks, [0.0, end], Some(fps), Vec::new())
}
