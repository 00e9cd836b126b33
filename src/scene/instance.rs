use crate::math::{Affine3A, Mat3};

/// A mesh placed in the world.
#[derive(Clone, Debug)]
pub struct Instance {
    /// The glTF node name (or `node_<index>` when the node has none).
    pub name: String,
    /// Index of the glTF node this instance comes from.
    pub node: usize,
    /// Index into [`crate::scene::Scene::meshes`].
    pub mesh: u32,
    /// Object space → world space (metres).
    pub world_from_object: Affine3A,
    /// World space → object space.
    pub object_from_world: Affine3A,
    /// Maps object-space normals to world space (inverse transpose of the linear part).
    pub normal_to_world: Mat3,
    /// True when the transform mirrors (negative determinant): winding, and so the front
    /// face, flips.
    pub flips_winding: bool,
}

impl Instance {
    /// An instance of `mesh` under `world_from_object`, which must be finite and invertible
    /// (the loader checks this).
    #[must_use]
    pub fn new(name: String, node: usize, mesh: u32, world_from_object: Affine3A) -> Self {
        let mut inst = Instance {
            name,
            node,
            mesh,
            world_from_object,
            object_from_world: Affine3A::IDENTITY,
            normal_to_world: Mat3::IDENTITY,
            flips_winding: false,
        };
        inst.set_transform(world_from_object);
        inst
    }

    /// Replaces the transform and its derived matrices.
    pub fn set_transform(&mut self, world_from_object: Affine3A) {
        self.world_from_object = world_from_object;
        self.object_from_world = world_from_object.inverse();
        let linear = Mat3::from(world_from_object.matrix3);
        self.normal_to_world = linear.inverse().transpose();
        self.flips_winding = linear.determinant() < 0.0;
    }
}
