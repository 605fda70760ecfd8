//! RELLIS-3D calibration: `camera_info.txt` (`fx fy cx cy`) and `transforms.yaml` (the camera
//! pose in the Ouster LiDAR frame, quaternion and translation).

use std::path::Path;

use nalgebra::{Isometry3, Matrix4, Quaternion, Translation3, UnitQuaternion};

use super::{check_focal_lengths, parse_f64, Calibration};
use crate::formats::error::{FormatError, Result};
use crate::formats::files::{read_text, write_file};

/// The RELLIS key holding the camera pose in the Ouster frame.
pub const RELLIS_TRANSFORM_KEY: &str = "os1_cloud_node-pylon_camera_node";

/// Reads RELLIS `camera_info.txt` (`fx fy cx cy`; anything after the fourth number is ignored,
/// as the reference's `loadtxt(...)[:4]` does) and `transforms.yaml`.
pub fn read_rellis_calibration(camera_info: &Path, transforms: &Path) -> Result<Calibration> {
    let [fx, fy, cx, cy] = parse_camera_info(&read_text(camera_info)?, camera_info)?;
    let camera_pose = parse_rellis_transforms(&read_text(transforms)?, transforms)?;
    let lidar_to_camera = camera_pose
        .try_inverse()
        .ok_or_else(|| FormatError::Invalid {
            path: transforms.to_path_buf(),
            message: "camera pose is not invertible".into(),
        })?;
    Ok(Calibration::from_pinhole(fx, fy, cx, cy, lidar_to_camera))
}

/// Parses the four numbers `fx fy cx cy` of a RELLIS `camera_info.txt`.
pub fn parse_camera_info(text: &str, path: &Path) -> Result<[f64; 4]> {
    let mut values = Vec::with_capacity(4);
    for (index, line) in text.lines().enumerate() {
        for token in line.split_whitespace() {
            if values.len() < 4 {
                values.push(parse_f64(path, index + 1, token)?);
            }
        }
    }
    match values[..] {
        [fx, fy, cx, cy] => {
            check_focal_lengths(path, 1, fx, fy)?;
            Ok([fx, fy, cx, cy])
        }
        _ => Err(FormatError::parse(
            path,
            1,
            format!("expected 4 numbers `fx fy cx cy`, found {}", values.len()),
        )),
    }
}

/// The `camera_info.txt` text: `fx fy cx cy` with six decimals.
pub fn format_camera_info([fx, fy, cx, cy]: [f64; 4]) -> String {
    format!("{fx:.6} {fy:.6} {cx:.6} {cy:.6}\n")
}

/// Writes `camera_info.txt` (see [`format_camera_info`]).
pub fn write_camera_info(path: &Path, pinhole: [f64; 4]) -> Result<()> {
    write_file(path, format_camera_info(pinhole).as_bytes())
}

/// Parses `transforms.yaml` and returns the **camera pose in the LiDAR frame** `[R(q) | t]`
/// (the file's convention); LiDAR->camera is its inverse.
///
/// Only the small subset of YAML these files use is understood: nested mappings in block
/// (`q:` then indented `w: 1.0`) or flow (`q: {w: 1.0, x: 0}`) style.
pub fn parse_rellis_transforms(text: &str, path: &Path) -> Result<Matrix4<f64>> {
    let mut in_key = false;
    let mut section = None::<char>;
    let mut q = [None::<f64>; 4]; // w, x, y, z
    let mut t = [None::<f64>; 3];
    for (index, raw) in text.lines().enumerate() {
        let line_no = index + 1;
        let code = raw.split('#').next().unwrap_or("");
        // Flow style: braces and commas separate entries just like line breaks do.
        for entry in code.split(['{', '}', ',']) {
            let entry = entry.trim();
            if entry.is_empty() {
                continue;
            }
            let Some((key, value)) = entry.split_once(':') else {
                return Err(FormatError::parse(
                    path,
                    line_no,
                    format!("expected `key: value`, found `{entry}`"),
                ));
            };
            let (key, value) = (key.trim().trim_matches(['"', '\'']), value.trim());
            if value.is_empty() {
                match key {
                    "q" | "t" if in_key => section = key.chars().next(),
                    _ => {
                        in_key = key == RELLIS_TRANSFORM_KEY;
                        section = None;
                    }
                }
                continue;
            }
            if !in_key {
                continue;
            }
            let slot = match (section, key) {
                (Some('q'), "w") => &mut q[0],
                (Some('q'), "x") => &mut q[1],
                (Some('q'), "y") => &mut q[2],
                (Some('q'), "z") => &mut q[3],
                (Some('t'), "x") => &mut t[0],
                (Some('t'), "y") => &mut t[1],
                (Some('t'), "z") => &mut t[2],
                _ => continue,
            };
            *slot = Some(parse_f64(path, line_no, value)?);
        }
    }
    let missing = |name: &str| FormatError::MissingKey {
        path: path.to_path_buf(),
        key: format!("{RELLIS_TRANSFORM_KEY}.{name}"),
    };
    let [Some(w), Some(x), Some(y), Some(z)] = q else {
        let names = ["q.w", "q.x", "q.y", "q.z"];
        return Err(missing(
            names[q.iter().position(Option::is_none).unwrap_or(0)],
        ));
    };
    let [Some(tx), Some(ty), Some(tz)] = t else {
        let names = ["t.x", "t.y", "t.z"];
        return Err(missing(
            names[t.iter().position(Option::is_none).unwrap_or(0)],
        ));
    };
    let quaternion = Quaternion::new(w, x, y, z);
    if quaternion.norm() < 1e-9 {
        return Err(FormatError::parse(path, 1, "quaternion q has zero length"));
    }
    let rotation = UnitQuaternion::from_quaternion(quaternion);
    let pose = Translation3::new(tx, ty, tz).to_homogeneous() * rotation.to_homogeneous();
    Ok(pose)
}

