//! glTF animations ([`crate::scene::StoredAnimation`]) turned into validated tracks.

use std::path::PathBuf;

use super::Animation;
use super::curve::Curve;
use super::target::{Target, Track};
use crate::error::{Error, Result};
use crate::scene::{ChannelPath, Scene};

/// Validates glTF animation `index` of `scene`'s file against the scene.
pub(crate) fn from_gltf(scene: &Scene, index: usize) -> Result<Animation> {
    let path = PathBuf::from(&scene.info.file);
    let err = |what: String| Error::Animation {
        path: path.clone(),
        what,
    };
    let count = scene.animations.len();
    let stored = scene.animations.get(index).ok_or_else(|| {
        err(format!(
            "animation {index} does not exist (the file has {count} animation{})",
            if count == 1 { "" } else { "s" }
        ))
    })?;
    if let Some(problem) = &stored.problem {
        return Err(err(problem.clone()));
    }
    let name = format!("animation {index} (`{}`)", stored.name);
    let mut tracks = Vec::with_capacity(stored.channels.len());
    let mut warnings = Vec::new();
    for (ci, ch) in stored.channels.iter().enumerate() {
        let nodes: Vec<usize> = scene.graph.occurrences(ch.node).collect();
        let node = nodes.first().map_or_else(
            || format!("node {}", ch.node),
            |&n| format!("node {} (`{}`)", ch.node, scene.graph.nodes[n].name),
        );
        let what = format!("{name} channel {ci} ({node} {})", ch.path.name());
        let target = match ch.path {
            ChannelPath::Translation => Target::Translation(nodes),
            ChannelPath::Rotation => Target::Rotation(nodes),
            ChannelPath::Scale => Target::Scale(nodes),
            ChannelPath::Weights => {
                warnings.push(format!(
                    "{what}: morph-target weights are not animated; channel skipped"
                ));
                continue;
            }
        };
        // Validate the keys, whether or not the node is in the loaded scene.
        let width = target.width();
        if ch.components != width {
            return Err(err(format!(
                "{what}: output has {} components per element, expected {width}",
                ch.components
            )));
        }
        let mut curve = Curve::new(ch.interpolation, ch.times.clone(), ch.values.clone(), width)
            .map_err(|m| err(format!("{what}: {m}")))?;
        if ch.path == ChannelPath::Rotation {
            curve
                .normalize_rotation_keys()
                .map_err(|m| err(format!("{what}: {m}")))?;
        }
        if matches!(&target, Target::Translation(n) | Target::Rotation(n) | Target::Scale(n) if n.is_empty())
        {
            warnings.push(format!(
                "{what}: the node is not in the loaded scene; channel skipped"
            ));
            continue;
        }
        tracks.push(Track {
            label: what,
            target,
            curve,
        });
    }
    let time_range = tracks
        .iter()
        .map(|t| t.curve.time_range())
        .reduce(|a, b| [a[0].min(b[0]), a[1].max(b[1])])
        .unwrap_or([0.0; 2]);
    Animation::new(
        &path,
        stored.name.clone(),
        tracks,
        time_range,
        None,
        warnings,
    )
}
