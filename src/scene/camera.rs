use crate::math::{Aabb, Affine3A, Quat, Ray, Vec2, Vec3};

/// A pinhole perspective camera looking down its local −Z axis, +Y up.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// glTF camera or node name.
    pub name: String,
    /// Camera space → world space (rigid; scale is ignored).
    pub world_from_camera: Affine3A,
    /// Vertical field of view, radians.
    pub yfov: f32,
    /// Aspect ratio (width / height) from the file, if it gives one. Rendering uses the
    /// image's own aspect ratio.
    pub aspect_ratio: Option<f32>,
}

impl Camera {
    /// A camera that frames `bounds` from the +Z side, slightly above, with a 45° vertical
    /// field of view, for scenes without a camera.
    #[must_use]
    pub fn framing(bounds: Aabb, aspect: f32) -> Self {
        let (center, radius) = if bounds.is_empty() {
            (Vec3::ZERO, 1.0)
        } else {
            (bounds.center(), (bounds.diagonal() * 0.5).max(1e-3))
        };
        let yfov = 45f32.to_radians();
        let half = (yfov * 0.5).tan() * aspect.min(1.0);
        let distance = radius / half.atan().sin();
        let dir = Vec3::new(0.0, 0.25, 1.0).normalize();
        let eye = center + dir * distance;
        // Columns: right, up, back (the camera looks down its −Z).
        let back = dir;
        let right = Vec3::Y.cross(back).normalize();
        let up = back.cross(right);
        let look = Affine3A::from_mat3_translation(glam::Mat3::from_cols(right, up, back), eye);
        Camera {
            name: "default framing".into(),
            world_from_camera: look,
            yfov,
            aspect_ratio: Some(aspect),
        }
    }

    /// Camera position in world space.
    #[must_use]
    pub fn position(&self) -> Vec3 {
        self.world_from_camera.translation.into()
    }

    /// The primary ray through film position `film` (pixels, origin top-left, x right,
    /// y down) of a `width × height` image. The direction is unit length.
    #[must_use]
    pub fn generate_ray(&self, film: Vec2, width: u32, height: u32) -> Ray {
        let aspect = width as f32 / height as f32;
        let tan_half = (self.yfov * 0.5).tan();
        let ndc_x = 2.0 * film.x / width as f32 - 1.0;
        let ndc_y = 1.0 - 2.0 * film.y / height as f32;
        let dir_cam = Vec3::new(ndc_x * tan_half * aspect, ndc_y * tan_half, -1.0);
        let (_, rotation, translation): (Vec3, Quat, Vec3) =
            self.world_from_camera.to_scale_rotation_translation();
        Ray::new(translation, (rotation * dir_cam).normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_down_minus_z() {
        let cam = Camera {
            name: "c".into(),
            world_from_camera: Affine3A::from_translation(Vec3::new(0.0, 1.0, 5.0)),
            yfov: 1.0,
            aspect_ratio: None,
        };
        let r = cam.generate_ray(Vec2::new(50.0, 50.0), 100, 100);
        assert!((r.dir - Vec3::NEG_Z).length() < 1e-6);
        assert_eq!(r.origin, Vec3::new(0.0, 1.0, 5.0));
        // Top edge of the image is yfov/2 above the axis.
        let top = cam.generate_ray(Vec2::new(50.0, 0.0), 100, 100);
        assert!((top.dir.y.atan2(-top.dir.z) - 0.5).abs() < 1e-5);
    }

    #[test]
    fn framing_sees_the_box_centre() {
        let b = Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0));
        let cam = Camera::framing(b, 1.5);
        let r = cam.generate_ray(Vec2::new(150.0, 50.0), 300, 100);
        let to_centre = (b.center() - r.origin).normalize();
        assert!(r.dir.dot(to_centre) > 0.9999);
    }
}
