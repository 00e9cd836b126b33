use crate::color::Rgb;
use crate::math::Vec2;

/// A 2-D texture of linear-RGB texels, sampled bilinearly with repeat wrapping (the glTF
/// sampler default).
#[derive(Clone, Debug)]
pub struct Texture {
    /// Width in texels.
    pub width: usize,
    /// Height in texels.
    pub height: usize,
    /// Row-major texels, top row first (glTF UV (0, 0) is the top-left corner).
    pub texels: Vec<Rgb>,
}

impl Texture {
    /// Bilinear lookup at texture coordinates `uv` (repeat wrap).
    #[must_use]
    pub fn sample(&self, uv: Vec2) -> Rgb {
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let wrap = |v: f32, n: usize| (v as i64).rem_euclid(n as i64) as usize;
        let texel = |xi: f32, yi: f32| {
            self.texels[wrap(yi, self.height) * self.width + wrap(xi, self.width)]
        };
        texel(x0, y0) * ((1.0 - fx) * (1.0 - fy))
            + texel(x0 + 1.0, y0) * (fx * (1.0 - fy))
            + texel(x0, y0 + 1.0) * ((1.0 - fx) * fy)
            + texel(x0 + 1.0, y0 + 1.0) * (fx * fy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_interpolates_and_wraps() {
        let t = Texture {
            width: 2,
            height: 1,
            texels: vec![Rgb::splat(0.0), Rgb::splat(1.0)],
        };
        // Texel centres.
        assert!((t.sample(Vec2::new(0.25, 0.5)).0[0] - 0.0).abs() < 1e-6);
        assert!((t.sample(Vec2::new(0.75, 0.5)).0[0] - 1.0).abs() < 1e-6);
        // Half way between the centres, and across the wrap seam.
        assert!((t.sample(Vec2::new(0.5, 0.5)).0[0] - 0.5).abs() < 1e-6);
        assert!((t.sample(Vec2::new(1.0, 0.5)).0[0] - 0.5).abs() < 1e-6);
        assert!((t.sample(Vec2::new(1.25, 0.5)).0[0] - 0.0).abs() < 1e-6);
    }
}
