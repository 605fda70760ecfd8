//! The error of every format reader and writer: each variant names the file (and the line,
//! where there is one) so that whoever holds a broken file knows what to fix.

use std::path::PathBuf;

/// Errors raised while reading or writing a dataset file.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// A file could not be opened or read.
    #[error("{path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A dataset file of zero bytes: never data, always a failed copy or write.
    #[error("{path}: empty file (0 bytes)")]
    Empty { path: PathBuf },
    /// A file or folder could not be created or written.
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An image file exists but does not decode (corrupt, truncated, unknown format).
    #[error("{path}: cannot decode image: {source}")]
    Decode {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    /// An image could not be encoded.
    #[error("cannot encode image {path}: {source}")]
    Encode {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    /// An image decodes but has an unexpected pixel type.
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
    /// A file that parses but describes something unusable (a singular camera pose, a scan
    /// point at NaN).
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    /// A binary point cloud whose length is not a whole number of points.
    #[error("{path}: {bytes} bytes is not a whole number of {point_bytes}-byte points")]
    TruncatedScan {
        path: PathBuf,
        bytes: u64,
        point_bytes: usize,
    },
}

impl FormatError {
    /// Wraps a read error with the path it concerns.
    pub fn read(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        FormatError::Read {
            path: path.into(),
            source,
        }
    }

    /// Wraps a write error with the path it concerns.
    pub fn write(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        FormatError::Write {
            path: path.into(),
            source,
        }
    }

    /// A parse error at a 1-based line of a text file.
    pub fn parse(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        FormatError::Parse {
            path: path.into(),
            line,
            message: message.into(),
        }
    }
}

/// Result alias of the formats module.
pub type Result<T> = std::result::Result<T, FormatError>;
