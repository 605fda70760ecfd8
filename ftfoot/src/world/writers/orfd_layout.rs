//! Writer for the ORFD layout (the flat `Final_Dataset` form the reference reads):
//!
//! ```text
//! <out>/Final_Dataset/<split>/image_data/<ts>.png          RGB
//! <out>/Final_Dataset/<split>/sparse_depth/<ts>.png        uint16 metres x 256, LiDAR points
//! <out>/Final_Dataset/<split>/dense_depth/<ts>.png         uint16 metres x 256, ray-cast depth
//! <out>/Final_Dataset/<split>/gt_image/<ts>_fillcolor.png  L8: 255 traversable, 0 not,
//!                                                          128 sky / unreachable
//! <out>/Final_Dataset/<split>/calib/<ts>.txt               cam_K, cam_RT, lidar_R, lidar_T
//! <out>/Final_Dataset/<split>/lidar_data/<ts>.bin          f32 x y z intensity ring, returns only
//! <out>/ORFD-custom/<split>/pose/pose_<ts[..8]>.csv        LiDAR pose per frame, 16 floats (4x4)
//! ```
//! `<ts>` is a 13-digit millisecond time stamp, 100 ms apart. A split may hold several drives
//! (on several maps, as ORFD's splits hold several scenes): drive k's stamps start 10^6 ms
//! after drive k-1's, so up to 10 000 frames per drive never share a stamp or a pose file with
//! another drive's. ORFD has no poses; the pose files
//! follow the reference's `ORFD-custom` convention (one file per 8-digit time-stamp prefix,
//! line i = the i-th frame of that prefix in time order).
//!
//! Frames: the ORFD LiDAR frame is x left, y forward, z up, as the ORFD README states (note that
//! this triple is left-handed); points, poses and cam_RT all use it consistently, so
//! `K · cam_RT · [lidar_R | lidar_T] · X` projects a point and `inv(P_i) · P_j` relates poses.
//! lidar_R is the identity and lidar_T zero. Intensity is on the Hesai 0-255 scale and the
//! fifth value is the beam (ring) number.

use crate::formats::calib::orfd::{write_orfd_calib, OrfdCalib};
use crate::formats::depth_png::write_depth_png;
use crate::formats::files::create_dir;
use crate::formats::image::{write_gray_png, write_rgb_png};
use crate::formats::kitti_scan::write_scan;
use crate::formats::pinhole::Pinhole;
use crate::formats::poses::{write_poses, PoseDigits, PoseFormat};
use crate::world::sensors::camera::Rig;
use crate::world::sensors::lidar::LidarPoint;
use crate::world::sensors::render::FrameRender;
use crate::world::WorldError;
use nalgebra::{Isometry3, Matrix3, Matrix4, Point3, Vector3};
use std::path::{Path, PathBuf};

/// First frame's time stamp; a multiple of 100 s so 1000 frames share one sequence key.
const START_MS: u64 = 1_700_000_000_000;
/// Time between the first stamps of two drives of one split (1000 s).
const DRIVE_STRIDE_MS: u64 = 1_000_000;
/// The most frames a drive may have so that its stamps stay below the next drive's.
pub const MAX_FRAMES_PER_DRIVE: usize = (DRIVE_STRIDE_MS / 100) as usize;

/// Maps LiDAR-frame coordinates (x forward, y left, z up) to ORFD's (x left, y forward, z up).
pub fn to_orfd_frame() -> Matrix4<f64> {
    Matrix4::new(
        0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    )
}

/// Writes one ORFD split.
pub struct OrfdWriter {
    first_ms: u64,
    split_dir: PathBuf,
    pose_dir: PathBuf,
    calib: OrfdCalib,
    cam_from_lidar: Isometry3<f32>,
    camera: Pinhole<f32>,
}

const FOLDERS: [&str; 6] = [
    "image_data",
    "sparse_depth",
    "dense_depth",
    "gt_image",
    "calib",
    "lidar_data",
];

impl OrfdWriter {
    /// Create the split folders for drive `drive` of the split (0 for a split of one drive).
    pub fn create(out: &Path, split: &str, drive: usize, rig: &Rig) -> Result<Self, WorldError> {
        let split_dir = out.join("Final_Dataset").join(split);
        for f in FOLDERS {
            create_dir(&split_dir.join(f))?;
        }
        let pose_dir = out.join("ORFD-custom").join(split).join("pose");
        create_dir(&pose_dir)?;
        Ok(OrfdWriter {
            first_ms: START_MS + DRIVE_STRIDE_MS * drive as u64,
            split_dir,
            pose_dir,
            calib: orfd_calib(rig),
            cam_from_lidar: rig.lidar_to_camera(),
            camera: rig.camera.pinhole(),
        })
    }

    /// Time stamp (file stem) of frame `index` of this writer's drive.
    pub fn stamp(&self, index: usize) -> String {
        (self.first_ms + 100 * index as u64).to_string()
    }