/// The `transforms.yaml` text (block style, eight decimals) of the camera pose in the LiDAR
/// frame.
pub fn format_rellis_transforms(camera_pose: &Isometry3<f64>) -> String {
    let q = camera_pose.rotation;
    let t = camera_pose.translation.vector;
    format!(
        "{RELLIS_TRANSFORM_KEY}:\n  q:\n    w: {:.8}\n    x: {:.8}\n    y: {:.8}\n    z: {:.8}\n  t:\n    x: {:.8}\n    y: {:.8}\n    z: {:.8}\n",
        q.w, q.i, q.j, q.k, t.x, t.y, t.z
    )
}

/// Writes `transforms.yaml` (see [`format_rellis_transforms`]).
pub fn write_rellis_transforms(path: &Path, camera_pose: &Isometry3<f64>) -> Result<()> {
    write_file(path, format_rellis_transforms(camera_pose).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_info_round_trips() {
        let pinhole = [2813.643, 2808.326, 969.286, 624.05];
        let text = format_camera_info(pinhole);
        assert_eq!(text, "2813.643000 2808.326000 969.286000 624.050000\n");
        assert_eq!(
            parse_camera_info(&text, Path::new("c.txt")).unwrap(),
            pinhole
        );
    }

    #[test]
    fn transforms_round_trip_to_eight_decimals() {
        let rotation = UnitQuaternion::from_euler_angles(-1.4, 0.1, -1.6);
        let pose = Isometry3::from_parts(Translation3::new(0.1, -0.02, -0.15), rotation);
        let text = format_rellis_transforms(&pose);
        let back = parse_rellis_transforms(&text, Path::new("t.yaml")).unwrap();
        assert!((back - pose.to_homogeneous()).abs().max() < 1e-7, "{back}");
    }

    #[test]
    fn transforms_yaml_block_and_flow_agree() {
        let block = "os1_cloud_node-pylon_camera_node:\n  q:\n    w: 1.0\n    x: 0\n    y: 0\n    z: 0\n  t:\n    x: 0.5\n    y: -1\n    z: 2\n";
        let flow = "other: {q: {w: 0, x: 1, y: 0, z: 0}}\nos1_cloud_node-pylon_camera_node: {q: {w: 1.0, x: 0, y: 0, z: 0}, t: {x: 0.5, y: -1, z: 2}}";
        let a = parse_rellis_transforms(block, Path::new("a.yaml")).unwrap();
        let b = parse_rellis_transforms(flow, Path::new("b.yaml")).unwrap();
        assert_eq!(a, b);
        assert_eq!(a[(0, 3)], 0.5);
        assert_eq!(a[(1, 3)], -1.0);
        assert_eq!(a[(0, 0)], 1.0);
    }

    #[test]
    fn transforms_yaml_missing_field_names_it() {
        let text = "os1_cloud_node-pylon_camera_node:\n  q:\n    w: 1.0\n    x: 0\n    y: 0\n  t:\n    x: 0\n    y: 0\n    z: 0\n";
        let err = parse_rellis_transforms(text, Path::new("t.yaml")).unwrap_err();
        assert!(err.to_string().contains("q.z"), "{err}");
        let bad = "os1_cloud_node-pylon_camera_node:\n  q:\n    w: one\n";
        let err = parse_rellis_transforms(bad, Path::new("t.yaml")).unwrap_err();
        assert!(matches!(err, FormatError::Parse { line: 3, .. }), "{err}");
    }

    #[test]
    fn camera_info_needs_four_numbers() {
        let p = Path::new("camera_info.txt");
        assert_eq!(
            parse_camera_info("1 2 3 4\n", p).unwrap(),
            [1.0, 2.0, 3.0, 4.0]
        );
        assert!(matches!(
            parse_camera_info("1 2 3", p),
            Err(FormatError::Parse { .. })
        ));
        assert!(matches!(
            parse_camera_info("1 x 3 4", p),
            Err(FormatError::Parse { line: 1, .. })
        ));
        let err = parse_camera_info("0 2 3 4\n", p).unwrap_err();
        assert!(err.to_string().contains("fx = 0"), "{err}");
    }
}
