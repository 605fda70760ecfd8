//! Listing a RELLIS-3D sequence folder: its scans, camera images and poses, with every
//! missing or odd file written to the scan report.

use std::path::{Path, PathBuf};

use nalgebra::Matrix4;

use super::report::{Problem, ScanReport};
use crate::data::error::{DataError, Result};
use crate::formats::poses::read_kitti_poses;

pub(super) fn list_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| DataError::io(dir, e))?;
    let mut paths = Vec::new();
    for entry in entries {
        paths.push(entry.map_err(|e| DataError::io(dir, e))?.path());
    }
    paths.sort();
    Ok(paths)
}

pub(super) fn file_name(path: &Path) -> &str {
    path.file_name().and_then(|n| n.to_str()).unwrap_or("")
}

/// The frame number of `frame<6 digits>-<stamp>.jpg` (characters 5..11, as the reference).
pub(super) fn image_frame_id(name: &str) -> Option<usize> {
    let digits = name.strip_prefix("frame")?.get(..6)?;
    digits
        .bytes()
        .all(|b| b.is_ascii_digit())
        .then(|| digits.parse().ok())?
}

/// The first existing candidate, else the first one (for the error message).
pub(super) fn first_existing(candidates: &[PathBuf]) -> PathBuf {
    candidates
        .iter()
        .find(|p| p.exists())
        .unwrap_or(&candidates[0])
        .clone()
}

pub(super) fn list_scans(
    dir: &Path,
    name: &str,
    report: &mut ScanReport,
) -> Result<Vec<(usize, PathBuf)>> {
    let scan_dir = dir.join("os1_cloud_node_kitti_bin");
    if !scan_dir.is_dir() {
        report.problems.push(Problem::MissingFile {
            frame: name.to_string(),
            missing: scan_dir,
        });
        return Ok(Vec::new());
    }
    let mut scans = Vec::new();
    for path in list_dir(&scan_dir)? {
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        match stem.parse::<usize>() {
            Ok(id) if path.extension().is_some_and(|e| e == "bin") => scans.push((id, path)),
            _ => report.problems.push(Problem::UnexpectedName { path }),
        }
    }
    scans.sort();
    Ok(scans)
}

pub(super) fn list_images(
    dir: &Path,
    name: &str,
    report: &mut ScanReport,
) -> Result<Vec<(usize, PathBuf)>> {
    let image_dir = dir.join("pylon_camera_node");
    if !image_dir.is_dir() {
        report.problems.push(Problem::MissingFile {
            frame: name.to_string(),
            missing: image_dir,
        });
        return Ok(Vec::new());
    }
    let mut images = Vec::new();
    for path in list_dir(&image_dir)? {
        match image_frame_id(file_name(&path)) {
            Some(id) => images.push((id, path)),
            None => report.problems.push(Problem::UnexpectedName { path }),
        }
    }
    images.sort();
    Ok(images)
}

pub(super) fn read_poses(
    dir: &Path,
    calibration_dir: &Path,
    scans: usize,
    report: &mut ScanReport,
) -> Option<Vec<Matrix4<f64>>> {
    let path = first_existing(&[dir.join("poses.txt"), calibration_dir.join("poses.txt")]);
    if !path.exists() {
        report.problems.push(Problem::MissingPoses { path });
        return None;
    }
    match read_kitti_poses(&path) {
        Ok(poses) if poses.len() == scans => Some(poses),
        Ok(poses) => {
            report.problems.push(Problem::PoseCount {
                path,
                poses: poses.len(),
                frames: scans,
            });
            None
        }
        Err(e) => {
            report.problems.push(Problem::UnreadablePoses {
                path,
                error: e.to_string(),
            });
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ids_come_from_the_image_name() {
        assert_eq!(image_frame_id("frame000104-1581624663_149.jpg"), Some(104));
        assert_eq!(image_frame_id("frame12-1.jpg"), None);
        assert_eq!(image_frame_id("image000104.jpg"), None);
    }
}
