use glam::Vec3;

/// A ray `origin + t · dir` for `t` in `[0, t_max]`.
///
/// `dir` is unit length for world-space rays (so `t` is a distance in metres); rays
/// transformed into an instance's object space keep the world `t` parametrisation and
/// therefore carry a non-unit direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point, metres.
    pub origin: Vec3,
    /// Direction of travel.
    pub dir: Vec3,
    /// Largest accepted parameter (∞ for an unbounded ray).
    pub t_max: f32,
}

impl Ray {
    /// An unbounded ray.
    #[must_use]
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        debug_assert!(origin.is_finite() && dir.is_finite());
        Ray {
            origin,
            dir,
            t_max: f32::INFINITY,
        }
    }

    /// A ray limited to `[0, t_max]`.
    #[must_use]
    pub fn segment(origin: Vec3, dir: Vec3, t_max: f32) -> Self {
        debug_assert!(origin.is_finite() && dir.is_finite() && !t_max.is_nan());
        Ray { origin, dir, t_max }
    }

    /// The point at parameter `t`.
    #[must_use]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}
