//! What a dataset scan found: the usable frames and every problem, with file names, so that
//! a user sees up front what is missing instead of a failure hours into training.

use std::fmt;
use std::path::PathBuf;

/// One problem found while scanning a dataset.
#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    /// A frame lacks a file it needs; the frame is left out.
    MissingFile { frame: String, missing: PathBuf },
    /// A frame lacks an optional file (e.g. ORFD ground truth); the frame is kept.
    MissingOptional { frame: String, missing: PathBuf },
    /// LiDAR scans with no camera image (RELLIS has images for about half of them).
    ScansWithoutImage {
        sequence: String,
        count: usize,
        first: Vec<PathBuf>,
    },
    /// A pose file whose line count does not match its frames; footprints are disabled there.
    PoseCount {
        path: PathBuf,
        poses: usize,
        frames: usize,
    },
    /// No pose file: the frames get no footprint.
    MissingPoses { path: PathBuf },
    /// A pose file that does not parse; the frames get no footprint.
    UnreadablePoses { path: PathBuf, error: String },
    /// Calibration that cannot be read; the frames that need it are left out.
    UnreadableCalibration { path: PathBuf, error: String },
    /// A file whose name does not follow the layout's pattern; ignored.
    UnexpectedName { path: PathBuf },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::MissingFile { frame, missing } => {
                write!(
                    f,
                    "frame {frame}: missing {} (frame skipped)",
                    missing.display()
                )
            }
            Problem::MissingOptional { frame, missing } => {
                write!(f, "frame {frame}: missing {} (optional)", missing.display())
            }
            Problem::ScansWithoutImage {
                sequence,
                count,
                first,
            } => {
                let names: Vec<String> = first.iter().map(|p| p.display().to_string()).collect();
                write!(
                    f,
                    "sequence {sequence}: {count} scans have no image, e.g. {}",
                    names.join(", ")
                )
            }
            Problem::PoseCount {
                path,
                poses,
                frames,
            } => write!(
                f,
                "{}: {poses} poses for {frames} frames (footprints disabled)",
                path.display()
            ),
            Problem::MissingPoses { path } => {
                write!(f, "{}: no pose file (no footprints)", path.display())
            }
            Problem::UnreadablePoses { path, error } => {
                write!(
                    f,
                    "{}: unreadable poses: {error} (no footprints)",
                    path.display()
                )
            }
            Problem::UnreadableCalibration { path, error } => {
                write!(f, "{}: unreadable calibration: {error}", path.display())
            }
            Problem::UnexpectedName { path } => {
                write!(f, "{}: unexpected file name (ignored)", path.display())
            }
        }
    }
}

/// The result of scanning a dataset root.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScanReport {
    pub root: PathBuf,
    /// Frames the dataset will serve.
    pub frames: usize,
    /// Of those, frames with a footprint source (poses that match).
    pub frames_with_poses: usize,
    pub problems: Vec<Problem>,
}

impl ScanReport {
    /// True when nothing is missing.
    pub fn is_clean(&self) -> bool {
        self.problems.is_empty()
    }
}

impl fmt::Display for ScanReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}: {} frames, {} with poses, {} problems",
            self.root.display(),
            self.frames,
            self.frames_with_poses,
            self.problems.len()
        )?;
        const SHOWN: usize = 20;
        for problem in self.problems.iter().take(SHOWN) {
            writeln!(f, "  {problem}")?;
        }
        if self.problems.len() > SHOWN {
            writeln!(f, "  ... and {} more", self.problems.len() - SHOWN)?;
        }
        Ok(())
    }
}
