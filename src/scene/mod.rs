//! The validated scene: meshes in object space, their instances in the world, materials,
//! textures, lights and cameras.
//!
//! The scene keeps its node hierarchy ([`SceneGraph`]) and the glTF animations of its file
//! ([`StoredAnimation`]), so that animation (`crate::anim`) can change local transforms and
//! recompute world transforms with [`Scene::update_world_transforms`].
//!
//! A [`Scene`] is produced by [`crate::load`] (or built by hand) and is always valid: every
//! index is in range, every transform finite and invertible, every triangle non-degenerate.
//! Rendering code therefore never fails on it.

mod camera;
mod graph;
mod info;
mod instance;
mod interaction;
mod light;
mod material;
mod mesh;
mod stored_animation;
mod texture;

pub use camera::Camera;
pub use graph::{LightSource, LocalTransform, SceneGraph, SceneNode, light_pose, rigid_part};
pub use info::SceneInfo;
pub use instance::Instance;
pub use interaction::SurfaceInteraction;
pub use light::{Light, LightRef, LightSet};
pub use material::{Material, TextureRef};
pub use mesh::Mesh;
pub use stored_animation::{ChannelPath, Interpolation, StoredAnimation, StoredChannel};
pub use texture::Texture;

/// Largest world-space coordinate a scene may reach, metres (a million kilometres; f32's
/// step there is 64 m). Within it, edges are at most 2·10⁹ m, so a triangle's cross
/// product, its squared length and so its area and normal stay finite; beyond it the BVH,
/// the light set and the tracer would meet infinities. The loader refuses such files and
/// the engine such edits.
pub const MAX_WORLD_COORDINATE: f32 = 1e9;

use crate::math::{Aabb, Affine3A, Vec3};

/// A complete, validated scene.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Triangle meshes in object space; instances refer to them by index.
    pub meshes: Vec<Mesh>,
    /// Placed copies of meshes (one per glTF node with a mesh, in the chosen scene).
    pub instances: Vec<Instance>,
    /// Materials referred to by mesh triangles.
    pub materials: Vec<Material>,
    /// Decoded textures (linear RGB).
    pub textures: Vec<Texture>,
    /// Punctual lights (point, spot, directional); emissive triangles become area lights in
    /// [`LightSet`].
    pub punctual_lights: Vec<Light>,
    /// Cameras in scene order.
    pub cameras: Vec<Camera>,
    /// The node hierarchy the instances, lights and cameras were placed by.
    pub graph: SceneGraph,
    /// The file's glTF animations (all of them, whichever scene was loaded).
    pub animations: Vec<StoredAnimation>,
    /// What the loader saw (counts, names, animation summary).
    pub info: SceneInfo,
}

impl Scene {
    /// World-space bounds of every instance (rest pose), metres.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.instances
            .iter()
            .fold(Aabb::EMPTY, |b, inst| b.union(self.instance_bounds(inst)))
    }

    /// World-space bounds of one instance.
    #[must_use]
    pub fn instance_bounds(&self, inst: &Instance) -> Aabb {
        self.meshes[inst.mesh as usize]
            .bounds
            .transformed(&inst.world_from_object)
    }

    /// Number of triangles over all instances.
    #[must_use]
    pub fn triangle_count(&self) -> usize {
        self.instances
            .iter()
            .map(|i| self.meshes[i.mesh as usize].triangles.len())
            .sum()
    }

    /// The camera to render from: camera `index` of [`Scene::cameras`] (the perspective
    /// cameras) if given, else the first camera, else a default framing of the scene
    /// bounds for the image aspect `aspect` (width / height).
    pub fn camera_or_default(&self, index: Option<usize>, aspect: f32) -> crate::Result<Camera> {
        match index {
            Some(i) => self.cameras.get(i).cloned().ok_or_else(|| {
                let skipped = match self.info.skipped_cameras {
                    0 => String::new(),
                    n => format!(
                        "; {n} orthographic one{} skipped",
                        if n == 1 { "" } else { "s" }
                    ),
                };
                crate::Error::InvalidSetting(format!(
                    "camera {i} does not exist (the scene has {} perspective camera{}{skipped})",
                    self.cameras.len(),
                    if self.cameras.len() == 1 { "" } else { "s" }
                ))
            }),
            None => Ok(self
                .cameras
                .first()
                .cloned()
                .unwrap_or_else(|| Camera::framing(self.bounds(), aspect))),
        }
    }

    /// The first node occurrence in [`Scene::graph`] called `name`.
    #[must_use]
    pub fn node_by_name(&self, name: &str) -> Option<usize> {
        self.graph.nodes.iter().position(|n| n.name == name)
    }

    /// Recomputes the world transforms of every node from the local transforms in
    /// [`Scene::graph`], then moves every instance, punctual light and camera placed by a
    /// node. An unchanged hierarchy reproduces the loaded transforms bit for bit.
    ///
    /// The local transforms must keep every instance and camera transform invertible
    /// (the loader and `crate::anim` ensure it). A light whose node transform collapses
    /// its −Z axis points straight down (−Y) rather than nowhere.
    pub fn update_world_transforms(&mut self) {
        self.graph.update_world();
        for node in &self.graph.nodes {
            let world = Affine3A::from_mat4(node.world);
            for &i in &node.instances {
                self.instances[i].set_transform(world);
            }
            for &c in &node.cameras {
                self.cameras[c].world_from_camera = rigid_part(world);
            }
            if !node.lights.is_empty() {
                let (position, mut direction) = light_pose(world);
                if direction == Vec3::ZERO {
                    direction = Vec3::NEG_Y;
                }
                for &l in &node.lights {
                    self.punctual_lights[l].set_pose(position, direction);
                }
            }
        }
    }

    /// Moves instance `index` to a new `world_from_object` transform.
    pub fn set_instance_transform(&mut self, index: usize, world_from_object: Affine3A) {
        self.instances[index].set_transform(world_from_object);
    }
}
