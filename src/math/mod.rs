//! Geometry primitives shared by every stage: rays, boxes, orthonormal frames.
//!
//! Positions are in metres; directions are unit length unless a doc says otherwise.

mod aabb;
mod frame;
mod huge_pages;
mod prefetch;
mod ray;

pub use aabb::Aabb;
pub use frame::Frame;
pub use glam::{Affine3A, Mat3, Mat4, Quat, Vec2, Vec3, Vec3A, Vec4};
pub use huge_pages::reserve_exact_huge;
pub use prefetch::prefetch;
pub use ray::Ray;

/// Offsets a surface point along its geometric normal `ng` so that a ray leaving it towards
/// `dir` does not hit the surface it starts on. The offset scales with the magnitude of the
/// coordinates because f32 rounding error does.
#[must_use]
pub fn offset_origin(p: Vec3, ng: Vec3, dir: Vec3) -> Vec3 {
    let scale = 1e-4_f32.max(p.abs().max_element() * 2e-6);
    if ng.dot(dir) >= 0.0 {
        p + ng * scale
    } else {
        p - ng * scale
    }
}
