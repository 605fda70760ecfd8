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
    /// Footprints are wanted but a sequence has no pose file to make them from.
    #[error("{path}: no pose file; footprints need one pose per frame (or switch footprints off)")]
    MissingPoses { path: PathBuf },
    /// A pose file whose lines do not pair one to one with the sequence's frames (line k is
    /// the pose of frame k, so any difference misplaces every footprint after it).
    #[error("{path}: {poses} poses for {frames} {frame_kind} (one line per {}, in order){}",
        frame_kind.trim_end_matches('s'), missing_note(.first_missing))]
    PoseCount {
        path: PathBuf,
        poses: usize,
        frames: usize,
        /// What a pose line pairs with: "scans" (RELLIS) or "images" (ORFD).
        frame_kind: &'static str,
        /// The first file missing from an otherwise numbered sequence, when there is one.
        first_missing: Option<PathBuf>,
    },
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

fn missing_note(first_missing: &Option<PathBuf>) -> String {
    first_missing
        .as_ref()
        .map(|p| format!("; {} is missing", p.display()))
        .unwrap_or_default()
}

/// Result alias of the data module.
pub type Result<T> = std::result::Result<T, DataError>;
