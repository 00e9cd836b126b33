//! Typed errors raised at the edges of the engine (file loading, validation, output).
//!
//! The core (acceleration, sampling, rendering) works on validated data and does not fail.

use std::path::PathBuf;

/// Everything that can go wrong while loading, validating or writing user-facing data.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The glTF file could not be parsed (malformed JSON, bad GLB container, …).
    #[error("{path}: malformed glTF: {message}")]
    GltfParse {
        /// The file concerned.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// The file requires a glTF extension that raymap cannot honour.
    #[error("{path}: required glTF extension `{extension}` is not supported")]
    UnsupportedExtension {
        /// The file concerned.
        path: PathBuf,
        /// The extension named in `extensionsRequired`.
        extension: String,
    },
    /// A buffer could not be loaded (missing .bin, bad data URI, …).
    #[error("{path}: buffer {index}: {message}")]
    Buffer {
        /// The glTF file concerned.
        path: PathBuf,
        /// The glTF buffer index.
        index: usize,
        /// What went wrong.
        message: String,
    },
    /// The glTF content is well-formed JSON but describes an invalid scene.
    #[error("{path}: {what}")]
    InvalidScene {
        /// The file concerned.
        path: PathBuf,
        /// A sentence naming the offending element (node, mesh, accessor index or name).
        what: String,
    },
    /// An animation (a glTF animation or an animation file) is invalid or does not fit the
    /// scene: unknown names, unsorted key times, wrong value counts, non-finite values.
    #[error("{path}: {what}")]
    Animation {
        /// The animation file, or the glTF file holding the animation.
        path: PathBuf,
        /// A sentence naming the animation, track or key and the problem.
        what: String,
    },
    /// An image could not be read or written.
    #[error(transparent)]
    Image(#[from] crate::image::ImageError),
    /// An edit of a live scene was refused (unknown object, non-finite or singular
    /// transform, out-of-range material or light values); the scene is unchanged.
    #[error("invalid edit: {0}")]
    InvalidEdit(String),
    /// A render or scene setting is out of range.
    #[error("invalid setting: {0}")]
    InvalidSetting(String),
}

/// `Result` with the engine's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
