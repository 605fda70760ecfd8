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
//! `<ts>` is a 13-digit millisecond time stamp, 100 ms apart. ORFD has no poses; the pose files
//! follow the reference's `ORFD-custom` convention (one file per 8-digit time-stamp prefix,
//! line i = the i-th frame of that prefix in time order).
//!
//! Frames: the ORFD LiDAR frame is x left, y forward, z up, as the ORFD README states (note that
//! this triple is left-handed); points, poses and cam_RT all use it consistently, so
//! `K · cam_RT · [lidar_R | lidar_T] · X` projects a point and `inv(P_i) · P_j` relates poses.
//! lidar_R is the identity and lidar_T zero. Intensity is on the Hesai 0-255 scale and the
//! fifth value is the beam (ring) number.

use super::camera::{CameraConfig, Rig};
use super::image_io::{
    create_dir, depth_to_u16, f32_bytes, save_gray16_png, save_gray_png, save_rgb_png, write_bytes,
};
use super::lidar::LidarPoint;
use super::render::FrameRender;
use super::WorldError;
use nalgebra::{Isometry3, Matrix4, Point3};
use std::path::{Path, PathBuf};

/// First frame's time stamp; a multiple of 100 s so 1000 frames share one sequence key.
const START_MS: u64 = 1_700_000_000_000;

/// Maps LiDAR-frame coordinates (x forward, y left, z up) to ORFD's (x left, y forward, z up).
pub fn to_orfd_frame() -> Matrix4<f64> {
    Matrix4::new(
        0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    )
}

/// Writes one ORFD split.
pub struct OrfdWriter {
    split_dir: PathBuf,
    pose_dir: PathBuf,
    calib: String,
    cam_from_lidar: Isometry3<f32>,
    camera: CameraConfig,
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
    /// Create the split folders.
    pub fn create(out: &Path, split: &str, rig: &Rig) -> Result<Self, WorldError> {
        let split_dir = out.join("Final_Dataset").join(split);
        for f in FOLDERS {
            create_dir(&split_dir.join(f))?;
        }
        let pose_dir = out.join("ORFD-custom").join(split).join("pose");
        create_dir(&pose_dir)?;
        Ok(OrfdWriter {
            split_dir,
            pose_dir,
            calib: calib_text(rig),
            cam_from_lidar: rig.lidar_to_camera(),
            camera: rig.camera.clone(),
        })
    }

    /// Time stamp (file stem) of frame `index`.
    pub fn stamp(index: usize) -> String {
        (START_MS + 100 * index as u64).to_string()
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
        let ts = Self::stamp(index);
        let (w, h) = (render.width, render.height);
        let d = &self.split_dir;
        save_rgb_png(
            &d.join("image_data").join(format!("{ts}.png")),
            &render.rgb,
            w,
            h,
        )?;
        let sparse = self.sparse_depth(render, cloud);
        save_gray16_png(
            &d.join("sparse_depth").join(format!("{ts}.png")),
            &sparse,
            w,
            h,
        )?;
        let dense = depth_to_u16(&render.depth);
        save_gray16_png(
            &d.join("dense_depth").join(format!("{ts}.png")),
            &dense,
            w,
            h,
        )?;
        save_gray_png(
            &d.join("gt_image").join(format!("{ts}_fillcolor.png")),
            gt,
            w,
            h,
        )?;
        write_bytes(
            &d.join("calib").join(format!("{ts}.txt")),
            self.calib.as_bytes(),
        )?;
        let returns = cloud
            .iter()
            .enumerate()
            .filter(|(_, p)| p[..3] != [0.0; 3])
            .flat_map(|(k, p)| {
                [
                    p[1],
                    p[0],
                    p[2],
                    p[3] / 0.0115 * 255.0,
                    (k % beams as usize) as f32,
                ]
            });
        write_bytes(
            &d.join("lidar_data").join(format!("{ts}.bin")),
            &f32_bytes(returns),
        )
    }

