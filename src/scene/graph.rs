use crate::color::Rgb;
use crate::math::{Affine3A, Mat4, Quat, Vec3};

/// A node's transform relative to its parent (metres, radians), as the file gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LocalTransform {
    /// parent_from_local = T × R × S. The rotation is stored as given and normalised
    /// whenever the matrix is formed.
    Trs {
        /// Translation, metres.
        translation: Vec3,
        /// Rotation quaternion (x, y, z, w); need not be unit length.
        rotation: Quat,
        /// Per-axis scale factors.
        scale: Vec3,
    },
    /// A column-major parent_from_local matrix (glTF `matrix`).
    Matrix(Mat4),
}

impl Default for LocalTransform {
    fn default() -> Self {
        LocalTransform::Trs {
            translation: Vec3::ZERO,
            rotation: Quat::IDENTITY,
            scale: Vec3::ONE,
        }
    }
}

impl LocalTransform {
    /// parent_from_local as a matrix.
    #[must_use]
    pub fn to_mat4(&self) -> Mat4 {
        match *self {
            LocalTransform::Trs {
                translation,
                rotation,
                scale,
            } => Mat4::from_scale_rotation_translation(scale, rotation.normalize(), translation),
            LocalTransform::Matrix(m) => m,
        }
    }

    /// The transform as translation, rotation and scale; a matrix is decomposed (any
    /// shear is lost), so that one component can be replaced.
    #[must_use]
    pub fn to_trs(&self) -> (Vec3, Quat, Vec3) {
        match *self {
            LocalTransform::Trs {
                translation,
                rotation,
                scale,
            } => (translation, rotation, scale),
            LocalTransform::Matrix(m) => {
                let (scale, rotation, translation) = m.to_scale_rotation_translation();
                (translation, rotation, scale)
            }
        }
    }
}

/// One occurrence of a glTF node in the loaded scene.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneNode {
    /// The glTF node name (or `node_<index>` when the node has none).
    pub name: String,
    /// Index of the glTF node. A node reached through several parents has one
    /// [`SceneNode`] per occurrence, all with the same `gltf_index`.
    pub gltf_index: usize,
    /// Index of the parent occurrence in [`SceneGraph::nodes`]; `None` for scene roots.
    /// Parents always come before their children.
    pub parent: Option<usize>,
    /// parent_from_local.
    pub local: LocalTransform,
    /// world_from_local, as of the last [`crate::scene::Scene::update_world_transforms`]
    /// (or the load).
    pub world: Mat4,
    /// Indices into [`crate::scene::Scene::instances`] placed by this node.
    pub instances: Vec<usize>,
    /// Indices into [`crate::scene::Scene::punctual_lights`] placed by this node.
    pub lights: Vec<usize>,
    /// Indices into [`crate::scene::Scene::cameras`] placed by this node.
    pub cameras: Vec<usize>,
}

/// The parameters a punctual light's emission is formed from (KHR_lights_punctual).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSource {
    /// Index of the node occurrence in [`SceneGraph::nodes`] that places the light.
    pub node: usize,
    /// Linear RGB colour (dimensionless).
    pub color: Rgb,
    /// Intensity: W·sr⁻¹ for point and spot lights, W·m⁻² for directional lights.
    pub intensity: f32,
}

impl LightSource {
    /// The light's emission, `color × intensity` (W·sr⁻¹ or W·m⁻² per channel).
    #[must_use]
    pub fn emission(&self) -> Rgb {
        self.color * self.intensity
    }
}

/// The node hierarchy of the loaded scene, kept so that changing a local transform can
/// move everything below it.
///
/// Empty for scenes built by hand; then nothing is attached and updates change nothing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneGraph {
    /// Node occurrences in depth-first order (parents before children).
    pub nodes: Vec<SceneNode>,
    /// One entry per [`crate::scene::Scene::punctual_lights`] entry, same order.
    pub lights: Vec<LightSource>,
}

impl SceneGraph {
    /// Recomputes [`SceneNode::world`] of every node from the local transforms.
    ///
    /// Uses the loader's exact arithmetic (`parent × local`, with the identity as the
    /// parent of a root), so an unchanged hierarchy reproduces the loaded transforms bit
    /// for bit.
    pub fn update_world(&mut self) {
        for i in 0..self.nodes.len() {
            let parent = self.nodes[i]
                .parent
                .map_or(Mat4::IDENTITY, |p| self.nodes[p].world);
            self.nodes[i].world = parent * self.nodes[i].local.to_mat4();
        }
    }

    /// Occurrences of glTF node `gltf_index`, in order.
    pub fn occurrences(&self, gltf_index: usize) -> impl Iterator<Item = usize> + '_ {
        self.nodes
            .iter()
            .enumerate()
            .filter(move |(_, n)| n.gltf_index == gltf_index)
            .map(|(i, _)| i)
    }
}

/// A camera frame from a node's world transform: rotation and translation only (scale is
/// dropped, so the frame stays rigid).
#[must_use]
pub fn rigid_part(world: Affine3A) -> Affine3A {
    let (_, rotation, translation) = world.to_scale_rotation_translation();
    Affine3A::from_rotation_translation(rotation, translation)
}

/// World position (metres) and unit emission axis (the node's −Z) of a light placed by a
/// node with world transform `world`. The axis is zero when the transform collapses −Z.
#[must_use]
pub fn light_pose(world: Affine3A) -> (Vec3, Vec3) {
    let position = Vec3::from(world.translation);
    let direction = world.transform_vector3(Vec3::NEG_Z).normalize_or_zero();
    (position, direction)
}
