//! Sparse depth images: LiDAR projected through the calibration, the reference's sparse
//! "nearest" downscale and the network scaling (the image and its PNG: `formats::depth_png`).

use nalgebra::Vector3;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::formats::calib::Calibration;
use crate::formats::depth_png::DepthImage;
use crate::formats::kitti_scan::LidarPoint;
use crate::formats::pinhole::project_homogeneous;

/// What happens when two LiDAR points land on the same pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Collision {
    /// A z-buffer: the nearest point wins (what the camera sees).
    Nearest,
    /// The reference: points are shuffled and the last one written wins, i.e. a random one.
    ShuffledLastWrite { seed: u64 },
}

/// How metric depth becomes the network's depth channel.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DepthScale {
    /// Metres are divided by this.
    pub divisor: f32,
    /// Clip the result to [0, 1].
    pub clip: bool,
}

impl DepthScale {
    /// RELLIS: metres / 48, clipped to [0, 1].
    pub const RELLIS: DepthScale = DepthScale {
        divisor: 48.0,
        clip: true,
    };
    /// ORFD: the raw uint16 value / 65536, i.e. metres / 256, not clipped.
    pub const ORFD: DepthScale = DepthScale {
        divisor: 256.0,
        clip: false,
    };

    pub fn apply(&self, metres: f32) -> f32 {
        let v = metres / self.divisor;
        if self.clip {
            v.clamp(0.0, 1.0)
        } else {
            v
        }
    }

    /// The network's depth channel of a depth image (0 stays 0).
    pub fn apply_image(&self, depth: &DepthImage) -> Vec<f32> {
        depth.metres.iter().map(|&d| self.apply(d)).collect()
    }
}

/// The reference's sparse nearest downscale: every measured source pixel (h, w) is written to
/// (floor(h*H'/H), floor(w*W'/W)); the last write in raster order wins. Integer arithmetic
/// keeps the mapping exact where the reference's float ratio could round.
pub fn downscale_sparse(depth: &DepthImage, height: usize, width: usize) -> DepthImage {
    let mut out = DepthImage::empty(height, width);
    for h in 0..depth.height {
        let oh = h * height / depth.height;
        for w in 0..depth.width {
            let d = depth.metres[h * depth.width + w];
            if d > 0.0 {
                out.metres[oh * width + w * width / depth.width] = d;
            }
        }
    }
    out
}

/// Projects a scan into a `height x width` depth image (the reference's `depth from LiDAR`).
/// Points with no return (all zeros) are skipped: they would all land on the one pixel where
/// the LiDAR origin projects.
pub fn project_depth(
    points: &[LidarPoint],
    calib: &Calibration,
    height: usize,
    width: usize,
    collision: Collision,
) -> DepthImage {
    let projection = calib.projection();
    let mut order: Vec<usize> = (0..points.len()).collect();
    if let Collision::ShuffledLastWrite { seed } = collision {
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    }
    let mut out = DepthImage::empty(height, width);
    for &i in &order {
        let p = points[i];
        if p.is_empty_return() {
            continue;
        }
        let point = Vector3::new(p.x as f64, p.y as f64, p.z as f64);
        let Some(hit) = project_homogeneous(&projection, &point, height, width) else {
            continue;
        };
        let slot = &mut out.metres[hit.row * width + hit.col];
        let depth = hit.depth as f32;
        let keep = match collision {
            Collision::Nearest => *slot == 0.0 || depth < *slot,
            Collision::ShuffledLastWrite { .. } => true,
        };
        if keep {
            *slot = depth;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    fn point(x: f32, y: f32, z: f32) -> LidarPoint {
        LidarPoint {
            x,
            y,
            z,
            intensity: 0.0,
        }
    }

    #[test]
    fn nearest_point_wins_and_shuffle_keeps_one_of_them() {
        let calib = Calibration::from_pinhole(10.0, 10.0, 2.0, 2.0, Matrix4::identity());
        // Three points on the optical axis, all landing on pixel (2, 2).
        let points = [
            point(0.0, 0.0, 5.0),
            point(0.0, 0.0, 2.0),
            point(0.0, 0.0, 9.0),
        ];
        let near = project_depth(&points, &calib, 4, 4, Collision::Nearest);
        assert_eq!(near.at(2, 2), 2.0);
        assert_eq!(near.count_valid(), 1);
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..32 {
            let d = project_depth(&points, &calib, 4, 4, Collision::ShuffledLastWrite { seed });
            seen.insert(d.at(2, 2) as u32);
        }
        assert!(
            seen.len() > 1,
            "shuffling must sometimes keep a farther point: {seen:?}"
        );
        assert!(seen.iter().all(|d| [2, 5, 9].contains(d)));
    }

    #[test]
    fn sparse_downscale_keeps_last_raster_write() {
        let mut d = DepthImage::empty(6, 6);
        d.metres[0] = 1.0; // (0, 0) -> (0, 0)
        d.metres[2 * 6 + 2] = 3.0; // (2, 2) -> (0, 0), later in raster order
        d.metres[5 * 6 + 5] = 7.0; // (5, 5) -> (1, 1)
        let small = downscale_sparse(&d, 2, 2);
        assert_eq!(small.metres, vec![3.0, 0.0, 0.0, 7.0]);
    }

    #[test]
    fn scaling_follows_the_reference() {
        assert_eq!(DepthScale::RELLIS.apply(24.0), 0.5);
        assert_eq!(DepthScale::RELLIS.apply(96.0), 1.0);
        assert_eq!(DepthScale::ORFD.apply(512.0), 2.0);
    }
}
