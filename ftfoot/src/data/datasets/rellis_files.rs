//! Listing a RELLIS-3D sequence folder: its scans, camera images and poses. Odd file names go
//! to the scan report; a missing folder or pose file, or poses that do not match the scans,
//! are errors.

use std::path::{Path, PathBuf};

use nalgebra::Matrix4;

use super::report::{Problem, ScanReport};
use crate::data::error::{DataError, Result};
use crate::formats::poses::read_kitti_poses;

const SCAN_DIR: &str = "os1_cloud_node_kitti_bin";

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

/// The folder `dir/sub`, which a sequence cannot do without.
fn required_dir(dir: &Path, sub: &str, what: &str) -> Result<PathBuf> {
    let path = dir.join(sub);
    if !path.is_dir() {
        return Err(DataError::Layout {
            path,
            message: format!("missing {what} folder: the sequence has no frames without it"),
        });
    }
    Ok(path)
}

/// The scans `<6 digits>.bin` by number; other names go to the report.
pub(super) fn list_scans(dir: &Path, report: &mut ScanReport) -> Result<Vec<(usize, PathBuf)>> {
    let mut scans = Vec::new();
    for path in list_dir(&required_dir(dir, SCAN_DIR, "LiDAR scan")?)? {
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        match stem.parse::<usize>() {
            Ok(id) if path.extension().is_some_and(|e| e == "bin") => scans.push((id, path)),
            _ => report.problems.push(Problem::UnexpectedName { path }),
        }
    }
    scans.sort();
    Ok(scans)
}

/// The camera images by frame number; other names go to the report.
pub(super) fn list_images(dir: &Path, report: &mut ScanReport) -> Result<Vec<(usize, PathBuf)>> {
    let mut images = Vec::new();
    for path in list_dir(&required_dir(dir, "pylon_camera_node", "camera image")?)? {
        match image_frame_id(file_name(&path)) {
            Some(id) => images.push((id, path)),
            None => report.problems.push(Problem::UnexpectedName { path }),
        }
    }
    images.sort();
    Ok(images)
}

/// The scan file of number `id` in the sequence folder `dir`.
pub(super) fn scan_path(dir: &Path, id: usize) -> PathBuf {
    dir.join(SCAN_DIR).join(format!("{id:06}.bin"))
}

/// The sequence's poses, line k being the pose of scan k: the pose file (in the sequence or
/// the calibration download) must exist, parse, and have exactly one line per scan.
pub(super) fn read_poses(
    dir: &Path,
    calibration_dir: &Path,
    scans: &[(usize, PathBuf)],
) -> Result<Vec<Matrix4<f64>>> {
    let path = first_existing(&[dir.join("poses.txt"), calibration_dir.join("poses.txt")]);
    if !path.exists() {
        return Err(DataError::MissingPoses { path });
    }
    let poses = read_kitti_poses(&path)?;
    // Scans are sorted by number, so they pair with the lines exactly when numbered 0..n.
    let numbered = scans.iter().enumerate().all(|(k, (id, _))| *id == k);
    if poses.len() != scans.len() || !numbered {
        let first_missing = scans
            .iter()
            .enumerate()
            .find(|(k, (id, _))| id != k)
            .map(|(k, _)| scan_path(dir, k));
        return Err(DataError::PoseCount {
            path,
            poses: poses.len(),
            frames: scans.len(),
            frame_kind: "scans",
            first_missing,
        });
    }
    Ok(poses)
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
