//! glTF animations: every channel's key times and outputs decoded into
//! [`StoredAnimation`]s, and a summary (counts and key-time range). Validation of the keys
//! and playback live in `crate::anim`.

use gltf::json;
use gltf::json::animation::{Interpolation as GltfInterpolation, Property};
use gltf::json::validation::Checked;

use super::{Ctx, label};
use crate::error::Result;
use crate::scene::{ChannelPath, Interpolation, StoredAnimation, StoredChannel};

/// Summary of a file's animations.
pub(crate) struct AnimationSummary {
    /// Number of animations.
    pub animations: usize,
    /// Channels over all animations.
    pub channels: usize,
    /// Earliest and latest key time over every sampler input, seconds (`None` without
    /// animations).
    pub time_range: Option<[f32; 2]>,
    /// Every animation's decoded channels.
    pub stored: Vec<StoredAnimation>,
}

/// Counts the animations, reads every sampler's input times and decodes the channels.
pub(crate) fn summarise(ctx: &mut Ctx<'_>) -> Result<AnimationSummary> {
    let root = ctx.root;
    let mut range: Option<[f32; 2]> = None;
    let mut stored = Vec::with_capacity(root.animations.len());
    for (ai, anim) in root.animations.iter().enumerate() {
        let name = label("animation", ai, anim.name.as_deref());
        let mut inputs = Vec::with_capacity(anim.samplers.len());
        for (si, sampler) in anim.samplers.iter().enumerate() {
            let what = format!("input of {name} sampler {si}");
            let times = ctx.buffers.read_scalar(sampler.input.value(), &what)?;
            if times.iter().any(|t| !t.is_finite()) {
                return Err(ctx.invalid(format!("{what}: non-finite key time")));
            }
            if times.windows(2).any(|w| w[1] < w[0]) {
                ctx.warnings
                    .push(format!("{what}: key times are not increasing"));
            }
            if let Some(&t) = times.first().filter(|&&t| t < 0.0) {
                ctx.warnings.push(format!(
                    "{what}: the first key time is {t} s; glTF requires times ≥ 0 (played as given)"
                ));
            }
            for &t in &times {
                range = Some(match range {
                    None => [t, t],
                    Some([lo, hi]) => [lo.min(t), hi.max(t)],
                });
            }
            inputs.push(times);
        }
        let decoded = decode(ctx, anim, &name, inputs);
        let (channels, problem) = match decoded {
            Ok(channels) => (channels, None),
            Err(problem) => {
                ctx.warnings
                    .push(format!("{problem} (the animation cannot be played)"));
                (Vec::new(), Some(problem))
            }
        };
        stored.push(StoredAnimation {
            name: anim
                .name
                .clone()
                .unwrap_or_else(|| format!("animation_{ai}")),
            channels,
            problem,
        });
    }
    Ok(AnimationSummary {
        animations: root.animations.len(),
        channels: root.animations.iter().map(|a| a.channels.len()).sum(),
        time_range: range,
        stored,
    })
}

/// Decodes the channels of `anim` (called `name` in messages) given its samplers' key
/// times; a problem is returned as a message naming the channel.
fn decode(
    ctx: &Ctx<'_>,
    anim: &json::Animation,
    name: &str,
    mut inputs: Vec<Vec<f32>>,
) -> std::result::Result<Vec<StoredChannel>, String> {
    let mut channels = Vec::with_capacity(anim.channels.len());
    for (ci, channel) in anim.channels.iter().enumerate() {
        let what = format!("{name} channel {ci}");
        let si = channel.sampler.value();
        let sampler = anim
            .samplers
            .get(si)
            .ok_or_else(|| format!("{what}: sampler {si} does not exist"))?;
        let node = channel.target.node.value();
        if node >= ctx.root.nodes.len() {
            return Err(format!(
                "{what}: targets node {node}, which does not exist (the file has {} nodes)",
                ctx.root.nodes.len()
            ));
        }
        let path = match channel.target.path {
            Checked::Valid(Property::Translation) => ChannelPath::Translation,
            Checked::Valid(Property::Rotation) => ChannelPath::Rotation,
            Checked::Valid(Property::Scale) => ChannelPath::Scale,
            Checked::Valid(Property::MorphTargetWeights) => ChannelPath::Weights,
            Checked::Invalid => return Err(format!("{what}: invalid target path")),
        };
        let interpolation = match sampler.interpolation {
            Checked::Valid(GltfInterpolation::Linear) => Interpolation::Linear,
            Checked::Valid(GltfInterpolation::Step) => Interpolation::Step,
            Checked::Valid(GltfInterpolation::CubicSpline) => Interpolation::CubicSpline,
            Checked::Invalid => return Err(format!("{what}: invalid sampler interpolation")),
        };
        let output = format!("output of {what}");
        let (values, components) = ctx
            .buffers
            .read_floats(sampler.output.value(), &output)
            .map_err(|e| strip_path(&e.to_string(), ctx))?;
        // Samplers may be shared; the last channel using one takes its times.
        let times = if anim.channels[ci + 1..]
            .iter()
            .any(|c| c.sampler.value() == si)
        {
            inputs.get(si).cloned().unwrap_or_default()
        } else {
            inputs.get_mut(si).map(std::mem::take).unwrap_or_default()
        };
        channels.push(StoredChannel {
            node: channel.target.node.value(),
            path,
            interpolation,
            times,
            values,
            components,
        });
    }
    Ok(channels)
}

/// An error message without the file name in front (the player adds it back).
fn strip_path(message: &str, ctx: &Ctx<'_>) -> String {
    let prefix = format!("{}: ", ctx.path.display());
    message.strip_prefix(&prefix).unwrap_or(message).to_owned()
}
