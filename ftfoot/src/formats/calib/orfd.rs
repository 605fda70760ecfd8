//! ORFD's per-frame `calib/<ts>.txt`: lines `cam_K: 9 numbers`, `cam_RT: 16`, `lidar_R: 9`,
//! `lidar_T: 3`, each number followed by a space, no final newline.

use std::path::Path;

use nalgebra::{Matrix3, Matrix4, Vector3};

use super::{check_focal_lengths, parse_f64, Calibration};
use crate::formats::error::{FormatError, Result};
use crate::formats::files::{read_text, write_file};

/// The four matrices of an ORFD calibration file, as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct OrfdCalib {
    /// Intrinsics K.
    pub cam_k: Matrix3<f64>,
    /// Camera from the (rotated) LiDAR frame.
    pub cam_rt: Matrix4<f64>,
    /// Rotation of the LiDAR frame.
    pub lidar_r: Matrix3<f64>,
    /// Translation of the LiDAR frame.
    pub lidar_t: Vector3<f64>,
}

impl OrfdCalib {
    /// The LiDAR->camera calibration `cam_RT * [lidar_R | lidar_T]`, as the reference composes it.
    pub fn calibration(&self) -> Calibration {
        let mut lidar = Matrix4::identity();
        lidar.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.lidar_r);
        lidar.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.lidar_t);
        Calibration {
            intrinsics: self.cam_k,
            lidar_to_camera: self.cam_rt * lidar,
        }
    }
}

/// Reads an ORFD per-frame `calib/<ts>.txt`.
pub fn read_orfd_calibration(path: &Path) -> Result<Calibration> {
    parse_orfd_calibration(&read_text(path)?, path)
}

/// Parses ORFD calibration text (trailing spaces and a missing final newline are fine).
pub fn parse_orfd_calibration(text: &str, path: &Path) -> Result<Calibration> {
    parse_orfd_calib(text, path).map(|c| c.calibration())
}

/// Parses the four matrices of ORFD calibration text.
pub fn parse_orfd_calib(text: &str, path: &Path) -> Result<OrfdCalib> {
    let mut cam_k = None;
    let mut cam_k_line = 0;
    let mut cam_rt = None;
    let mut lidar_r = None;
    let mut lidar_t = None;
    for (index, line) in text.lines().enumerate() {
        let line_no = index + 1;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let Some((key, rest)) = line.split_once(':') else {
            return Err(FormatError::parse(
                path,
                line_no,
                format!("expected `key: numbers`, found `{line}`"),
            ));
        };
        let values = rest
            .split_whitespace()
            .map(|token| parse_f64(path, line_no, token))
            .collect::<Result<Vec<f64>>>()?;
        let (slot, expected) = match key.trim() {
            "cam_K" => (&mut cam_k, 9),
            "cam_RT" => (&mut cam_rt, 16),
            "lidar_R" => (&mut lidar_r, 9),
            "lidar_T" => (&mut lidar_t, 3),
            _ => continue,
        };
        if key.trim() == "cam_K" {
            cam_k_line = line_no;
        }
        if values.len() != expected {
            return Err(FormatError::parse(
                path,
                line_no,
                format!(
                    "`{}` needs {expected} numbers, found {}",
                    key.trim(),
                    values.len()
                ),
            ));
        }
        *slot = Some(values);
    }
    let take = |slot: Option<Vec<f64>>, key: &str| {
        slot.ok_or_else(|| FormatError::MissingKey {
            path: path.to_path_buf(),
            key: key.into(),
        })
    };
    let calib = OrfdCalib {
        cam_k: Matrix3::from_row_slice(&take(cam_k, "cam_K")?),
        cam_rt: Matrix4::from_row_slice(&take(cam_rt, "cam_RT")?),
        lidar_r: Matrix3::from_row_slice(&take(lidar_r, "lidar_R")?),
        lidar_t: Vector3::from_row_slice(&take(lidar_t, "lidar_T")?),
    };
    check_focal_lengths(path, cam_k_line, calib.cam_k[(0, 0)], calib.cam_k[(1, 1)])?;
    Ok(calib)
}

