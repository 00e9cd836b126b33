use glam::{UVec2, Vec3, Vec3A};
use obvhs::{BvhBuildParams, cwbvh::CwBvh, ray::RayHit, triangle::Triangle};

use crate::accel::{WatertightRay, ploc};
use crate::math::Aabb;

/// The bottom level: an 8-wide BVH over one mesh's triangles in object space.
#[derive(Clone, Debug)]
pub struct MeshBvh {
    bvh: CwBvh,
    /// Triangle corners in BVH leaf order.
    corners: Vec<[Vec3A; 3]>,
    /// Original triangle index of each entry of `corners`.
    original: Vec<u32>,
    bounds: Aabb,
}

impl MeshBvh {
    /// Builds the BVH of the triangles `triangles` over `positions` (object space, metres).
    /// Triangles must be non-degenerate (the loader guarantees it).
    #[must_use]
    pub fn new(positions: &[Vec3], triangles: &[[u32; 3]], params: BvhBuildParams) -> Self {
        let tris: Vec<Triangle> = triangles
            .iter()
            .map(|t| {
                let [v0, v1, v2] = t.map(|i| Vec3A::from(positions[i as usize]));
                Triangle { v0, v1, v2 }
            })
            .collect();
        let bounds =
            Aabb::from_points(tris.iter().flat_map(|t| [t.v0, t.v1, t.v2].map(Vec3::from)));
        if tris.is_empty() {
            return MeshBvh {
                bvh: CwBvh::default(),
                corners: Vec::new(),
                original: Vec::new(),
                bounds,
            };
        }
        let bvh = ploc::build_cwbvh_from_tris(&tris, params);
        let original: Vec<u32> = bvh.primitive_indices.clone();
        let corners = original
            .iter()
            .map(|&i| {
                let t = &tris[i as usize];
                [t.v0, t.v1, t.v2]
            })
            .collect();
        MeshBvh {
            bvh,
            corners,
            original,
            bounds,
        }
    }

    /// Object-space bounds of the mesh.
    #[must_use]
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Number of triangles.
    #[must_use]
    pub fn len(&self) -> usize {
        self.corners.len()
    }

    /// True when the mesh has no triangles.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.corners.is_empty()
    }

    /// Closest hit of the object-space ray `origin + t · dir` with `t` in (0, `t_max`]:
    /// `(t, original triangle, b1, b2)`.
    #[must_use]
    pub fn intersect(&self, origin: Vec3A, dir: Vec3A, t_max: f32) -> Option<(f32, u32, f32, f32)> {
        if self.is_empty() {
            return None;
        }
        let wt = WatertightRay::new(origin, dir);
        let (ray, back) = traversal_ray(origin, dir, t_max);
        let mut hit = RayHit::none();
        let mut bary = (0.0, 0.0);
        self.bvh.ray_traverse(ray, &mut hit, |r, slot| {
            let [p0, p1, p2] = self.corners[slot];
            match wt.intersect(p0, p1, p2, 0.0, r.tmax - back) {
                Some((t, b1, b2)) => {
                    bary = (b1, b2);
                    t + back
                }
                None => f32::INFINITY,
            }
        });
        // `bary` belongs to the last accepted (closest) candidate: the traversal shortens
        // the ray on every accepted hit, so any later candidate must be closer.
        let t = hit.t - back;
        (hit.t < ray.tmax).then(|| (t, self.original[hit.primitive_id as usize], bary.0, bary.1))
    }

    /// True when some triangle is hit with `t` in (0, `t_max`).
    #[must_use]
    pub fn occluded(&self, origin: Vec3A, dir: Vec3A, t_max: f32) -> bool {
        if self.is_empty() {
            return false;
        }
        let wt = WatertightRay::new(origin, dir);
        let (ray, _) = traversal_ray(origin, dir, t_max);
        !self.bvh.ray_traverse_miss(ray, |_, slot| {
            let [p0, p1, p2] = self.corners[slot];
            match wt.intersect(p0, p1, p2, 0.0, t_max) {
                Some((t, _, _)) if t < t_max => 0.0,
                _ => f32::INFINITY,
            }
        })
    }

    /// Calls `f(original triangle, corners)` for every triangle whose leaf box overlaps the
    /// object-space box `query` (a superset of the overlapping triangles).
    pub fn for_each_candidate(&self, query: &Aabb, mut f: impl FnMut(u32, [Vec3A; 3])) {
        if self.is_empty() {
            return;
        }
        let q = query.to_obvhs();
        let mut state = self.bvh.new_traversal(Vec3A::ZERO);
        let mut node;
        obvhs::traverse!(
            self.bvh,
            node,
            state,
            node.intersect_aabb(&q, state.oct_inv4),
            {
                let slot = state.primitive_id as usize;
                f(self.original[slot], self.corners[slot]);
            }
        );
    }
}

