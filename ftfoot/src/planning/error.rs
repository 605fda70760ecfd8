//! What can go wrong between per-frame traversability and a driven path.

use std::path::PathBuf;

use crate::formats::FormatError;

#[derive(Debug, thiserror::Error)]
pub enum PlanningError {
    /// A setting that cannot work, by its key.
    #[error("bad planning setting `{key}`: {reason}")]
    Config { key: String, reason: String },
    /// A frame's calibration whose LiDAR-to-camera transform cannot be inverted.
    #[error("the LiDAR-to-camera transform is singular")]
    SingularCalibration,
    /// A traversability view that does not cover the depth image pixel for pixel.
    #[error("a {}x{} traversability view for a {}x{} depth image", view.0, view.1, depth.0, depth.1)]
    ViewSize {
        view: (usize, usize),
        depth: (usize, usize),
    },
    /// A file of the world's extras that is missing or malformed.
    #[error("{}: {reason}", path.display())]
    BadFile { path: PathBuf, reason: String },
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error(transparent)]
    Planner(#[from] super::planners::PlanError),
    #[error(transparent)]
    Trial(#[from] super::trials::TrialConfigError),
}

impl PlanningError {
    pub fn config(key: &str, reason: impl Into<String>) -> Self {
        PlanningError::Config {
            key: key.into(),
            reason: reason.into(),
        }
    }

    pub fn bad_file(path: &std::path::Path, reason: impl Into<String>) -> Self {
        PlanningError::BadFile {
            path: path.to_path_buf(),
            reason: reason.into(),
        }
    }
}
