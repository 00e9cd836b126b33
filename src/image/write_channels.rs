//! Writing named float channels (geometry AOVs: depth, position, normal) to an EXR file.

use std::io::Write;
use std::path::Path;

use exr::prelude::{AnyChannel, AnyChannels, Encoding, FlatSamples, SmallVec, WritableImage};

use super::atomic::write_atomically;
use super::{Channels, ImageError};

/// Writes `channels` (name → `width × height` row-major f32 samples, top row first) as a
/// single-layer EXR at `path`, through a temporary file and a rename like
/// [`super::write_image`]. Fails if a channel has the wrong length or the path does not
/// end in `.exr`.
pub fn write_channels_exr(
    path: &Path,
    width: usize,
    height: usize,
    channels: &Channels,
) -> Result<(), ImageError> {
    let err = |message: String| ImageError::Exr {
        path: path.to_path_buf(),
        message,
    };
    let is_exr = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if !is_exr {
        return Err(ImageError::UnsupportedExtension {
            path: path.to_path_buf(),
        });
    }
    if width == 0 || height == 0 || channels.is_empty() {
        return Err(err(format!("cannot write an empty {width}x{height} image")));
    }
    if let Some((name, v)) = channels.iter().find(|(_, v)| v.len() != width * height) {
        return Err(err(format!(
            "channel {name} has {} samples, expected {width}x{height}",
            v.len()
        )));
    }
    let list: Vec<AnyChannel<FlatSamples>> = channels
        .iter()
        .map(|(name, v)| AnyChannel::new(name.as_str(), FlatSamples::F32(v.clone())))
        .collect();
    let image = exr::prelude::Image::from_encoded_channels(
        (width, height),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(list)),
    );
    write_atomically(path, |w| {
        image
            .write()
            .to_buffered(&mut *w)
            .map_err(|e| err(e.to_string()))?;
        w.flush().map_err(|source| ImageError::Io {
            path: path.to_path_buf(),
            source,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::read_exr_channels;

    #[test]
    fn channels_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("aov.exr");
        let mut c = Channels::new();
        c.insert("depth".into(), vec![1.0, 2.5, 0.0, -1.0, 3.0, 4.0]);
        c.insert("N.X".into(), vec![0.5; 6]);
        write_channels_exr(&p, 3, 2, &c).unwrap();
        let (w, h, back) = read_exr_channels(&p).unwrap();
        assert_eq!((w, h), (3, 2));
        assert_eq!(back["depth"], c["depth"]);
        assert_eq!(back["N.X"], c["N.X"]);
        assert!(write_channels_exr(&dir.path().join("x.png"), 3, 2, &c).is_err());
        c.insert("bad".into(), vec![0.0; 5]);
        assert!(write_channels_exr(&dir.path().join("y.exr"), 3, 2, &c).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
