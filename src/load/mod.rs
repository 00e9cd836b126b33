//! glTF 2.0 loading: a `.gltf` file (buffers embedded as base64 data URIs or stored in
//! files next to it) or a `.glb` file becomes a validated [`Scene`].
//!
//! This module is the only user of the `gltf` crate. Everything read from the file is
//! checked once here, so the scene handed to the renderer is always valid (see
//! [`crate::scene`]); malformed input gives a typed [`Error`], never a panic.
//!
//! What is loaded:
//! - **Geometry**: triangle primitives (`TRIANGLES`, and `TRIANGLE_STRIP` / `TRIANGLE_FAN`
//!   converted to triangles); points and lines are skipped with a warning. Indexed (u8, u16,
//!   u32) or not, strided or interleaved views, sparse accessors, morph targets at their
//!   default weights (the node's `weights`, else the mesh's). All primitives of a glTF mesh
//!   are merged into one [`crate::scene::Mesh`] with a material per triangle; meshes are
//!   shared by the nodes that use them. Lengths are metres, object space.
//! - **Materials** ([`crate::scene::Material`]): base colour (linear) and its texture
//!   (sRGB-decoded to linear), metallic, roughness, `KHR_materials_transmission`,
//!   `KHR_materials_ior`, emission = `emissiveFactor × KHR_materials_emissive_strength`
//!   (W·sr⁻¹·m⁻²), double-sidedness. Primitives without a material use glTF's default
//!   material, appended after the file's materials.
//! - **Nodes**: world = parent × local (matrix or TRS), one [`crate::scene::Instance`] per
//!   node occurrence with a mesh; perspective cameras (looking down the node's −Z, scale
//!   removed); `KHR_lights_punctual` lights, `color × intensity` taken as W·sr⁻¹ (point,
//!   spot) or W·m⁻² (directional), pointing along the node's −Z.
//! - **Node hierarchy**: kept in [`Scene::graph`] (local transforms, and what each node
//!   places), so that animation can recompute world transforms.
//! - **Animations**: every glTF animation's channels, decoded from their accessors into
//!   [`Scene::animations`] and summarised in [`SceneInfo`]; they are validated and played
//!   by `crate::anim`. An animation whose data cannot be decoded still lets the scene load
//!   (with a warning); playing it is an error.
//!
//! Non-fatal problems (skipped primitives, orthographic cameras, dropped degenerate
//! triangles, ignored extensions) are listed in [`SceneInfo::warnings`].

mod animation;
mod container;
mod data;
mod file_access;
mod limits;
mod material;
mod mesh;
mod nodes;

use std::path::{Path, PathBuf};

use gltf::json;

pub use container::SUPPORTED_REQUIRED_EXTENSIONS;
pub use limits::LoadLimits;

pub use crate::scene::MAX_WORLD_COORDINATE;

pub(crate) use file_access::{ReadError, read_regular_file};

use crate::error::{Error, Result};
use crate::math::{Aabb, Vec3};
use crate::scene::{Material, Scene, SceneInfo};

/// How to load a file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// Index of the glTF scene to load; `None` loads the file's default scene (`scene`),
    /// else scene 0. An index the file does not have is [`Error::InvalidSetting`].
    pub scene: Option<usize>,
    /// A folder whose files the scene's URIs may name, besides the scene's own folder
    /// (`--asset-root`). By default only regular files inside the scene file's folder are
    /// read, after `..` and symbolic links are resolved; absolute paths and URI schemes
    /// other than `data:` are always refused.
    pub asset_root: Option<PathBuf>,
    /// What the load may take in memory and work.
    pub limits: LoadLimits,
}

/// Shared state while loading one file.
pub(crate) struct Ctx<'a> {
    /// The glTF file.
    pub path: &'a Path,
    /// Which files the file's URIs may name.
    pub access: &'a file_access::AssetAccess,
    /// What the load may still read and decode.
    pub budget: &'a limits::ByteBudget,
    /// The load's limits.
    pub limits: &'a LoadLimits,
    /// The validated JSON tree.
    pub root: &'a json::Root,
    /// The file's buffers, views range-checked.
    pub buffers: data::BufferSet<'a>,
    /// Non-fatal problems found so far.
    pub warnings: Vec<String>,
    /// (mesh name, material) of primitives whose every triangle was degenerate; an
    /// emissive one is an error (a light without area), checked once materials are known.
    pub zero_area_primitives: Vec<(String, u32)>,
}

