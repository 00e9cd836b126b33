//! Animation: keyframed changes of a [`Scene`] over time, from a glTF animation of the
//! scene's file or from an animation file (`animations/*.json`, see
//! docs/animation-format.md).
//!
//! An [`Animation`] is validated once, against the scene it will drive: names resolve,
//! key times are finite and strictly increasing, value counts match, every value is
//! finite. [`Animation::apply`] then cannot fail: it sets every driven property to its
//! value at a time `t` (seconds) and recomputes the world transforms below every moved
//! node. It depends only on the driven properties' keys and `t`, never on what was applied
//! before, so frames can be evaluated in any order and on any machine.
//!
//! What can be driven:
//! - node translation (metres), rotation (unit quaternion) and scale: the node's local
//!   transform, moving every instance, punctual light and camera below it;
//! - punctual light colour (linear RGB) and intensity (W·sr⁻¹ for point and spot lights,
//!   W·m⁻² for directional lights); the emission is `colour × intensity`;
//! - material base colour (linear RGB, clamped to [0, 1]);
//! - camera vertical field of view (radians).

mod curve;
mod file;
mod gltf;
mod target;

use std::path::Path;

use crate::error::{Error, Result};
use crate::scene::Scene;

use target::Track;

/// A validated animation of one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    name: String,
    tracks: Vec<Track>,
    time_range: [f32; 2],
    frame_rate: Option<f32>,
    warnings: Vec<String>,
}

/// Largest animation file read, bytes (256 MiB: millions of keys).
pub const MAX_ANIMATION_FILE_BYTES: u64 = 1 << 28;

impl Animation {
    /// Builds an animation from resolved tracks; two tracks driving the same property are
    /// an error (reported against `path`).
    fn new(
        path: &Path,
        name: String,
        tracks: Vec<Track>,
        time_range: [f32; 2],
        frame_rate: Option<f32>,
        warnings: Vec<String>,
    ) -> Result<Self> {
        for (i, a) in tracks.iter().enumerate() {
            if let Some(b) = tracks[..i]
                .iter()
                .find(|b| b.target.key() == a.target.key())
            {
                return Err(Error::Animation {
                    path: path.to_path_buf(),
                    what: format!("{} and {} drive the same property", b.label, a.label),
                });
            }
        }
        Ok(Animation {
            name,
            tracks,
            time_range,
            frame_rate,
            warnings,
        })
    }

    /// glTF animation `index` of the file `scene` was loaded from ([`Scene::animations`]),
    /// validated against the scene.
    ///
    /// Channels that drive morph-target weights, or nodes outside the loaded scene, are
    /// skipped with a warning ([`Animation::warnings`]).
    ///
    /// # Errors
    /// [`Error::Animation`] (naming the animation and channel) when `index` is out of
    /// range, the animation's data could not be decoded, key times are not finite and
    /// strictly increasing, the output count does not match the input count (× 3 for
    /// cubic splines), an output is not finite, a rotation key is zero, or two channels
    /// drive the same property.
    pub fn from_gltf(scene: &Scene, index: usize) -> Result<Animation> {
        gltf::from_gltf(scene, index)
    }

    /// Loads and validates the animation file at `path` against `scene`.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read; [`Error::Animation`] (naming the
    /// problem) for malformed JSON, a missing or non-positive `fps`, unknown node, light,
    /// material or camera names, unsorted or duplicate key times, values of the wrong
    /// length, non-finite values, or two tracks driving the same property.
    pub fn load_file(path: &Path, scene: &Scene) -> Result<Animation> {
        let animation_error = |what: String| Error::Animation {
            path: path.to_path_buf(),
            what,
        };
        // Only a regular file is read (a FIFO would block, a device never end), and only
        // up to a size no animation file needs.
        let bytes = crate::load::read_regular_file(path, MAX_ANIMATION_FILE_BYTES).map_err(
            |e| match e {
                crate::load::ReadError::Io(source) => Error::Io {
                    path: path.to_path_buf(),
                    source,
                },
                other => animation_error(format!("cannot read the file: {other}")),
            },
        )?;
        let text = String::from_utf8(bytes)
            .map_err(|e| animation_error(format!("the file is not UTF-8 text: {e}")))?;
        Animation::from_json(&text, path, scene)
    }

    /// Parses and validates animation-file text; `path` names it in error messages.
    ///
    /// # Errors
    /// As [`Animation::load_file`], without the I/O error.
    pub fn from_json(text: &str, path: &Path, scene: &Scene) -> Result<Animation> {
        file::from_json(text, path, scene)
    }

    /// The animation's name: the glTF animation name, or the file's `name` (else its
    /// file stem).
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Start and end time, seconds. glTF animations span their key times; files span
    /// 0 to `duration` (default: the last key time).
    #[must_use]
    pub fn time_range(&self) -> [f32; 2] {
        self.time_range
    }

    /// Frames per second, if the animation gives one (files do, glTF animations do not).
    #[must_use]
    pub fn frame_rate(&self) -> Option<f32> {
        self.frame_rate
    }

    /// Number of frames at [`Animation::frame_rate`] that cover the time range, both ends
    /// included: frame n is at [`Animation::frame_time`]`(n)`. `None` without a frame
    /// rate.
    #[must_use]
    pub fn frame_count(&self) -> Option<u32> {
        let fps = f64::from(self.frame_rate?);
        let span = f64::from(self.time_range[1] - self.time_range[0]);
        // A hair of slack so that a duration of exactly k frames includes frame k.
        Some(((span * fps + 1e-6).floor() as u32).saturating_add(1))
    }

