//! Camera calibration of both datasets: intrinsics K and the rigid LiDAR->camera transform,
//! and the reference's pinhole projection rule (no distortion, truncation to the pixel).

use std::path::Path;

use nalgebra::{Matrix3, Matrix4, Quaternion, Translation3, UnitQuaternion, Vector3, Vector4};

use super::error::{DataError, Result};

/// Pinhole intrinsics plus the LiDAR->camera extrinsic of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// 3x3 intrinsics `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` (ORFD stores a full matrix).
    pub intrinsics: Matrix3<f64>,
    /// Maps homogeneous LiDAR points to camera coordinates (x right, y down, z forward).
    pub lidar_to_camera: Matrix4<f64>,
}

/// Where a point lands in the image: the pixel it marks and its camera depth in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projected {
    pub row: usize,
    pub col: usize,
    /// Sub-pixel coordinates before truncation.
    pub v: f64,
    pub u: f64,
    /// Depth along the optical axis, metres.
    pub depth: f64,
}

impl Calibration {
    /// Builds a calibration from `fx fy cx cy` and a LiDAR->camera transform.
    pub fn from_pinhole(fx: f64, fy: f64, cx: f64, cy: f64, lidar_to_camera: Matrix4<f64>) -> Self {
        let intrinsics = Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0);
        Calibration {
            intrinsics,
            lidar_to_camera,
        }
    }

    /// The reference's 4x4 projection `K4 * T`, K4 being the identity with K in its corner.
    pub fn projection(&self) -> Matrix4<f64> {
        let mut k4 = Matrix4::identity();
        k4.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.intrinsics);
        k4 * self.lidar_to_camera
    }

    /// Projects a LiDAR point into a `height x width` image with the reference's rule: kept
    /// when the depth w > 0 and 0 <= x < w*W, 0 <= y < w*H; the pixel is (int(y/w), int(x/w)).
    pub fn project(&self, point: &Vector3<f64>, height: usize, width: usize) -> Option<Projected> {
        project_with(&self.projection(), point, height, width)
    }

    /// The point in camera coordinates (x right, y down, z forward), metres.
    pub fn to_camera(&self, point: &Vector3<f64>) -> Vector3<f64> {
        (self.lidar_to_camera * point.push(1.0)).xyz()
    }
}

/// Projection with a precomputed `K4 * T` matrix (see [`Calibration::project`]); use it in
/// loops over many points.
pub fn project_with(
    projection: &Matrix4<f64>,
    point: &Vector3<f64>,
    height: usize,
    width: usize,
) -> Option<Projected> {
    let p: Vector4<f64> = projection * point.push(1.0);
    let (x, y, w) = (p[0], p[1], p[2]);
    let inside = w > 0.0 && x >= 0.0 && x < w * width as f64 && y >= 0.0 && y < w * height as f64;
    if !inside {
        return None;
    }
    let (u, v) = (x / w, y / w);
    Some(Projected {
        // Both are below the image size here, but rounding of x/w can reach it exactly.
        row: (v as usize).min(height - 1),
        col: (u as usize).min(width - 1),
        v,
        u,
        depth: w,
    })
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))
}

fn parse_f64(path: &Path, line: usize, token: &str) -> Result<f64> {
    token
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| DataError::parse(path, line, format!("`{token}` is not a finite number")))
}

