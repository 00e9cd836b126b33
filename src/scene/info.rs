/// A summary of what the loader saw in a file, printed by `raymap info`.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SceneInfo {
    /// The file the scene came from.
    pub file: String,
    /// Index of the glTF scene that was loaded.
    pub scene_index: usize,
    /// Number of scenes in the file.
    pub scenes: usize,
    /// Number of glTF nodes in the file.
    pub nodes: usize,
    /// Number of glTF meshes in the file.
    pub meshes: usize,
    /// Mesh instances in the loaded scene (nodes with a mesh, each occurrence counted).
    pub mesh_instances: usize,
    /// Triangles over all instances of the loaded scene.
    pub triangles: usize,
    /// World-space bounds of the loaded scene, rest pose, metres (min corner).
    pub bounds_min: [f32; 3],
    /// World-space bounds, max corner.
    pub bounds_max: [f32; 3],
    /// Number of glTF materials in the file.
    pub materials: usize,
    /// Punctual lights in the loaded scene.
    pub lights: usize,
    /// Emissive triangles (area lights) in the loaded scene.
    pub emissive_triangles: usize,
    /// Perspective cameras in the loaded scene (the ones in `Scene::cameras`).
    pub cameras: usize,
    /// Camera nodes in the loaded scene that were skipped (orthographic projection).
    pub skipped_cameras: usize,
    /// Number of glTF animations in the file.
    pub animations: usize,
    /// Names of the glTF animations (`animation_<index>` when unnamed), in file order.
    pub animation_names: Vec<String>,
    /// Animation channels over all animations.
    pub channels: usize,
    /// Earliest and latest keyframe time over all animations, seconds.
    pub animation_time_range: Option<[f32; 2]>,
    /// Non-fatal problems (skipped primitives, unsupported features).
    pub warnings: Vec<String>,
}
