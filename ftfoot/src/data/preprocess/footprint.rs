//! Footprint labels (reference section 5.6): the ground the platform will touch over its
//! future poses, projected into the current camera frame.
//!
//! For frame i and every future pose j in i..min(i+horizon, N), a contact template (a 0.5 m
//! disk, or optionally a rectangle of the platform's width) placed in the LiDAR frame of pose
//! j is moved into frame i with `inv(P_i) * P_j` and projected; every projected template point
//! marks one pixel.

use nalgebra::{Matrix4, Vector3};
use serde::{Deserialize, Serialize};

use crate::data::error::{DataError, Result};
use crate::data::mask::Mask;
use crate::formats::calib::Calibration;
use crate::formats::depth_png::DepthImage;
use crate::formats::pinhole::project_homogeneous;

/// A horizontal axis of the LiDAR frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum HorizontalAxis {
    X,
    Y,
}

/// Replaces the reference's 0.5 m disk by a rectangle as wide as the platform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlatformWidth {
    /// Full width in metres, across the direction of travel.
    pub width: f64,
    /// The LiDAR axis that points sideways (RELLIS Ouster: Y; ORFD Hesai: X).
    pub lateral_axis: HorizontalAxis,
}

/// Drops footprint points hidden behind something nearer in the LiDAR depth image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Occlusion {
    /// Half-size in pixels of the window whose median LiDAR depth is the visible surface.
    pub window: usize,
    /// A point is hidden when it is this much farther than the visible surface: the larger
    /// of `tolerance_m` and `relative * depth`.
    pub tolerance_m: f64,
    pub relative: f64,
}

impl Default for Occlusion {
    fn default() -> Self {
        Occlusion {
            window: 8,
            tolerance_m: 0.5,
            relative: 0.1,
        }
    }
}

/// Everything that defines a footprint label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FootprintConfig {
    /// Number of poses from the current one on (150 RELLIS, 75 ORFD).
    pub horizon: usize,
    /// Template centre in each future LiDAR frame, metres.
    pub centre: [f64; 3],
    /// Force the height of every moved template point to this z of the current frame
    /// (ORFD: -1.25 m, a flat ground plane); `None` keeps the transformed height.
    pub flatten_z: Option<f64>,
    /// Disk radius (0.25 m); also the half-length of the rectangle of [`PlatformWidth`].
    pub disk_radius: f64,
    /// Improvement, off by default: the platform's real width.
    pub platform: Option<PlatformWidth>,
    /// Improvement, off by default: occlusion against LiDAR depth.
    pub occlusion: Option<Occlusion>,
}

impl FootprintConfig {
    /// The reference's RELLIS settings: 150 poses, disk at (+1, 0, -1) m.
    pub fn rellis() -> Self {
        FootprintConfig {
            horizon: 150,
            centre: [1.0, 0.0, -1.0],
            flatten_z: None,
            disk_radius: 0.25,
            platform: None,
            occlusion: None,
        }
    }

    /// The reference's ORFD settings: 75 poses, disk at (0, +0.5, 0) m flattened to z = -1.25 m.
    pub fn orfd() -> Self {
        FootprintConfig {
            horizon: 75,
            centre: [0.0, 0.5, 0.0],
            flatten_z: Some(-1.25),
            disk_radius: 0.25,
            platform: None,
            occlusion: None,
        }
    }

    /// A short stable text naming the settings, used to key the disk cache.
    pub fn cache_tag(&self) -> String {
        format!("{self:?}")
    }

    /// The contact template points in a future LiDAR frame.
    pub fn template(&self) -> Vec<Vector3<f64>> {
        let c = Vector3::from(self.centre);
        let r = self.disk_radius;
        match self.platform {
            None => {
                // 360 angles x 11 radii r/10 * 0.25 m, as the reference (3960 points).
                let mut points = Vec::with_capacity(3960);
                for degree in 0..360 {
                    let (s, co) = (degree as f64).to_radians().sin_cos();
                    for step in 0..=10 {
                        let radius = step as f64 / 10.0 * r;
                        points.push(c + Vector3::new(radius * co, radius * s, 0.0));
                    }
                }
                points
            }
            Some(platform) => {
                let spacing = r / 10.0;
                let half_width = platform.width / 2.0;
                let lateral_steps = (half_width / spacing).ceil() as i64;
                let mut points = Vec::new();
                for a in -lateral_steps..=lateral_steps {
                    let lateral = (a as f64 * spacing).clamp(-half_width, half_width);
                    for b in -10..=10 {
                        let along = b as f64 * spacing;
                        let offset = match platform.lateral_axis {
                            HorizontalAxis::X => Vector3::new(lateral, along, 0.0),
                            HorizontalAxis::Y => Vector3::new(along, lateral, 0.0),
                        };
                        points.push(c + offset);
                    }
                }
                points
            }
        }
    }
}

