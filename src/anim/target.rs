//! What a track drives, how names in an animation resolve to parts of a scene, and how a
//! sampled value is written into the scene.

use crate::color::Rgb;
use crate::math::{Quat, Vec3};
use crate::scene::{LocalTransform, Scene};

use super::curve::Curve;

/// Smallest |scale factor| an animation sets: a scale key through zero would make the
/// instance transform singular, which the renderer cannot invert.
pub(crate) const MIN_SCALE: f32 = 1e-4;

/// Smallest and largest vertical field of view an animation sets, radians.
const YFOV_RANGE: [f32; 2] = [1e-3, std::f32::consts::PI - 1e-3];

/// The property a track drives.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Target {
    /// Local translation (metres) of these node occurrences.
    Translation(Vec<usize>),
    /// Local rotation of these node occurrences.
    Rotation(Vec<usize>),
    /// Local scale of these node occurrences.
    Scale(Vec<usize>),
    /// Colour (linear RGB) of these punctual lights.
    LightColor(Vec<usize>),
    /// Intensity (W·sr⁻¹, or W·m⁻² for directional lights) of these punctual lights.
    LightIntensity(Vec<usize>),
    /// Base colour of these materials.
    BaseColor(Vec<usize>),
    /// Vertical field of view (radians) of this camera.
    CameraYfov(usize),
}

impl Target {
    /// Numbers per key of the driven value.
    pub(crate) fn width(&self) -> usize {
        match self {
            Target::Rotation(_) => 4,
            Target::Translation(_)
            | Target::Scale(_)
            | Target::LightColor(_)
            | Target::BaseColor(_) => 3,
            Target::LightIntensity(_) | Target::CameraYfov(_) => 1,
        }
    }

    /// True when the value moves nodes (world transforms must be recomputed).
    pub(crate) fn moves_nodes(&self) -> bool {
        matches!(
            self,
            Target::Translation(_) | Target::Rotation(_) | Target::Scale(_)
        )
    }

    /// A key identifying the driven property, to detect two tracks driving one thing.
    pub(crate) fn key(&self) -> (u8, Vec<usize>) {
        match self {
            Target::Translation(v) => (0, v.clone()),
            Target::Rotation(v) => (1, v.clone()),
            Target::Scale(v) => (2, v.clone()),
            Target::LightColor(v) => (3, v.clone()),
            Target::LightIntensity(v) => (4, v.clone()),
            Target::BaseColor(v) => (5, v.clone()),
            Target::CameraYfov(c) => (6, vec![*c]),
        }
    }
}

/// One animated property: its keys and what it drives.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Track {
    /// The property, for messages ("node `short_block` translation").
    pub label: String,
    /// What the track drives.
    pub target: Target,
    /// The keys; rotation curves have unit key values.
    pub curve: Curve,
}

impl Track {
    /// Writes the value at time `t` (seconds) into `scene`. Derived state (world
    /// transforms) is left to the caller.
    pub(crate) fn write(&self, scene: &mut Scene, t: f32) {
        match &self.target {
            Target::Translation(nodes) => {
                let v = vec3(self.curve.sample(t));
                set_trs(scene, nodes, |trs| trs.0 = v);
            }
            Target::Rotation(nodes) => {
                let q = self.curve.sample_rotation(t);
                set_trs(scene, nodes, |trs| trs.1 = q);
            }
            Target::Scale(nodes) => {
                let s = vec3(self.curve.sample(t)).map(|c| {
                    if c.abs() < MIN_SCALE {
                        MIN_SCALE.copysign(c)
                    } else {
                        c
                    }
                });
                set_trs(scene, nodes, |trs| trs.2 = s);
            }
            Target::LightColor(lights) => {
                let c = rgb(self.curve.sample(t)).map(|x| x.max(0.0));
                for &l in lights {
                    scene.graph.lights[l].color = c;
                    let e = scene.graph.lights[l].emission();
                    scene.punctual_lights[l].set_emission(e);
                }
            }
            Target::LightIntensity(lights) => {
                let k = self.curve.sample(t)[0].max(0.0);
                for &l in lights {
                    scene.graph.lights[l].intensity = k;
                    let e = scene.graph.lights[l].emission();
                    scene.punctual_lights[l].set_emission(e);
                }
            }
            Target::BaseColor(materials) => {
                let c = rgb(self.curve.sample(t)).map(|x| x.clamp(0.0, 1.0));
                for &m in materials {
                    scene.materials[m].base_color = c;
                }
            }
            Target::CameraYfov(c) => {
                let y = self.curve.sample(t)[0].clamp(YFOV_RANGE[0], YFOV_RANGE[1]);
                scene.cameras[*c].yfov = y;
            }
        }
    }
}

fn vec3(v: [f32; 4]) -> Vec3 {
    Vec3::new(v[0], v[1], v[2])
}

fn rgb(v: [f32; 4]) -> Rgb {
    Rgb::new(v[0], v[1], v[2])
}

