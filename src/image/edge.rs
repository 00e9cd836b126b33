//! Edge-band masks from a geometry AOV, ported from `shared/reference/compare.py`:
//! pixels within a few pixels of a crease, an occlusion/silhouette boundary or a change
//! of shape, where renderers (and their pixel filters) disagree most.
//!
//! Masks are `Vec<bool>` with one entry per pixel, row-major, top row first.

use std::path::{Path, PathBuf};

use super::{Channels, ImageError, read_exr_channels};

/// Channels an AOV file must have: hit distance, world position and shading normal.
pub const REQUIRED_AOV_CHANNELS: [&str; 7] = ["depth", "P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z"];

/// Neighbours whose normals differ by more than this angle (degrees) straddle an edge.
pub const NORMAL_DEG: f64 = 15.0;

/// Neighbours whose points are off each other's tangent plane by more than this
/// fraction of their distance straddle an edge (dimensionless).
pub const PLANE_TOL: f64 = 0.1;

/// Neighbours straddling an edge whose points are farther apart than this fraction of the
/// nearer one's hit distance sit on either side of a silhouette (one surface in front of
/// another) rather than a crease (dimensionless). Neighbours on one surface are about a
/// pixel's footprint apart, 0.3 % of the distance at a 40° field of view over 256 pixels,
/// so only a surface seen within 3° of grazing comes near it.
pub const SILHOUETTE_GAP: f64 = 0.05;

/// A geometry AOV image (as `aov.exr` beside each reference): per pixel `depth` (hit
/// distance in metres; ≤ 0 or absent for a miss), world-space position `P.X/Y/Z`
/// (metres), shading normal `N.X/Y/Z` (unit length, shorter where averaged across a
/// crease) and optionally `shape` (an index per shape, stored as float).
#[derive(Debug, Clone, PartialEq)]
pub struct Aov {
    /// The file it came from (for error messages).
    pub path: PathBuf,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Channel name → row-major, top-row-first samples; holds at least
    /// [`REQUIRED_AOV_CHANNELS`].
    pub channels: Channels,
}

impl Aov {
    /// Reads the AOV EXR at `path`; fails with [`ImageError::MissingAovChannels`] if it
    /// lacks any of [`REQUIRED_AOV_CHANNELS`].
    pub fn read(path: &Path) -> Result<Self, ImageError> {
        let (width, height, channels) = read_exr_channels(path)?;
        Self::from_channels(path, width, height, channels)
    }

