use crate::math::{Vec2, Vec3};
use crate::scene::Scene;

/// The local geometry at a ray–surface hit, in world space.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceInteraction {
    /// Hit point, metres.
    pub p: Vec3,
    /// Unit geometric normal on the front (counter-clockwise) side of the triangle.
    pub ng: Vec3,
    /// Unit shading normal (interpolated vertex normals), on the same side as `ng`.
    pub ns: Vec3,
    /// Texture coordinates (zero when the mesh has none).
    pub uv: Vec2,
    /// Material index.
    pub material: u32,
    /// Instance index.
    pub instance: u32,
    /// Triangle index within the instance's mesh.
    pub triangle: u32,
}

impl Scene {
    /// The interaction at barycentrics (`b1`, `b2`) of `triangle` of `instance`.
    #[must_use]
    pub fn interaction(
        &self,
        instance: u32,
        triangle: u32,
        b1: f32,
        b2: f32,
    ) -> SurfaceInteraction {
        let inst = &self.instances[instance as usize];
        let mesh = &self.meshes[inst.mesh as usize];
        let idx = mesh.triangles[triangle as usize];
        let [p0, p1, p2] = idx.map(|i| mesh.positions[i as usize]);
        let b0 = 1.0 - b1 - b2;
        let p_obj = p0 * b0 + p1 * b1 + p2 * b2;
        let p = inst.world_from_object.transform_point3(p_obj);
        // Object-space face normal through the inverse transpose: the front side stays the
        // counter-clockwise side even under mirroring transforms (glTF's rule).
        let ng = (inst.normal_to_world * (p1 - p0).cross(p2 - p0)).normalize();
        let ns = match &mesh.normals {
            Some(n) => {
                let [n0, n1, n2] = idx.map(|i| n[i as usize]);
                let s = (inst.normal_to_world * (n0 * b0 + n1 * b1 + n2 * b2)).normalize_or_zero();
                if s == Vec3::ZERO {
                    ng
                } else if s.dot(ng) < 0.0 {
                    -s
                } else {
                    s
                }
            }
            None => ng,
        };
        let uv = match &mesh.uvs {
            Some(uv) => {
                let [u0, u1, u2] = idx.map(|i| uv[i as usize]);
                u0 * b0 + u1 * b1 + u2 * b2
            }
            None => Vec2::ZERO,
        };
        SurfaceInteraction {
            p,
            ng,
            ns,
            uv,
            material: mesh.triangle_materials[triangle as usize],
            instance,
            triangle,
        }
    }
}
