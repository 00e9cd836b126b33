//! Frames of an animation for `animate` and `bench update`: the animation to play, its
//! frame rate and range, output file patterns, and moving an engine to a frame's pose.

use std::path::{Component, Path, PathBuf};

use anyhow::Context;

use raymap::anim::Animation;
use raymap::dynamic::changes::{same_light, same_material, same_transform};
use raymap::engine::Engine;
use raymap::scene::Scene;

use super::usage::usage_bail;

/// A half-open frame range `A..B` (`A..` runs to the animation's last frame).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRange {
    /// First frame.
    pub start: u32,
    /// One past the last frame; `None` for the end of the animation.
    pub end: Option<u32>,
}

/// Parses `A..B` or `A..` (clap value parser).
pub fn parse_frame_range(s: &str) -> Result<FrameRange, String> {
    let Some((a, b)) = s.split_once("..") else {
        return Err(format!("`{s}` is not a frame range A..B (half-open)"));
    };
    let num = |t: &str| {
        t.trim().parse::<u32>().map_err(|e| match e.kind() {
            std::num::IntErrorKind::PosOverflow => {
                format!(
                    "`{t}` in `{s}` is too large a frame number (at most {})",
                    u32::MAX
                )
            }
            _ => format!("`{t}` in `{s}` is not a frame number"),
        })
    };
    let start = num(a)?;
    let end = if b.trim().is_empty() {
        None
    } else {
        Some(num(b)?)
    };
    if let Some(e) = end
        && e <= start
    {
        return Err(format!(
            "frame range {start}..{e} is empty (half-open: A..B renders A to B − 1)"
        ));
    }
    Ok(FrameRange { start, end })
}

/// The `--frames` argument, parsed (a malformed range is a usage error). Parsed here
/// rather than by clap so that the message stays on one line.
pub fn frames_arg(arg: Option<&str>) -> anyhow::Result<Option<FrameRange>> {
    arg.map(parse_frame_range)
        .transpose()
        .map_err(|e| super::usage::usage_error(format!("--frames: {e}")))
}

/// The most frames one `animate` or `bench update` run plays (over nine hours at 30 fps);
/// longer animations are played in `--frames` ranges, which give the same frames.
pub const MAX_FRAMES_PER_RUN: u32 = 1_000_000;

/// The animation being played, with the frame rate and frames chosen.
pub struct Timeline {
    /// The validated animation.
    pub animation: Animation,
    /// Frames per second, as given (reports: [`Timeline::fps_as_given`]; timing widens it
    /// to `f64`).
    fps: f32,
    /// Frames of the whole animation at `fps` (both ends of its time range included).
    pub frame_count: u32,
    /// The frames to play, half-open.
    pub frames: std::ops::Range<u32>,
}

impl Timeline {
    /// The animation from `file`, else the scene's first glTF animation; `fps` overrides
    /// the file's frame rate (glTF animations have none, so it is required for them); the
    /// range must lie inside the animation's frames.
    pub fn new(
        scene: &Scene,
        file: Option<&Path>,
        fps: Option<f32>,
        range: Option<FrameRange>,
    ) -> anyhow::Result<Timeline> {
        if let Some(f) = fps
            && !(f.is_finite() && f > 0.0)
        {
            usage_bail!("--fps must be a finite number of frames per second > 0, got {f}");
        }
        let animation = match file {
            Some(path) => Animation::load_file(path, scene)?,
            None => {
                if scene.animations.is_empty() {
                    usage_bail!(
                        "the scene has no glTF animation; give an animation file with --animation FILE"
                    );
                }
                Animation::from_gltf(scene, 0)?
            }
        };
        for w in animation.warnings() {
            errln!("warning: {w}");
        }
        let fps = match (fps, animation.frame_rate()) {
            (Some(f), _) | (None, Some(f)) => f,
            (None, None) => usage_bail!(
                "glTF animation `{}` has no frame rate; give one with --fps F",
                animation.name()
            ),
        };
        let [t0, t1] = animation.time_range();
        // The same count as `Animation::frame_count`, at the chosen rate.
        let frames_f64 = (f64::from(t1 - t0) * f64::from(fps) + 1e-6).floor() + 1.0;
        if frames_f64 > f64::from(u32::MAX) {
            usage_bail!(
                "animation `{}` lasts {} s: at {fps} fps that is {frames_f64:.3e} frames, more than frame numbers can count ({}); lower --fps",
                animation.name(),
                t1 - t0,
                u32::MAX
            );
        }
        let frame_count = frames_f64 as u32;
        let range = range.unwrap_or(FrameRange {
            start: 0,
            end: None,
        });
        let end = range.end.unwrap_or(frame_count);
        if end > frame_count || range.start >= end {
            usage_bail!(
                "frames {}..{end} are out of range: animation `{}` has {frame_count} frames (0..{frame_count}) at {fps} fps",
                range.start,
                animation.name()
            );
        }
        if end - range.start > MAX_FRAMES_PER_RUN {
            usage_bail!(
                "frames {}..{end} are {} frames, more than one run plays (at most {MAX_FRAMES_PER_RUN}): animation `{}` has {frame_count} frames at {fps} fps; give a shorter --frames A..B or a lower --fps",
                range.start,
                end - range.start,
                animation.name()
            );
        }
        Ok(Timeline {
            animation,
            fps,
            frame_count,
            frames: range.start..end,
        })
    }

