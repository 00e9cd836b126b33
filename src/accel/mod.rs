//! Ray–scene intersection: a two-level BVH on obvhs.
//!
//! Each mesh gets an 8-wide compressed BVH (obvhs `CwBvh`) in object space — the bottom
//! level. A binary BVH (obvhs `Bvh2`, one instance per leaf) over the instances' world
//! boxes is the top level; moving an instance updates only that leaf of the top level.
//! Both levels are built by `ploc.rs`: obvhs's PLOC builder with a pairing rule that
//! keeps coincident instances and repeated triangles O(n log n).
//! Triangles are intersected with the watertight test of Woop, Benthin and Wald (2013),
//! so rays through shared edges and vertices of closed meshes never slip through.
//!
//! The accelerator sees only positions, index triples and transforms, never scene types.

mod blas;
pub(crate) mod ploc;
mod tlas;
mod tri_box;
mod twins;
mod watertight;

pub use blas::MeshBvh;
pub use tlas::SceneAccel;
pub use tri_box::triangle_overlaps_box;
pub use watertight::WatertightRay;

/// The closest intersection of a ray with the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit (metres along a unit world direction).
    pub t: f32,
    /// Instance index (as given to [`SceneAccel::new`]).
    pub instance: u32,
    /// Triangle index within the instance's mesh.
    pub triangle: u32,
    /// Barycentric weight of the triangle's second vertex.
    pub b1: f32,
    /// Barycentric weight of the triangle's third vertex.
    pub b2: f32,
}
