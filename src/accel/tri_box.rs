use glam::Vec3;

use crate::math::Aabb;

/// Exact triangle / axis-aligned box overlap by the separating-axis theorem
/// (Akenine-Möller 2001): the box axes, the triangle normal and the nine edge cross
/// products. Touching counts as overlap.
#[must_use]
pub fn triangle_overlaps_box(tri: [Vec3; 3], aabb: &Aabb) -> bool {
    let c = aabb.center();
    let h = aabb.extent() * 0.5;
    let v = tri.map(|p| p - c);
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    // Axis test: projections of the triangle and the box onto `axis` must overlap.
    let separated = |axis: Vec3| {
        let p = v.map(|q| q.dot(axis));
        let r = h.x * axis.x.abs() + h.y * axis.y.abs() + h.z * axis.z.abs();
        let (lo, hi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
        lo > r || hi < -r
    };
    for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
        if separated(axis) {
            return false;
        }
    }
    if separated(e[0].cross(e[1])) {
        return false;
    }
    for edge in e {
        for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
            let a = edge.cross(axis);
            if a != Vec3::ZERO && separated(a) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{CounterRng, Domain};

    /// Oracle: sample points of the triangle densely; any inside the box proves overlap.
    /// Used one way only (sampling can miss thin overlaps), plus a separating-plane check
    /// the other way.
    #[test]
    fn agrees_with_sampling_oracle() {
        let mut rng = CounterRng::new(Domain::Misc, 11, 0, 0);
        let mut r3 = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 4.0 - 2.0;
        let aabb = Aabb::new(Vec3::splat(-0.5), Vec3::splat(0.5));
        for _ in 0..2000 {
            let tri = [r3(), r3(), r3()];
            let overlap = triangle_overlaps_box(tri, &aabb);
            let sampled = (0..=40).any(|i| {
                (0..=40 - i).any(|j| {
                    let (b1, b2) = (i as f32 / 40.0, j as f32 / 40.0);
                    aabb.contains(tri[0] * (1.0 - b1 - b2) + tri[1] * b1 + tri[2] * b2)
                })
            });
            if sampled {
                assert!(overlap, "{tri:?} has a point in the box");
            }
            if !overlap {
                // Separated: no vertex inside either.
                assert!(tri.iter().all(|p| !aabb.contains(*p)));
            }
        }
    }
}
