//! Camera calibration of both datasets: intrinsics K and the rigid LiDAR->camera transform,
//! read from (and written as) RELLIS-3D `camera_info.txt` + `transforms.yaml` or ORFD's
//! per-frame `calib/<ts>.txt`.

pub mod orfd;
pub mod rellis;

use nalgebra::{Matrix3, Matrix4, Vector3};

use super::error::{FormatError, Result};
use super::pinhole::{project_homogeneous, Projected};

/// Pinhole intrinsics plus the LiDAR->camera extrinsic of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// 3x3 intrinsics `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` (ORFD stores a full matrix).
    pub intrinsics: Matrix3<f64>,
    /// Maps homogeneous LiDAR points to camera coordinates (x right, y down, z forward).
    pub lidar_to_camera: Matrix4<f64>,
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

    /// Projects a LiDAR point into a `height x width` image with the reference's rule (see
    /// [`project_homogeneous`]; use that with [`Calibration::projection`] in loops).
    pub fn project(
        &self,
        point: &Vector3<f64>,
        height: usize,
        width: usize,
    ) -> Option<Projected<f64>> {
        project_homogeneous(&self.projection(), point, height, width)
    }

    /// The point in camera coordinates (x right, y down, z forward), metres.
    pub fn to_camera(&self, point: &Vector3<f64>) -> Vector3<f64> {
        (self.lidar_to_camera * point.push(1.0)).xyz()
    }

    /// Inverse of [`Calibration::to_camera`]; `None` when the extrinsic is singular.
    pub fn camera_to_lidar(&self) -> Option<Matrix4<f64>> {
        self.lidar_to_camera.try_inverse()
    }

    /// The camera-frame point at `depth` metres along the ray through the centre of pixel
    /// (col, row), the inverse of the projection up to the pixel's truncation (the same
    /// pixel-centre rule as [`super::pinhole::Pinhole::ray`]).
    pub fn back_project(&self, col: usize, row: usize, depth: f64) -> Vector3<f64> {
        let k = &self.intrinsics;
        let (fx, fy, cx, cy, skew) = (k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)], k[(0, 1)]);
        let y = (row as f64 + 0.5 - cy) / fy;
        let x = (col as f64 + 0.5 - cx - skew * y) / fx;
        Vector3::new(x * depth, y * depth, depth)
    }
}

/// Parses a number of a calibration file; NaN and infinities are errors.
fn parse_f64(path: &std::path::Path, line: usize, token: &str) -> Result<f64> {
    token
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| FormatError::parse(path, line, format!("`{token}` is not a finite number")))
}

/// A camera's focal lengths must be positive: with fx or fy zero every point projects to one
/// column or row, and a negative one mirrors the image, both without any other symptom.
fn check_focal_lengths(path: &std::path::Path, line: usize, fx: f64, fy: f64) -> Result<()> {
    if fx > 0.0 && fy > 0.0 {
        return Ok(());
    }
    Err(FormatError::parse(
        path,
        line,
        format!("focal lengths must be positive, found fx = {fx}, fy = {fy}"),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Translation3};

    #[test]
    fn back_projection_inverts_the_projection_at_pixel_centres() {
        let rot = Rotation3::from_euler_angles(-1.5, 0.1, -1.6);
        let t = Translation3::new(0.1, -0.3, 0.2).to_homogeneous() * rot.to_homogeneous();
        let calib = Calibration::from_pinhole(410.0, 395.0, 161.0, 92.5, t);
        for (col, row, depth) in [(0, 0, 1.0), (160, 90, 7.5), (319, 179, 31.0)] {
            let cam = calib.back_project(col, row, depth);
            let lidar = calib.camera_to_lidar().unwrap() * cam.push(1.0);
            let p = calib.project(&lidar.xyz(), 180, 320).unwrap();
            assert_eq!((p.col, p.row), (col, row));
            assert!((p.u - (col as f64 + 0.5)).abs() < 1e-9 && (p.depth - depth).abs() < 1e-9);
        }
    }
}
