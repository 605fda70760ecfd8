//! LiDAR pose files: RELLIS `poses.txt` (KITTI, 12 numbers per line, row-major 3x4) and the
//! reference's ORFD `pose_<seqkey>.csv` (16 comma-separated numbers, row-major 4x4).
//! Poses are kept as general 4x4 matrices: SLAM output is not exactly orthonormal, and the
//! reference inverts the matrices as they are.

use std::path::Path;

use nalgebra::Matrix4;

use super::error::{FormatError, Result};
use super::files::{read_text, write_file};

/// The two pose line formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseFormat {
    /// 12 whitespace-separated numbers: the top 3x4 of the pose.
    Kitti,
    /// 16 comma-separated numbers: the full 4x4.
    Csv,
}

impl PoseFormat {
    fn numbers(self) -> usize {
        match self {
            PoseFormat::Kitti => 12,
            PoseFormat::Csv => 16,
        }
    }

    fn separator(self) -> &'static str {
        match self {
            PoseFormat::Kitti => " ",
            PoseFormat::Csv => ",",
        }
    }
}

/// How a written number is spelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseDigits {
    /// The shortest scientific form that reads back to the same `f64`.
    RoundTrip,
    /// Scientific with this many digits after the point (enough for `f32` poses at 9).
    Decimals(usize),
}

/// Poses whose determinant is smaller than this in magnitude are rejected as singular.
pub const MIN_POSE_DETERMINANT: f64 = 1e-6;

/// Reads a KITTI-style `poses.txt`; line k is the pose of scan k. Blank lines are skipped.
pub fn read_kitti_poses(path: &Path) -> Result<Vec<Matrix4<f64>>> {
    parse_poses(&read_text(path)?, path, PoseFormat::Kitti)
}

/// Reads an ORFD pose CSV; line i is the pose of the i-th frame of that sequence key.
pub fn read_csv_poses(path: &Path) -> Result<Vec<Matrix4<f64>>> {
    parse_poses(&read_text(path)?, path, PoseFormat::Csv)
}

/// Parses pose text in the given format; a malformed line or a singular pose is an error
/// naming its (1-based) line.
pub fn parse_poses(text: &str, path: &Path, format: PoseFormat) -> Result<Vec<Matrix4<f64>>> {
    let mut poses = Vec::new();
    for (index, line) in text.lines().enumerate() {
        let line_no = index + 1;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let tokens: Vec<&str> = match format {
            PoseFormat::Kitti => line.split_whitespace().collect(),
            PoseFormat::Csv => line.split(',').map(str::trim).collect(),
        };
        let expected = format.numbers();
        if tokens.len() != expected {
            return Err(FormatError::parse(
                path,
                line_no,
                format!("a pose needs {expected} numbers, found {}", tokens.len()),
            ));
        }
        let mut values = [0.0f64; 16];
        for (slot, token) in values.iter_mut().zip(&tokens) {
            *slot = token
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    FormatError::parse(path, line_no, format!("`{token}` is not a finite number"))
                })?;
        }
        if format == PoseFormat::Kitti {
            values[12..].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        }
        let pose = Matrix4::from_row_slice(&values);
        // Footprints invert every pose. A rigid pose has determinant 1 (SLAM drift moves it
        // by far less than this bound), so anything near 0 is a corrupt line, not a pose.
        if pose.determinant().abs() < MIN_POSE_DETERMINANT {
            return Err(FormatError::parse(
                path,
                line_no,
                "singular pose (not invertible)",
            ));
        }
        poses.push(pose);
    }
    Ok(poses)
}

/// Formats poses one per line, row-major (KITTI: the top three rows only).
pub fn format_poses(poses: &[Matrix4<f64>], format: PoseFormat, digits: PoseDigits) -> String {
    let rows = format.numbers() / 4;
    let mut out = String::new();
    for pose in poses {
        let numbers: Vec<String> = (0..rows)
            .flat_map(|r| (0..4).map(move |c| pose[(r, c)]))
            .map(|v| match digits {
                PoseDigits::RoundTrip => format!("{v:e}"),
                PoseDigits::Decimals(d) => format!("{v:.d$e}"),
            })
            .collect();
        out.push_str(&numbers.join(format.separator()));
        out.push('\n');
    }
    out
}

