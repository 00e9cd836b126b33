//! False-colour maps of the signed relative error of one image against another, for
//! looking at where an estimate is biased (too dark along edges, too bright in corners).

use super::{Image, luminance};

/// The signed relative luminance error `(L_c − L_r) / (L_r + eps)` of `candidate` against
/// `reference` per pixel, as a display image: black where they agree, red where the
/// candidate is brighter and blue where it is darker, full intensity at `±scale` (e.g.
/// 0.5 for ±50 %) and beyond. Non-finite candidate pixels show as magenta. Both images
/// must have the same size.
#[must_use]
pub fn error_map(candidate: &Image, reference: &Image, scale: f64, eps: f64) -> Image {
    assert_eq!(
        (candidate.width, candidate.height),
        (reference.width, reference.height),
        "error map of images of different sizes"
    );
    let mut out = Image::new(candidate.width, candidate.height);
    for (i, (c, r)) in candidate.pixels.iter().zip(&reference.pixels).enumerate() {
        let (lc, lr) = (luminance(*c), luminance(*r));
        let rgb = if !lc.is_finite() {
            [1.0, 0.0, 1.0]
        } else {
            let e = ((lc - lr) / (lr + eps) / scale).clamp(-1.0, 1.0) as f32;
            if e >= 0.0 {
                [e, 0.0, 0.0]
            } else {
                [0.0, 0.0, -e]
            }
        };
        out.pixels[i] = rgb;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signs_and_saturation() {
        let reference = Image::from_pixels(3, 1, vec![[1.0; 3]; 3]).unwrap();
        let candidate = Image::from_pixels(3, 1, vec![[1.0; 3], [1.25; 3], [0.0; 3]]).unwrap();
        let m = error_map(&candidate, &reference, 0.5, 0.0);
        assert_eq!(m.pixels[0], [0.0, 0.0, 0.0]);
        assert!((m.pixels[1][0] - 0.5).abs() < 1e-6 && m.pixels[1][2] == 0.0);
        assert_eq!(m.pixels[2], [0.0, 0.0, 1.0]);
    }
}
