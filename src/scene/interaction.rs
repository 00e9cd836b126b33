use crate::math::{Vec2, Vec3, prefetch};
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
    /// Starts loading what [`Scene::interaction`] first reads of `triangle` of
    /// `instance`: its vertex indices and its material. Out-of-range indices are ignored.
    #[inline]
    pub fn prefetch_triangle(&self, instance: u32, triangle: u32) {
        if let Some(mesh) = self.mesh_of(instance) {
            let t = triangle as usize;
            if let Some(idx) = mesh.triangles.get(t) {
                prefetch(idx, 1);
            }
            if let Some(m) = mesh.triangle_materials.get(t) {
                prefetch(m, 1);
            }
        }
    }

    /// Starts loading the vertex data (positions, normals, texture coordinates) that
    /// [`Scene::interaction`] reads for `triangle` of `instance`. Reads the triangle's
    /// vertex indices, so it pays off after [`Scene::prefetch_triangle`] had time to
    /// bring them in. Out-of-range indices are ignored.
    #[inline]
    pub fn prefetch_vertices(&self, instance: u32, triangle: u32) {
        let Some(mesh) = self.mesh_of(instance) else {
            return;
        };
        let Some(idx) = mesh.triangles.get(triangle as usize) else {
            return;
        };
        for &i in idx {
            let i = i as usize;
            if let Some(p) = mesh.positions.get(i) {
                prefetch(p, 1);
            }
            if let Some(n) = mesh.normals.as_ref().and_then(|n| n.get(i)) {
                prefetch(n, 1);
            }
            if let Some(uv) = mesh.uvs.as_ref().and_then(|uv| uv.get(i)) {
                prefetch(uv, 1);
            }
        }
    }

    /// The mesh of instance `instance`, if both exist.
    #[inline]
    fn mesh_of(&self, instance: u32) -> Option<&crate::scene::Mesh> {
        let inst = self.instances.get(instance as usize)?;
        self.meshes.get(inst.mesh as usize)
    }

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
        let ng = face_normal(inst.normal_to_world * (p1 - p0).cross(p2 - p0));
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

/// `n` normalized. A transform that stretches normals a lot (a mesh scaled far down along
/// one axis) can make `n`'s squared length overflow, and `normalize` then gives zero: such
/// a vector is scaled to a largest component of 1 first. The common case is unchanged bit
/// for bit.
#[inline]
fn face_normal(n: Vec3) -> Vec3 {
    let unit = n.normalize();
    if unit.is_finite() && unit != Vec3::ZERO {
        return unit;
    }
    let largest = n.abs().max_element();
    if largest.is_finite() && largest > 0.0 {
        (n / largest).normalize()
    } else {
        unit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_normals_survive_overflowing_squares() {
        let n = Vec3::new(3.0, 0.0, 4.0);
        assert_eq!(
            face_normal(n),
            n.normalize(),
            "the common case is untouched"
        );
        // Squared length overflows f32: normalize alone gives zero.
        let big = Vec3::new(3e30, 0.0, 4e30);
        assert_eq!(big.normalize(), Vec3::ZERO);
        assert!((face_normal(big) - Vec3::new(0.6, 0.0, 0.8)).length() < 1e-6);
    }
}