    /// The frame rate as given (`29.97`, not the `29.969999313354492` its `f32` widens
    /// to), for JSON reports: the shortest decimal that reads back as the same `f32`.
    #[must_use]
    pub fn fps_as_given(&self) -> f64 {
        self.fps.to_string().parse().unwrap_or(f64::from(self.fps))
    }

    /// Time of `frame`, seconds: start + frame / fps in double precision, as
    /// `Animation::frame_time`, so a frame has the same time on every run and machine.
    #[must_use]
    pub fn time(&self, frame: u32) -> f32 {
        (f64::from(self.animation.time_range()[0]) + f64::from(frame) / f64::from(self.fps)) as f32
    }

    /// Poses the rest scene at every frame of `frames` and fails, naming the frame, the
    /// time and the node, light or material, if any pose is one no frame could be traced
    /// in (a transform that overflows or cannot be inverted, a negative or infinite
    /// colour…): before the first frame is written, and the same in every mode.
    pub fn check_poses(
        &self,
        rest: &Scene,
        frames: impl Iterator<Item = u32>,
    ) -> anyhow::Result<()> {
        use raymap::dynamic::validate::{
            check_light, check_material, check_placement, check_transform,
        };
        let mut posed = rest.clone();
        for frame in frames {
            let time = self.time(frame);
            self.animation.apply(&mut posed, time);
            let at = || format!("frame {frame} (t = {time} s)");
            for inst in &posed.instances {
                check_transform(&inst.world_from_object)
                    .and_then(|()| {
                        check_placement(&posed.meshes[inst.mesh as usize], &inst.world_from_object)
                    })
                    .with_context(|| format!("{}: node {}", at(), inst.name))?;
            }
            for (i, l) in posed.punctual_lights.iter().enumerate() {
                check_light(l).with_context(|| format!("{}: light {i}", at()))?;
            }
            for (i, m) in posed.materials.iter().enumerate() {
                check_material(m, posed.textures.len())
                    .with_context(|| format!("{}: material {i} ({})", at(), m.name))?;
            }
        }
        Ok(())
    }

    /// A copy of the rest scene posed at `frame`.
    #[must_use]
    pub fn pose(&self, rest: &Scene, frame: u32) -> Scene {
        let mut scene = rest.clone();
        self.animation.apply(&mut scene, self.time(frame));
        scene
    }
}

/// Hands every difference between the engine's scene and `posed` to the engine:
/// instance transforms, punctual lights and materials (what an animation can change and
/// photons see). Returns the number of edits.
pub fn pose_engine(engine: &mut Engine, posed: &Scene) -> anyhow::Result<usize> {
    let mut edits = 0;
    let current = engine.scene();
    let moved: Vec<usize> = (0..posed.instances.len())
        .filter(|&i| {
            !same_transform(
                &current.instances[i].world_from_object,
                &posed.instances[i].world_from_object,
            )
        })
        .collect();
    let lights: Vec<usize> = (0..posed.punctual_lights.len())
        .filter(|&i| !same_light(&current.punctual_lights[i], &posed.punctual_lights[i]))
        .collect();
    let materials: Vec<usize> = (0..posed.materials.len())
        .filter(|&i| !same_material(&current.materials[i], &posed.materials[i]))
        .collect();
    for i in moved {
        engine.set_transform(i, posed.instances[i].world_from_object)?;
        edits += 1;
    }
    for i in lights {
        engine.set_light(i, posed.punctual_lights[i].clone())?;
        edits += 1;
    }
    for i in materials {
        engine.set_material(i, posed.materials[i].clone())?;
        edits += 1;
    }
    Ok(edits)
}