/// The footprint of frame `frame_index` in a `height x width` image (no occlusion test).
pub fn footprint_mask(
    poses: &[Matrix4<f64>],
    frame_index: usize,
    calib: &Calibration,
    image_size: (usize, usize),
    cfg: &FootprintConfig,
) -> Result<Mask> {
    footprint_mask_with_depth(poses, frame_index, calib, image_size, cfg, None)
}

/// As [`footprint_mask`], with the depth image that `cfg.occlusion` tests against (required
/// when the occlusion option is on; same pixel grid as the mask or scaled onto it).
pub fn footprint_mask_with_depth(
    poses: &[Matrix4<f64>],
    frame_index: usize,
    calib: &Calibration,
    (height, width): (usize, usize),
    cfg: &FootprintConfig,
    depth: Option<&DepthImage>,
) -> Result<Mask> {
    if frame_index >= poses.len() {
        return Err(DataError::FrameIndex {
            index: frame_index,
            len: poses.len(),
        });
    }
    let occlusion = match (cfg.occlusion, depth) {
        (Some(o), Some(d)) => Some((o, d)),
        (Some(_), None) => {
            return Err(DataError::Config(
                "footprint occlusion is on but no depth image was given".into(),
            ))
        }
        (None, _) => None,
    };
    let current_inverse = poses[frame_index]
        .try_inverse()
        .ok_or_else(|| DataError::Geometry {
            context: format!("pose {frame_index}"),
            message: "pose matrix is singular".into(),
        })?;
    let projection = calib.projection();
    let template = cfg.template();
    let end = (frame_index + cfg.horizon).min(poses.len());
    let mut mask = Mask::zeros(height, width);
    for future in &poses[frame_index..end] {
        let relative = current_inverse * future;
        for point in &template {
            let mut moved = (relative * point.push(1.0)).xyz();
            if let Some(z) = cfg.flatten_z {
                moved.z = z;
            }
            let Some(hit) = project_homogeneous(&projection, &moved, height, width) else {
                continue;
            };
            if let Some((o, d)) = occlusion {
                if is_hidden(d, hit.row, hit.col, hit.depth, (height, width), &o) {
                    continue;
                }
            }
            mask.data[hit.row * width + hit.col] = 1;
        }
    }
    Ok(mask)
}

/// True when the median LiDAR depth around the pixel is clearly nearer than `depth`.
fn is_hidden(
    d: &DepthImage,
    row: usize,
    col: usize,
    depth: f64,
    (height, width): (usize, usize),
    o: &Occlusion,
) -> bool {
    let (r, c) = (row * d.height / height, col * d.width / width);
    let (r0, r1) = (r.saturating_sub(o.window), (r + o.window + 1).min(d.height));
    let (c0, c1) = (c.saturating_sub(o.window), (c + o.window + 1).min(d.width));
    let mut seen: Vec<f32> = (r0..r1)
        .flat_map(|rr| (c0..c1).map(move |cc| (rr, cc)))
        .map(|(rr, cc)| d.at(rr, cc))
        .filter(|&v| v > 0.0)
        .collect();
    if seen.is_empty() {
        return false;
    }
    let mid = seen.len() / 2;
    let (_, median, _) = seen.select_nth_unstable_by(mid, f32::total_cmp);
    let tolerance = o.tolerance_m.max(o.relative * depth);
    (*median as f64) < depth - tolerance
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disk_template_matches_the_reference_count_and_extent() {
        let t = FootprintConfig::rellis().template();
        assert_eq!(t.len(), 3960);
        let max_r = t
            .iter()
            .map(|p| ((p.x - 1.0).powi(2) + p.y.powi(2)).sqrt())
            .fold(0.0, f64::max);
        assert!((max_r - 0.25).abs() < 1e-12);
        assert!(t.iter().all(|p| p.z == -1.0));
    }

    #[test]
    fn platform_rectangle_spans_the_width_sideways() {
        let mut cfg = FootprintConfig::orfd();
        cfg.platform = Some(PlatformWidth {
            width: 1.5,
            lateral_axis: HorizontalAxis::X,
        });
        let t = cfg.template();
        let (min_x, max_x) = t
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.x), b.max(p.x)));
        assert!((min_x + 0.75).abs() < 1e-12 && (max_x - 0.75).abs() < 1e-12);
        let max_dy = t.iter().map(|p| (p.y - 0.5).abs()).fold(0.0, f64::max);
        assert!((max_dy - 0.25).abs() < 1e-12);
    }

    #[test]
    fn frame_out_of_range_is_an_error() {
        let calib = Calibration::from_pinhole(1.0, 1.0, 0.0, 0.0, Matrix4::identity());
        let err = footprint_mask(
            &[Matrix4::identity()],
            1,
            &calib,
            (4, 4),
            &FootprintConfig::rellis(),
        );
        assert!(matches!(
            err,
            Err(DataError::FrameIndex { index: 1, len: 1 })
        ));
    }
}
