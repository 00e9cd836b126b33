use glam::Vec3A;

/// A ray prepared for the watertight ray–triangle test (Woop, Benthin, Wald, JCGT 2013).
///
/// The test shears space so that the ray runs along +Z through the origin, then evaluates
/// 2-D edge functions. Edge functions of a shared edge are computed identically for both
/// triangles (with an f64 fallback when one is exactly zero), so a ray through an edge or a
/// vertex hits at least one of the triangles that share it.
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay {
    origin: Vec3A,
    kx: usize,
    ky: usize,
    kz: usize,
    sx: f32,
    sy: f32,
    sz: f32,
}

impl WatertightRay {
    /// Prepares `origin + t · dir` (any non-zero `dir`; `t` keeps its parametrisation).
    #[must_use]
    pub fn new(origin: Vec3A, dir: Vec3A) -> Self {
        let a = dir.abs();
        let kz = if a.x > a.y {
            if a.x > a.z { 0 } else { 2 }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Keep the winding of the sheared triangle: swap when the dominant axis is negative.
        if dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        WatertightRay {
            origin,
            kx,
            ky,
            kz,
            sx: dir[kx] / dir[kz],
            sy: dir[ky] / dir[kz],
            sz: 1.0 / dir[kz],
        }
    }

    /// Intersects triangle (p0, p1, p2) from either side. Returns `(t, b1, b2)` for a hit
    /// with `t_min < t ≤ t_max`, where b1 and b2 weight p1 and p2.
    #[inline]
    #[must_use]
    pub fn intersect(
        &self,
        p0: Vec3A,
        p1: Vec3A,
        p2: Vec3A,
        t_min: f32,
        t_max: f32,
    ) -> Option<(f32, f32, f32)> {
        let (kx, ky, kz) = (self.kx, self.ky, self.kz);
        let a = p0 - self.origin;
        let b = p1 - self.origin;
        let c = p2 - self.origin;
        let ax = a[kx] - self.sx * a[kz];
        let ay = a[ky] - self.sy * a[kz];
        let bx = b[kx] - self.sx * b[kz];
        let by = b[ky] - self.sy * b[kz];
        let cx = c[kx] - self.sx * c[kz];
        let cy = c[ky] - self.sy * c[kz];
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        // Exactly-zero edge functions are decided in double precision so that the two
        // triangles sharing the edge agree on the ray's side.
        if u == 0.0 || v == 0.0 || w == 0.0 {
            let (ax, ay, bx, by, cx, cy) = (
                f64::from(ax),
                f64::from(ay),
                f64::from(bx),
                f64::from(by),
                f64::from(cx),
                f64::from(cy),
            );
            u = (cx * by - cy * bx) as f32;
            v = (ax * cy - ay * cx) as f32;
            w = (bx * ay - by * ax) as f32;
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let az = self.sz * a[kz];
        let bz = self.sz * b[kz];
        let cz = self.sz * c[kz];
        let t_scaled = u * az + v * bz + w * cz;
        let inv = 1.0 / det;
        let t = t_scaled * inv;
        if !(t > t_min && t <= t_max) {
            return None;
        }
        Some((t, v * inv, w * inv))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{CounterRng, Domain};

    #[test]
    fn hits_and_barycentrics() {
        let r = WatertightRay::new(Vec3A::new(0.25, 0.25, 1.0), Vec3A::new(0.0, 0.0, -2.0));
        let (t, b1, b2) = r
            .intersect(Vec3A::ZERO, Vec3A::X, Vec3A::Y, 0.0, f32::INFINITY)
            .unwrap();
        assert!(
            (t - 0.5).abs() < 1e-6,
            "t is in units of the direction's length"
        );
        assert!((b1 - 0.25).abs() < 1e-6 && (b2 - 0.25).abs() < 1e-6);
        // Back side and range limits.
        assert!(
            r.intersect(Vec3A::ZERO, Vec3A::Y, Vec3A::X, 0.0, 1.0)
                .is_some()
        );
        assert!(
            r.intersect(Vec3A::ZERO, Vec3A::X, Vec3A::Y, 0.0, 0.4)
                .is_none()
        );
        assert!(
            r.intersect(Vec3A::ZERO, Vec3A::X, Vec3A::Y, 0.6, 1.0)
                .is_none()
        );
    }

    #[test]
    fn shared_edge_of_a_quad_never_leaks() {
        // A unit quad split along its diagonal; rays aimed exactly at diagonal points must
        // hit one of the two halves.
        let (p0, p1, p2, p3) = (
            Vec3A::new(0.0, 0.0, 0.0),
            Vec3A::new(1.0, 0.0, 0.0),
            Vec3A::new(1.0, 1.0, 0.0),
            Vec3A::new(0.0, 1.0, 0.0),
        );
        let mut rng = CounterRng::new(Domain::Misc, 9, 0, 0);
        for i in 0..20_000 {
            let s = (i as f32 + 0.5) / 20_000.0;
            let target = Vec3A::new(s, s, 0.0);
            let o = Vec3A::new(
                rng.next_f32() * 4.0 - 2.0,
                rng.next_f32() * 4.0 - 2.0,
                1.0 + rng.next_f32(),
            );
            let r = WatertightRay::new(o, target - o);
            let hit = r.intersect(p0, p1, p2, 0.0, f32::INFINITY).is_some()
                || r.intersect(p0, p2, p3, 0.0, f32::INFINITY).is_some();
            assert!(hit, "ray {i} through the shared edge leaked");
        }
    }
}