    /// Write all files of frame `index`; `gt` is the driving platform's traversability image.
    pub fn write_frame(
        &self,
        index: usize,
        render: &FrameRender,
        cloud: &[LidarPoint],
        beams: u32,
        gt: &[u8],
    ) -> Result<(), WorldError> {
        let ts = self.stamp(index);
        let (w, h) = (render.width, render.height);
        let d = &self.split_dir;
        write_rgb_png(
            &d.join("image_data").join(format!("{ts}.png")),
            &render.rgb,
            w,
            h,
        )?;
        let sparse = self.sparse_depth(render, cloud);
        write_depth_png(
            &d.join("sparse_depth").join(format!("{ts}.png")),
            &sparse,
            w,
            h,
        )?;
        write_depth_png(
            &d.join("dense_depth").join(format!("{ts}.png")),
            &render.depth,
            w,
            h,
        )?;
        write_gray_png(
            &d.join("gt_image").join(format!("{ts}_fillcolor.png")),
            gt,
            w,
            h,
        )?;
        write_orfd_calib(&d.join("calib").join(format!("{ts}.txt")), &self.calib)?;
        // ORFD frame (x left, y forward), Hesai 0-255 intensity, the ring last; returns only.
        let returns: Vec<[f32; 5]> = cloud
            .iter()
            .enumerate()
            .filter(|(_, p)| !p.is_empty_return())
            .map(|(k, p)| {
                [
                    p.y,
                    p.x,
                    p.z,
                    p.intensity / 0.0115 * 255.0,
                    (k % beams as usize) as f32,
                ]
            })
            .collect();
        Ok(write_scan(
            &d.join("lidar_data").join(format!("{ts}.bin")),
            &returns,
        )?)
    }

    /// LiDAR points projected into the image, nearest point per pixel, metres (0 for none).
    fn sparse_depth(&self, render: &FrameRender, cloud: &[LidarPoint]) -> Vec<f32> {
        let (w, h) = (render.width as usize, render.height as usize);
        let mut depth = vec![f32::INFINITY; w * h];
        for p in cloud.iter().filter(|p| !p.is_empty_return()) {
            let c = self.cam_from_lidar * Point3::new(p.x, p.y, p.z);
            if let Some(hit) = self.camera.project(&c) {
                let slot = &mut depth[hit.row * w + hit.col];
                *slot = slot.min(hit.depth);
            }
        }
        for z in &mut depth {
            if !z.is_finite() {
                *z = 0.0;
            }
        }
        depth
    }

    /// Write the pose files, one per 8-digit time-stamp prefix.
    pub fn write_poses(&self, poses: &[Isometry3<f32>]) -> Result<(), WorldError> {
        let flip = to_orfd_frame();
        let mut files: Vec<(String, Vec<Matrix4<f64>>)> = Vec::new();
        for (index, pose) in poses.iter().enumerate() {
            let key = self.stamp(index)[..8].to_string();
            // Pose of the ORFD-frame LiDAR: world <- LiDAR <- ORFD frame.
            let m = pose.to_homogeneous().cast::<f64>() * flip;
            if files.last().is_none_or(|(k, _)| *k != key) {
                files.push((key.clone(), Vec::new()));
            }
            if let Some((_, file)) = files.last_mut() {
                file.push(m);
            }
        }
        for (key, file) in files {
            write_poses(
                &self.pose_dir.join(format!("pose_{key}.csv")),
                &file,
                PoseFormat::Csv,
                PoseDigits::Decimals(9),
            )?;
        }
        Ok(())
    }
}

/// The per-frame calibration: the rig's intrinsics, camera from ORFD-frame LiDAR as cam_RT,
/// lidar_R the identity and lidar_T zero.
pub fn orfd_calib(rig: &Rig) -> OrfdCalib {
    let c = &rig.camera;
    // Camera from ORFD-frame LiDAR: camera <- LiDAR <- ORFD frame (the flip is its own inverse).
    let cam_rt = rig.lidar_to_camera().to_homogeneous().cast::<f64>() * to_orfd_frame();
    OrfdCalib {
        cam_k: c.pinhole().matrix().cast::<f64>(),
        cam_rt,
        lidar_r: Matrix3::identity(),
        lidar_t: Vector3::zeros(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::calib::orfd::{format_orfd_calib, parse_orfd_calibration};
    use std::path::Path;

    #[test]
    fn calib_read_by_the_loader_projects_orfd_frame_points_like_the_rig() {
        let rig = Rig::default();
        let text = format_orfd_calib(&orfd_calib(&rig));
        let calib = parse_orfd_calibration(&text, Path::new("calib.txt")).unwrap();
        // A point 8 m ahead and 1 m to the left, in ORFD coordinates (x left, y forward, z up).
        let c = &rig.camera;
        let (height, width) = (c.height as usize, c.width as usize);
        let hit = calib
            .project(&Vector3::new(1.0, 8.0, -0.5), height, width)
            .unwrap();
        let p = rig.lidar_to_camera() * Point3::new(8.0f32, 1.0, -0.5);
        let expect = c.pinhole().project(&p).unwrap();
        assert!((hit.u - expect.u as f64).abs() < 1e-3, "{hit:?} {expect:?}");
        assert!((hit.v - expect.v as f64).abs() < 1e-3, "{hit:?} {expect:?}");
        assert!(
            hit.u < c.cx as f64,
            "a point on the left lands left of the centre"
        );
    }
}
