//! Images: an in-memory linear RGB frame buffer, EXR/PNG output, EXR input and the
//! reference comparison metrics of `shared/reference/compare.py`.
//!
//! Pixel values are linear RGB (Rec.709 primaries) radiance in W·sr⁻¹·m⁻² per channel,
//! stored row-major with the top row first (as EXR and PNG store them).

mod atomic;
pub mod compare;
pub mod edge;
mod error;
mod error_map;
pub mod read;
pub mod tonemap;
pub mod write;
mod write_channels;

pub use atomic::check_writable;
pub use compare::{Comparison, FileComparison, RegionMetrics, Regions, compare, compare_files};
pub use edge::{
    Aov, EdgeKinds, aov_beside, dilate, edge_band, edge_kind_bands, edge_kinds, edge_pixels,
};
pub use error::ImageError;
pub use error_map::error_map;
pub use read::{Channels, image_size, read_exr, read_exr_channels};
pub use tonemap::{ToneMap, ToneMapOptions};
pub use write::{check_output_format, check_output_path, write_image};
pub use write_channels::write_channels_exr;

/// Rec.709 / sRGB luminance weights for linear R, G, B.
pub const LUMINANCE_WEIGHTS: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// Luminance (same unit as the channels: W·sr⁻¹·m⁻²) of one linear RGB pixel, computed in
/// `f64` with the Rec.709 weights [`LUMINANCE_WEIGHTS`].
pub fn luminance(rgb: [f32; 3]) -> f64 {
    LUMINANCE_WEIGHTS[0] * f64::from(rgb[0])
        + LUMINANCE_WEIGHTS[1] * f64::from(rgb[1])
        + LUMINANCE_WEIGHTS[2] * f64::from(rgb[2])
}

/// A linear RGB image: `pixels[y * width + x]` is the radiance (W·sr⁻¹·m⁻² per channel)
/// of pixel column `x`, row `y`, with row 0 at the top.
///
/// The fields are public; code that builds an `Image` by hand must keep
/// `pixels.len() == width * height` (the writers and [`compare()`] check it and return
/// [`ImageError::PixelCount`] otherwise).
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major linear RGB radiance (W·sr⁻¹·m⁻² per channel), top row first.
    pub pixels: Vec<[f32; 3]>,
}

impl Image {
    /// A black (all-zero radiance) image of `width × height` pixels.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            pixels: vec![[0.0; 3]; width * height],
        }
    }

    /// An image from row-major, top-row-first linear RGB radiance (W·sr⁻¹·m⁻² per
    /// channel); fails with [`ImageError::PixelCount`] unless
    /// `pixels.len() == width * height`.
    pub fn from_pixels(
        width: usize,
        height: usize,
        pixels: Vec<[f32; 3]>,
    ) -> Result<Self, ImageError> {
        let img = Self {
            width,
            height,
            pixels,
        };
        img.check()?;
        Ok(img)
    }

    /// Checks that `pixels` holds exactly `width × height` entries.
    pub fn check(&self) -> Result<(), ImageError> {
        if self.width.checked_mul(self.height) == Some(self.pixels.len()) {
            Ok(())
        } else {
            Err(ImageError::PixelCount {
                width: self.width,
                height: self.height,
                len: self.pixels.len(),
            })
        }
    }

    /// Linear RGB radiance (W·sr⁻¹·m⁻² per channel) of pixel `(x, y)`, `y = 0` at the top.
    ///
    /// # Panics
    /// If `x >= width` or `y >= height`.
    pub fn get(&self, x: usize, y: usize) -> [f32; 3] {
        self.pixels[self.index(x, y)]
    }

    /// Sets pixel `(x, y)` (`y = 0` at the top) to linear RGB radiance `rgb`
    /// (W·sr⁻¹·m⁻² per channel).
    ///
    /// # Panics
    /// If `x >= width` or `y >= height`.
    pub fn set(&mut self, x: usize, y: usize, rgb: [f32; 3]) {
        let i = self.index(x, y);
        self.pixels[i] = rgb;
    }

    /// The first pixel, in row-major order, whose channels differ from `other`'s in any
    /// bit, or `(usize::MAX, usize::MAX)` when the sizes differ; `None` when the images
    /// are identical bit for bit.
    #[must_use]
    pub fn first_difference(&self, other: &Image) -> Option<(usize, usize)> {
        if (self.width, self.height) != (other.width, other.height) {
            return Some((usize::MAX, usize::MAX));
        }
        let bits = |p: &[f32; 3]| p.map(f32::to_bits);
        let i = self
            .pixels
            .iter()
            .zip(&other.pixels)
            .position(|(a, b)| bits(a) != bits(b))?;
        Some((i % self.width.max(1), i / self.width.max(1)))
    }

    /// Mean Rec.709 luminance (0.2126 R + 0.7152 G + 0.0722 B, in W·sr⁻¹·m⁻²) over all
    /// pixels, accumulated in `f64`; 0 for an empty image. Non-finite pixels propagate.
    pub fn mean_luminance(&self) -> f64 {
        if self.pixels.is_empty() {
            return 0.0;
        }
        let sum: f64 = self.pixels.iter().map(|&p| luminance(p)).sum();
        sum / self.pixels.len() as f64
    }

    fn index(&self, x: usize, y: usize) -> usize {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {}x{} image",
            self.width,
            self.height
        );
        y * self.width + x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_is_black_and_sized() {
        let img = Image::new(3, 2);
        assert_eq!(img.pixels.len(), 6);
        assert!(img.pixels.iter().all(|p| *p == [0.0; 3]));
        assert_eq!(img.mean_luminance(), 0.0);
    }

    #[test]
    fn get_set_row_major_top_first() {
        let mut img = Image::new(3, 2);
        img.set(2, 1, [1.0, 2.0, 3.0]);
        assert_eq!(img.get(2, 1), [1.0, 2.0, 3.0]);
        assert_eq!(img.pixels[5], [1.0, 2.0, 3.0]);
        img.set(1, 0, [4.0, 5.0, 6.0]);
        assert_eq!(img.pixels[1], [4.0, 5.0, 6.0]);
    }

    #[test]
    #[should_panic(expected = "outside")]
    fn get_out_of_bounds_panics() {
        let img = Image::new(2, 2);
        let _ = img.get(2, 0);
    }

    #[test]
    fn mean_luminance_uses_rec709() {
        let mut img = Image::new(2, 1);
        img.set(0, 0, [1.0, 0.0, 0.0]);
        img.set(1, 0, [0.0, 1.0, 1.0]);
        let want = (0.2126 + 0.7152 + 0.0722) / 2.0;
        assert!((img.mean_luminance() - want).abs() < 1e-12);
        assert!((luminance([1.0, 1.0, 1.0]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn empty_image_mean_is_zero() {
        assert_eq!(Image::new(0, 5).mean_luminance(), 0.0);
    }

    #[test]
    fn from_pixels_checks_length() {
        assert!(Image::from_pixels(2, 2, vec![[0.0; 3]; 4]).is_ok());
        assert!(matches!(
            Image::from_pixels(2, 2, vec![[0.0; 3]; 3]),
            Err(ImageError::PixelCount { len: 3, .. })
        ));
    }
}
