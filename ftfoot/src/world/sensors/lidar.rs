//! A spinning LiDAR like the Ouster OS1-64: 64 beams, 1024 columns, range noise, intensity by
//! class, partial penetration of reeds and specular dropout on water.
//!
//! Output is organised like RELLIS-3D scans: point index = column · beams + beam, beam 0 the
//! highest, points without a return stored as zeros, coordinates in the LiDAR frame (x forward,
//! y left, z up). Column 0 looks backwards and columns sweep clockwise seen from above.

use crate::world::terrain::classes::Class;
use crate::world::terrain::noise::{hash2, unit};
use crate::world::terrain::scene::{Layer, World};
use nalgebra::{Isometry3, Vector3};

/// A scan's point: x, y, z in the LiDAR frame and the intensity as reflectivity on the RELLIS
/// scale (raw / 65535), exactly as the `.bin` scan stores it.
pub use crate::formats::kitti_scan::LidarPoint;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// LiDAR parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LidarConfig {
    /// Number of beams (rows).
    pub beams: u32,
    /// Number of columns per revolution.
    pub columns: u32,
    /// Elevation of the highest beam, degrees.
    pub fov_up_deg: f32,
    /// Elevation of the lowest beam, degrees.
    pub fov_down_deg: f32,
    /// Returns closer than this are dropped, metres.
    pub min_range: f32,
    /// Returns farther than this are dropped, metres.
    pub max_range: f32,
    /// Standard deviation of the range noise, metres.
    pub range_noise: f32,
    /// Probability that a beam passes through reeds to the ground beneath.
    pub reed_pass: f32,
    /// Probability that a beam hitting water gives no return.
    pub water_dropout: f32,
}

impl Default for LidarConfig {
    fn default() -> Self {
        LidarConfig {
            beams: 64,
            columns: 1024,
            fov_up_deg: 16.6,
            fov_down_deg: -16.6,
            min_range: 0.8,
            max_range: 120.0,
            range_noise: 0.015,
            reed_pass: 0.6,
            water_dropout: 0.7,
        }
    }
}

/// Largest intensity written, close to the RELLIS sample's 0.0115.
const INTENSITY_SCALE: f32 = 0.0115;

impl LidarConfig {
    /// Unit direction of (beam, column) in the LiDAR frame.
    pub fn direction(&self, beam: u32, column: u32) -> Vector3<f32> {
        let frac = if self.beams > 1 {
            beam as f32 / (self.beams - 1) as f32
        } else {
            0.5
        };
        let el = (self.fov_up_deg + (self.fov_down_deg - self.fov_up_deg) * frac).to_radians();
        let az = std::f32::consts::PI - std::f32::consts::TAU * column as f32 / self.columns as f32;
        Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
    }

    /// One revolution from `lidar_pose` (LiDAR frame to world). `frame_seed` fixes the noise.
    pub fn scan(
        &self,
        world: &World,
        lidar_pose: &Isometry3<f32>,
        frame_seed: u64,
    ) -> Vec<LidarPoint> {
        let beams = self.beams as usize;
        let origin = lidar_pose.translation.vector;
        let mut points = vec![LidarPoint::default(); beams * self.columns as usize];
        points
            .par_chunks_mut(beams)
            .enumerate()
            .for_each(|(col, column)| {
                for (beam, out) in column.iter_mut().enumerate() {
                    let d_local = self.direction(beam as u32, col as u32);
                    let d = lidar_pose.rotation * d_local;
                    let key = hash2(frame_seed, col as i64, beam as i64);
                    if let Some((range, class, cos_inc)) = self.beam(world, origin, d, key) {
                        let noisy = range + self.range_noise * gaussian(key);
                        let p = d_local * noisy;
                        let refl = class.appearance().reflectivity;
                        let intensity = INTENSITY_SCALE
                            * refl
                            * (0.3 + 0.7 * cos_inc)
                            * (1.0 - 0.5 * (range / self.max_range));
                        *out = LidarPoint {
                            x: p.x,
                            y: p.y,
                            z: p.z,
                            intensity,
                        };
                    }
                }
            });
        points
    }

    /// Range, class and incidence cosine of one beam, or None for no return.
    fn beam(
        &self,
        world: &World,
        origin: Vector3<f32>,
        d: Vector3<f32>,
        key: u64,
    ) -> Option<(f32, Class, f32)> {
        let mut hit = world.cast(origin, d, 0.0, self.max_range, Layer::Surface)?;
        let through = unit(hash2(key, 1, 0)) < self.reed_pass;
        if hit.class.penetrable() && hit.tree_part.is_none() && through {
            hit = world.cast(origin, d, hit.t, self.max_range, Layer::Ground)?;
        }
        if matches!(hit.class, Class::Puddle | Class::Water)
            && unit(hash2(key, 2, 0)) < self.water_dropout
        {
            return None;
        }
        if hit.t < self.min_range {
            return None;
        }
        Some((hit.t, hit.class, hit.normal.dot(&d).abs()))
    }
}

/// A standard normal deviate from a hash (Box-Muller).
fn gaussian(key: u64) -> f32 {
    let u1 = unit(hash2(key, 3, 0)).max(1e-7);
    let u2 = unit(hash2(key, 4, 0));
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beam_directions_span_the_field_of_view() {
        let cfg = LidarConfig::default();
        let top = cfg.direction(0, 0);
        let bottom = cfg.direction(63, 0);
        assert!((top.z.asin().to_degrees() - 16.6).abs() < 1e-3);
        assert!((bottom.z.asin().to_degrees() + 16.6).abs() < 1e-3);
        // Column 0 looks backwards; sweeping clockwise it looks left, then forwards.
        assert!(cfg.direction(32, 0).x < -0.99);
        assert!(cfg.direction(32, 256).y > 0.99);
        assert!(cfg.direction(32, 512).x > 0.99);
    }
}
