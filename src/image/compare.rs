//! Candidate-vs-reference error metrics, a port of `shared/reference/compare.py`.
//!
//! All metrics are computed in `f64` over linear RGB radiance (W·sr⁻¹·m⁻² per channel):
//!
//! - `rmse = sqrt(mean((c − r)²))` over pixels and channels (W·sr⁻¹·m⁻²);
//! - `rel_mse = mean((c − r)² / (r² + eps))` (dimensionless when `eps` is read as
//!   (W·sr⁻¹·m⁻²)²), `rel_rmse = sqrt(rel_mse)`;
//! - `lum_candidate`, `lum_reference`: mean Rec.709 luminance (W·sr⁻¹·m⁻²), and
//!   `lum_ratio = lum_candidate / lum_reference` (1 = same overall brightness).
//!
//! Non-finite candidate channels are counted (per pixel) and then treated as 0; non-finite
//! reference channels are treated as 0 silently — both as compare.py does.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use super::edge::{
    Aov, EdgeKinds, aov_beside, dilate, edge_band, edge_kind_bands, edge_kinds, edge_pixels,
};
use super::{Image, ImageError, LUMINANCE_WEIGHTS, read_exr};

/// compare.py's default edge-band radius, in pixels.
pub const DEFAULT_BAND_PX: usize = 3;

/// compare.py's default `eps` in the `rel_mse` denominator ((W·sr⁻¹·m⁻²)²).
pub const DEFAULT_EPS: f64 = 0.01;

/// Serializes NaN (an undefined metric) as JSON `null` and reads `null` back as NaN.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// Error metrics over one region of pixels. With `pixels == 0` every other field is NaN
/// (JSON `null`; compare.py prints only `pixels` then); `lum_ratio` is NaN when
/// `lum_reference == 0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RegionMetrics {
    /// Number of pixels in the region.
    pub pixels: usize,
    /// Root-mean-square error over pixels and RGB channels (W·sr⁻¹·m⁻²).
    #[serde(with = "nan_as_null", default = "nan")]
    pub rmse: f64,
    /// Mean of `(c − r)² / (r² + eps)` over pixels and channels ("relMSE", dimensionless).
    #[serde(with = "nan_as_null", default = "nan")]
    pub rel_mse: f64,
    /// `sqrt(rel_mse)`.
    #[serde(with = "nan_as_null", default = "nan")]
    pub rel_rmse: f64,
    /// Mean Rec.709 luminance of the candidate (W·sr⁻¹·m⁻²).
    #[serde(with = "nan_as_null", default = "nan", alias = "lum_c")]
    pub lum_candidate: f64,
    /// Mean Rec.709 luminance of the reference (W·sr⁻¹·m⁻²).
    #[serde(with = "nan_as_null", default = "nan", alias = "lum_r")]
    pub lum_reference: f64,
    /// `lum_candidate / lum_reference` (1 = same overall brightness; dimensionless).
    #[serde(with = "nan_as_null", default = "nan")]
    pub lum_ratio: f64,
}

fn nan() -> f64 {
    f64::NAN
}

/// Metrics for the whole image and, when an edge band was given, inside and outside it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Regions {
    /// All pixels.
    pub all: RegionMetrics,
    /// Pixels inside the edge band (absent without a band).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge: Option<RegionMetrics>,
    /// Pixels outside the edge band (absent without a band).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub non_edge: Option<RegionMetrics>,
    /// The part of the edge band around silhouettes, where a surface ends with nothing
    /// right beyond it ([`EdgeKinds::silhouette`]; absent without an AOV).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub silhouette: Option<RegionMetrics>,
    /// The part of the edge band around creases, such as a room's concave corners
    /// ([`EdgeKinds::crease`]; absent without an AOV).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crease: Option<RegionMetrics>,
}

