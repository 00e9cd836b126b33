//! glTF animations, summarised (counts and key-time range); playback lives elsewhere.

use super::{Ctx, label};
use crate::error::Result;

/// Summary of a file's animations.
pub(crate) struct AnimationSummary {
    /// Number of animations.
    pub animations: usize,
    /// Channels over all animations.
    pub channels: usize,
    /// Earliest and latest key time over every sampler input, seconds (`None` without
    /// animations).
    pub time_range: Option<[f32; 2]>,
}

/// Counts the animations and reads every sampler's input times.
pub(crate) fn summarise(ctx: &mut Ctx<'_>) -> Result<AnimationSummary> {
    let root = ctx.root;
    let mut range: Option<[f32; 2]> = None;
    for (ai, anim) in root.animations.iter().enumerate() {
        let name = label("animation", ai, anim.name.as_deref());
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
            for &t in &times {
                range = Some(match range {
                    None => [t, t],
                    Some([lo, hi]) => [lo.min(t), hi.max(t)],
                });
            }
        }
    }
    Ok(AnimationSummary {
        animations: root.animations.len(),
        channels: root.animations.iter().map(|a| a.channels.len()).sum(),
        time_range: range,
    })
}
