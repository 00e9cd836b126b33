//! EXR input: all channels of the first layer as `f32`, or its RGB radiance as an
//! [`Image`].

use std::collections::BTreeMap;
use std::path::Path;

use exr::prelude::traits::*;
use exr::prelude::{FlatSamples, Vec2};

use super::{Image, ImageError};

/// Decoded EXR channels: name → `width × height` samples (row-major, top row first) in
/// the file's units (colour: linear radiance, W·sr⁻¹·m⁻²).
pub type Channels = BTreeMap<String, Vec<f32>>;

/// Every channel of the first (valid) layer of the EXR file at `path`, as
/// `(width, height, name → samples)`. Samples are row-major, top row first, converted to
/// `f32` (from `f16` exactly, from `u32` by rounding to nearest `f32`). Channel names are
/// kept in full, e.g. `R`, `depth`, `P.X`, `beauty.R`. Values keep their file units (for
/// colour channels: linear radiance, W·sr⁻¹·m⁻²).
///
/// Fails with [`ImageError::Io`] if the file cannot be opened, [`ImageError::Exr`] if it
/// is not a readable flat EXR or has sub-sampled channels.
pub fn read_exr_channels(path: &Path) -> Result<(usize, usize, Channels), ImageError> {
    let exr_err = |message: String| ImageError::Exr {
        path: path.to_path_buf(),
        message,
    };
    // Open ourselves first so a missing file is an I/O error, not a decoder message.
    let file = open_exr(path)?;
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::BufReader::new(file))
        .map_err(|e| exr_err(describe_exr_error(&e)))?;
    let layer = image.layer_data;
    let (width, height) = (layer.size.x(), layer.size.y());
    let n = width * height;
    let mut out = BTreeMap::new();
    for ch in &layer.channel_data.list {
        let name = ch.name.to_string();
        if ch.sampling != Vec2(1, 1) {
            return Err(exr_err(format!(
                "channel {name} is sub-sampled ({}x{}), which is not supported",
                ch.sampling.x(),
                ch.sampling.y()
            )));
        }
        let values: Vec<f32> = match &ch.sample_data {
            FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
            FlatSamples::F32(v) => v.clone(),
            FlatSamples::U32(v) => v.iter().map(|&u| u as f32).collect(),
        };
        if values.len() != n {
            return Err(exr_err(format!(
                "channel {name} has {} samples, expected {width}x{height}",
                values.len()
            )));
        }
        out.insert(name, values);
    }
    Ok((width, height, out))
}

/// Finds channel `c` as compare.py does: the exact name, else the first name (in sorted
/// order) whose last `.`-separated component is `c` (e.g. `beauty.R`).
fn find_channel<'a>(channels: &'a Channels, c: &str) -> Option<&'a [f32]> {
    if let Some(v) = channels.get(c) {
        return Some(v);
    }
    channels
        .iter()
        .find(|(k, _)| k.rsplit('.').next() == Some(c))
        .map(|(_, v)| v.as_slice())
}

/// The grey channel: `Y`, else the first `*.Y` that is not the second component of a
/// vector (no `*.X` beside it, as in the AOV's `P` and `N`).
fn find_luminance(channels: &Channels) -> Option<&[f32]> {
    if let Some(v) = channels.get("Y") {
        return Some(v);
    }
    channels
        .iter()
        .find(|(k, _)| {
            k.strip_suffix(".Y")
                .is_some_and(|prefix| !channels.contains_key(&format!("{prefix}.X")))
        })
        .map(|(_, v)| v.as_slice())
}

/// Builds an [`Image`] from decoded channels: `R`, `G`, `B` (or names ending in `.R`,
/// `.G`, `.B`); if any of the three is missing, `Y` (or a `*.Y` that is not part of a
/// vector) as grey.
pub(crate) fn rgb_from_channels(
    path: &Path,
    width: usize,
    height: usize,
    channels: &Channels,
) -> Result<Image, ImageError> {
    let (r, g, b) = match (
        find_channel(channels, "R"),
        find_channel(channels, "G"),
        find_channel(channels, "B"),
    ) {
        (Some(r), Some(g), Some(b)) => (r, g, b),
        _ => match find_luminance(channels) {
            Some(y) => (y, y, y),
            None => {
                return Err(ImageError::NoRgbChannels {
                    path: path.to_path_buf(),
                    channels: channels.keys().cloned().collect(),
                });
            }
        },
    };
    let pixels = r
        .iter()
        .zip(g)
        .zip(b)
        .map(|((&r, &g), &b)| [r, g, b])
        .collect();
    Image::from_pixels(width, height, pixels)
}