    /// Time of frame `frame`, seconds: start + frame / fps, computed in double precision
    /// so that every machine gets the same time for the same frame. `None` without a
    /// frame rate.
    #[must_use]
    pub fn frame_time(&self, frame: u32) -> Option<f32> {
        let fps = f64::from(self.frame_rate?);
        Some((f64::from(self.time_range[0]) + f64::from(frame) / fps) as f32)
    }

    /// True when the animation can move or zoom a camera of `scene` (the scene it was
    /// built for): it drives a camera's field of view, or the transform of a node that
    /// places a camera or is an ancestor of one. A function of the animation and the
    /// scene alone, not of the frames played.
    #[must_use]
    pub fn moves_camera(&self, scene: &Scene) -> bool {
        let nodes = &scene.graph.nodes;
        // Node occurrences that place a camera or have a descendant that does (parents
        // come before their children).
        let mut holds_camera: Vec<bool> = nodes.iter().map(|n| !n.cameras.is_empty()).collect();
        for i in (0..nodes.len()).rev() {
            if holds_camera[i]
                && let Some(p) = nodes[i].parent
            {
                holds_camera[p] = true;
            }
        }
        self.tracks.iter().any(|t| match &t.target {
            target::Target::CameraYfov(_) => true,
            target::Target::Translation(n)
            | target::Target::Rotation(n)
            | target::Target::Scale(n) => n
                .iter()
                .any(|&i| holds_camera.get(i).copied().unwrap_or(false)),
            _ => false,
        })
    }

    /// Number of animated properties.
    #[must_use]
    pub fn track_count(&self) -> usize {
        self.tracks.len()
    }

    /// Non-fatal problems found while building the animation (skipped channels).
    #[must_use]
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Sets every property this animation drives to its value at time `t` (seconds),
    /// recomputing world transforms of affected instances, lights and cameras.
    ///
    /// Before the first key and after the last the end values hold. The result depends
    /// only on `scene`'s undriven properties and `t`: applying frame 57 to a fresh copy
    /// of the rest scene gives exactly what applying frames 0..57 in turn gives.
    /// `scene` must be the scene the animation was built against (or a copy of it).
    pub fn apply(&self, scene: &mut Scene, t: f32) {
        let mut moved = false;
        for track in &self.tracks {
            track.write(scene, t);
            moved |= track.target.moves_nodes();
        }
        if moved {
            scene.update_world_transforms();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Affine3A, Mat4, Quat, Vec3};
    use crate::scene::{Instance, LocalTransform, Mesh, SceneGraph, SceneNode};
    use std::path::PathBuf;

    /// A parent node with a child instance one metre along the parent's +X.
    fn parent_and_child() -> Scene {
        let node = |name: &str, gltf_index, parent, x: f32| SceneNode {
            name: name.into(),
            gltf_index,
            parent,
            local: LocalTransform::Trs {
                translation: Vec3::new(x, 0.0, 0.0),
                rotation: Quat::IDENTITY,
                scale: Vec3::ONE,
            },
            world: Mat4::IDENTITY,
            instances: Vec::new(),
            lights: Vec::new(),
            cameras: Vec::new(),
        };
        let mut child = node("child", 1, Some(0), 1.0);
        child.instances.push(0);
        let mut scene = Scene {
            meshes: vec![Mesh::default()],
            instances: vec![Instance::new("child".into(), 1, 0, Affine3A::IDENTITY)],
            graph: SceneGraph {
                nodes: vec![node("parent", 0, None, 0.0), child],
                lights: Vec::new(),
            },
            ..Default::default()
        };
        scene.update_world_transforms();
        scene
    }

    #[test]
    fn animating_a_parent_moves_the_child_instance() {
        let mut scene = parent_and_child();
        let origin = |s: &Scene| Vec3::from(s.instances[0].world_from_object.translation);
        assert!(origin(&scene).abs_diff_eq(Vec3::X, 1e-6));
        let json = r#"{"fps": 10, "nodes": {"parent": {
            "rotation": {"keys": [{"time": 0, "value": [0, 0, 0, 1]},
                                  {"time": 1, "value": [0, 0.7071068, 0, 0.7071068]}]},
            "translation": {"interpolation": "step",
                            "keys": [{"time": 0, "value": [0, 2, 0]}]}}}}"#;
        let anim = Animation::from_json(json, &PathBuf::from("t.json"), &scene).unwrap();
        anim.apply(&mut scene, 1.0);
        // +90° about Y takes the child's +X offset to −Z; the parent sits at y = 2.
        assert!(
            origin(&scene).abs_diff_eq(Vec3::new(0.0, 2.0, -1.0), 1e-6),
            "{}",
            origin(&scene)
        );
        anim.apply(&mut scene, 0.5);
        let p = origin(&scene);
        assert!((p.y - 2.0).abs() < 1e-6 && (p.x.hypot(p.z) - 1.0).abs() < 1e-6);
        assert!(
            (p.z.atan2(p.x) + std::f32::consts::FRAC_PI_4).abs() < 1e-5,
            "{p}"
        );
    }
}
