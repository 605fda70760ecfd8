//! What a dataset scan found. Informational findings (odd file names, scans without images,
//! absent optional files) go into the [`ScanReport`]; a bad frame (a required file missing,
//! empty or unreadable) is an error, or with `skip_bad_frames` a named [`SkippedFrame`]; a
//! sequence that cannot serve what was asked (no poses for footprints, poses that do not
//! match) is always an error. Nothing that changes what training sees is only reported.

use std::fmt;
use std::path::PathBuf;

use rayon::prelude::*;

use crate::data::error::{DataError, Result};
use crate::data::loader::SkippedFrame;

/// One informational finding of a dataset scan: nothing a frame needs is missing.
#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    /// A frame lacks an optional file (e.g. ORFD ground truth); the frame is kept.
    MissingOptional { frame: String, missing: PathBuf },
    /// LiDAR scans with no camera image (RELLIS has images for about half of them).
    ScansWithoutImage {
        sequence: String,
        count: usize,
        first: Vec<PathBuf>,
    },
    /// No pose file where poses are optional (ORFD outside training): those frames get no
    /// footprint. Training refuses them.
    MissingPoses { path: PathBuf },
    /// A file whose name does not follow the layout's pattern; ignored.
    UnexpectedName { path: PathBuf },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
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
            Problem::MissingPoses { path } => {
                write!(f, "{}: no pose file (no footprints)", path.display())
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
    /// True when the scan found nothing to report.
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

/// A bad frame found while opening: the error itself, or with `skip_bad_frames` an entry in
/// `skipped` (the error text names the file).
pub(crate) fn bad_frame(
    skip_bad_frames: bool,
    skipped: &mut Vec<SkippedFrame>,
    name: String,
    error: DataError,
) -> Result<()> {
    if !skip_bad_frames {
        return Err(error);
    }
    skipped.push(SkippedFrame {
        name,
        error: error.to_string(),
    });
    Ok(())
}

/// Keeps the frames that pass `check` (run in parallel: it reads file headers); the others
/// go through [`bad_frame`], in frame order, so the error returned is the first bad frame's.
pub(crate) fn keep_good_frames<F: Send + Sync>(
    frames: Vec<F>,
    skip_bad_frames: bool,
    skipped: &mut Vec<SkippedFrame>,
    name: impl Fn(&F) -> String,
    check: impl Fn(&F) -> Result<()> + Sync,
) -> Result<Vec<F>> {
    let errors: Vec<Option<DataError>> = frames.par_iter().map(|f| check(f).err()).collect();
    let mut good = Vec::with_capacity(frames.len());
    for (frame, error) in frames.into_iter().zip(errors) {
        match error {
            None => good.push(frame),
            Some(e) => bad_frame(skip_bad_frames, skipped, name(&frame), e)?,
        }
    }
    Ok(good)
}
