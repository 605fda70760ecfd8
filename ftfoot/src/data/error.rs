//! The one error type of the data side: every variant names the file (and line, where there
//! is one) so that a user with a broken dataset knows what to fix.

use std::path::PathBuf;

use crate::formats::error::FormatError;

/// Errors raised while reading datasets, preprocessing frames or building samples.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A folder or cache file could not be listed, read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A dataset file (scan, image, poses, calibration) that cannot be read or parsed.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// A binary array file (.npy) that is malformed or of an unsupported kind.
    #[error("{path}: bad .npy file: {message}")]
    Npy { path: PathBuf, message: String },
    /// A geometric quantity that cannot be used (a singular pose, a camera behind the scene).
    #[error("{context}: {message}")]
    Geometry { context: String, message: String },
    /// The dataset root does not have the expected layout.
    #[error("{path}: {message}")]
    Layout { path: PathBuf, message: String },
    /// A configuration value that cannot work (zero size, a crop larger than the image).
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A frame index outside the dataset.
    #[error("frame index {index} out of range for a dataset of {len} frames")]
    FrameIndex { index: usize, len: usize },
}

impl DataError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DataError::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result alias of the data module.
pub type Result<T> = std::result::Result<T, DataError>;
