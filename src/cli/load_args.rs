//! The options of every subcommand that loads a glTF scene: which files it may read and
//! how much it may take.

use std::path::PathBuf;

use clap::Args;
use raymap::load::{LoadLimits, LoadOptions};

/// File-access and resource-limit options for loading a scene.
#[derive(Clone, Debug, Args)]
pub struct LoadArgs {
    /// A folder whose files the scene's URIs may name, besides the scene's own folder
    /// (by default only regular files inside the scene's folder are read; absolute paths
    /// and URI schemes other than `data:` are always refused).
    #[arg(long, value_name = "DIR")]
    pub asset_root: Option<PathBuf>,
    /// Bytes that loading may read and decode: the file, its buffers, decoded accessors
    /// and textures (12 bytes a texel), summed [default: 1 GiB].
    #[arg(long, value_name = "BYTES", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_load_bytes: Option<u64>,
    /// Texels (width × height) of one texture image [default: 8192 × 8192].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_texels: Option<u64>,
    /// Mesh instances a scene may place [default: 2,097,152].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=(1 << 40)))]
    pub max_instances: Option<u64>,
    /// Triangles over a scene's distinct meshes [default: 4,194,304].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=(1 << 40)))]
    pub max_triangles: Option<u64>,
    /// Emissive triangles as placed (each instance counts its mesh's) [default: 1,048,576].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=(1 << 40)))]
    pub max_emissive_triangles: Option<u64>,
}

impl LoadArgs {
    /// The library's load options for glTF scene `scene` (`None`: the file's default).
    pub fn options(&self, scene: Option<usize>) -> LoadOptions {
        let defaults = LoadLimits::default();
        let count = |v: Option<u64>, default: usize| {
            v.map_or(default, |n| usize::try_from(n).unwrap_or(usize::MAX))
        };
        LoadOptions {
            scene,
            asset_root: self.asset_root.clone(),
            limits: LoadLimits {
                max_decoded_bytes: self.max_load_bytes.unwrap_or(defaults.max_decoded_bytes),
                max_texels: self.max_texels.unwrap_or(defaults.max_texels),
                max_instances: count(self.max_instances, defaults.max_instances),
                max_triangles: count(self.max_triangles, defaults.max_triangles),
                max_emissive_triangles: count(
                    self.max_emissive_triangles,
                    defaults.max_emissive_triangles,
                ),
            },
        }
    }
}
