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

use crate::formats::calib::rellis::{write_camera_info, write_rellis_transforms};
use crate::formats::files::{create_dir, write_file};
use crate::formats::image::write_jpeg;
use crate::formats::kitti_scan::write_scan;
use crate::formats::poses::{write_poses, PoseDigits, PoseFormat};
use crate::world::sensors::camera::Rig;
use crate::world::sensors::lidar::LidarPoint;
use crate::world::sensors::render::FrameRender;
use crate::world::WorldError;
use nalgebra::{Isometry3, Matrix4};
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
        let pinhole = [c.fx, c.fy, c.cx, c.cy].map(f64::from);
        write_camera_info(&seq_dir.join("camera_info.txt"), pinhole)?;
        write_rellis_transforms(
            &seq_dir.join("transforms.yaml"),
            &rig.camera_in_lidar().cast::<f64>(),
        )?;
        let identity = "1 0 0 0 0 1 0 0 0 0 1 0";
        let calib: String = ["P0", "P1", "P2", "P3", "Tr"]
            .iter()
            .map(|k| format!("{k}: {identity}\n"))
            .collect();
        write_file(&seq_dir.join("calib.txt"), calib.as_bytes())?;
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
        write_jpeg(&jpg, &render.rgb, render.width, render.height)?;
        let bin = self
            .seq_dir
            .join("os1_cloud_node_kitti_bin")
            .join(format!("{index:06}.bin"));
        let records: Vec<[f32; 4]> = cloud.iter().map(LidarPoint::record).collect();
        Ok(write_scan(&bin, &records)?)
    }

    /// Write `poses.txt` (LiDAR poses in the world frame).
    pub fn write_poses(&self, poses: &[Isometry3<f32>]) -> Result<(), WorldError> {
        // f32 -> f64 is exact, so the nine decimals spell the f32 values.
        let poses: Vec<Matrix4<f64>> = poses.iter().map(|p| p.to_homogeneous().cast()).collect();
        Ok(write_poses(
            &self.seq_dir.join("poses.txt"),
            &poses,
            PoseFormat::Kitti,
            PoseDigits::Decimals(9),
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::calib::rellis::read_rellis_calibration;
    use nalgebra::{Point3, Vector3};

    #[test]
    fn the_loader_reads_back_the_rig_from_the_calibration_files() {
        let out = std::env::temp_dir().join(format!("ftfoot-rellis-calib-{}", std::process::id()));
        let rig = Rig::default();
        RellisWriter::create(&out, "00000", &rig).unwrap();
        let seq = out.join("00000");
        let calib =
            read_rellis_calibration(&seq.join("camera_info.txt"), &seq.join("transforms.yaml"))
                .unwrap();
        std::fs::remove_dir_all(&out).unwrap();
        let p = Point3::new(6.0f32, -1.5, -0.8);
        let expect = rig.lidar_to_camera() * p;
        let got = calib.to_camera(&Vector3::new(6.0, -1.5, -0.8));
        assert!((got - expect.coords.cast::<f64>()).norm() < 1e-5, "{got}");
        // Ahead of the vehicle is in front of the camera.
        assert!(expect.z > 5.0);
        assert!((calib.intrinsics[(0, 0)] - rig.camera.fx as f64).abs() < 1e-6);
    }
}