/// The first four bytes of every OpenEXR file.
const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// The first eight bytes of every PNG file.
const PNG_MAGIC: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Opens the EXR file at `path`, positioned at its start. Fails with [`ImageError::Io`]
/// when it cannot be read, and with [`ImageError::Exr`] naming what the file is instead
/// when it does not start like an OpenEXR file (the decoder would only say that its
/// identifier is missing).
fn open_exr(path: &Path) -> Result<std::fs::File, ImageError> {
    use std::io::{Read, Seek};
    let io = |source| ImageError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut head = Vec::with_capacity(8);
    (&mut file).take(8).read_to_end(&mut head).map_err(io)?;
    file.rewind().map_err(io)?;
    let what = if head.is_empty() {
        "the file is empty"
    } else if head.starts_with(&EXR_MAGIC) {
        return Ok(file);
    } else if head.starts_with(&PNG_MAGIC) {
        "this is a PNG file, not an OpenEXR one"
    } else {
        "not an OpenEXR file (it does not start with the EXR magic number)"
    };
    Err(ImageError::Exr {
        path: path.to_path_buf(),
        message: what.to_string(),
    })
}

/// A decoder error in words: a file that ends early is called truncated.
fn describe_exr_error(e: &exr::error::Error) -> String {
    match e {
        exr::error::Error::Invalid(m) if m.contains("missing bytes") => {
            format!("truncated or corrupt OpenEXR file ({m})")
        }
        exr::error::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            "truncated OpenEXR file (it ends early)".to_string()
        }
        other => other.to_string(),
    }
}