/// Result of [`compare()`]: image size, count of non-finite candidate pixels and the
/// per-region metrics (field names as in compare.py's JSON, lum_c/lum_r spelt out).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Candidate pixels with at least one non-finite channel (treated as 0 in the metrics).
    pub nonfinite_candidate_pixels: usize,
    /// `eps` used in the `rel_mse` denominator ((W·sr⁻¹·m⁻²)²).
    pub eps: f64,
    /// Metrics per region.
    pub regions: Regions,
}

/// The reference's own noise level from `meta.json` (its error against a noise-free
/// image): a perfect candidate scores about this.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseEstimate {
    /// Expected rmse of the reference (W·sr⁻¹·m⁻²).
    pub rmse: f64,
    /// Expected rel_mse of the reference (dimensionless).
    pub rel_mse: f64,
}

/// Result of [`compare_files`]: compare.py's `--json` output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileComparison {
    /// Candidate EXR path, as given.
    pub candidate: PathBuf,
    /// Reference EXR path, as given.
    pub reference: PathBuf,
    /// The AOV file the edge band came from, if one was used.
    pub aov: Option<PathBuf>,
    /// Edge-band radius in pixels.
    pub band_px: usize,
    /// Size, non-finite count, eps and metrics.
    #[serde(flatten)]
    pub comparison: Comparison,
    /// The reference's estimated noise, from `meta.json` beside it, if present.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_noise: Option<NoiseEstimate>,
    /// Why an AOV found beside the reference (not given) was not used, if it was not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aov_skipped: Option<String>,
}

/// Sums over one region, in `f64`.
#[derive(Default)]
struct Acc {
    pixels: usize,
    d2: f64,
    rel: f64,
    lum_c: f64,
    lum_r: f64,
}

impl Acc {
    fn add(&mut self, c: [f64; 3], r: [f64; 3], eps: f64) {
        self.pixels += 1;
        for k in 0..3 {
            let d2 = (c[k] - r[k]) * (c[k] - r[k]);
            self.d2 += d2;
            self.rel += d2 / (r[k] * r[k] + eps);
        }
        let lum = |p: [f64; 3]| {
            p[0] * LUMINANCE_WEIGHTS[0] + p[1] * LUMINANCE_WEIGHTS[1] + p[2] * LUMINANCE_WEIGHTS[2]
        };
        self.lum_c += lum(c);
        self.lum_r += lum(r);
    }

    fn metrics(&self) -> RegionMetrics {
        if self.pixels == 0 {
            return RegionMetrics {
                pixels: 0,
                rmse: f64::NAN,
                rel_mse: f64::NAN,
                rel_rmse: f64::NAN,
                lum_candidate: f64::NAN,
                lum_reference: f64::NAN,
                lum_ratio: f64::NAN,
            };
        }
        let n = self.pixels as f64;
        let rel_mse = self.rel / (3.0 * n);
        let (lc, lr) = (self.lum_c / n, self.lum_r / n);
        RegionMetrics {
            pixels: self.pixels,
            rmse: (self.d2 / (3.0 * n)).sqrt(),
            rel_mse,
            rel_rmse: rel_mse.sqrt(),
            lum_candidate: lc,
            lum_reference: lr,
            lum_ratio: if lr != 0.0 { lc / lr } else { f64::NAN },
        }
    }
}

fn finite_or_zero(p: [f32; 3]) -> [f64; 3] {
    p.map(|v| if v.is_finite() { f64::from(v) } else { 0.0 })
}

