use crate::color::Rgb;
use crate::math::{Aabb, Vec3};

/// Bit flags describing how a stored ray came about.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct RayFlags(pub u8);

impl RayFlags {
    /// The ray left a specular (mirror or dielectric) surface.
    pub const AFTER_SPECULAR: RayFlags = RayFlags(1);
    /// Every scattering event before this ray was specular (a caustic ray: light → specular
    /// chain → this ray), and there was at least one.
    pub const CAUSTIC: RayFlags = RayFlags(2);
    /// The ray passed through a surface (refraction).
    pub const TRANSMITTED: RayFlags = RayFlags(4);

    /// True when every flag of `other` is set.
    #[must_use]
    pub fn contains(self, other: RayFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// Union of flag sets.
    #[must_use]
    pub fn with(self, other: RayFlags) -> RayFlags {
        RayFlags(self.0 | other.0)
    }
}

/// One segment of a photon path.
///
/// The segment runs from `origin` along the unit `dir` (direction of light travel) for
/// `length` metres (∞ when the photon escapes the scene) and carries `power` watts per
/// channel. The incident direction at its end is `wi = −dir`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StoredRay {
    /// Start point, metres.
    pub origin: Vec3,
    /// Unit direction of travel.
    pub dir: Vec3,
    /// Distance to the surface the ray ended on, metres; ∞ for an escaping ray.
    pub length: f32,
    /// Power carried along the segment, W per channel.
    pub power: Rgb,
    /// Index of the photon path the ray belongs to.
    pub path: u32,
    /// Instance the ray ended on (`u32::MAX` when it escaped).
    pub end_instance: u32,
    /// Position in its path: 0 for the ray leaving the light.
    pub bounce: u8,
    /// How the ray came about.
    pub flags: RayFlags,
}

impl StoredRay {
    /// Instance id meaning "escaped".
    pub const ESCAPED: u32 = u32::MAX;

    /// A ray from `origin` along unit `dir` for `length` metres carrying `power` watts,
    /// not yet part of a path (path 0, bounce 0, no flags, ended on instance 0).
    #[must_use]
    pub fn new(origin: Vec3, dir: Vec3, length: f32, power: Rgb) -> Self {
        StoredRay {
            origin,
            dir,
            length,
            power,
            path: 0,
            end_instance: 0,
            bounce: 0,
            flags: RayFlags::default(),
        }
    }

    /// Every bit of the ray, field by field, so that comparisons tell −0 from +0 and NaNs
    /// by payload (what "the same ray set" means for incremental updates and retraces).
    #[must_use]
    pub fn to_bits(&self) -> [u32; 14] {
        let [ox, oy, oz] = self.origin.to_array().map(f32::to_bits);
        let [dx, dy, dz] = self.dir.to_array().map(f32::to_bits);
        let [pr, pg, pb] = self.power.0.map(f32::to_bits);
        [
            ox,
            oy,
            oz,
            dx,
            dy,
            dz,
            self.length.to_bits(),
            pr,
            pg,
            pb,
            self.path,
            self.end_instance,
            u32::from(self.bounce),
            u32::from(self.flags.0),
        ]
    }

    /// The end point, if the ray ended on a surface.
    #[must_use]
    pub fn end(&self) -> Option<Vec3> {
        self.length
            .is_finite()
            .then(|| self.origin + self.dir * self.length)
    }

    /// The point at distance `t` along the ray.
    #[must_use]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }

    /// Bounds of the segment clipped to `[0, min(length, clip)]`; `clip` bounds escaping
    /// rays (pass the scene diagonal, say).
    #[must_use]
    pub fn bounds(&self, clip: f32) -> Aabb {
        let t = self.length.min(clip);
        Aabb::from_points([self.origin, self.at(t)])
    }
}