    /// LiDAR points projected into the image, nearest point per pixel, metres x 256.
    fn sparse_depth(&self, render: &FrameRender, cloud: &[LidarPoint]) -> Vec<u16> {
        let (w, h) = (render.width as usize, render.height as usize);
        let mut depth = vec![f32::INFINITY; w * h];
        for p in cloud.iter().filter(|p| p[..3] != [0.0; 3]) {
            let c = self.cam_from_lidar * Point3::new(p[0], p[1], p[2]);
            if let Some((u, v, z)) = self.camera.project(&c) {
                let slot = &mut depth[v as usize * w + u as usize];
                *slot = slot.min(z);
            }
        }
        depth
            .iter()
            .map(|&z| {
                if z.is_finite() {
                    (z * 256.0).round().min(65535.0) as u16
                } else {
                    0
                }
            })
            .collect()
    }

    /// Write the pose files, one per 8-digit time-stamp prefix.
    pub fn write_poses(&self, poses: &[Isometry3<f32>]) -> Result<(), WorldError> {
        let flip = to_orfd_frame();
        let mut files: Vec<(String, String)> = Vec::new();
        for (index, pose) in poses.iter().enumerate() {
            let key = Self::stamp(index)[..8].to_string();
            // Pose of the ORFD-frame LiDAR: world <- LiDAR <- ORFD frame.
            let m = pose.to_homogeneous().cast::<f64>() * flip;
            let line: Vec<String> = m.transpose().iter().map(|v| format!("{v:.9e}")).collect();
            if files.last().is_none_or(|(k, _)| *k != key) {
                files.push((key.clone(), String::new()));
            }
            if let Some((_, text)) = files.last_mut() {
                text.push_str(&line.join(","));
                text.push('\n');
            }
        }
        for (key, text) in files {
            write_bytes(
                &self.pose_dir.join(format!("pose_{key}.csv")),
                text.as_bytes(),
            )?;
        }
        Ok(())
    }
}

/// The per-frame calibration text, formatted like ORFD's (trailing spaces, no final newline).
pub fn calib_text(rig: &Rig) -> String {
    let c = &rig.camera;
    let k = [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0];
    // Camera from ORFD-frame LiDAR: camera <- LiDAR <- ORFD frame (the flip is its own inverse).
    let rt = rig.lidar_to_camera().to_homogeneous().cast::<f64>() * to_orfd_frame();
    let join = |v: &mut dyn Iterator<Item = f64>| -> String {
        v.map(|x| format!("{x} ")).collect::<String>()
    };
    format!(
        "cam_K: {}\ncam_RT: {}\nlidar_R: {}\nlidar_T: {}",
        join(&mut k.iter().map(|&v| v as f64)),
        join(&mut rt.transpose().iter().copied()),
        join(&mut [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0].into_iter()),
        join(&mut [0.0, 0.0, 0.0].into_iter()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3, Vector4};

    fn numbers(line: &str) -> Vec<f64> {
        line.split_whitespace()
            .skip(1)
            .map(|t| t.parse().unwrap())
            .collect()
    }

    #[test]
    fn calib_chain_projects_orfd_frame_points_like_the_rig() {
        let rig = Rig::default();
        let text = calib_text(&rig);
        assert!(!text.ends_with('\n'));
        let lines: Vec<&str> = text.lines().collect();
        let k = Matrix3::from_row_slice(&numbers(lines[0]));
        let rt = Matrix4::from_row_slice(&numbers(lines[1]));
        let r = Matrix3::from_row_slice(&numbers(lines[2]));
        let t = Vector3::from_row_slice(&numbers(lines[3]));
        let mut lidar = Matrix4::identity();
        lidar.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        lidar.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
        // A point 8 m ahead and 1 m to the left, in ORFD coordinates (x left, y forward, z up).
        let x = Vector4::new(1.0, 8.0, -0.5, 1.0);
        let cam = rt * lidar * x;
        let uvw = k * cam.xyz();
        let (u, v) = (uvw.x / uvw.z, uvw.y / uvw.z);
        let p = rig.lidar_to_camera() * Point3::new(8.0f32, 1.0, -0.5);
        let c = &rig.camera;
        let (eu, ev) = (c.fx * p.x / p.z + c.cx, c.fy * p.y / p.z + c.cy);
        assert!((u - eu as f64).abs() < 1e-3 && (v - ev as f64).abs() < 1e-3);
        assert!(
            u < c.cx as f64,
            "a point on the left lands left of the centre"
        );
    }
}
