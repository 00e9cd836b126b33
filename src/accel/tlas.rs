use glam::{Affine3A, Vec3, Vec3A};
use obvhs::{BvhBuildParams, bvh2::Bvh2, ray::RayHit};

use crate::accel::blas::positive_zeros;
use crate::accel::{Hit, MeshBvh, triangle_overlaps_box};
use crate::math::{Aabb, Ray};

/// One placed mesh in the top level.
#[derive(Clone, Debug)]
struct TopInstance {
    mesh: u32,
    object_from_world: Affine3A,
    world_from_object: Affine3A,
    world_bounds: Aabb,
}

/// The two-level BVH of a scene: [`MeshBvh`] per mesh, a top-level BVH over instances.
#[derive(Clone)]
pub struct SceneAccel {
    meshes: Vec<MeshBvh>,
    instances: Vec<TopInstance>,
    top: Bvh2,
}

impl std::fmt::Debug for SceneAccel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneAccel")
            .field("meshes", &self.meshes.len())
            .field("instances", &self.instances.len())
            .field("top_nodes", &self.top.nodes.len())
            .finish()
    }
}

impl SceneAccel {
    /// Builds the accelerator. `meshes` yields each mesh's object-space positions and
    /// triangles; `instances` yields (mesh index, `world_from_object`) in instance order,
    /// which fixes the instance indices reported in [`Hit`].
    pub fn new<'a>(
        meshes: impl IntoIterator<Item = (&'a [Vec3], &'a [[u32; 3]])>,
        instances: impl IntoIterator<Item = (u32, Affine3A)>,
    ) -> Self {
        Self::with_params(meshes, instances, BvhBuildParams::medium_build())
    }

    /// As [`SceneAccel::new`], with explicit obvhs build settings for the meshes.
    pub fn with_params<'a>(
        meshes: impl IntoIterator<Item = (&'a [Vec3], &'a [[u32; 3]])>,
        instances: impl IntoIterator<Item = (u32, Affine3A)>,
        params: BvhBuildParams,
    ) -> Self {
        use rayon::prelude::*;
        let inputs: Vec<_> = meshes.into_iter().collect();
        let meshes: Vec<MeshBvh> = inputs
            .par_iter()
            .map(|(p, t)| MeshBvh::new(p, t, params))
            .collect();
        let instances: Vec<TopInstance> = instances
            .into_iter()
            .map(|(mesh, world_from_object)| TopInstance {
                mesh,
                object_from_world: world_from_object.inverse(),
                world_from_object,
                world_bounds: meshes[mesh as usize]
                    .bounds()
                    .transformed(&world_from_object),
            })
            .collect();
        let top = build_top(&instances);
        SceneAccel {
            meshes,
            instances,
            top,
        }
    }

    /// Number of instances.
    #[must_use]
    pub fn instance_count(&self) -> usize {
        self.instances.len()
    }

    /// World bounds of instance `i`.
    #[must_use]
    pub fn instance_bounds(&self, i: usize) -> Aabb {
        self.instances[i].world_bounds
    }

    /// Moves instance `i` to `world_from_object`. Only the instance's leaf of the top
    /// level is updated (detached and re-inserted); the mesh BVHs are untouched.
    pub fn set_instance_transform(&mut self, i: usize, world_from_object: Affine3A) {
        let inst = &mut self.instances[i];
        inst.world_from_object = world_from_object;
        inst.object_from_world = world_from_object.inverse();
        inst.world_bounds = self.meshes[inst.mesh as usize]
            .bounds()
            .transformed(&world_from_object);
        let b = top_box(inst);
        self.top.move_primitive(b, i as u32);
    }

    /// The closest hit of `ray` (unit direction) with `t` in (0, `ray.t_max`].
    #[must_use]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        if self.instances.is_empty() {
            return None;
        }
        let top_ray = obvhs::ray::Ray::new(
            ray.origin.into(),
            positive_zeros(ray.dir.into()),
            0.0,
            ray.t_max,
        );
        let mut top_hit = RayHit::none();
        let mut best: Option<Hit> = None;
        self.top.ray_traverse(top_ray, &mut top_hit, |r, slot| {
            let i = self.top.primitive_indices[slot];
            let inst = &self.instances[i as usize];
            let o = inst.object_from_world.transform_point3a(r.origin);
            let d = inst.object_from_world.transform_vector3a(r.direction);
            match self.meshes[inst.mesh as usize].intersect(o, d, r.tmax) {
                Some((t, triangle, b1, b2)) => {
                    best = Some(Hit {
                        t,
                        instance: i,
                        triangle,
                        b1,
                        b2,
                    });
                    t
                }
                None => f32::INFINITY,
            }
        });
        best
    }

    /// True when anything lies on `ray` with `t` in (0, `ray.t_max`) — a shadow ray.
    #[must_use]
    pub fn occluded(&self, ray: &Ray) -> bool {
        if self.instances.is_empty() {
            return false;
        }
        let top_ray = obvhs::ray::Ray::new(
            ray.origin.into(),
            positive_zeros(ray.dir.into()),
            0.0,
            ray.t_max,
        );
        !self.top.ray_traverse_miss(top_ray, |r, slot| {
            let inst = &self.instances[self.top.primitive_indices[slot] as usize];
            let o = inst.object_from_world.transform_point3a(r.origin);
            let d = inst.object_from_world.transform_vector3a(r.direction);
            if self.meshes[inst.mesh as usize].occluded(o, d, r.tmax) {
                0.0
            } else {
                f32::INFINITY
            }
        })
    }

    /// Calls `f(instance, triangle)` for every triangle that overlaps the world box `query`
    /// (exact triangle–box test in world space).
    pub fn overlap_box(&self, query: &Aabb, mut f: impl FnMut(u32, u32)) {
        if self.instances.is_empty() || query.is_empty() {
            return;
        }
        self.top.aabb_traverse(query.to_obvhs(), |top, node_id| {
            let node = &top.nodes[node_id as usize];
            for s in node.first_index..node.first_index + node.prim_count {
                let i = top.primitive_indices[s as usize];
                let inst = &self.instances[i as usize];
                if !inst.world_bounds.overlaps(query) {
                    continue;
                }
                let local = query.transformed(&inst.object_from_world);
                self.meshes[inst.mesh as usize].for_each_candidate(&local, |tri, corners| {
                    let world =
                        corners.map(|p| Vec3::from(inst.world_from_object.transform_point3a(p)));
                    if triangle_overlaps_box(world, query) {
                        f(i, tri);
                    }
                });
            }
            true
        });
    }

    /// Checks the top level's internal invariants (used by tests); panics on violation.
    pub fn validate(&self) {
        let boxes: Vec<obvhs::aabb::Aabb> = self.instances.iter().map(top_box).collect();
        if !boxes.is_empty() {
            self.top.validate(&boxes, false, false);
        }
    }
}

/// The top-level box of an instance; flat boxes (planes) get a small thickness so the box
/// tests of the top level stay robust.
fn top_box(inst: &TopInstance) -> obvhs::aabb::Aabb {
    let b = inst.world_bounds;
    let pad = Vec3::splat(1e-6 * (1.0 + b.max.abs().max(b.min.abs()).max_element()));
    obvhs::aabb::Aabb::new(Vec3A::from(b.min - pad), Vec3A::from(b.max + pad))
}

/// A top level with one instance per leaf, so single instances can be moved in place.
fn build_top(instances: &[TopInstance]) -> Bvh2 {
    let boxes: Vec<obvhs::aabb::Aabb> = instances.iter().map(top_box).collect();
    if boxes.is_empty() {
        return Bvh2::default();
    }
    let mut params = BvhBuildParams::fast_build();
    params.max_prims_per_leaf = 1;
    obvhs::bvh2::builder::build_bvh2(&boxes, params, &mut Default::default())
}
