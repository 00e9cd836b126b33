use glam::{Affine3A, Vec3, Vec3A};
use obvhs::{BvhBuildParams, bvh2::Bvh2, ray::RayHit};

use crate::accel::blas::positive_zeros;
use crate::accel::twins::Twins;
use crate::accel::{Hit, MeshBvh, ploc, triangle_overlaps_box};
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
    /// The groups of coincident instances; the top level holds each group's leader only.
    twins: Twins,
    top: Bvh2,
    /// Build settings of the mesh BVHs, reused for meshes added later so that they get the
    /// same tree (and so the same hits at shared edges) as in a fresh build.
    params: BvhBuildParams,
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
        let twins = Twins::new(instances.iter().map(|i| (i.mesh, &i.world_from_object)));
        let top = build_top(&instances, &twins);
        SceneAccel {
            meshes,
            instances,
            twins,
            top,
            params,
        }
    }

    /// Number of meshes.
    #[must_use]
    pub fn mesh_count(&self) -> usize {
        self.meshes.len()
    }

    /// Adds the BVH of a mesh (object-space positions in metres and triangles), built with
    /// the settings of the existing meshes; returns its mesh index.
    pub fn push_mesh(&mut self, positions: &[Vec3], triangles: &[[u32; 3]]) -> u32 {
        self.meshes
            .push(MeshBvh::new(positions, triangles, self.params));
        (self.meshes.len() - 1) as u32
    }

    /// Replaces every instance by `instances` ((mesh index, `world_from_object`) in
    /// instance order) and rebuilds the top level — the tree a fresh [`SceneAccel::new`]
    /// over the same meshes and instances would have. The mesh BVHs are kept.
    pub fn set_instances(&mut self, instances: impl IntoIterator<Item = (u32, Affine3A)>) {
        self.instances = instances
            .into_iter()
            .map(|(mesh, world_from_object)| TopInstance {
                mesh,
                object_from_world: world_from_object.inverse(),
                world_from_object,
                world_bounds: self.meshes[mesh as usize]
                    .bounds()
                    .transformed(&world_from_object),
            })
            .collect();
        self.twins = Twins::new(
            self.instances
                .iter()
                .map(|i| (i.mesh, &i.world_from_object)),
        );
        self.top = build_top(&self.instances, &self.twins);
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

    /// Object space → world space of instance `i`.
    #[must_use]
    pub fn instance_transform(&self, i: usize) -> Affine3A {
        self.instances[i].world_from_object
    }

    /// Mesh index of instance `i`.
    #[must_use]
    pub fn instance_mesh(&self, i: usize) -> u32 {
        self.instances[i].mesh
    }

    /// Moves instance `i` to `world_from_object`. Only the instance's leaf of the top
    /// level is updated (detached and re-inserted), and the leaves of twins whose lead
    /// changes (see `twins.rs`); the mesh BVHs are untouched.
    pub fn set_instance_transform(&mut self, i: usize, world_from_object: Affine3A) {
        let was_leader = self.twins.is_leader(i as u32);
        let inst = &mut self.instances[i];
        inst.world_from_object = world_from_object;
        inst.object_from_world = world_from_object.inverse();
        inst.world_bounds = self.meshes[inst.mesh as usize]
            .bounds()
            .transformed(&world_from_object);
        let changes = self.twins.place(i as u32, inst.mesh, &world_from_object);
        // Leaves are added before any is taken away, so the top level never empties.
        if was_leader && self.twins.is_leader(i as u32) {
            self.top
                .move_primitive(top_box(&self.instances[i]), i as u32);
        }
        for &g in &changes.gained {
            self.top
                .insert_primitive(top_box(&self.instances[g as usize]), g);
        }
        for &l in &changes.lost {
            self.top.remove_primitive(l);
        }
    }

    /// The closest hit of `ray` (unit direction) with `t` in (0, `ray.t_max`).
    ///
    /// Among instances hit at the same `t` the lowest instance index wins, so the answer
    /// is a function of the instances alone, not of the top level's shape (which depends
    /// on the order instances were moved in): each instance's own closest hit is exactly
    /// [`SceneAccel::intersect_instance`]'s, and the winner is the smallest
    /// `(t, instance)`.
    #[must_use]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        if self.instances.is_empty() {
            return None;
        }
        let top_ray = top_ray(ray);
        let mut top_hit = RayHit::none();
        let mut best: Option<Hit> = None;
        self.top.ray_traverse(top_ray, &mut top_hit, |r, slot| {
            let i = self.top.primitive_indices[slot];
            // The mesh search admits hits a little beyond the best so far: an instance
            // that ties with it (or rounds onto it) must be seen to break the tie by index.
            let bound = best.map_or(ray.t_max, |b| tie_bound(b.t).min(ray.t_max));
            if let Some(h) = self.instance_hit(i, r, bound)
                && best.is_none_or(|b| (h.t, h.instance) < (b.t, b.instance))
            {
                best = Some(h);
            }
            // The top level prunes boxes entered beyond what it gets back; keep the margin.
            best.map_or(f32::INFINITY, |b| tie_bound(b.t))
        });
        best
    }

    /// The closest hit of `ray` (unit direction, `t` in (0, `ray.t_max`)) with instance `i`
    /// alone, bit for bit the hit [`SceneAccel::intersect`] weighs for that instance.
    #[must_use]
    pub fn intersect_instance(&self, i: usize, ray: &Ray) -> Option<Hit> {
        self.instance_hit(i as u32, &top_ray(ray), ray.t_max)
    }

    /// True when instance `i` alone is hit by `ray` (unit direction) with `t` in
    /// (0, `ray.t_max`): the any-hit form of [`SceneAccel::intersect_instance`], which stops
    /// at the first hit found. The two agree except, at most, for a hit within rounding of
    /// `ray.t_max`.
    #[must_use]
    pub fn instance_occludes(&self, i: usize, ray: &Ray) -> bool {
        let inst = &self.instances[i];
        let r = top_ray(ray);
        let o = inst.object_from_world.transform_point3a(r.origin);
        let d = inst.object_from_world.transform_vector3a(r.direction);
        self.meshes[inst.mesh as usize].occluded(o, d, ray.t_max)
    }

    /// Instance `i`'s closest hit along the top-level ray `r` below `bound`.
    fn instance_hit(&self, i: u32, r: &obvhs::ray::Ray, bound: f32) -> Option<Hit> {
        let inst = &self.instances[i as usize];
        let o = inst.object_from_world.transform_point3a(r.origin);
        let d = inst.object_from_world.transform_vector3a(r.direction);
        self.meshes[inst.mesh as usize]
            .intersect(o, d, bound)
            .map(|(t, triangle, b1, b2)| Hit {
                t,
                instance: i,
                triangle,
                b1,
                b2,
            })
    }

    /// True when anything lies on `ray` with `t` in (0, `ray.t_max`) — a shadow ray.
    #[must_use]
    pub fn occluded(&self, ray: &Ray) -> bool {
        if self.instances.is_empty() {
            return false;
        }
        !self.top.ray_traverse_miss(top_ray(ray), |r, slot| {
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
                // The leader stands for its twins, which overlap the box alike.
                let twins = self.twins.members(i);
                let local = query.transformed(&inst.object_from_world);
                self.meshes[inst.mesh as usize].for_each_candidate(&local, |tri, corners| {
                    let world =
                        corners.map(|p| Vec3::from(inst.world_from_object.transform_point3a(p)));
                    if triangle_overlaps_box(world, query) {
                        for &twin in twins {
                            f(twin, tri);
                        }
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

/// The world ray as the top level traverses it (−0.0 direction components made +0.0).
fn top_ray(ray: &Ray) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(
        ray.origin.into(),
        positive_zeros(ray.dir.into()),
        0.0,
        ray.t_max,
    )
}

/// A bound just above `t` (metres): wide enough that a mesh search bounded by it still
/// reports a hit at `t` itself through the rounding of its traversal offset (≈ 4e-4 m
/// scaled by the instance's scale; the margin covers scales up to ~10³), narrow enough to
/// keep the pruning.
fn tie_bound(t: f32) -> f32 {
    t + (t.abs() + 1.0) * 1e-6
}

/// The top-level box of an instance; flat boxes (planes) get a small thickness so the box
/// tests of the top level stay robust.
fn top_box(inst: &TopInstance) -> obvhs::aabb::Aabb {
    let b = inst.world_bounds;
    let pad = Vec3::splat(1e-6 * (1.0 + b.max.abs().max(b.min.abs()).max_element()));
    obvhs::aabb::Aabb::new(Vec3A::from(b.min - pad), Vec3A::from(b.max + pad))
}

/// A top level with one instance per leaf, so single instances can be moved in place,
/// holding only the leaders of groups of twins (built over every instance, then the
/// other twins' leaves taken out, so primitive ids stay instance indices).
fn build_top(instances: &[TopInstance], twins: &Twins) -> Bvh2 {
    let boxes: Vec<obvhs::aabb::Aabb> = instances.iter().map(top_box).collect();
    if boxes.is_empty() {
        return Bvh2::default();
    }
    let mut params = BvhBuildParams::fast_build();
    params.max_prims_per_leaf = 1;
    let mut top = ploc::build_bvh2(&boxes, params);
    if !twins.all_single() {
        for i in 0..instances.len() as u32 {
            if !twins.is_leader(i) {
                top.remove_primitive(i);
            }
        }
    }
    top
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{CounterRng, Domain};

    /// Two coincident unit quads in the plane y = 0, as instances 1 and 2 of four (the
    /// others are small boxes elsewhere, so the top level has some shape).
    fn coincident() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let p = vec![
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(-1.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, -1.0),
        ];
        (p, vec![[0, 1, 2], [0, 2, 3]])
    }

    #[test]
    fn ties_go_to_the_lowest_instance_whatever_the_tree() {
        let (p, t) = coincident();
        let far = |x: f32| Affine3A::from_translation(Vec3::new(x, 5.0, 0.0));
        let xfs = [far(-4.0), Affine3A::IDENTITY, Affine3A::IDENTITY, far(4.0)];
        let fresh = SceneAccel::new([(p.as_slice(), t.as_slice())], xfs.map(|x| (0, x)));
        // Move the instances about and back: the top level's shape changes, the hits must
        // not.
        let mut moved = fresh.clone();
        for (i, x) in [(2, far(9.0)), (1, far(-9.0)), (0, far(1.0)), (3, far(-1.0))] {
            moved.set_instance_transform(i, x);
        }
        for (i, x) in [(3, xfs[3]), (1, xfs[1]), (0, xfs[0]), (2, xfs[2])] {
            moved.set_instance_transform(i, x);
        }
        moved.validate();
        let mut rng = CounterRng::new(Domain::Misc, 3, 0, 0);
        for _ in 0..2000 {
            let o = Vec3::new(rng.next_f32() * 2.0 - 1.0, 1.0, rng.next_f32() * 2.0 - 1.0);
            let d = Vec3::new(rng.next_f32() - 0.5, -1.0, rng.next_f32() - 0.5).normalize();
            let ray = Ray::new(o, d);
            let (a, b) = (fresh.intersect(&ray), moved.intersect(&ray));
            assert_eq!(a, b);
            if let Some(h) = a {
                assert_eq!(h.instance, 1, "the tie goes to the lower index");
                assert_eq!(Some(h), fresh.intersect_instance(1, &ray));
            }
        }
    }

    #[test]
    fn any_hit_of_one_instance_agrees_with_its_closest_hit() {
        // A box of 12 triangles, moved and turned; rays from random points at random
        // lengths, some ending just short of or just past the box.
        let p: Vec<Vec3> = (0..8)
            .map(|c| Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, (c >> 2) as f32))
            .collect();
        let t = vec![
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ];
        let xf = Affine3A::from_rotation_translation(
            glam::Quat::from_rotation_y(0.4),
            Vec3::new(0.3, -0.2, 0.1),
        );
        let accel = SceneAccel::new([(p.as_slice(), t.as_slice())], [(0, xf)]);
        let mut rng = CounterRng::new(Domain::Misc, 9, 0, 0);
        let mut v = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 4.0 - 2.0;
        let mut hits = 0;
        for i in 0..4000 {
            let origin = v();
            let aim = xf.transform_point3(Vec3::splat(0.5)) + v() * 0.4;
            let dir = (aim - origin).normalize_or(Vec3::Y);
            let closest = accel.intersect_instance(0, &Ray::new(origin, dir));
            let length = match (i % 3, closest) {
                (0, Some(h)) => h.t * 0.999,
                (1, Some(h)) => h.t * 1.001,
                _ => 0.5 + 3.0 * (i % 7) as f32 / 7.0,
            };
            let seg = Ray::segment(origin, dir, length);
            let any = accel.instance_occludes(0, &seg);
            assert_eq!(any, accel.intersect_instance(0, &seg).is_some(), "ray {i}");
            hits += usize::from(any);
        }
        assert!(hits > 1000 && hits < 3000, "{hits} of 4000 hit");
    }

    /// 20,000 instances at one place: obvhs's PLOC made their top level a chain (depth ≈ n,
    /// an O(n²) build: 16,000 took 6 s); it must be balanced, and stay so after a rebuild.
    #[test]
    fn coincident_instances_give_a_balanced_top_level() {
        let (p, t) = coincident();
        let n = 20_000;
        let mut accel = SceneAccel::new(
            [(p.as_slice(), t.as_slice())],
            (0..n).map(|_| (0, Affine3A::IDENTITY)),
        );
        accel.validate();
        // ⌈log2 20,000⌉ + 1 = 16 for a perfectly balanced tree.
        let d = ploc::depth(&accel.top);
        assert!(d <= 20, "top-level depth {d} for {n} coincident instances");
        // Half of them moved onto one other spot: two coincident groups.
        let far = Affine3A::from_translation(Vec3::new(3.0, 0.0, 0.0));
        let place = |i: usize| {
            if i.is_multiple_of(2) {
                far
            } else {
                Affine3A::IDENTITY
            }
        };
        accel.set_instances((0..n).map(|i| (0, place(i))));
        accel.validate();
        let d = ploc::depth(&accel.top);
        assert!(d <= 20, "top-level depth {d} for two coincident groups");
        // Ties go to the lowest index of each group.
        for (x, lowest) in [(3.2, 0), (0.2, 1)] {
            let hit = accel.intersect(&Ray::new(Vec3::new(x, 1.0, 0.1), Vec3::NEG_Y));
            assert!(hit.is_some_and(|h| h.instance == lowest && (h.t - 1.0).abs() < 1e-5));
        }
    }

    #[test]
    fn rebuilt_instances_match_a_fresh_build() {
        let (p, t) = coincident();
        let xf = Affine3A::from_translation(Vec3::new(0.0, 0.5, 0.0));
        let mut a = SceneAccel::new([(p.as_slice(), t.as_slice())], [(0, Affine3A::IDENTITY)]);
        let m = a.push_mesh(&p, &t);
        a.set_instances([(0, Affine3A::IDENTITY), (m, xf)]);
        let b = SceneAccel::new(
            [(p.as_slice(), t.as_slice()), (p.as_slice(), t.as_slice())],
            [(0, Affine3A::IDENTITY), (1, xf)],
        );
        assert_eq!((a.mesh_count(), a.instance_count()), (2, 2));
        let ray = Ray::new(Vec3::new(0.1, 2.0, 0.2), Vec3::NEG_Y);
        assert_eq!(a.intersect(&ray), b.intersect(&ray));
        assert_eq!(a.intersect(&ray).map(|h| h.instance), Some(1));
        assert_eq!(a.instance_transform(1), xf);
        assert_eq!(a.instance_mesh(1), 1);
    }

    /// Twins moved in, out of and between groups: hits, shadow tests and box overlaps
    /// equal a brute-force pass over every instance, and a fresh build, throughout.
    #[test]
    fn twins_answer_as_every_instance_would() {
        let (p, t) = coincident();
        let spot = |k: u32| {
            Affine3A::from_rotation_translation(
                glam::Quat::from_rotation_z(0.1 * k as f32),
                Vec3::new(0.7 * k as f32, 0.3 * k as f32, 0.0),
            )
        };
        let n = 24;
        let mut rng = CounterRng::new(Domain::Misc, 17, 0, 0);
        let mut xfs: Vec<Affine3A> = (0..n).map(|i| spot(i % 3)).collect();
        let mut moved =
            SceneAccel::new([(p.as_slice(), t.as_slice())], xfs.iter().map(|&x| (0, x)));
        for step in 0..60 {
            let i = (rng.next_f32() * n as f32) as usize % n as usize;
            xfs[i] = spot((rng.next_f32() * 4.0) as u32);
            moved.set_instance_transform(i, xfs[i]);
            let fresh =
                SceneAccel::new([(p.as_slice(), t.as_slice())], xfs.iter().map(|&x| (0, x)));
            for _ in 0..60 {
                let o = Vec3::new(rng.next_f32() * 4.0 - 1.0, 2.0, rng.next_f32() * 2.0 - 1.0);
                let d = Vec3::new(rng.next_f32() - 0.5, -1.0, rng.next_f32() - 0.5).normalize();
                let ray = Ray::new(o, d);
                let brute = (0..n as usize)
                    .filter_map(|k| moved.intersect_instance(k, &ray))
                    .min_by(|a, b| (a.t, a.instance).partial_cmp(&(b.t, b.instance)).unwrap());
                assert_eq!(moved.intersect(&ray), brute, "step {step}");
                assert_eq!(fresh.intersect(&ray), brute, "step {step}");
                assert_eq!(moved.occluded(&ray), brute.is_some());
            }
            let query = Aabb::new(Vec3::new(0.5, -0.5, -0.2), Vec3::new(1.5, 0.5, 0.2));
            let mut got = Vec::new();
            moved.overlap_box(&query, |i, tri| got.push((i, tri)));
            got.sort_unstable();
            let mut want = Vec::new();
            for k in 0..n {
                let one = SceneAccel::new([(p.as_slice(), t.as_slice())], [(0, xfs[k as usize])]);
                one.overlap_box(&query, |_, tri| want.push((k, tri)));
            }
            want.sort_unstable();
            assert_eq!(got, want, "step {step}");
        }
    }
}
