//! Writer for the RELLIS-3D layout:
//!
//! ```text
//! <out>/<seq>/pylon_camera_node/frame<6 digits>-<sec>_<ms>.jpg   camera image
//! <out>/<seq>/os1_cloud_node_kitti_bin/<6 digits>.bin            LiDAR scan, f32 x y z intensity
//! <out>/<seq>/poses.txt          LiDAR pose per scan, KITTI 3x4 row-major, world frame
//! <out>/<seq>/camera_info.txt    "fx fy cx cy"
//! <out>/<seq>/transforms.yaml    camera pose in the LiDAR frame (q w,x,y,z and t x,y,z)
//! <out>/<seq>/calib.txt          KITTI-style identity, as shipped by RELLIS-3D
//! ```
//! The LiDAR frame is x forward, y left, z up; scans are organised column-major with zeros for
//! missing returns, like the real Ouster scans.

use super::camera::Rig;
use super::image_io::{create_dir, f32_bytes, save_jpeg, write_bytes};
use super::lidar::LidarPoint;
use super::render::FrameRender;
use super::WorldError;
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};

/// First frame's time stamp, milliseconds since the Unix epoch.
const START_MS: u64 = 1_600_000_000_000;

/// Writes one RELLIS-3D sequence.
pub struct RellisWriter {
    seq_dir: PathBuf,
}

impl RellisWriter {
    /// Create the sequence folders and write the calibration files.
    pub fn create(out: &Path, sequence: &str, rig: &Rig) -> Result<Self, WorldError> {
        let seq_dir = out.join(sequence);
        create_dir(&seq_dir.join("pylon_camera_node"))?;
        create_dir(&seq_dir.join("os1_cloud_node_kitti_bin"))?;
        let c = &rig.camera;
        write_bytes(
            &seq_dir.join("camera_info.txt"),
            format!("{:.6} {:.6} {:.6} {:.6}\n", c.fx, c.fy, c.cx, c.cy).as_bytes(),
        )?;
        write_bytes(
            &seq_dir.join("transforms.yaml"),
            transforms_yaml(rig).as_bytes(),
        )?;
        let identity = "1 0 0 0 0 1 0 0 0 0 1 0";
        let calib: String = ["P0", "P1", "P2", "P3", "Tr"]
            .iter()
            .map(|k| format!("{k}: {identity}\n"))
            .collect();
        write_bytes(&seq_dir.join("calib.txt"), calib.as_bytes())?;
        Ok(RellisWriter { seq_dir })
    }

    /// File stem of frame `index`'s image, e.g. `frame000012-1600000001_200`.
    pub fn image_stem(index: usize) -> String {
        let ms = START_MS + 100 * index as u64;
        format!("frame{index:06}-{}_{:03}", ms / 1000, ms % 1000)
    }

    /// Write frame `index`'s image and scan.
    pub fn write_frame(
        &self,
        index: usize,
        render: &FrameRender,
        cloud: &[LidarPoint],
    ) -> Result<(), WorldError> {
        let jpg = self
            .seq_dir
            .join("pylon_camera_node")
            .join(format!("{}.jpg", Self::image_stem(index)));
        save_jpeg(&jpg, &render.rgb, render.width, render.height)?;
        let bin = self
            .seq_dir
            .join("os1_cloud_node_kitti_bin")
            .join(format!("{index:06}.bin"));
        write_bytes(&bin, &f32_bytes(cloud.iter().flatten().copied()))
    }

    /// Write `poses.txt` (LiDAR poses in the world frame).
    pub fn write_poses(&self, poses: &[Isometry3<f32>]) -> Result<(), WorldError> {
        let mut text = String::new();
        for pose in poses {
            let m = pose.to_homogeneous();
            let row: Vec<String> = (0..3)
                .flat_map(|r| (0..4).map(move |c| (r, c)))
                .map(|(r, c)| format!("{:.9e}", m[(r, c)]))
                .collect();
            text.push_str(&row.join(" "));
            text.push('\n');
        }
        write_bytes(&self.seq_dir.join("poses.txt"), text.as_bytes())
    }
}

/// The `transforms.yaml` text: the camera's pose in the LiDAR frame.
pub fn transforms_yaml(rig: &Rig) -> String {
    let pose = rig.camera_in_lidar();
    let q = pose.rotation;
    let t = pose.translation.vector;
    format!(
        "os1_cloud_node-pylon_camera_node:\n  q:\n    w: {:.8}\n    x: {:.8}\n    y: {:.8}\n    z: {:.8}\n  t:\n    x: {:.8}\n    y: {:.8}\n    z: {:.8}\n",
        q.w, q.i, q.j, q.k, t.x, t.y, t.z
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion};

    #[test]
    fn inverting_the_written_transform_gives_lidar_to_camera() {
        let rig = Rig::default();
        let text = transforms_yaml(&rig);
        let value = |key: &str, after: &str| -> f32 {
            let tail = &text[text.find(after).unwrap()..];
            let line = tail
                .lines()
                .find(|l| l.trim_start().starts_with(key))
                .unwrap();
            line.split(':').nth(1).unwrap().trim().parse().unwrap()
        };
        let q = Quaternion::new(
            value("w:", "q:"),
            value("x:", "q:"),
            value("y:", "q:"),
            value("z:", "q:"),
        );
        let t = Translation3::new(value("x:", "t:"), value("y:", "t:"), value("z:", "t:"));
        // What a loader does: [R(q) | t] is the camera pose in the LiDAR frame; invert it.
        let lidar_to_cam = Isometry3::from_parts(t, UnitQuaternion::from_quaternion(q)).inverse();
        let p = Point3::new(6.0, -1.5, -0.8);
        let expect = rig.lidar_to_camera() * p;
        assert!((lidar_to_cam * p - expect).norm() < 1e-5);
        // Ahead of the vehicle is in front of the camera.
        assert!(expect.z > 5.0);
    }
}
