//! Path-traced references of animation frames, for measuring the density estimates of
//! `raymap animate` against them frame by frame.
//!
//! ```text
//! cargo run --release --example frame_reference -- SCENE ANIMATION FRAME OUT.exr [SPP] [WIDTH]
//! ```
//!
//! Poses SCENE (glTF) with ANIMATION (an `animations/*.json` file) at FRAME, renders it
//! with the reference path tracer (max depth 12, the seed 0, SPP samples per pixel,
//! default 1024, WIDTH pixels wide, default 256, height from the camera's aspect ratio),
//! and writes OUT.exr and, beside it, OUT.aov.exr — the geometry AOV that
//! `raymap compare --aov` takes for its edge band.

use std::path::{Path, PathBuf};

use raymap::anim::Animation;
use raymap::image::{ToneMapOptions, write_channels_exr, write_image};
use raymap::load::{LoadOptions, load_scene};
use raymap::render::{RenderSettings, geometry_aov, render_image};
use raymap::shading::PreparedScene;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [scene, animation, frame, out, rest @ ..] = args.as_slice() else {
        return Err("usage: frame_reference SCENE ANIMATION FRAME OUT.exr [SPP] [WIDTH]".into());
    };
    let spp: u32 = rest.first().map_or(Ok(1024), |s| s.parse())?;
    let width: u32 = rest.get(1).map_or(Ok(256), |s| s.parse())?;
    let frame: u32 = frame.parse()?;
    let mut posed = load_scene(Path::new(scene), &LoadOptions::default())?;
    let anim = Animation::load_file(Path::new(animation), &posed)?;
    let t = anim
        .frame_time(frame)
        .ok_or_else(|| format!("the animation has no frame {frame}"))?;
    anim.apply(&mut posed, t);
    let aspect = posed
        .cameras
        .first()
        .and_then(|c| c.aspect_ratio)
        .unwrap_or(1.0);
    let height = (width as f32 / aspect).round() as u32;
    let camera = posed.camera_or_default(None, width as f32 / height as f32)?;
    let prepared = PreparedScene::new(posed);
    let settings = RenderSettings {
        width,
        height,
        spp,
        ..RenderSettings::default()
    };
    let (image, stats) = render_image(&prepared, &camera, &settings, &|_| {});
    write_image(Path::new(out), &image, &ToneMapOptions::default())?;
    let aov = PathBuf::from(out.trim_end_matches(".exr").to_string() + ".aov.exr");
    write_channels_exr(
        &aov,
        width as usize,
        height as usize,
        &geometry_aov(&prepared, &camera, width, height),
    )?;
    eprintln!(
        "frame {frame} (t = {t} s): {width}x{height} at {spp} spp in {:.1} s -> {out}, {}",
        stats.render_s,
        aov.display()
    );
    Ok(())
}
