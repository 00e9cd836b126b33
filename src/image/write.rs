//! Image output: linear `f32` EXR or tone-mapped 8-bit sRGB PNG, chosen by extension,
//! always written all-or-nothing (temporary file + rename).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use exr::prelude::{Encoding, SpecificChannels, Vec2, WritableImage};
use image::ImageEncoder;
use image::codecs::png::PngEncoder;

use super::atomic::write_atomically;
use super::{Image, ImageError, ToneMapOptions};

/// Output format, from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Exr,
    Png,
}

fn format_of(path: &Path) -> Result<Format, ImageError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("exr") => Ok(Format::Exr),
        Some("png") => Ok(Format::Png),
        _ => Err(ImageError::UnsupportedExtension {
            path: path.to_path_buf(),
        }),
    }
}

/// Checks that [`write_image`] knows the format of `path`: its extension is `.exr` or
/// `.png` (case-insensitive; else [`ImageError::UnsupportedExtension`]).
pub fn check_output_format(path: &Path) -> Result<(), ImageError> {
    format_of(path).map(|_| ())
}

/// Checks, before any rendering work, that [`write_image`] can write `path`: its extension
/// is `.exr` or `.png` (case-insensitive; else [`ImageError::UnsupportedExtension`]) and
/// its parent directory exists (else [`ImageError::Io`] with `NotFound`, or
/// `NotADirectory` when a file stands there). It does not
/// create anything.
pub fn check_output_path(path: &Path) -> Result<(), ImageError> {
    format_of(path)?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if dir.is_dir() {
        super::check_writable(path)
    } else {
        let (kind, what) = if dir.exists() {
            (std::io::ErrorKind::NotADirectory, "is not a directory")
        } else {
            (std::io::ErrorKind::NotFound, "does not exist")
        };
        Err(ImageError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(kind, format!("output directory {} {what}", dir.display())),
        })
    }
}

/// Writes `img` (linear RGB radiance, W·sr⁻¹·m⁻² per channel) to `path`, the format chosen
/// by the extension (case-insensitive):
///
/// - `.exr`: the radiance unchanged as 32-bit float `R`, `G`, `B` channels (ZIP-compressed
///   scan lines); non-finite values are kept; `opts` is ignored.
/// - `.png`: 8-bit sRGB, each channel mapped by [`ToneMapOptions::encode`]: non-finite → 0,
///   × 2^`exposure_ev`, tone map, sRGB OETF.
///
/// Any other extension fails with [`ImageError::UnsupportedExtension`] before any work is
/// done. The file is written to a hidden temporary file in the same directory
/// (`.<name>.tmp-<pid>-<n>`) and renamed over `path` only when complete; on failure the
/// temporary file is removed and no (partial) `path` is left behind.
pub fn write_image(path: &Path, img: &Image, opts: &ToneMapOptions) -> Result<(), ImageError> {
    let format = format_of(path)?;
    img.check()?;
    match format {
        Format::Exr => {
            if img.width == 0 || img.height == 0 {
                return Err(ImageError::Exr {
                    path: path.to_path_buf(),
                    message: format!("cannot write an empty {}x{} image", img.width, img.height),
                });
            }
            write_atomically(path, |w| write_exr_to(path, w, img))
        }
        Format::Png => {
            let png_err = |message: String| ImageError::Png {
                path: path.to_path_buf(),
                message,
            };
            let (w, h) = match (u32::try_from(img.width), u32::try_from(img.height)) {
                (Ok(w), Ok(h)) if w > 0 && h > 0 => (w, h),
                _ => {
                    return Err(png_err(format!(
                        "cannot write a {}x{} image as PNG",
                        img.width, img.height
                    )));
                }
            };
            let bytes: Vec<u8> = img
                .pixels
                .iter()
                .flat_map(|&p| opts.encode_rgb(p))
                .collect();
            write_atomically(path, |out| {
                PngEncoder::new(out)
                    .write_image(&bytes, w, h, image::ExtendedColorType::Rgb8)
                    .map_err(|e| png_err(e.to_string()))
            })
        }
    }
}

