//! Errors raised while reading, writing or comparing images.

use std::path::PathBuf;

/// Everything that can go wrong in [`crate::image`]: every variant that concerns a file
/// names it.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// A file could not be created, written, renamed or read.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file concerned (the final output path, also when a temporary file failed).
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The EXR encoder or decoder failed (malformed file, unsupported feature, …).
    #[error("{}: EXR: {message}", .path.display())]
    Exr {
        /// The file concerned.
        path: PathBuf,
        /// What the `exr` crate said.
        message: String,
    },
    /// The PNG encoder failed.
    #[error("{}: PNG: {message}", .path.display())]
    Png {
        /// The file concerned.
        path: PathBuf,
        /// What the `image` crate said.
        message: String,
    },
    /// The EXR file has neither `R`, `G`, `B` (possibly layer-prefixed, e.g. `beauty.R`)
    /// nor `Y` channels.
    #[error("{}: no R,G,B (or Y) channels; channels are: {}", .path.display(), .channels.join(", "))]
    NoRgbChannels {
        /// The file concerned.
        path: PathBuf,
        /// The channel names the file does have, sorted.
        channels: Vec<String>,
    },
    /// Two images (or an image and its AOV) that must have the same size do not.
    #[error("size mismatch: {}x{} vs {}x{}", .a.0, .a.1, .b.0, .b.1)]
    SizeMismatch {
        /// First size, `(width, height)` in pixels.
        a: (usize, usize),
        /// Second size, `(width, height)` in pixels.
        b: (usize, usize),
    },
    /// Two image files that must have the same size do not.
    #[error("{} is {}x{} pixels but {} is {}x{}", .a.display(), .a_size.0, .a_size.1, .b.display(), .b_size.0, .b_size.1)]
    FileSizeMismatch {
        /// The first file.
        a: PathBuf,
        /// Its size, `(width, height)` in pixels.
        a_size: (usize, usize),
        /// The second file.
        b: PathBuf,
        /// Its size, `(width, height)` in pixels.
        b_size: (usize, usize),
    },
    /// An edge-band mask does not have one entry per pixel.
    #[error("mask has {actual} entries, image has {expected} pixels")]
    MaskLength {
        /// Pixel count of the images (width × height).
        expected: usize,
        /// Length of the mask given.
        actual: usize,
    },
    /// An [`Image`](super::Image)'s `pixels` vector does not hold `width × height` entries.
    #[error("image is {width}x{height} but holds {len} pixels")]
    PixelCount {
        /// Declared width in pixels.
        width: usize,
        /// Declared height in pixels.
        height: usize,
        /// Actual length of `pixels`.
        len: usize,
    },
    /// The AOV file lacks channels needed for the edge band.
    #[error("{}: lacks AOV channels {}", .path.display(), .missing.join(", "))]
    MissingAovChannels {
        /// The AOV file concerned.
        path: PathBuf,
        /// The required channels that are absent.
        missing: Vec<String>,
    },
    /// The output path's extension is neither `.exr` nor `.png` (case-insensitive).
    #[error("{}: unsupported image extension (expected .exr or .png)", .path.display())]
    UnsupportedExtension {
        /// The path given.
        path: PathBuf,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_file() {
        let e = ImageError::NoRgbChannels {
            path: PathBuf::from("/x/a.exr"),
            channels: vec!["depth".into(), "N.X".into()],
        };
        let s = e.to_string();
        assert!(s.contains("/x/a.exr") && s.contains("depth, N.X"), "{s}");
        let e = ImageError::SizeMismatch {
            a: (2, 3),
            b: (4, 5),
        };
        assert_eq!(e.to_string(), "size mismatch: 2x3 vs 4x5");
        let e = ImageError::UnsupportedExtension {
            path: PathBuf::from("out.tga"),
        };
        assert!(e.to_string().starts_with("out.tga:"));
    }

    #[test]
    fn io_error_has_source() {
        use std::error::Error as _;
        let e = ImageError::Io {
            path: PathBuf::from("p"),
            source: std::io::Error::other("boom"),
        };
        assert!(e.source().is_some());
    }
}