/// The `(width, height)` in pixels of the `.exr` or `.png` image at `path`, read from its
/// header only. Fails with [`ImageError::Io`] when the file cannot be opened,
/// [`ImageError::Exr`] or [`ImageError::Png`] when it is not a readable image of that
/// kind.
pub fn image_size(path: &Path) -> Result<(usize, usize), ImageError> {
    let is_png = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if is_png {
        let png_err = |message: String| ImageError::Png {
            path: path.to_path_buf(),
            message,
        };
        let reader = image::ImageReader::open(path).map_err(|source| ImageError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let reader = reader
            .with_guessed_format()
            .map_err(|e| png_err(e.to_string()))?;
        if reader.format() != Some(image::ImageFormat::Png) {
            return Err(png_err("not a PNG file".to_string()));
        }
        let (w, h) = reader
            .into_dimensions()
            .map_err(|e| png_err(e.to_string()))?;
        return Ok((w as usize, h as usize));
    }
    let file = std::io::BufReader::new(open_exr(path)?);
    let meta =
        exr::meta::MetaData::read_from_buffered(file, false).map_err(|e| ImageError::Exr {
            path: path.to_path_buf(),
            message: describe_exr_error(&e),
        })?;
    let header = meta.headers.first().ok_or_else(|| ImageError::Exr {
        path: path.to_path_buf(),
        message: "no layer".to_string(),
    })?;
    Ok((header.layer_size.x(), header.layer_size.y()))
}

/// Reads the linear RGB radiance (W·sr⁻¹·m⁻² per channel) of the EXR file at `path`: the
/// first layer's `R`, `G`, `B` channels (or names ending in `.R`, `.G`, `.B`, e.g.
/// `beauty.R`), or a `Y` channel as grey when R, G, B are not all present — the same
/// choice as compare.py. Fails with [`ImageError::NoRgbChannels`] if there are neither.
pub fn read_exr(path: &Path) -> Result<Image, ImageError> {
    let (w, h, channels) = read_exr_channels(path)?;
    rgb_from_channels(path, w, h, &channels)
}

#[cfg(test)]
mod tests {
    use super::*;
    use exr::prelude::{AnyChannel, AnyChannels, Encoding, LayerAttributes, WritableImage, f16};
    use std::path::PathBuf;

    fn write_any(path: &Path, w: usize, h: usize, chans: Vec<(&str, FlatSamples)>) {
        let list = chans
            .into_iter()
            .map(|(n, s)| AnyChannel::new(n, s))
            .collect();
        let layer = exr::prelude::Layer::new(
            (w, h),
            LayerAttributes::default(),
            Encoding::UNCOMPRESSED,
            AnyChannels::sort(list),
        );
        exr::prelude::Image::from_layer(layer)
            .write()
            .to_file(path)
            .unwrap();
    }

    #[test]
    fn files_that_are_not_exr_say_what_they_are() {
        let dir = tempfile::tempdir().unwrap();
        let msg = |name: &str, bytes: &[u8]| {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            read_exr(&p).unwrap_err().to_string()
        };
        assert!(msg("empty.exr", b"").contains("empty"));
        assert!(msg("png.exr", &PNG_MAGIC).contains("PNG file"));
        assert!(msg("text.exr", b"hello world").contains("not an OpenEXR file"));
        // A real file cut short.
        let p = dir.path().join("whole.exr");
        write_any(&p, 4, 4, vec![("Y", FlatSamples::F32(vec![1.0; 16]))]);
        assert_eq!(image_size(&p).unwrap(), (4, 4));
        let bytes = std::fs::read(&p).unwrap();
        let cut = msg("cut.exr", &bytes[..bytes.len() / 2]);
        assert!(cut.contains("truncated"), "{cut}");
    }

    #[test]
    fn a_vector_component_is_not_taken_for_grey() {
        let p = Path::new("aov.exr");
        let mut c = Channels::new();
        for name in ["P.X", "P.Y", "P.Z", "depth"] {
            c.insert(name.to_string(), vec![1.0]);
        }
        assert!(matches!(
            rgb_from_channels(p, 1, 1, &c),
            Err(ImageError::NoRgbChannels { .. })
        ));
        c.insert("beauty.Y".to_string(), vec![0.25]);
        let grey = rgb_from_channels(p, 1, 1, &c).unwrap();
        assert_eq!(grey.pixels[0], [0.25; 3]);
    }

    #[test]
    fn converts_f16_and_u32_and_keeps_names() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.exr");
        write_any(
            &p,
            2,
            1,
            vec![
                ("depth", FlatSamples::F32(vec![1.5, -2.0])),
                (
                    "N.X",
                    FlatSamples::F16(vec![f16::from_f32(0.5), f16::from_f32(-1.0)]),
                ),
                ("shape", FlatSamples::U32(vec![3, 7])),
            ],
        );
        let (w, h, ch) = read_exr_channels(&p).unwrap();
        assert_eq!((w, h), (2, 1));
        assert_eq!(ch.keys().collect::<Vec<_>>(), vec!["N.X", "depth", "shape"]);
        assert_eq!(ch["depth"], vec![1.5, -2.0]);
        assert_eq!(ch["N.X"], vec![0.5, -1.0]);
        assert_eq!(ch["shape"], vec![3.0, 7.0]);
        // no colour channels
        match read_exr(&p) {
            Err(ImageError::NoRgbChannels { channels, .. }) => {
                assert_eq!(channels, vec!["N.X", "depth", "shape"])
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn y_only_is_grey_and_prefixed_rgb_found() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("y.exr");
        write_any(&p, 1, 2, vec![("Y", FlatSamples::F32(vec![0.25, 4.0]))]);
        let img = read_exr(&p).unwrap();
        assert_eq!(img.pixels, vec![[0.25; 3], [4.0; 3]]);

        let p = dir.path().join("rgb.exr");
        write_any(
            &p,
            1,
            1,
            vec![
                ("beauty.R", FlatSamples::F32(vec![1.0])),
                ("beauty.G", FlatSamples::F32(vec![2.0])),
                ("beauty.B", FlatSamples::F32(vec![3.0])),
                ("Y", FlatSamples::F32(vec![9.0])),
            ],
        );
        assert_eq!(read_exr(&p).unwrap().pixels, vec![[1.0, 2.0, 3.0]]);
    }

    #[test]
    fn partial_rgb_falls_back_to_y() {
        // as compare.py: R and G without B → Y
        let mut ch = BTreeMap::new();
        ch.insert("R".to_string(), vec![1.0]);
        ch.insert("G".to_string(), vec![2.0]);
        ch.insert("Y".to_string(), vec![5.0]);
        let img = rgb_from_channels(Path::new("x"), 1, 1, &ch).unwrap();
        assert_eq!(img.pixels, vec![[5.0; 3]]);
    }

    #[test]
    fn missing_file_is_io_error_and_garbage_is_exr_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("none.exr");
        assert!(matches!(read_exr(&p), Err(ImageError::Io { path, .. }) if path == p));
        let g = dir.path().join("garbage.exr");
        std::fs::write(&g, b"this is not an exr file").unwrap();
        assert!(matches!(read_exr(&g), Err(ImageError::Exr { path, .. }) if path == g));
    }

    fn reference_dir() -> Option<PathBuf> {
        let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference/cornell_box");
        d.is_dir().then_some(d)
    }

    #[test]
    fn reads_the_cornell_box_references() {
        let Some(d) = reference_dir() else {
            eprintln!("skipping: ../shared/reference/cornell_box not found");
            return;
        };
        let (w, h, aov) = read_exr_channels(&d.join("aov.exr")).unwrap();
        eprintln!("aov.exr channels: {:?}", aov.keys().collect::<Vec<_>>());
        assert_eq!((w, h), (256, 256));
        for c in ["depth", "P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "shape"] {
            assert!(aov.contains_key(c), "{c}");
        }
        let (_, _, tot) = read_exr_channels(&d.join("total.exr")).unwrap();
        eprintln!("total.exr channels: {:?}", tot.keys().collect::<Vec<_>>());
        let img = read_exr(&d.join("total.exr")).unwrap();
        assert_eq!((img.width, img.height), (256, 256));
        // meta.json: mean_luminance.total = 0.1382104330781865
        assert!((img.mean_luminance() - 0.138_210_433_078_186_5).abs() < 1e-6);
    }
}
