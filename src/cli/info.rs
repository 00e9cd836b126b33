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
    // What `--camera N` picks: the perspective cameras in the order the nodes place them.
    let camera_names: Vec<&str> = scene.cameras.iter().map(|c| c.name.as_str()).collect();
    if a.json {
        let mut value = serde_json::to_value(info).context("serialising info")?;
        value["camera_names"] = serde_json::json!(camera_names);
        println!(
            "{}",
            serde_json::to_string_pretty(&value).context("serialising info")?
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
    if !camera_names.is_empty() {
        let listed: Vec<String> = camera_names
            .iter()
            .enumerate()
            .map(|(i, n)| format!("{i} `{n}`"))
            .collect();
        println!("--camera        {}", listed.join(", "));
    }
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