    /// Wraps decoded channels (each `width × height` samples), checking that the required
    /// ones are present. `path` is only used to label errors.
    pub fn from_channels(
        path: &Path,
        width: usize,
        height: usize,
        channels: Channels,
    ) -> Result<Self, ImageError> {
        let missing: Vec<String> = REQUIRED_AOV_CHANNELS
            .iter()
            .filter(|c| !channels.contains_key(**c))
            .map(|c| c.to_string())
            .collect();
        if !missing.is_empty() {
            return Err(ImageError::MissingAovChannels {
                path: path.to_path_buf(),
                missing,
            });
        }
        let n = width * height;
        if let Some((name, v)) = channels.iter().find(|(_, v)| v.len() != n) {
            return Err(ImageError::Exr {
                path: path.to_path_buf(),
                message: format!(
                    "channel {name} has {} samples, expected {width}x{height}",
                    v.len()
                ),
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            width,
            height,
            channels,
        })
    }

    fn channel(&self, name: &str) -> &[f32] {
        // present by construction for the required channels
        self.channels.get(name).map_or(&[], Vec::as_slice)
    }
}

/// `aov.exr` in the folder of `reference` (made absolute first, as compare.py does).
pub fn aov_beside(reference: &Path) -> PathBuf {
    let abs = std::path::absolute(reference).unwrap_or_else(|_| reference.to_path_buf());
    abs.parent()
        .map_or_else(|| PathBuf::from("aov.exr"), |d| d.join("aov.exr"))
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `numpy.maximum`: NaN if either argument is NaN.
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Pixels touching a geometric discontinuity, with the default thresholds
/// [`NORMAL_DEG`] and [`PLANE_TOL`]; see [`edge_pixels_with`].
pub fn edge_pixels(aov: &Aov) -> Vec<bool> {
    edge_pixels_with(aov, NORMAL_DEG, PLANE_TOL)
}

/// Pixels touching a geometric discontinuity between neighbours (compare.py's
/// `edge_pixels`). A pixel is a hit if `depth > 0`. Hit pixels whose normal is shorter
/// than 0.98 are edges (normals averaged across a crease). For each neighbour pair at
/// offsets (row, column) (0, 1), (1, 0), (1, 1), (1, −1), both pixels become edges if one
/// is a hit and the other not, or if both are hits and: their unit normals differ by more
/// than `normal_deg` degrees; or either point lies off the other's tangent plane by more
/// than `plane_tol` × their distance (metres / metres); or their `shape` values differ by
/// more than 1e-3. Computed in `f64` like the script.
///
/// # Panics
/// If `aov` was assembled by hand (bypassing [`Aov::from_channels`]) with a required
/// channel missing or shorter than `width × height`.
pub fn edge_pixels_with(aov: &Aov, normal_deg: f64, plane_tol: f64) -> Vec<bool> {
    let kinds = edge_kinds_with(aov, normal_deg, plane_tol);
    kinds
        .silhouette
        .iter()
        .zip(&kinds.crease)
        .map(|(&a, &b)| a || b)
        .collect()
}

/// The pixels of [`edge_pixels`] split by the kind of discontinuity they touch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EdgeKinds {
    /// Pixels next to a silhouette: a neighbour that misses, or lies on a surface farther
    /// than [`SILHOUETTE_GAP`] × the hit distance away — where a surface ends with nothing
    /// right beyond it. A density estimate whose neighbourhood hangs over such an edge
    /// darkens there.
    pub silhouette: Vec<bool>,
    /// Pixels next to a crease: the surface folds (its normal turns, as in a room's
    /// corners or a box's edges) or changes shape without a gap in depth.
    pub crease: Vec<bool>,
}

/// [`edge_pixels`] split into silhouette and crease pixels (a pixel may be both), with
/// the default thresholds.
pub fn edge_kinds(aov: &Aov) -> EdgeKinds {
    edge_kinds_with(aov, NORMAL_DEG, PLANE_TOL)
}

/// [`edge_pixels_with`] split into silhouette and crease pixels (see [`EdgeKinds`]); their
/// union is exactly [`edge_pixels_with`]. A pixel whose normal was averaged across an
/// edge (shorter than 0.98) is a silhouette pixel when a neighbour pair marks it so, else a
/// crease pixel.
///
/// # Panics
/// As [`edge_pixels_with`].
pub fn edge_kinds_with(aov: &Aov, normal_deg: f64, plane_tol: f64) -> EdgeKinds {
    let (w, h) = (aov.width, aov.height);
    let n = w * h;
    let depth = aov.channel("depth");
    let vec3 = |x: &str, y: &str, z: &str| -> Vec<[f64; 3]> {
        let (x, y, z) = (aov.channel(x), aov.channel(y), aov.channel(z));
        (0..n)
            .map(|i| [f64::from(x[i]), f64::from(y[i]), f64::from(z[i])])
            .collect()
    };
    let p = vec3("P.X", "P.Y", "P.Z");
    let nrm = vec3("N.X", "N.Y", "N.Z");
    let shape = aov.channels.get("shape");
    let hit: Vec<bool> = depth.iter().map(|&d| d > 0.0).collect();
    let nlen: Vec<f64> = nrm.iter().map(|&v| dot(v, v).sqrt()).collect();
    let nn: Vec<[f64; 3]> = nrm
        .iter()
        .zip(&nlen)
        .map(|(v, &l)| {
            let d = l.max(1e-12);
            [v[0] / d, v[1] / d, v[2] / d]
        })
        .collect();
    // A normal averaged across an edge: the pixel straddles one (of either kind).
    let short: Vec<bool> = (0..n).map(|i| hit[i] && nlen[i] < 0.98).collect();
    let mut crease = vec![false; n];
    let mut silhouette = vec![false; n];
    let cos_t = normal_deg.to_radians().cos();
    for (dy, dx) in [(0usize, 1isize), (1, 0), (1, 1), (1, -1)] {
        for ya in 0..h.saturating_sub(dy) {
            let yb = ya + dy;
            for xa in 0..w {
                let Some(xb) = xa.checked_add_signed(dx).filter(|&xb| xb < w) else {
                    continue;
                };
                let (a, b) = (ya * w + xa, yb * w + xb);
                let mark = if hit[a] != hit[b] {
                    Some(&mut silhouette)
                } else if hit[a] {
                    let dp = [p[b][0] - p[a][0], p[b][1] - p[a][1], p[b][2] - p[a][2]];
                    let dist = dot(dp, dp).sqrt();
                    let off = nan_max(dot(nn[a], dp).abs(), dot(nn[b], dp).abs());
                    let edge = dot(nn[a], nn[b]) < cos_t
                        || off > plane_tol * dist
                        // compare.py does this in float32 (numpy 2 casts the 1e-3 down)
                        || shape.is_some_and(|s| (s[a] - s[b]).abs() > 1e-3_f32);
                    let near = f64::from(depth[a].min(depth[b]));
                    match edge {
                        false => None,
                        true if dist > SILHOUETTE_GAP * near => Some(&mut silhouette),
                        true => Some(&mut crease),
                    }
                } else {
                    None
                };
                if let Some(m) = mark {
                    m[a] = true;
                    m[b] = true;
                }
            }
        }
    }
    // A straddling pixel next to a silhouette belongs to it; otherwise to a crease.
    for i in 0..n {
        crease[i] |= short[i] && !silhouette[i];
    }
    EdgeKinds { silhouette, crease }
}

/// Dilates a `width × height` mask by a disc of radius `r` pixels: a pixel is set if any
/// set pixel lies at an offset `(dy, dx)` with `dy² + dx² ≤ r²` (outside the image counts
/// as unset). `r = 0` returns a copy.
///
/// # Panics
/// If `mask.len() != width * height`.
pub fn dilate(mask: &[bool], width: usize, height: usize, r: usize) -> Vec<bool> {
    assert_eq!(mask.len(), width * height, "mask size");
    if r == 0 {
        return mask.to_vec();
    }
    let ri = r as isize;
    let offsets: Vec<(isize, isize)> = (-ri..=ri)
        .flat_map(|dy| (-ri..=ri).map(move |dx| (dy, dx)))
        .filter(|&(dy, dx)| dy * dy + dx * dx <= ri * ri)
        .collect();
    let mut out = vec![false; mask.len()];
    for y in 0..height {
        for x in 0..width {
            out[y * width + x] = offsets.iter().any(|&(dy, dx)| {
                match (y.checked_add_signed(dy), x.checked_add_signed(dx)) {
                    (Some(sy), Some(sx)) if sy < height && sx < width => mask[sy * width + sx],
                    _ => false,
                }
            });
        }
    }
    out
}

/// The edge band: [`edge_pixels`] of `aov` dilated by `band` pixels (compare.py's
/// `edge_band`; its default band is 3).
pub fn edge_band(aov: &Aov, band: usize) -> Vec<bool> {
    dilate(&edge_pixels(aov), aov.width, aov.height, band)
}

/// The edge band split by kind: the silhouette and crease pixels of [`edge_kinds`], each
/// dilated by `band` pixels. Their union is [`edge_band`].
pub fn edge_kind_bands(aov: &Aov, band: usize) -> EdgeKinds {
    let k = edge_kinds(aov);
    EdgeKinds {
        silhouette: dilate(&k.silhouette, aov.width, aov.height, band),
        crease: dilate(&k.crease, aov.width, aov.height, band),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat floor (normal +Y) facing the camera, optionally with a miss region.
    fn flat(w: usize, h: usize) -> Channels {
        let n = w * h;
        let mut ch = Channels::new();
        ch.insert("depth".to_string(), vec![1.0; n]);
        let px: Vec<f32> = (0..n).map(|i| (i % w) as f32 * 0.01).collect();
        let pz: Vec<f32> = (0..n).map(|i| (i / w) as f32 * 0.01).collect();
        ch.insert("P.X".to_string(), px);
        ch.insert("P.Y".to_string(), vec![0.0; n]);
        ch.insert("P.Z".to_string(), pz);
        ch.insert("N.X".to_string(), vec![0.0; n]);
        ch.insert("N.Y".to_string(), vec![1.0; n]);
        ch.insert("N.Z".to_string(), vec![0.0; n]);
        ch.insert("shape".to_string(), vec![0.0; n]);
        ch
    }

    fn aov(w: usize, h: usize, ch: Channels) -> Aov {
        Aov::from_channels(Path::new("t.exr"), w, h, ch).unwrap()
    }

    #[test]
    fn flat_plane_has_no_edges() {
        let a = aov(6, 5, flat(6, 5));
        assert!(edge_pixels(&a).iter().all(|&e| !e));
    }

    #[test]
    fn miss_boundary_marks_both_sides() {
        let (w, h) = (6, 4);
        let mut ch = flat(w, h);
        let depth = ch.get_mut("depth").unwrap();
        for y in 0..h {
            for x in 3..w {
                depth[y * w + x] = 0.0;
            }
        }
        let e = edge_pixels(&aov(w, h, ch));
        for y in 0..h {
            let row: Vec<bool> = (0..w).map(|x| e[y * w + x]).collect();
            assert_eq!(row, vec![false, false, true, true, false, false], "row {y}");
        }
    }

    #[test]
    fn shape_change_normal_change_and_short_normal() {
        let (w, h) = (5, 1);
        let mut ch = flat(w, h);
        ch.get_mut("shape").unwrap()[4] = 1.0;
        let e = edge_pixels(&aov(w, h, ch));
        assert_eq!(e, vec![false, false, false, true, true]);

        let mut ch = flat(w, h);
        ch.get_mut("N.Y").unwrap()[0] = 0.5; // short normal, same direction
        let e = edge_pixels(&aov(w, h, ch));
        assert_eq!(e, vec![true, false, false, false, false]);

        let mut ch = flat(w, h);
        // 30° tilt around Z at pixel 2
        let (s, c) = 30f32.to_radians().sin_cos();
        ch.get_mut("N.X").unwrap()[2] = s;
        ch.get_mut("N.Y").unwrap()[2] = c;
        let e = edge_pixels(&aov(w, h, ch));
        assert_eq!(e, vec![false, true, true, true, false]);
    }

    #[test]
    fn step_in_height_is_a_plane_offset_edge() {
        let (w, h) = (4, 1);
        let mut ch = flat(w, h);
        ch.get_mut("P.Y").unwrap()[3] = 0.05; // 5 cm step over a 1 cm pixel spacing
        let e = edge_pixels(&aov(w, h, ch));
        assert_eq!(e, vec![false, false, true, true]);
    }

    #[test]
    fn edges_split_into_silhouettes_and_creases() {
        let (w, h) = (8, 1);
        // Depth 1 m, pixels 1 cm apart: pixels 0–1 lie on a plate 20 cm above the floor
        // (a silhouette), pixel 5 on a fold of the floor (a crease), pixel 7 misses.
        let mut ch = flat(w, h);
        for x in 0..2 {
            ch.get_mut("P.Y").unwrap()[x] = 0.2;
        }
        let (s, c) = 30f32.to_radians().sin_cos();
        ch.get_mut("N.X").unwrap()[5] = s;
        ch.get_mut("N.Y").unwrap()[5] = c;
        ch.get_mut("depth").unwrap()[7] = 0.0;
        let a = aov(w, h, ch);
        let k = edge_kinds(&a);
        let t = true;
        let f = false;
        assert_eq!(k.silhouette, vec![f, t, t, f, f, f, t, t]);
        assert_eq!(k.crease, vec![f, f, f, f, t, t, t, f]);
        let union: Vec<bool> = k
            .silhouette
            .iter()
            .zip(&k.crease)
            .map(|(a, b)| a | b)
            .collect();
        assert_eq!(union, edge_pixels(&a));
        // A normal averaged across the plate's outline stays a silhouette pixel.
        let mut ch = a.channels.clone();
        ch.get_mut("N.Y").unwrap()[1] = 0.5;
        let kb = edge_kinds(&aov(w, h, ch));
        assert_eq!(kb.silhouette, k.silhouette);
        assert_eq!(kb.crease, k.crease);
        let bands = edge_kind_bands(&a, 1);
        assert_eq!(bands.crease, vec![f, f, f, t, t, t, t, t]);
    }

    #[test]
    fn diagonal_neighbours_count() {
        // a single miss pixel in the middle marks its 8-neighbourhood via the 4 offsets
        let (w, h) = (3, 3);
        let mut ch = flat(w, h);
        ch.get_mut("depth").unwrap()[4] = 0.0;
        let e = edge_pixels(&aov(w, h, ch));
        assert!(e.iter().all(|&v| v));
    }

    #[test]
    fn missing_channels_reported() {
        let mut ch = flat(2, 2);
        ch.remove("N.Z");
        ch.remove("depth");
        match Aov::from_channels(Path::new("a.exr"), 2, 2, ch) {
            Err(ImageError::MissingAovChannels { missing, .. }) => {
                assert_eq!(missing, vec!["depth", "N.Z"])
            }
            other => panic!("{other:?}"),
        }
        // shape is optional
        let mut ch = flat(2, 2);
        ch.remove("shape");
        assert!(Aov::from_channels(Path::new("a.exr"), 2, 2, ch).is_ok());
    }

    #[test]
    fn dilate_is_a_disc() {
        let (w, h) = (7, 7);
        let mut m = vec![false; w * h];
        m[3 * w + 3] = true;
        let d = dilate(&m, w, h, 2);
        let count = d.iter().filter(|&&v| v).count();
        assert_eq!(count, 13); // offsets with dy²+dx² ≤ 4
        assert!(d[3 * w + 1] && d[3 * w + 5] && d[w + 3] && d[2 * w + 2]);
        assert!(!d[w + 1]); // (−2, −2): 8 > 4
        assert_eq!(dilate(&m, w, h, 0), m);
        // clipped at the border
        let mut m = vec![false; w * h];
        m[0] = true;
        assert_eq!(dilate(&m, w, h, 1).iter().filter(|&&v| v).count(), 3);
    }

    #[test]
    fn aov_beside_reference() {
        assert_eq!(
            aov_beside(Path::new("/a/b/total.exr")),
            PathBuf::from("/a/b/aov.exr")
        );
        let rel = aov_beside(Path::new("total.exr"));
        assert!(rel.is_absolute() && rel.ends_with("aov.exr"));
    }
}
