//! The one error type of the data side: every variant names the file (and line, where there
//! is one) so that a user with a broken dataset knows what to fix.

use std::path::PathBuf;

/// Errors raised while reading datasets, preprocessing frames or building samples.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A file or directory could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An image file exists but does not decode (corrupt, truncated, unknown format).
    #[error("{path}: cannot decode image: {source}")]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    /// An image decodes but has an unexpected pixel type or size.
    #[error("{path}: {found}, expected {expected}")]
    ImageFormat {
        path: PathBuf,
        found: String,
        expected: String,
    },
    /// A text file (poses, calibration, yaml) has a malformed line.
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// A key that a calibration file must hold is absent.
    #[error("{path}: missing `{key}`")]
    MissingKey { path: PathBuf, key: String },
    /// A binary point cloud whose length is not a whole number of points.
    #[error("{path}: {bytes} bytes is not a whole number of {point_bytes}-byte points")]
    TruncatedScan {
        path: PathBuf,
        bytes: u64,
        point_bytes: usize,
    },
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

    /// A parse error at a 1-based line of a text file.
    pub fn parse(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        DataError::Parse {
            path: path.into(),
            line,
            message: message.into(),
        }
    }
}

/// Result alias of the data module.
pub type Result<T> = std::result::Result<T, DataError>;