/// Compares `candidate` with `reference` (linear RGB radiance, W·sr⁻¹·m⁻² per channel,
/// same size) as compare.py does: metrics over all pixels and, if `band` is given (one
/// entry per pixel, row-major, e.g. from [`edge_band`]), over the pixels inside
/// (`edge`) and outside (`non_edge`) it. `eps > 0` ((W·sr⁻¹·m⁻²)², compare.py's default
/// [`DEFAULT_EPS`]) keeps `rel_mse` finite where the reference is black.
///
/// Fails with [`ImageError::SizeMismatch`] if the sizes differ (`a` = candidate),
/// [`ImageError::MaskLength`] if `band` has the wrong length, [`ImageError::PixelCount`]
/// if either image is malformed.
pub fn compare(
    candidate: &Image,
    reference: &Image,
    band: Option<&[bool]>,
    eps: f64,
) -> Result<Comparison, ImageError> {
    candidate.check()?;
    reference.check()?;
    if (candidate.width, candidate.height) != (reference.width, reference.height) {
        return Err(ImageError::SizeMismatch {
            a: (candidate.width, candidate.height),
            b: (reference.width, reference.height),
        });
    }
    if let Some(b) = band
        && b.len() != reference.pixels.len()
    {
        return Err(ImageError::MaskLength {
            expected: reference.pixels.len(),
            actual: b.len(),
        });
    }
    let (mut all, mut edge, mut non_edge) = (Acc::default(), Acc::default(), Acc::default());
    let mut nonfinite = 0;
    for (i, (&cp, &rp)) in candidate.pixels.iter().zip(&reference.pixels).enumerate() {
        if cp.iter().any(|v| !v.is_finite()) {
            nonfinite += 1;
        }
        let (c, r) = (finite_or_zero(cp), finite_or_zero(rp));
        all.add(c, r, eps);
        if let Some(b) = band {
            if b[i] {
                edge.add(c, r, eps);
            } else {
                non_edge.add(c, r, eps);
            }
        }
    }
    Ok(Comparison {
        width: reference.width,
        height: reference.height,
        nonfinite_candidate_pixels: nonfinite,
        eps,
        regions: Regions {
            all: all.metrics(),
            edge: band.map(|_| edge.metrics()),
            non_edge: band.map(|_| non_edge.metrics()),
            silhouette: None,
            crease: None,
        },
    })
}

/// The metrics over the pixels of `mask` only (one entry per pixel, row-major), with the
/// conventions of [`compare()`]; the images are checked by the caller.
fn masked_metrics(candidate: &Image, reference: &Image, mask: &[bool], eps: f64) -> RegionMetrics {
    let mut acc = Acc::default();
    for ((&cp, &rp), _) in candidate
        .pixels
        .iter()
        .zip(&reference.pixels)
        .zip(mask)
        .filter(|(_, m)| **m)
    {
        acc.add(finite_or_zero(cp), finite_or_zero(rp), eps);
    }
    acc.metrics()
}

/// `meta.json` beside `reference`: `noise_estimate[<reference file stem>]`, if readable.
fn reference_noise(reference: &Path) -> Option<NoiseEstimate> {
    let abs = std::path::absolute(reference).ok()?;
    let text = std::fs::read_to_string(abs.parent()?.join("meta.json")).ok()?;
    let meta: serde_json::Value = serde_json::from_str(&text).ok()?;
    let stem = abs.file_stem()?.to_str()?;
    serde_json::from_value(meta.get("noise_estimate")?.get(stem)?.clone()).ok()
}