/// Output file of `frame` for `pattern`: each run of `#` becomes the frame number,
/// zero-padded to the run's length (wider numbers are written in full).
#[must_use]
pub fn frame_path(pattern: &Path, frame: u32) -> PathBuf {
    let text = pattern.to_string_lossy();
    let mut out = String::with_capacity(text.len() + 4);
    let mut run = 0usize;
    for c in text.chars() {
        if c == '#' {
            run += 1;
            continue;
        }
        if run > 0 {
            out.push_str(&format!("{frame:0run$}"));
            run = 0;
        }
        out.push(c);
    }
    if run > 0 {
        out.push_str(&format!("{frame:0run$}"));
    }
    PathBuf::from(out)
}

/// True when `pattern` has a `#` run for the frame number.
#[must_use]
pub fn has_frame_number(pattern: &Path) -> bool {
    pattern.to_string_lossy().contains('#')
}

/// Writes `text` to `path` through a hidden temporary file in the same directory, renamed
/// over `path` when complete, so that a failed run never leaves a truncated file.
pub fn write_text_atomically(path: &Path, text: &str) -> anyhow::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{} is not a file name", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .with_context(|| format!("writing {}", path.display()));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// True when `a` and `b` name the same file, whether or not it exists yet: each is
/// [`resolved`] through the directories that exist.
pub fn same_path(a: &Path, b: &Path) -> bool {
    resolved(a) == resolved(b)
}

/// The directory `path` is in (`.` for a bare file name).
pub fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// `path` made absolute and canonical as far as it exists: its longest existing ancestor
/// resolved (symbolic links, `.` and `..`), the rest of it joined lexically.
pub fn resolved(path: &Path) -> PathBuf {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let parts: Vec<Component<'_>> = abs.components().collect();
    for split in (1..=parts.len()).rev() {
        let head: PathBuf = parts[..split].iter().collect();
        if let Ok(mut out) = head.canonicalize() {
            for part in &parts[split..] {
                match part {
                    Component::ParentDir => {
                        out.pop();
                    }
                    Component::Normal(name) => out.push(name),
                    _ => {}
                }
            }
            return out;
        }
    }
    abs
}

/// Creates the directory `path` would be written in (and its parents) unless it exists;
/// fails, naming it, when something else stands there or it cannot be created.
pub fn ensure_parent_dir(path: &Path) -> anyhow::Result<()> {
    let dir = parent_dir(path);
    if dir.is_dir() {
        return Ok(());
    }
    if dir.exists() {
        anyhow::bail!("{}: {} is not a directory", path.display(), dir.display());
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: creating directory {}", path.display(), dir.display()))
}

/// Fails unless the directory `path` would be written in exists.
pub fn check_parent_dir(path: &Path) -> anyhow::Result<()> {
    let dir = parent_dir(path);
    if dir.is_dir() {
        Ok(())
    } else if dir.exists() {
        anyhow::bail!("{}: {} is not a directory", path.display(), dir.display())
    } else {
        anyhow::bail!(
            "{}: output directory {} does not exist",
            path.display(),
            dir.display()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ranges_are_half_open_and_checked() {
        assert_eq!(
            parse_frame_range("2..5"),
            Ok(FrameRange {
                start: 2,
                end: Some(5)
            })
        );
        assert_eq!(
            parse_frame_range("7.."),
            Ok(FrameRange {
                start: 7,
                end: None
            })
        );
        assert!(parse_frame_range("5..2").is_err());
        assert!(parse_frame_range("3..3").is_err());
        assert!(parse_frame_range("3").is_err());
        assert!(parse_frame_range("a..4").is_err());
        let e = parse_frame_range("1000000000000..").unwrap_err();
        assert!(e.contains("too large"), "{e}");
    }

    #[test]
    fn hash_runs_become_padded_frame_numbers() {
        let p = |s: &str, f| frame_path(Path::new(s), f).to_string_lossy().into_owned();
        assert_eq!(p("frames/frame_####.exr", 7), "frames/frame_0007.exr");
        assert_eq!(p("f#_#.png", 12), "f12_12.png");
        assert_eq!(p("a/##", 3), "a/03");
        assert_eq!(p("x.png", 3), "x.png");
        assert!(!has_frame_number(Path::new("x.png")));
    }
}