impl Ctx<'_> {
    /// An [`Error::InvalidScene`] for this file.
    pub(crate) fn invalid(&self, what: String) -> Error {
        Error::InvalidScene {
            path: self.path.to_path_buf(),
            what,
        }
    }
}

/// The typed error for a failed read of the scene file itself.
fn read_error(path: &Path, e: ReadError) -> Error {
    match e {
        ReadError::Io(source) => Error::Io {
            path: path.to_path_buf(),
            source,
        },
        ReadError::Refused(what) => Error::InvalidScene {
            path: path.to_path_buf(),
            what,
        },
        ReadError::NotRegular => Error::InvalidScene {
            path: path.to_path_buf(),
            what: "cannot read the file: not a regular file".into(),
        },
        too_large @ ReadError::TooLarge { .. } => Error::InvalidScene {
            path: path.to_path_buf(),
            what: format!(
                "cannot read the file: {too_large} (LoadLimits::max_decoded_bytes, \
                 --max-load-bytes)"
            ),
        },
    }
}

/// Names a glTF element for messages: "node 3 (`arm`)", or "node 3" when unnamed.
pub(crate) fn label(kind: &str, index: usize, name: Option<&str>) -> String {
    match name {
        Some(n) => format!("{kind} {index} (`{n}`)"),
        None => format!("{kind} {index}"),
    }
}

