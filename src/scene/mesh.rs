use crate::math::{Aabb, Vec2, Vec3};

/// A triangle mesh in object space.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// glTF mesh name (or `mesh_<index>`).
    pub name: String,
    /// Vertex positions, metres (object space).
    pub positions: Vec<Vec3>,
    /// Unit vertex normals for smooth shading, when the file has them.
    pub normals: Option<Vec<Vec3>>,
    /// Texture coordinates (TEXCOORD_0), when the file has them.
    pub uvs: Option<Vec<Vec2>>,
    /// Vertex indices, counter-clockwise = front face.
    pub triangles: Vec<[u32; 3]>,
    /// Material index per triangle.
    pub triangle_materials: Vec<u32>,
    /// Object-space bounds of the positions used by triangles.
    pub bounds: Aabb,
}

impl Mesh {
    /// The three object-space corners of triangle `t`.
    #[must_use]
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|i| self.positions[i as usize])
    }

    /// How far from the origin the mesh's bounds reach when placed by `world_from_object`:
    /// the largest |coordinate| over the eight transformed corners, metres; infinite when a
    /// corner is not finite, 0 for a mesh without triangles. The loader and the engine hold
    /// it to [`crate::scene::MAX_WORLD_COORDINATE`] alike.
    #[must_use]
    pub fn reach_when_placed(&self, world_from_object: &crate::math::Affine3A) -> f32 {
        let b = self.bounds;
        if b.is_empty() {
            return 0.0;
        }
        b.corners().iter().fold(0.0_f32, |reach, &corner| {
            let world = world_from_object.transform_point3(corner);
            // max_element skips NaN, so a non-finite corner is made infinite explicitly.
            let far = if world.is_finite() {
                world.abs().max_element()
            } else {
                f32::INFINITY
            };
            reach.max(far)
        })
    }

    /// The bounds of the positions the triangles use, computed afresh (what
    /// [`Mesh::bounds`] should hold).
    #[must_use]
    pub fn triangle_bounds(&self) -> Aabb {
        Aabb::from_points(
            self.triangles
                .iter()
                .flat_map(|t| t.iter().map(|&i| self.positions[i as usize])),
        )
    }

    /// Recomputes [`Mesh::bounds`] from the triangles.
    pub fn update_bounds(&mut self) {
        self.bounds = self.triangle_bounds();
    }
}