/// compare.py end to end: reads the candidate and reference EXRs (RGB, or Y as grey), the
/// AOV — `aov` if given (it must then exist and fit), else [`aov_beside`] the reference if
/// that file exists and fits (else [`FileComparison::aov_skipped`] says why not) — builds the edge band of radius `band_px` pixels, and compares with
/// `eps` ((W·sr⁻¹·m⁻²)²). Also picks up the reference's noise estimate from `meta.json`
/// beside it.
///
/// Fails as [`read_exr`], [`Aov::read`] and [`compare()`] do; a given AOV of another size
/// than the images is [`ImageError::FileSizeMismatch`].
pub fn compare_files(
    candidate: &Path,
    reference: &Path,
    aov: Option<&Path>,
    band_px: usize,
    eps: f64,
) -> Result<FileComparison, ImageError> {
    let c = read_exr(candidate)?;
    let r = read_exr(reference)?;
    let mismatch = |a: &Path, a_size, b: &Path, b_size| ImageError::FileSizeMismatch {
        a: a.to_path_buf(),
        a_size,
        b: b.to_path_buf(),
        b_size,
    };
    if (c.width, c.height) != (r.width, r.height) {
        return Err(mismatch(
            candidate,
            (c.width, c.height),
            reference,
            (r.width, r.height),
        ));
    }
    let mut aov_skipped = None;
    let (aov_path, aov) = match aov {
        Some(p) => {
            let a = Aov::read(p)?;
            if (a.width, a.height) != (r.width, r.height) {
                return Err(mismatch(
                    p,
                    (a.width, a.height),
                    reference,
                    (r.width, r.height),
                ));
            }
            (Some(p.to_path_buf()), Some(a))
        }
        // One found beside the reference may belong to another render: it is used only
        // when it fits, and otherwise skipped with the reason.
        None => {
            let p = aov_beside(reference);
            match p.is_file().then(|| Aov::read(&p)) {
                None => (None, None),
                Some(Ok(a)) if (a.width, a.height) == (r.width, r.height) => (Some(p), Some(a)),
                Some(Ok(a)) => {
                    aov_skipped = Some(format!(
                        "{} (found beside the reference) is {}x{} pixels, the images {}x{}: edge-band metrics skipped (pass --aov)",
                        p.display(),
                        a.width,
                        a.height,
                        r.width,
                        r.height
                    ));
                    (None, None)
                }
                Some(Err(e)) => {
                    aov_skipped = Some(format!(
                        "{} (found beside the reference) is not a usable AOV ({e}): edge-band metrics skipped (pass --aov)",
                        p.display()
                    ));
                    (None, None)
                }
            }
        }
    };
    // Dilation distributes over union: the two kinds' bands make the edge band.
    let kinds = aov.as_ref().map(|a| edge_kind_bands(a, band_px));
    let band: Option<Vec<bool>> = kinds.as_ref().map(|k| {
        k.silhouette
            .iter()
            .zip(&k.crease)
            .map(|(&a, &b)| a || b)
            .collect()
    });
    let mut comparison = compare(&c, &r, band.as_deref(), eps)?;
    if let Some(k) = &kinds {
        comparison.regions.silhouette = Some(masked_metrics(&c, &r, &k.silhouette, eps));
        comparison.regions.crease = Some(masked_metrics(&c, &r, &k.crease, eps));
    }
    Ok(FileComparison {
        candidate: candidate.to_path_buf(),
        reference: reference.to_path_buf(),
        aov: aov_path,
        band_px,
        comparison,
        reference_noise: reference_noise(reference),
        aov_skipped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(pixels: Vec<[f32; 3]>, w: usize) -> Image {
        let h = pixels.len() / w;
        Image::from_pixels(w, h, pixels).unwrap()
    }

    #[test]
    fn identical_images() {
        let a = img(vec![[0.1, 0.2, 0.3], [1.0, 0.0, 2.0]], 2);
        let c = compare(&a, &a, None, DEFAULT_EPS).unwrap();
        let m = c.regions.all;
        assert_eq!(m.pixels, 2);
        assert_eq!(m.rmse, 0.0);
        assert_eq!(m.rel_mse, 0.0);
        assert_eq!(m.lum_ratio, 1.0);
        assert!(c.regions.edge.is_none() && c.regions.non_edge.is_none());
    }

    #[test]
    fn masked_metrics_equal_the_band_of_compare() {
        let c = img(vec![[1.0, 0.5, 0.2], [0.0, 0.3, 0.0], [2.0, 2.0, 1.0]], 3);
        let r = img(vec![[0.5, 0.5, 0.5], [2.0, 2.0, 2.0], [1.0, 1.0, 1.0]], 3);
        let mask = [true, false, true];
        let cmp = compare(&c, &r, Some(&mask), 0.01).unwrap();
        assert_eq!(
            masked_metrics(&c, &r, &mask, 0.01),
            cmp.regions.edge.unwrap()
        );
        assert_eq!(masked_metrics(&c, &r, &[false; 3], 0.01).pixels, 0);
    }

    #[test]
    fn hand_computed_metrics() {
        let c = img(vec![[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]], 2);
        let r = img(vec![[0.0, 0.0, 0.0], [2.0, 2.0, 2.0]], 2);
        let band = [true, false];
        let cmp = compare(&c, &r, Some(&band), 0.5).unwrap();
        let all = cmp.regions.all;
        // d² = 1 (×3), 4 (×3) → mean 2.5
        assert!((all.rmse - 2.5f64.sqrt()).abs() < 1e-12);
        // rel = 1/0.5 = 2 (×3), 4/4.5 (×3)
        let want = (2.0 + 4.0 / 4.5) / 2.0;
        assert!((all.rel_mse - want).abs() < 1e-12);
        assert!((all.rel_rmse - want.sqrt()).abs() < 1e-12);
        assert!((all.lum_candidate - 0.5).abs() < 1e-12);
        assert!((all.lum_reference - 1.0).abs() < 1e-12);
        assert!((all.lum_ratio - 0.5).abs() < 1e-12);
        let e = cmp.regions.edge.unwrap();
        assert_eq!(e.pixels, 1);
        assert!((e.rmse - 1.0).abs() < 1e-12);
        assert!(e.lum_ratio.is_nan()); // black reference
        let ne = cmp.regions.non_edge.unwrap();
        assert_eq!(ne.pixels, 1);
        assert!((ne.rmse - 2.0).abs() < 1e-12);
    }

    #[test]
    fn non_finite_candidate_counted_and_zeroed() {
        let c = img(vec![[f32::NAN, 1.0, 1.0], [1.0, f32::INFINITY, 1.0]], 2);
        let r = img(vec![[0.0, 1.0, 1.0], [1.0, 0.0, 1.0]], 2);
        let cmp = compare(&c, &r, None, DEFAULT_EPS).unwrap();
        assert_eq!(cmp.nonfinite_candidate_pixels, 2);
        assert_eq!(cmp.regions.all.rmse, 0.0);
    }

    #[test]
    fn errors() {
        let a = Image::new(2, 2);
        let b = Image::new(2, 3);
        assert!(matches!(
            compare(&a, &b, None, 0.01),
            Err(ImageError::SizeMismatch {
                a: (2, 2),
                b: (2, 3)
            })
        ));
        assert!(matches!(
            compare(&a, &a, Some(&[true; 3]), 0.01),
            Err(ImageError::MaskLength {
                expected: 4,
                actual: 3
            })
        ));
    }

    #[test]
    fn empty_region_is_null_in_json() {
        let a = Image::new(2, 1);
        let cmp = compare(&a, &a, Some(&[false, false]), 0.01).unwrap();
        let e = cmp.regions.edge.unwrap();
        assert_eq!(e.pixels, 0);
        assert!(e.rmse.is_nan());
        let j = serde_json::to_value(cmp).unwrap();
        assert_eq!(j["regions"]["edge"]["pixels"], 0);
        assert!(j["regions"]["edge"]["rmse"].is_null());
        // all-black reference: lum_ratio undefined
        assert!(j["regions"]["all"]["lum_ratio"].is_null());
        let back: Comparison = serde_json::from_value(j).unwrap();
        assert!(back.regions.edge.unwrap().rmse.is_nan());
        assert_eq!(back.width, 2);
    }

    #[test]
    fn reads_compare_py_json_names() {
        let py = r#"{"pixels": 3, "rmse": 0.5, "rel_mse": 0.25, "rel_rmse": 0.5,
                    "lum_c": 1.0, "lum_r": 2.0, "lum_ratio": 0.5}"#;
        let m: RegionMetrics = serde_json::from_str(py).unwrap();
        assert_eq!(m.lum_candidate, 1.0);
        assert_eq!(m.lum_reference, 2.0);
        let empty: RegionMetrics = serde_json::from_str(r#"{"pixels": 0}"#).unwrap();
        assert!(empty.rmse.is_nan());
    }
}