/// Reads RELLIS `camera_info.txt` (`fx fy cx cy`; anything after the fourth number is ignored,
/// as the reference's `loadtxt(...)[:4]` does) and `transforms.yaml`.
pub fn read_rellis_calibration(camera_info: &Path, transforms: &Path) -> Result<Calibration> {
    let [fx, fy, cx, cy] = parse_camera_info(&read_text(camera_info)?, camera_info)?;
    let camera_pose = parse_rellis_transforms(&read_text(transforms)?, transforms)?;
    let lidar_to_camera = camera_pose
        .try_inverse()
        .ok_or_else(|| DataError::Geometry {
            context: transforms.display().to_string(),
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
        [fx, fy, cx, cy] if fx > 0.0 && fy > 0.0 => Ok([fx, fy, cx, cy]),
        [_, _, _, _] => Err(DataError::parse(path, 1, "focal lengths must be positive")),
        _ => Err(DataError::parse(
            path,
            1,
            format!("expected 4 numbers `fx fy cx cy`, found {}", values.len()),
        )),
    }
}

/// The RELLIS key holding the camera pose in the Ouster frame.
pub const RELLIS_TRANSFORM_KEY: &str = "os1_cloud_node-pylon_camera_node";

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
                return Err(DataError::parse(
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
    let missing = |name: &str| DataError::MissingKey {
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
        return Err(DataError::parse(path, 1, "quaternion q has zero length"));
    }
    let rotation = UnitQuaternion::from_quaternion(quaternion);
    let pose = Translation3::new(tx, ty, tz).to_homogeneous() * rotation.to_homogeneous();
    Ok(pose)
}

/// Reads an ORFD per-frame `calib/<ts>.txt`.
pub fn read_orfd_calibration(path: &Path) -> Result<Calibration> {
    parse_orfd_calibration(&read_text(path)?, path)
}

/// Parses ORFD calibration text: lines `cam_K: 9 numbers`, `cam_RT: 16`, `lidar_R: 9`,
/// `lidar_T: 3` (trailing spaces and a missing final newline are fine). The LiDAR->camera
/// transform is `cam_RT * [lidar_R | lidar_T]`, as the reference composes it.
pub fn parse_orfd_calibration(text: &str, path: &Path) -> Result<Calibration> {
    let mut cam_k = None;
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
            return Err(DataError::parse(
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
        if values.len() != expected {
            return Err(DataError::parse(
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
        slot.ok_or_else(|| DataError::MissingKey {
            path: path.to_path_buf(),
            key: key.into(),
        })
    };
    let cam_k = take(cam_k, "cam_K")?;
    let cam_rt = take(cam_rt, "cam_RT")?;
    let lidar_r = take(lidar_r, "lidar_R")?;
    let lidar_t = take(lidar_t, "lidar_T")?;
    let intrinsics = Matrix3::from_row_slice(&cam_k);
    let cam_rt = Matrix4::from_row_slice(&cam_rt);
    let mut lidar = Matrix4::identity();
    lidar
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::from_row_slice(&lidar_r));
    lidar
        .fixed_view_mut::<3, 1>(0, 3)
        .copy_from(&Vector3::from_row_slice(&lidar_t));
    Ok(Calibration {
        intrinsics,
        lidar_to_camera: cam_rt * lidar,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn identity_calibration() -> Calibration {
        Calibration::from_pinhole(100.0, 100.0, 50.0, 40.0, Matrix4::identity())
    }

    #[test]
    fn known_point_lands_on_known_pixel() {
        let calib = identity_calibration();
        // (1, -0.5, 4) m: u = 100*1/4 + 50 = 75, v = 100*(-0.5)/4 + 40 = 27.5.
        let p = calib
            .project(&Vector3::new(1.0, -0.5, 4.0), 80, 100)
            .unwrap();
        assert_eq!((p.row, p.col), (27, 75));
        assert!((p.depth - 4.0).abs() < 1e-12);
    }

    #[test]
    fn points_behind_or_outside_are_dropped() {
        let calib = identity_calibration();
        assert!(calib
            .project(&Vector3::new(0.0, 0.0, -1.0), 80, 100)
            .is_none());
        // u = 100*3/1 + 50 = 350 > 100.
        assert!(calib
            .project(&Vector3::new(3.0, 0.0, 1.0), 80, 100)
            .is_none());
        // The last column is exclusive: u = 100 exactly is outside.
        assert!(calib
            .project(&Vector3::new(0.5, 0.0, 1.0), 80, 100)
            .is_none());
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
        assert!(matches!(err, DataError::Parse { line: 3, .. }), "{err}");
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
            Err(DataError::Parse { .. })
        ));
        assert!(matches!(
            parse_camera_info("1 x 3 4", p),
            Err(DataError::Parse { line: 1, .. })
        ));
    }

    #[test]
    fn orfd_calibration_composes_and_reports_bad_lines() {
        let text = "cam_K: 10 0 5 0 10 4 0 0 1 \ncam_RT: 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 \nlidar_R: 0 -1 0 1 0 0 0 0 1 \nlidar_T: 0 0 3 ";
        let calib = parse_orfd_calibration(text, Path::new("c.txt")).unwrap();
        // lidar_R rotates x to y: (1, 0, 0) -> (0, 1, 0), then +3 in z.
        let cam = calib.to_camera(&Vector3::new(1.0, 0.0, 0.0));
        assert!((cam - Vector3::new(0.0, 1.0, 3.0)).norm() < 1e-12);
        let short = text.replace("lidar_T: 0 0 3 ", "lidar_T: 0 0");
        let err = parse_orfd_calibration(&short, Path::new("c.txt")).unwrap_err();
        assert!(matches!(err, DataError::Parse { line: 4, .. }), "{err}");
        let missing = text.replace("cam_K", "cam_Q");
        let err = parse_orfd_calibration(&missing, Path::new("c.txt")).unwrap_err();
        assert!(
            matches!(err, DataError::MissingKey { ref key, .. } if key == "cam_K"),
            "{err}"
        );
    }
}