/// obvhs's 8-wide node test ignores child boxes that the ray leaves before t = 1e-4 (its
/// `EPSILON`), which would miss triangles just in front of the origin — e.g. the second
/// wall of a corner seen from a point pushed off the first. The traversal therefore starts
/// a little behind the origin; the triangle test still uses the real ray. Returns the
/// traversal ray and how far back (in `t` units) it starts.
fn traversal_ray(origin: Vec3A, dir: Vec3A, t_max: f32) -> (obvhs::ray::Ray, f32) {
    const BACK_OFF: f32 = 4e-4;
    let back = BACK_OFF / dir.length().max(1e-30);
    let dir = positive_zeros(dir);
    let ray = obvhs::ray::Ray::new(origin - dir * back, dir, 0.0, t_max + back);
    (ray, back)
}

/// `v` with every −0.0 component turned into +0.0. obvhs's 8-wide traversal misses every
/// hit of a ray with a −0.0 direction component (e.g. exactly `−Vec3::Y`): its octant
/// and its inverse direction disagree on the sign of zero.
#[inline]
pub(crate) fn positive_zeros(v: Vec3A) -> Vec3A {
    v + Vec3A::ZERO
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Depth of an 8-wide BVH: a node's internal children sit side by side from
    /// `child_base_idx`, one per set bit of `imask`.
    fn depth(bvh: &CwBvh) -> usize {
        let mut deepest = 0;
        let mut stack = vec![(0usize, 1usize)];
        while let Some((node, d)) = stack.pop() {
            deepest = deepest.max(d);
            let n = &bvh.nodes[node];
            let base = n.child_base_idx as usize;
            stack.extend((0..n.imask.count_ones() as usize).map(|k| (base + k, d + 1)));
        }
        deepest
    }

    /// 20,000 copies of one triangle (plus a few others): obvhs's PLOC chained them (an O(n²)
    /// build: 16,000 took 14.7 s); the 8-wide tree must be about log8 n deep, and every
    /// copy must still be found.
    #[test]
    fn repeated_triangles_give_a_shallow_tree() {
        let n = 20_000u32;
        let mut positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ];
        let mut triangles = vec![[0, 1, 2]; n as usize];
        for k in 0..10 {
            let x = 2.0 + k as f32;
            let base = positions.len() as u32;
            positions.extend([
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x + 1.0, 0.0, 0.0),
                Vec3::new(x, 0.0, 1.0),
            ]);
            triangles.insert(k * 1000, [base, base + 1, base + 2]);
        }
        let mesh = MeshBvh::new(&positions, &triangles, BvhBuildParams::medium_build());
        assert_eq!(mesh.len(), triangles.len());
        let d = depth(&mesh.bvh);
        // 20,010 triangles in leaves of up to 3: ⌈log8 6,670⌉ + 1 = 6 when balanced.
        assert!(d <= 10, "depth {d}");
        // Every repeated triangle overlaps a box around it, so each is a candidate.
        let mut found = vec![false; triangles.len()];
        let query = Aabb::new(Vec3::splat(-0.1), Vec3::new(1.1, 0.1, 1.1));
        mesh.for_each_candidate(&query, |t, _| found[t as usize] = true);
        for (t, tri) in triangles.iter().enumerate() {
            assert!(found[t] || tri[0] != 0, "triangle {t}");
        }
        let down = Vec3A::NEG_Y + Vec3A::ZERO;
        let hit = mesh.intersect(Vec3A::new(0.2, 1.0, 0.3), down, f32::INFINITY);
        assert!(hit.is_some_and(
            |(t, tri, _, _)| (t - 1.0).abs() < 1e-5 && triangles[tri as usize][0] == 0
        ));
        let hit = mesh.intersect(Vec3A::new(5.2, 1.0, 0.3), down, f32::INFINITY);
        assert!(hit.is_some_and(
            |(t, tri, _, _)| (t - 1.0).abs() < 1e-5 && triangles[tri as usize][0] != 0
        ));
        assert!(mesh.occluded(Vec3A::new(0.2, 1.0, 0.3), down, 2.0));
    }
}
