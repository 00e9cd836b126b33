use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use raymap::load::{LoadOptions, load_scene};

/// Arguments of `raymap info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// glTF scene (.gltf or .glb).
    scene_file: PathBuf,
    /// glTF scene index [default: the file's default scene].
    #[arg(long)]
    scene: Option<usize>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(a: InfoArgs) -> anyhow::Result<()> {
    let scene = load_scene(&a.scene_file, &LoadOptions { scene: a.scene })?;
    let info = &scene.info;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(info).context("serialising info")?
        );
        return Ok(());
    }
    println!("file            {}", info.file);
    println!("scene           {} of {}", info.scene_index, info.scenes);
    println!("nodes           {}", info.nodes);
    println!("meshes          {}", info.meshes);
    println!("mesh instances  {}", info.mesh_instances);
    println!("triangles       {}", info.triangles);
    println!(
        "bounds (m)      {:?} .. {:?}",
        info.bounds_min, info.bounds_max
    );
    println!("materials       {}", info.materials);
    println!(
        "lights          {} punctual, {} emissive triangles",
        info.lights, info.emissive_triangles
    );
    println!("cameras         {}", info.cameras);
    println!(
        "animations      {} ({} channels)",
        info.animations, info.channels
    );
    if !info.animation_names.is_empty() {
        println!("animation names {}", info.animation_names.join(", "));
    }
    if let Some([t0, t1]) = info.animation_time_range {
        println!("animation time  {t0} s .. {t1} s");
    }
    for w in &info.warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}