/// The calibration text as ORFD spells it: row-major numbers, each followed by a space, no
/// final newline.
pub fn format_orfd_calib(calib: &OrfdCalib) -> String {
    // nalgebra stores column-major: the transpose's storage order is the row-major order.
    let row_major = |m: &[f64]| -> String { m.iter().map(|x| format!("{x} ")).collect() };
    format!(
        "cam_K: {}\ncam_RT: {}\nlidar_R: {}\nlidar_T: {}",
        row_major(calib.cam_k.transpose().as_slice()),
        row_major(calib.cam_rt.transpose().as_slice()),
        row_major(calib.lidar_r.transpose().as_slice()),
        row_major(calib.lidar_t.as_slice()),
    )
}

/// Writes a `calib/<ts>.txt` (see [`format_orfd_calib`]).
pub fn write_orfd_calib(path: &Path, calib: &OrfdCalib) -> Result<()> {
    write_file(path, format_orfd_calib(calib).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "cam_K: 10 0 5 0 10 4 0 0 1 \ncam_RT: 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 \nlidar_R: 0 -1 0 1 0 0 0 0 1 \nlidar_T: 0 0 3 ";

    #[test]
    fn orfd_calib_round_trips_exactly() {
        let calib = OrfdCalib {
            cam_k: Matrix3::new(1487.75, 0.0, 625.01, 0.0, 1471.06, 376.48, 0.0, 0.0, 1.0),
            cam_rt: Matrix4::new(
                0.999, -0.0387, -0.0213, 0.0019, -0.0256, -0.115, -0.993, 0.1408, 0.036, 0.9926,
                -0.116, 0.0831, 0.0, 0.0, 0.0, 1.0,
            ),
            lidar_r: Matrix3::new(
                -0.9965, -0.0835, 0.0081, 0.0838, -0.9944, 0.0648, 0.0026, 0.0652, 0.9979,
            ),
            lidar_t: Vector3::new(0.1, 0.0, -1.0 / 3.0),
        };
        let text = format_orfd_calib(&calib);
        assert!(text.starts_with("cam_K: 1487.75 0 625.01 0 "), "{text}");
        assert!(!text.ends_with('\n'));
        assert_eq!(parse_orfd_calib(&text, Path::new("c.txt")).unwrap(), calib);
    }

    #[test]
    fn orfd_calibration_composes_and_reports_bad_lines() {
        let calib = parse_orfd_calibration(TEXT, Path::new("c.txt")).unwrap();
        // lidar_R rotates x to y: (1, 0, 0) -> (0, 1, 0), then +3 in z.
        let cam = calib.to_camera(&Vector3::new(1.0, 0.0, 0.0));
        assert!((cam - Vector3::new(0.0, 1.0, 3.0)).norm() < 1e-12);
        let short = TEXT.replace("lidar_T: 0 0 3 ", "lidar_T: 0 0");
        let err = parse_orfd_calibration(&short, Path::new("c.txt")).unwrap_err();
        assert!(matches!(err, FormatError::Parse { line: 4, .. }), "{err}");
        let flat = TEXT.replace("cam_K: 10 0 5 0 10", "cam_K: 10 0 5 0 -1");
        let err = parse_orfd_calibration(&flat, Path::new("c.txt")).unwrap_err();
        assert!(matches!(err, FormatError::Parse { line: 1, .. }), "{err}");
        assert!(err.to_string().contains("fy = -1"), "{err}");
        let missing = TEXT.replace("cam_K", "cam_Q");
        let err = parse_orfd_calibration(&missing, Path::new("c.txt")).unwrap_err();
        assert!(
            matches!(err, FormatError::MissingKey { ref key, .. } if key == "cam_K"),
            "{err}"
        );
    }
}
