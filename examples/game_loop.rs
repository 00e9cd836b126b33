//! A game loop over the Cornell box: each tick moves the short block, brings the photon
//! paths and the ray map up to date incrementally, renders a small image (96 × 96, 2 spp)
//! from the camera side kept since the last tick (`Estimate::RestRadius`: only the samples
//! and density terms the move reached are recomputed), and prints the update's and the
//! render's statistics (one JSON object per tick); at the end it reports the tails of the
//! ticks' times (p50 / p95 / p99 / max of the update, the render and the whole tick, the
//! first tick apart: it pays for first refinements) as one JSON object, and the same
//! work timed as a full retrace.
//!
//! ```text
//! cargo run --release --example game_loop -- [PHOTONS] [TICKS]
//! ```
//!
//! Defaults: 100 000 photon paths, 10 ticks. The block swings up to 4 cm either way along
//! x and turns 2° per tick about its vertical axis, staying inside the box.

use std::time::Instant;

use anyhow::Context;
use raymap::dynamic::FrameTimeTails;
use raymap::engine::{Engine, EngineSettings, Estimate, RenderOptions};
use raymap::load::{LoadOptions, load_scene};
use raymap::math::{Affine3A, Vec3};
use raymap::photon::{PhotonSettings, trace_photons};
use raymap::raymap::{Metric, RayMap};
use raymap::render::{DensitySource, Neighbourhood, RenderSettings};
use raymap::shading::PreparedScene;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let photons: u32 = match args.next() {
        Some(a) => a.parse().context("PHOTONS must be a whole number")?,
        None => 100_000,
    };
    let ticks: u32 = match args.next() {
        Some(a) => a.parse().context("TICKS must be a whole number")?,
        None => 10,
    };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.gltf");
    let scene = load_scene(&path, &LoadOptions::default())?;
    let settings = EngineSettings {
        photons: PhotonSettings {
            photons,
            ..PhotonSettings::default()
        },
        keep_rest_rays: true,
        ..EngineSettings::default()
    };
    let t = Instant::now();
    let mut engine = Engine::new(scene, settings)?;
    eprintln!(
        "traced {photons} paths ({} rays) and built the ray map in {:.1} ms",
        engine.store().ray_count(),
        t.elapsed().as_secs_f64() * 1e3
    );

    let block = engine.object_id("short_block")?;
    let rest = engine.scene().instances[engine.object_index(block)?].world_from_object;
    let pivot = engine
        .scene()
        .instance_bounds(&engine.scene().instances[engine.object_index(block)?])
        .center();
    let camera = engine.scene().cameras[0].clone();
    let options = RenderOptions {
        image: RenderSettings {
            width: 96,
            height: 96,
            spp: 2,
            ..RenderSettings::default()
        },
        source: DensitySource::RayMap(Metric::TangentPlane),
        neighbourhood: Neighbourhood::nearest(50),
        final_gather: 0,
        radius_extension: false,
        estimate: Estimate::RestRadius,
    };
    let first = engine.render(&camera, &options)?;
    eprintln!(
        "first render (from scratch) {:.1} ms",
        first.frame.as_ref().map_or(0.0, |f| f.total_ms)
    );
    let (mut updates, mut renders, mut whole) = (Vec::new(), Vec::new(), Vec::new());
    for tick in 1..=ticks {
        // Slide along +x and turn about the block's own vertical axis.
        let turn = Affine3A::from_translation(pivot)
            * Affine3A::from_rotation_y((2.0 * tick as f32).to_radians())
            * Affine3A::from_translation(-pivot);
        let slide =
            Affine3A::from_translation(Vec3::new(0.04 * (0.5 * tick as f32).sin(), 0.0, 0.0));
        let t = Instant::now();
        engine.set_transform(block, slide * turn * rest)?;
        let stats = engine.update()?;
        let update_ms = t.elapsed().as_secs_f64() * 1e3;
        let render = engine.render(&camera, &options)?.frame;
        let tick_ms = t.elapsed().as_secs_f64() * 1e3;
        updates.push(update_ms);
        renders.push(tick_ms - update_ms);
        whole.push(tick_ms);
        println!(
            "{}",
            serde_json::json!({ "tick": tick, "stats": stats, "render": render })
        );
    }

    // The same scene from scratch: fresh BVHs, every path traced, a new ray map.
    let t = Instant::now();
    let fresh = PreparedScene::new(engine.scene().clone());
    let store = trace_photons(&fresh, &engine.settings().photons);
    let map = RayMap::new(&store, engine.ray_map().bounds(), engine.settings().ray_map);
    let full_ms = t.elapsed().as_secs_f64() * 1e3;
    let later = |v: &[f64]| FrameTimeTails::of(v.get(1..).unwrap_or(&[]));
    println!(
        "{}",
        serde_json::json!({
            "first_tick_ms": { "update": updates.first(), "render": renders.first(), "tick": whole.first() },
            "later_ticks": { "update": later(&updates), "render": later(&renders), "tick": later(&whole) },
            "full_retrace_ms": full_ms,
        })
    );
    eprintln!(
        "ticks after the first: update p50 / p99 / max {}; a full retrace and map build takes {full_ms:.1} ms ({} rays, {} references)",
        later(&updates).map_or("-".into(), |t| format!(
            "{:.2} / {:.2} / {:.2} ms",
            t.p50_ms, t.p99_ms, t.max_ms
        )),
        store.ray_count(),
        map.reference_count()
    );
    Ok(())
}