/// Encodes `img` as a linear f32 RGB EXR into `w` (explicitly, so the temporary file's
/// name plays no part). `path` only labels errors.
fn write_exr_to(path: &Path, w: &mut BufWriter<File>, img: &Image) -> Result<(), ImageError> {
    let width = img.width;
    let channels = SpecificChannels::rgb(|Vec2(x, y): Vec2<usize>| {
        let [r, g, b] = img.pixels[y * width + x];
        (r, g, b)
    });
    exr::prelude::Image::from_encoded_channels(
        (img.width, img.height),
        Encoding::SMALL_LOSSLESS,
        channels,
    )
    .write()
    .to_buffered(&mut *w)
    .map_err(|e| ImageError::Exr {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    w.flush().map_err(|source| ImageError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::{ToneMap, read_exr};

    fn ramp(w: usize, h: usize) -> Image {
        let mut img = Image::new(w, h);
        for y in 0..h {
            for x in 0..w {
                img.set(x, y, [x as f32 * 0.1, y as f32 * 0.25, 0.5]);
            }
        }
        img
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn extension_is_case_insensitive() {
        assert_eq!(format_of(Path::new("a.EXR")).unwrap(), Format::Exr);
        assert_eq!(format_of(Path::new("a.Png")).unwrap(), Format::Png);
        assert!(format_of(Path::new("a.jpg")).is_err());
        assert!(format_of(Path::new("exr")).is_err());
    }

    #[test]
    fn check_output_path_extension_and_directory() {
        let dir = tempfile::tempdir().unwrap();
        assert!(check_output_path(&dir.path().join("a.exr")).is_ok());
        assert!(check_output_path(&dir.path().join("a.PNG")).is_ok());
        assert!(check_output_path(Path::new("relative.png")).is_ok());
        assert!(matches!(
            check_output_path(&dir.path().join("a.bmp")),
            Err(ImageError::UnsupportedExtension { .. })
        ));
        assert!(matches!(
            check_output_path(&dir.path().join("missing/a.exr")),
            Err(ImageError::Io { .. })
        ));
        assert!(names(dir.path()).is_empty());
    }

    #[test]
    fn unsupported_extension_checked_first() {
        // even a malformed image reports the extension, and nothing is created
        let dir = tempfile::tempdir().unwrap();
        let bad = Image {
            width: 3,
            height: 3,
            pixels: vec![],
        };
        let p = dir.path().join("x.tiff");
        assert!(matches!(
            write_image(&p, &bad, &ToneMapOptions::default()),
            Err(ImageError::UnsupportedExtension { .. })
        ));
        assert!(names(dir.path()).is_empty());
    }

    #[test]
    fn pixel_count_checked() {
        let dir = tempfile::tempdir().unwrap();
        let bad = Image {
            width: 3,
            height: 3,
            pixels: vec![[0.0; 3]; 8],
        };
        for n in ["x.exr", "x.png"] {
            let r = write_image(&dir.path().join(n), &bad, &ToneMapOptions::default());
            assert!(matches!(r, Err(ImageError::PixelCount { len: 8, .. })));
        }
        assert!(names(dir.path()).is_empty());
    }

    #[test]
    fn empty_image_is_an_error_not_a_file() {
        let dir = tempfile::tempdir().unwrap();
        for n in ["x.exr", "x.png"] {
            let r = write_image(&dir.path().join(n), &Image::new(0, 4), &Default::default());
            assert!(r.is_err(), "{n}");
        }
        assert!(names(dir.path()).is_empty());
    }

    #[test]
    fn exr_round_trip_with_non_finite() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.exr");
        let mut img = ramp(5, 3);
        img.set(1, 1, [f32::NAN, f32::INFINITY, -f32::INFINITY]);
        img.set(4, 2, [-1.5, 1e-30, 65504.5]);
        write_image(&p, &img, &ToneMapOptions::default()).unwrap();
        let back = read_exr(&p).unwrap();
        assert_eq!((back.width, back.height), (5, 3));
        for (a, b) in img.pixels.iter().zip(&back.pixels) {
            for c in 0..3 {
                assert_eq!(a[c].to_bits(), b[c].to_bits());
            }
        }
        assert_eq!(names(dir.path()), vec!["r.exr".to_string()]);
    }

    #[test]
    fn png_is_tone_mapped_srgb() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("o.png");
        let mut img = Image::new(3, 2);
        img.set(0, 0, [0.18, 1.0, 7.0]);
        img.set(1, 0, [f32::NAN, -1.0, 0.0]);
        img.set(2, 1, [1.0, 1.0, 1.0]);
        let opts = ToneMapOptions {
            exposure_ev: 0.0,
            tone_map: ToneMap::Clamp,
        };
        write_image(&p, &img, &opts).unwrap();
        let dec = image::open(&p).unwrap().to_rgb8();
        assert_eq!(dec.dimensions(), (3, 2));
        assert_eq!(dec.get_pixel(0, 0).0, [118, 255, 255]);
        assert_eq!(dec.get_pixel(1, 0).0, [0, 0, 0]);
        assert_eq!(dec.get_pixel(2, 1).0, [255, 255, 255]);
        let reinhard = ToneMapOptions {
            exposure_ev: 0.0,
            tone_map: ToneMap::Reinhard,
        };
        write_image(&p, &img, &reinhard).unwrap();
        let dec = image::open(&p).unwrap().to_rgb8();
        // 1/(1+1) = 0.5 → sRGB 0.7354 → 188
        assert_eq!(dec.get_pixel(2, 1).0, [188, 188, 188]);
        assert_eq!(names(dir.path()), vec!["o.png".to_string()]);
    }

    #[test]
    fn missing_directory_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("nope").join("o.exr");
        let r = write_image(&p, &ramp(2, 2), &ToneMapOptions::default());
        assert!(matches!(r, Err(ImageError::Io { .. })));
        assert!(names(dir.path()).is_empty());
    }
}
