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

    /// Recomputes [`Mesh::bounds`] from the triangles.
    pub fn update_bounds(&mut self) {
        self.bounds = Aabb::from_points(
            self.triangles
                .iter()
                .flat_map(|t| t.iter().map(|&i| self.positions[i as usize])),
        );
    }
}