/// Loads scene `opts.scene` of the glTF 2.0 file at `path` (`.gltf` or `.glb`).
///
/// Every field of the returned [`Scene`] is filled, including [`Scene::info`].
///
/// # Errors
/// - [`Error::Io`] when the file cannot be read;
/// - [`Error::GltfParse`] for malformed JSON, a bad or truncated GLB container, or a
///   document that fails glTF validation (e.g. an index out of range);
/// - [`Error::UnsupportedExtension`] when `extensionsRequired` lists an extension not in
///   [`SUPPORTED_REQUIRED_EXTENSIONS`];
/// - [`Error::Buffer`] when a buffer cannot be loaded or is shorter than its `byteLength`,
///   or a buffer view or accessor reaches outside its data;
/// - [`Error::InvalidSetting`] when `opts.scene` names a scene the file does not have, or
///   the scene's folder or `opts.asset_root` cannot be resolved;
/// - [`Error::Buffer`] or [`Error::InvalidScene`] naming the URI when a buffer or image
///   URI is refused (absolute, another scheme, outside the allowed folders, not a regular
///   file);
/// - [`Error::InvalidScene`] naming the limit and its flag when the file would take more
///   than `opts.limits` allows (bytes read and decoded, texels, instances, triangles,
///   emissive triangles), or when the node hierarchy is not strict trees or a mesh is
///   placed beyond ±[`MAX_WORLD_COORDINATE`] metres;
/// - [`Error::InvalidScene`] for a default scene index out of range, a non-finite or singular node
///   transform, an index out of its primitive's vertex range, a non-finite position, a
///   missing or undecodable image, and similar content errors (the message names the
///   element).
pub fn load_scene(path: &Path, opts: &LoadOptions) -> Result<Scene> {
    // Read and parse the file.
    let budget = limits::ByteBudget::new(opts.limits.max_decoded_bytes);
    let bytes = read_regular_file(path, budget.left()).map_err(|e| read_error(path, e))?;
    budget
        .spend(bytes.len() as u64, "the file")
        .map_err(|what| Error::InvalidScene {
            path: path.to_path_buf(),
            what,
        })?;
    let access = file_access::AssetAccess::new(path, opts.asset_root.as_deref())
        .map_err(|e| Error::InvalidSetting(format!("{}: {e}", path.display())))?;
    let container::Document { root, blob } = container::parse(path, &bytes, &budget)?;
    drop(bytes);
    let mut warnings: Vec<String> = root
        .extensions_used
        .iter()
        .filter(|e| !container::KNOWN_EXTENSIONS.contains(&e.as_str()))
        .map(|e| format!("extension {e} is not supported and is ignored"))
        .collect();
    // Pick the scene.
    let scene_count = root.scenes.len();
    let scene_index = opts
        .scene
        .unwrap_or_else(|| root.scene.map_or(0, |s| s.value()));
    if let Some(asked) = opts.scene.filter(|&s| s >= scene_count) {
        // The caller's setting is the problem, not the file.
        return Err(Error::InvalidSetting(format!(
            "scene {asked} does not exist: {} has {scene_count} scene{}",
            path.display(),
            if scene_count == 1 { "" } else { "s" }
        )));
    }
    if scene_index >= scene_count {
        return Err(Error::InvalidScene {
            path: path.to_path_buf(),
            what: format!(
                "scene {scene_index} does not exist: the file has {scene_count} scene{}",
                if scene_count == 1 { "" } else { "s" }
            ),
        });
    }
    // Load the buffers.
    let buffers = data::BufferSet::load(path, &access, &budget, &root, blob)?;
    let mut ctx = Ctx {
        path,
        access: &access,
        budget: &budget,
        limits: &opts.limits,
        root: &root,
        buffers,
        warnings: Vec::new(),
        zero_area_primitives: Vec::new(),
    };
    ctx.warnings.append(&mut warnings);
    // Convert materials, then place the scene's nodes.
    let (mut materials, textures) = material::load_materials(&mut ctx)?;
    let default_material = materials.len() as u32;
    let placed = nodes::place_scene(&mut ctx, scene_index, default_material)?;
    if placed.uses_default_material {
        materials.push(Material::default());
    }
    if let Some((mesh, m)) = ctx
        .zero_area_primitives
        .iter()
        .find(|(_, m)| materials[*m as usize].is_emissive())
    {
        return Err(ctx.invalid(format!(
            "{mesh}: a primitive with emissive material {m} ({}) has zero area: every triangle is degenerate, so the light cannot emit",
            materials[*m as usize].name
        )));
    }
    let anims = animation::summarise(&mut ctx)?;
    // The placed meshes' boxes: their reach, the bounds, the emitters. This is a pass
    // over instances, not over every placed vertex (a mesh placed many times would cost
    // instances × vertices); the engine measures placements the same way.
    let emissive_per_mesh: Vec<usize> = placed
        .meshes
        .iter()
        .map(|mesh| {
            mesh.triangle_materials
                .iter()
                .filter(|&&m| materials[m as usize].is_emissive())
                .count()
        })
        .collect();
    let mut bounds = Aabb::EMPTY;
    let mut emissive_triangles = 0usize;
    for inst in &placed.instances {
        let mesh = &placed.meshes[inst.mesh as usize];
        let reach = mesh.reach_when_placed(&inst.world_from_object);
        if reach > MAX_WORLD_COORDINATE {
            return Err(ctx.invalid(format!(
                "node `{}`: its mesh reaches {reach:e} m from the origin, beyond the \
                 ±{MAX_WORLD_COORDINATE:e} m raymap accepts (a transform or vertex this large \
                 overflows f32 arithmetic)",
                inst.name
            )));
        }
        bounds = bounds.union(mesh.bounds.transformed(&inst.world_from_object));
        emissive_triangles += emissive_per_mesh[inst.mesh as usize];
        // Each placed emitter is a light of its own (an entry of the light set).
        if emissive_triangles > opts.limits.max_emissive_triangles {
            return Err(ctx.invalid(format!(
                "node `{}`: the scene places more than {} emissive triangles, the limit \
                 (LoadLimits::max_emissive_triangles, --max-emissive-triangles)",
                inst.name, opts.limits.max_emissive_triangles
            )));
        }
    }
    if bounds.is_empty() {
        ctx.warnings
            .push(format!("scene {scene_index} has no triangles"));
        bounds = Aabb::new(Vec3::ZERO, Vec3::ZERO);
    }
    let warnings = std::mem::take(&mut ctx.warnings);
    let mut scene = Scene {
        meshes: placed.meshes,
        instances: placed.instances,
        materials,
        textures,
        punctual_lights: placed.lights,
        cameras: placed.cameras,
        graph: placed.graph,
        animations: anims.stored,
        info: SceneInfo::default(),
    };
    scene.info = SceneInfo {
        file: path.display().to_string(),
        scene_index,
        scenes: scene_count,
        nodes: root.nodes.len(),
        meshes: root.meshes.len(),
        mesh_instances: scene.instances.len(),
        triangles: scene.triangle_count(),
        bounds_min: bounds.min.to_array(),
        bounds_max: bounds.max.to_array(),
        materials: root.materials.len(),
        lights: scene.punctual_lights.len(),
        emissive_triangles,
        cameras: scene.cameras.len(),
        skipped_cameras: placed.skipped_cameras,
        animations: anims.animations,
        channels: anims.channels,
        animation_time_range: anims.time_range,
        animation_names: scene.animations.iter().map(|a| a.name.clone()).collect(),
        warnings,
    };
    Ok(scene)
}
