//! Pinhole camera and sensor rig: intrinsics, the camera's mounting on the vehicle, and the
//! fixed camera-LiDAR extrinsic.
//!
//! Frames: the LiDAR (vehicle) frame is x forward, y left, z up (KITTI / RELLIS convention of
//! this world); the camera optical frame is x right, y down, z forward.

use crate::formats::pinhole::Pinhole;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics, image size and mounting.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraConfig {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels.
    pub cx: f32,
    /// Principal point y, pixels.
    pub cy: f32,
    /// Camera height above the ground under the vehicle, metres.
    pub mount_height: f32,
    /// How far ahead of the LiDAR the camera sits, metres.
    pub mount_forward: f32,
    /// Downward pitch of the optical axis, degrees.
    pub pitch_deg: f32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig::orfd_like(640, 360)
    }
}

impl CameraConfig {
    /// ORFD's field of view (46.6° × 27.5°) at the given size (default 640×360).
    pub fn orfd_like(width: u32, height: u32) -> Self {
        let s = width as f32 / 1280.0;
        CameraConfig {
            width,
            height,
            fx: 1487.75 * s,
            fy: 1471.06 * s * (1280.0 * height as f32) / (720.0 * width as f32),
            cx: 0.5 * width as f32,
            cy: 0.5 * height as f32,
            mount_height: 0.85,
            mount_forward: 0.10,
            pitch_deg: 6.0,
        }
    }

    /// RELLIS-3D's Basler geometry: 1920×1200, fx 2813.6, fy 2808.3, cx 969.3, cy 624.0.
    pub fn rellis() -> Self {
        CameraConfig {
            width: 1920,
            height: 1200,
            fx: 2813.643,
            fy: 2808.326,
            cx: 969.286,
            cy: 624.050,
            mount_height: 0.85,
            mount_forward: 0.10,
            pitch_deg: 6.0,
        }
    }

    /// The same field of view at a different image size.
    pub fn resized(&self, width: u32, height: u32) -> Self {
        let (sx, sy) = (
            width as f32 / self.width as f32,
            height as f32 / self.height as f32,
        );
        CameraConfig {
            width,
            height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: self.cx * sx,
            cy: self.cy * sy,
            ..self.clone()
        }
    }

    /// The camera model: intrinsics and image size.
    #[inline]
    pub fn pinhole(&self) -> Pinhole<f32> {
        Pinhole {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            width: self.width,
            height: self.height,
        }
    }

    /// Ray direction in the camera frame through the centre of pixel (col, row), scaled so
    /// its z is 1 (the ray parameter then equals the depth).
    #[inline]
    pub fn pixel_ray(&self, col: u32, row: u32) -> Vector3<f32> {
        self.pinhole().ray(col, row)
    }
}

/// The sensor rig: LiDAR mounting height and the camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    /// LiDAR height above the ground under the vehicle, metres.
    pub lidar_height: f32,
    /// The camera.
    pub camera: CameraConfig,
}

impl Default for Rig {
    fn default() -> Self {
        Rig {
            lidar_height: 1.0,
            camera: CameraConfig::default(),
        }
    }
}

impl Rig {
    /// Camera pose in the LiDAR frame (maps camera-frame points to LiDAR-frame points).
    pub fn camera_in_lidar(&self) -> Isometry3<f32> {
        let p = self.camera.pitch_deg.to_radians();
        let z = Vector3::new(p.cos(), 0.0, -p.sin());
        let x = Vector3::new(0.0, -1.0, 0.0);
        let y = z.cross(&x);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        let t = Translation3::new(
            self.camera.mount_forward,
            0.0,
            self.camera.mount_height - self.lidar_height,
        );
        Isometry3::from_parts(t, UnitQuaternion::from_rotation_matrix(&rot))
    }

    /// LiDAR-to-camera transform (the inverse of [`Rig::camera_in_lidar`]).
    pub fn lidar_to_camera(&self) -> Isometry3<f32> {
        self.camera_in_lidar().inverse()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    #[test]
    fn forward_point_projects_below_centre_because_of_pitch() {
        let rig = Rig::default();
        let cam = &rig.camera;
        // A point 10 m ahead at camera height, seen by a camera pitched down.
        let ahead = Point3::new(10.0, 0.0, cam.mount_height - rig.lidar_height);
        let p = rig.lidar_to_camera() * ahead;
        let hit = cam.pinhole().project(&p).expect("in view");
        let (u, v, depth) = (hit.col, hit.row, hit.depth);
        assert!((u as f32 - cam.cx).abs() <= 1.0);
        assert!(
            (v as f32) < cam.cy,
            "pitched down: horizon above centre, v {v}"
        );
        assert!(
            (depth - (10.0 - cam.mount_forward) * cam.pitch_deg.to_radians().cos()).abs() < 0.05
        );
        // A point to the left lands left of centre.
        let left = rig.lidar_to_camera() * Point3::new(10.0, 2.0, 0.0);
        assert!(cam.pinhole().project(&left).unwrap().col < u);
    }

    #[test]
    fn pixel_ray_and_projection_are_inverse() {
        let cam = CameraConfig::rellis().resized(320, 200);
        for &(c, r) in &[(0, 0), (17, 123), (319, 199)] {
            let ray = cam.pixel_ray(c, r) * 7.5;
            let hit = cam.pinhole().project(&Point3::from(ray)).unwrap();
            assert_eq!((hit.col, hit.row), (c as usize, r as usize));
            assert!((hit.depth - 7.5).abs() < 1e-5);
        }
    }
}