/// Replaces one component of the local TRS of every node in `nodes` (a matrix transform
/// is decomposed first).
fn set_trs(scene: &mut Scene, nodes: &[usize], f: impl Fn(&mut (Vec3, Quat, Vec3))) {
    for &n in nodes {
        let node = &mut scene.graph.nodes[n];
        let mut trs = node.local.to_trs();
        f(&mut trs);
        node.local = LocalTransform::Trs {
            translation: trs.0,
            rotation: trs.1,
            scale: trs.2,
        };
    }
}

/// Most known names quoted in an "unknown name" message.
const MAX_LISTED: usize = 40;

/// "known nodes: a, b, c" for an error message (distinct names, in scene order).
fn known(kind: &str, names: impl Iterator<Item = String>) -> String {
    let mut seen: Vec<String> = Vec::new();
    for n in names {
        if !seen.contains(&n) {
            seen.push(n);
        }
    }
    if seen.is_empty() {
        return format!("the scene has no {kind}");
    }
    let more = seen.len().saturating_sub(MAX_LISTED);
    seen.truncate(MAX_LISTED);
    let list = seen
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ");
    if more > 0 {
        format!("known {kind}: {list} and {more} more")
    } else {
        format!("known {kind}: {list}")
    }
}

/// Every occurrence of the glTF node called `name`. Errors: no such node (listing the
/// known ones), or two different glTF nodes with that name.
pub(crate) fn nodes_named(scene: &Scene, name: &str) -> Result<Vec<usize>, String> {
    let nodes = &scene.graph.nodes;
    let Some(first) = nodes.iter().find(|n| n.name == name) else {
        return Err(format!(
            "unknown node `{name}` ({})",
            known("nodes", nodes.iter().map(|n| n.name.clone()))
        ));
    };
    if let Some(other) = nodes
        .iter()
        .find(|n| n.name == name && n.gltf_index != first.gltf_index)
    {
        return Err(format!(
            "node name `{name}` is ambiguous: glTF nodes {} and {} are both called that",
            first.gltf_index, other.gltf_index
        ));
    }
    Ok(scene.graph.occurrences(first.gltf_index).collect())
}

/// Every punctual light placed by a node called `name`.
pub(crate) fn lights_named(scene: &Scene, name: &str) -> Result<Vec<usize>, String> {
    let found: Vec<usize> = (0..scene.punctual_lights.len())
        .filter(|&i| scene.punctual_lights[i].name() == name)
        .collect();
    if found.is_empty() {
        let area = scene
            .materials
            .iter()
            .any(|m| m.is_emissive() && m.name == name)
            || scene.graph.nodes.iter().any(|n| n.name == name);
        let hint = if area {
            "; emissive surfaces are not punctual lights: animate their node or material"
        } else {
            ""
        };
        return Err(format!(
            "unknown light `{name}` ({}{hint})",
            known(
                "lights",
                scene.punctual_lights.iter().map(|l| l.name().to_owned())
            )
        ));
    }
    if scene.graph.lights.len() != scene.punctual_lights.len() {
        return Err(format!(
            "light `{name}`: the scene keeps no colour and intensity for its lights"
        ));
    }
    Ok(found)
}

/// Every material called `name`.
pub(crate) fn materials_named(scene: &Scene, name: &str) -> Result<Vec<usize>, String> {
    let found: Vec<usize> = (0..scene.materials.len())
        .filter(|&i| scene.materials[i].name == name)
        .collect();
    if found.is_empty() {
        return Err(format!(
            "unknown material `{name}` ({})",
            known("materials", scene.materials.iter().map(|m| m.name.clone()))
        ));
    }
    Ok(found)
}

/// The occurrences of the glTF node that places camera `index`.
pub(crate) fn camera_nodes(scene: &Scene, index: usize) -> Result<Vec<usize>, String> {
    if index >= scene.cameras.len() {
        return Err(format!(
            "camera {index} does not exist (the scene has {} perspective camera{})",
            scene.cameras.len(),
            if scene.cameras.len() == 1 { "" } else { "s" }
        ));
    }
    let node = scene
        .graph
        .nodes
        .iter()
        .find(|n| n.cameras.contains(&index))
        .ok_or_else(|| format!("camera {index} is not placed by any node"))?;
    Ok(scene.graph.occurrences(node.gltf_index).collect())
}

/// The camera placed by the node called `name`.
pub(crate) fn camera_named(scene: &Scene, name: &str) -> Result<usize, String> {
    let nodes = nodes_named(scene, name)?;
    nodes
        .iter()
        .find_map(|&n| scene.graph.nodes[n].cameras.first().copied())
        .ok_or_else(|| {
            let with: Vec<String> = scene
                .graph
                .nodes
                .iter()
                .filter(|n| !n.cameras.is_empty())
                .map(|n| n.name.clone())
                .collect();
            format!(
                "node `{name}` holds no perspective camera ({})",
                known("camera nodes", with.into_iter())
            )
        })
}
