use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use serde_json::json;

use raymap::engine::{Engine, EngineSettings, Estimate, RenderOptions};
use raymap::image::{check_output_format, check_output_path, write_image};
use raymap::load::load_scene;
use raymap::raymap::RayMapSettings;
use raymap::render::{DensitySource, RenderSettings};
use raymap::scene::Camera;

use super::frames::{
    Timeline, check_parent_dir, ensure_parent_dir, frame_path, frames_arg, has_frame_number,
    parent_dir, pose_engine, resolved, same_path, write_text_atomically,
};
use super::options::{Integrator, SharedOptions};
use super::progress;
use super::render::{ToneMapArg, tone_options};
use super::usage::usage_bail;

/// Arguments of `raymap animate`.
#[derive(Debug, Args)]
pub struct AnimateArgs {
    /// glTF scene (.gltf or .glb).
    scene_file: PathBuf,
    /// Animation file (animations/*.json) [default: the scene's first glTF animation].
    #[arg(long)]
    animation: Option<PathBuf>,
    /// Frames to render, half-open `A..B` (`A..` to the end) [default: every frame].
    #[arg(long)]
    frames: Option<String>,
    /// Frames per second; overrides an animation file's `fps`, required for glTF
    /// animations (they have no frame rate).
    #[arg(long, allow_negative_numbers = true)]
    fps: Option<f32>,
    /// Output pattern: .exr (linear) or .png (tone-mapped); each run of `#` becomes the
    /// zero-padded frame number (required when more than one frame is rendered).
    #[arg(short, long, default_value = "frame_####.png")]
    output: PathBuf,
    /// Write per-frame statistics (JSON, one object for the run) to this file.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Build a fresh engine (trace every path, build the ray map) for every frame instead
    /// of updating the previous frame's.
    #[arg(long)]
    full_retrace: bool,
    /// Also retrace every rendered frame from scratch and fail, naming the frame, unless
    /// the engine's photon paths equal the retrace bit for bit.
    #[arg(long)]
    verify: bool,
    /// Render frames whose output file exists (they are skipped otherwise, once checked to
    /// be readable images of this run's size).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    shared: SharedOptions,
    /// PNG exposure in stops (radiance × 2^EV before tone mapping).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    exposure: f32,
    /// PNG tone map.
    #[arg(long, value_enum, default_value_t = ToneMapArg::Clamp)]
    tonemap: ToneMapArg,
    /// Print the statistics (as written by --stats) on stdout.
    #[arg(long)]
    json: bool,
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

pub fn run(a: AnimateArgs) -> anyhow::Result<()> {
    let tone = tone_options(a.exposure, a.tonemap)?;
    let s = &a.shared;
    if s.integrator == Integrator::Path {
        usage_bail!(
            "animate renders from the engine's photon paths: use --integrator raymap or photonmap (the path tracer has no photons to update)"
        );
    }
    let metric = s.ray_metric()?;
    let neighbourhood = s.neighbourhood()?;
    let range = frames_arg(a.frames.as_deref())?;

    // Check every input and output before any tracing.
    let rest = load_scene(&a.scene_file, &s.load_options())?;
    // The loader's warnings once the animation is known to play: a glTF animation it warned
    // about is refused by the timeline in one line of its own.
    let timeline = Timeline::new(&rest, a.animation.as_deref(), a.fps, range)?;
    for w in &rest.info.warnings {
        errln!("warning: {w}");
    }
    let frames = timeline.frames.clone();
    // The default estimate follows the whole animation (not the frames played), so every
    // chunk of it renders with the same one.
    let estimate = s.estimate(!timeline.animation.moves_camera(&rest))?;
    if !has_frame_number(&a.output) && frames.len() > 1 {
        anyhow::bail!(
            "{}: {} frames need a `#` run in the output name for the frame number (e.g. frame_####.png)",
            a.output.display(),
            frames.len()
        );
    }
    if a.output.parent().is_some_and(has_frame_number) {
        anyhow::bail!(
            "{}: the `#` run of the frame number must be in the file name, not in a directory",
            a.output.display()
        );
    }
    let outputs: Vec<(u32, PathBuf)> = frames.map(|f| (f, frame_path(&a.output, f))).collect();
    timeline.check_poses(&rest, outputs.iter().map(|(f, _)| *f))?;
    if let Some((_, first)) = outputs.first() {
        check_output_format(first)?;
    }
    let height = s.image_height(
        rest.cameras
            .get(s.camera.unwrap_or(0))
            .and_then(|c| c.aspect_ratio),
    )?;
    let aspect = s.width as f32 / height as f32;
    let image = RenderSettings {
        width: s.width,
        height,
        spp: s.spp,
        seed: s.seed,
        max_depth: s.max_depth,
        min_scatter: 0,
    };
    image.validate()?;
    rest.camera_or_default(s.camera, aspect)?;
    let extension = s.extension(rest.bounds().diagonal())?;
    // The stats may go in the frames' directory or one above it, which the run creates
    // below; they are checked once it exists, anywhere else now.
    let mut stats_in_created_dir = false;
    if let Some(p) = &a.stats {
        let mut inputs = std::iter::once(&a.scene_file).chain(a.animation.as_ref());
        if let Some(input) = inputs.find(|i| same_path(i, p)) {
            anyhow::bail!(
                "--stats {} would overwrite the input {}",
                p.display(),
                input.display()
            );
        }
        // Every frame is in one directory: compare names only when the stats go there too.
        let stats_dir = resolved(parent_dir(p));
        let frames_dir = outputs.first().map(|(_, o)| resolved(parent_dir(o)));
        if frames_dir.as_ref() == Some(&stats_dir)
            && let Some((f, _)) = outputs.iter().find(|(_, o)| o.file_name() == p.file_name())
        {
            anyhow::bail!("--stats {} is also the output of frame {f}", p.display());
        }
        stats_in_created_dir =
            frames_dir.is_some_and(|d| d.starts_with(&stats_dir) && !stats_dir.is_dir());
        if !stats_in_created_dir {
            check_parent_dir(p)?;
            raymap::image::check_writable(p)?;
        }
    }
    // Every other check passed: the frames' directory is created (frames/frame_####.png
    // needs no mkdir first).
    if let Some((_, first)) = outputs.first() {
        ensure_parent_dir(first)?;
    }
    for (_, path) in &outputs {
        check_output_path(path)?;
    }
    if let Some(p) = a.stats.as_ref().filter(|_| stats_in_created_dir) {
        check_parent_dir(p)?;
        raymap::image::check_writable(p)?;
    }
    // A frame file that exists is skipped, so it must be one this run could have written:
    // a readable image of this size (anything else is not overwritten silently).
    if !a.force {
        for (frame, path) in outputs.iter().filter(|(_, p)| p.exists()) {
            match raymap::image::image_size(path) {
                Ok(size) if size == (image.width as usize, image.height as usize) => {}
                Ok((w, h)) => anyhow::bail!(
                    "{}: frame {frame} exists but is {w}x{h} pixels, not {}x{} (--force renders it again)",
                    path.display(),
                    image.width,
                    image.height
                ),
                Err(e) => anyhow::bail!(
                    "frame {frame} exists but is not a readable image ({e}); --force renders it again"
                ),
            }
        }
    }
    // A scene without a camera is framed once, at rest, so the view does not follow the
    // moving bounds.
    let fixed_camera = rest
        .cameras
        .is_empty()
        .then(|| Camera::framing(rest.bounds(), aspect));
    let engine_settings = EngineSettings {
        photons: s.photon_settings(),
        ray_map: RayMapSettings {
            extension,
            ..RayMapSettings::DEFAULT
        },
        cross_check: false,
        keep_rest_rays: estimate == Estimate::RestRadius,
        refine_ahead: true,
    };
    let options = RenderOptions {
        image: image.clone(),
        source: match s.integrator {
            Integrator::Photonmap => DensitySource::PhotonMap,
            _ => DensitySource::RayMap(metric),
        },
        neighbourhood,
        final_gather: s.final_gather,
        radius_extension: s.radius_extension(),
        estimate,
    };
    // A fresh engine (the run's, per frame with --full-retrace, or to verify a frame) of a
    // posed scene: with the rest-radius estimate it takes the rest pose's rays from
    // `rest`. Its map is refined ahead only when later frames will update it.
    let fresh_engine = |posed: &raymap::scene::Scene,
                        rest: Option<&raymap::frame_cache::RestRadius>,
                        updated_later: bool|
     -> anyhow::Result<Engine> {
        let settings = EngineSettings {
            refine_ahead: updated_later,
            ..engine_settings
        };
        Ok(match rest {
            Some(r) => Engine::with_rest(
                posed.clone(),
                EngineSettings {
                    keep_rest_rays: false,
                    ..settings
                },
                r.clone(),
            )?,
            None => Engine::new(posed.clone(), settings)?,
        })
    };

    let records = s.with_pool(|| -> anyhow::Result<Vec<serde_json::Value>> {
        let bar = progress::bar(outputs.len() as u64, "frames", s.quiet);
        let log = |line: String| match &bar {
            Some(b) => b.println(line),
            None if !s.quiet => errln!("{line}"),
            None => {}
        };
        let mut engine: Option<Engine> = None;
        // The rest pose's rays, traced once, when the estimate takes its radii from them.
        let mut rest_rays: Option<raymap::frame_cache::RestRadius> = None;
        let mut records = Vec::with_capacity(outputs.len());
        let mut previous_rays = 0u64;
        for (frame, path) in &outputs {
            let (frame, time) = (*frame, timeline.time(*frame));
            // A frame whose file exists is not posed at all: the next rendered frame's
            // update starts from the last rendered pose, and an update is exact whatever
            // the edits, so skipping changes no later frame.
            if !a.force && path.exists() {
                log(format!("frame {frame}: {} exists, skipped", path.display()));
                records.push(json!({
                    "frame": frame, "time_s": time, "output": path, "skipped": true,
                }));
                if let Some(b) = &bar {
                    b.inc(1);
                }
                continue;
            }
            let posed = timeline.pose(&rest, frame);
            let t = Instant::now();
            // The rest-radius estimate needs the rest pose's rays: the first engine is
            // built at rest (and then posed like any later frame), so a run of any frame
            // range gets the same radii.
            // The first frame of the run builds its engine (at rest, then posed, or posed).
            let initial = engine.is_none();
            if estimate == Estimate::RestRadius && engine.is_none() && rest_rays.is_none() {
                // Kept as the run's engine unless every frame gets a fresh one.
                let at_rest = Engine::new(
                    rest.clone(),
                    EngineSettings {
                        refine_ahead: !a.full_retrace,
                        ..engine_settings
                    },
                )?;
                rest_rays = at_rest.rest_radius().cloned();
                if !a.full_retrace {
                    engine = Some(at_rest);
                }
            }
            let (e, update, edits) = match engine.take() {
                Some(mut e) if !a.full_retrace => {
                    let edits = pose_engine(&mut e, &posed)?;
                    let st = e.update()?;
                    (e, Some(st), edits)
                }
                _ => (
                    fresh_engine(&posed, rest_rays.as_ref(), !a.full_retrace)?,
                    None,
                    0,
                ),
            };
            let update_ms = ms(t);
            let total_paths = e.store().path_count() as u64;
            let total_rays = e.store().ray_count() as u64;
            let camera = match &fixed_camera {
                Some(c) => c.clone(),
                None => posed.camera_or_default(s.camera, aspect)?,
            };
            let t = Instant::now();
            let rendered = e.render(&camera, &options)?;
            let render_ms = ms(t);
            let img = &rendered.image;
            // --verify: the photon paths and the image against a fresh engine's.
            let verified = if a.verify {
                let fresh = fresh_engine(&posed, rest_rays.as_ref(), false)?;
                if let Some(d) = e.store().first_difference(fresh.store()) {
                    anyhow::bail!(
                        "frame {frame} (t = {time} s): the engine's photon paths differ from a full retrace ({d})"
                    );
                }
                let again = fresh.render(&camera, &options)?.image;
                if let Some((x, y)) = img.first_difference(&again) {
                    anyhow::bail!(
                        "frame {frame} (t = {time} s): pixel ({x}, {y}) differs from a render from scratch"
                    );
                }
                Some(true)
            } else {
                None
            };
            let t = Instant::now();
            write_image(path, img, &tone).with_context(|| format!("writing {}", path.display()))?;
            let write_ms = ms(t);
            let mode = match (&update, a.full_retrace) {
                _ if initial && !a.full_retrace => "initial",
                (Some(_), _) => "incremental",
                (None, true) => "full",
                (None, false) => "initial",
            };
            // A fresh engine traced every path: all of them count as affected, and the
            // previous frame's rays as removed.
            let (affected_paths, rays_removed, rays_added) = match &update {
                Some(u) if !initial => (u.affected_paths, u.rays_removed, u.rays_added),
                _ => (total_paths, previous_rays, total_rays),
            };
            previous_rays = total_rays;
            log(format!(
                "frame {frame} (t = {time:.4} s): {mode} {update_ms:.0} ms, {affected_paths} of {total_paths} paths; render {render_ms:.0} ms -> {}",
                path.display()
            ));
            records.push(json!({
                "frame": frame,
                "time_s": time,
                "output": path,
                "skipped": false,
                "mode": mode,
                "edits": edits,
                "update_ms": update_ms,
                "render_ms": render_ms,
                "write_ms": write_ms,
                "affected_paths": affected_paths,
                "total_paths": total_paths,
                "total_rays": total_rays,
                "rays_removed": rays_removed,
                "rays_added": rays_added,
                "verified": verified,
                "mean_luminance": img.mean_luminance(),
                "reshaded_fraction": rendered.frame.as_ref().map(|f| f.reshaded_fraction()),
                "untouched_pixel_fraction": rendered.frame.as_ref().map(|f| f.untouched_pixels as f64 / f.pixels.max(1) as f64),
                "density_updated_fraction": rendered.frame.as_ref().map(|f| f.density_updated_fraction()),
                "render": rendered.frame,
                "update": update,
            }));
            engine = Some(e);
            if let Some(b) = &bar {
                b.inc(1);
            }
        }
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        Ok(records)
    })??;

    let rendered = records.iter().filter(|r| r["skipped"] == false).count();
    if !s.quiet && rendered < records.len() {
        errln!(
            "{} of {} frames existed and were skipped (--force renders them again)",
            records.len() - rendered,
            records.len()
        );
    }
    let report = json!({
        "scene": a.scene_file,
        "animation": timeline.animation.name(),
        "fps": timeline.fps_as_given(),
        "animation_frames": timeline.frame_count,
        "first_frame": timeline.frames.start,
        "end_frame": timeline.frames.end,
        "mode": if a.full_retrace { "full" } else { "incremental" },
        "integrator": format!("{:?}", s.integrator).to_lowercase(),
        "width": image.width,
        "height": image.height,
        "spp": image.spp,
        "seed": image.seed,
        "photons": engine_settings.photons.photons,
        "frames": records,
    });
    let text = format!("{report:#}\n");
    if let Some(p) = &a.stats {
        write_text_atomically(p, &text)?;
    }
    if a.json {
        out!("{text}");
    }
    Ok(())
}