/// Writes poses to `path` (see [`format_poses`]).
pub fn write_poses(
    path: &Path,
    poses: &[Matrix4<f64>],
    format: PoseFormat,
    digits: PoseDigits,
) -> Result<()> {
    write_file(path, format_poses(poses, format, digits).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose() -> Matrix4<f64> {
        let mut pose = Matrix4::identity();
        pose[(0, 3)] = 1.25;
        pose[(1, 0)] = -0.5;
        pose[(2, 3)] = 1e-3;
        pose
    }

    #[test]
    fn kitti_round_trip_keeps_every_entry() {
        let poses = [Matrix4::identity(), pose()];
        let text = format_poses(&poses, PoseFormat::Kitti, PoseDigits::RoundTrip);
        let back = parse_poses(&text, Path::new("poses.txt"), PoseFormat::Kitti).unwrap();
        assert_eq!(back, poses);
    }

    #[test]
    fn csv_round_trip_keeps_the_bottom_row() {
        let mut odd = pose();
        odd[(3, 0)] = 0.25;
        let text = format_poses(&[odd], PoseFormat::Csv, PoseDigits::RoundTrip);
        let back = parse_poses(&text, Path::new("p.csv"), PoseFormat::Csv).unwrap();
        assert_eq!(back, vec![odd]);
    }

    #[test]
    fn fixed_decimals_read_back_f32_poses_exactly() {
        // Ten significant digits identify every f32, so an f32 pose survives the text.
        let value = 0.123_456_79_f32;
        let mut pose = Matrix4::identity();
        pose[(0, 3)] = value as f64;
        let text = format_poses(&[pose], PoseFormat::Kitti, PoseDigits::Decimals(9));
        assert!(text.starts_with("1.000000000e0 "), "{text}");
        let back = parse_poses(&text, Path::new("poses.txt"), PoseFormat::Kitti).unwrap();
        assert_eq!(back[0][(0, 3)] as f32, value);
    }

    #[test]
    fn csv_reads_full_matrix() {
        let text = "1,0,0,2, 0,1,0,3, 0,0,1,4, 0,0,0,1\n";
        let poses = parse_poses(text, Path::new("p.csv"), PoseFormat::Csv).unwrap();
        assert_eq!(poses[0][(1, 3)], 3.0);
    }

    #[test]
    fn malformed_line_is_named() {
        let text = "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n";
        let err = parse_poses(text, Path::new("poses.txt"), PoseFormat::Kitti).unwrap_err();
        assert!(matches!(err, FormatError::Parse { line: 2, .. }), "{err}");
        assert!(err.to_string().starts_with("poses.txt:2:"), "{err}");
        let text = "1 0 0 0 0 1 0 0 0 0 1 nan\n";
        let err = parse_poses(text, Path::new("poses.txt"), PoseFormat::Kitti).unwrap_err();
        assert!(matches!(err, FormatError::Parse { line: 1, .. }), "{err}");
    }

    #[test]
    fn singular_pose_names_its_line() {
        let text = "1 0 0 0 0 1 0 0 0 0 1 0\n\n1 0 0 5 0 1 0 0 0 0 0 0\n";
        let err = parse_poses(text, Path::new("poses.txt"), PoseFormat::Kitti).unwrap_err();
        assert!(matches!(err, FormatError::Parse { line: 3, .. }), "{err}");
        assert!(err.to_string().contains("singular"), "{err}");
        let text = "1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,0\n";
        let err = parse_poses(text, Path::new("p.csv"), PoseFormat::Csv).unwrap_err();
        assert!(matches!(err, FormatError::Parse { line: 1, .. }), "{err}");
    }
}
