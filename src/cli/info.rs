use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use raymap::load::load_scene;

use super::load_args::LoadArgs;

/// Arguments of `raymap info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// glTF scene (.gltf or .glb).
    scene_file: PathBuf,
    /// glTF scene index [default: the file's default scene].
    #[arg(long, allow_negative_numbers = true)]
    scene: Option<usize>,
    /// Which files loading may read, and how much it may take.
    #[command(flatten)]
    load: LoadArgs,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(a: InfoArgs) -> anyhow::Result<()> {
    let scene = load_scene(&a.scene_file, &a.load.options(a.scene))?;
    let info = &scene.info;
    // What `--camera N` picks: the perspective cameras in the order the nodes place them.
    let camera_names: Vec<&str> = scene.cameras.iter().map(|c| c.name.as_str()).collect();
    if a.json {
        let mut value = serde_json::to_value(info).context("serialising info")?;
        value["camera_names"] = serde_json::json!(camera_names);
        outln!(
            "{}",
            serde_json::to_string_pretty(&value).context("serialising info")?
        );
        return Ok(());
    }
    outln!("file            {}", info.file);
    outln!("scene           {} of {}", info.scene_index, info.scenes);
    outln!("nodes           {}", info.nodes);
    outln!("meshes          {}", info.meshes);
    outln!("mesh instances  {}", info.mesh_instances);
    outln!("triangles       {}", info.triangles);
    outln!(
        "bounds (m)      {:?} .. {:?}",
        info.bounds_min,
        info.bounds_max
    );
    outln!("materials       {}", info.materials);
    outln!(
        "lights          {} punctual, {} emissive triangles",
        info.lights,
        info.emissive_triangles
    );
    outln!("cameras         {}", info.cameras);
    if !camera_names.is_empty() {
        let listed: Vec<String> = camera_names
            .iter()
            .enumerate()
            .map(|(i, n)| format!("{i} `{n}`"))
            .collect();
        outln!("--camera        {}", listed.join(", "));
    }
    outln!(
        "animations      {} ({} channels)",
        info.animations,
        info.channels
    );
    if !info.animation_names.is_empty() {
        outln!("animation names {}", info.animation_names.join(", "));
    }
    if let Some([t0, t1]) = info.animation_time_range {
        outln!("animation time  {t0} s .. {t1} s");
    }
    for w in &info.warnings {
        errln!("warning: {w}");
    }
    Ok(())
}
