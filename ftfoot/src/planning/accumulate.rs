//! The global cost map: every frame's per-pixel traversability pushed through its depth and
//! pose onto the world's ground grid.
//!
//! Two departures from the reference's accumulation (last write wins, every height kept):
//! - a cell's cost is the range-weighted mean of every observation that reaches it (weight
//!   1 / range: a near look at a cell outweighs a far one, and no frame erases another);
//! - only observations within `ground_band_m` of the lowest point ever seen in the cell
//!   count, so a tree crown over a trail does not paint the trail under it. A cell seen only
//!   through an obstacle's top keeps the obstacle.
//!
//! It takes two passes over the frames, because the lowest point of a cell is known only once
//! every frame has been seen: [`CostAccumulator::add_ground`] for every frame, then
//! [`CostAccumulator::add_view`] for every frame.

use nalgebra::{Matrix4, Vector3};
use serde::{Deserialize, Serialize};

use super::error::PlanningError;
use super::grid::{CostGrid, GridFrame};
use super::polyline::bounding_box;
use crate::formats::{Calibration, DepthImage};

/// How frames become a global cost map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AccumulateConfig {
    /// Grid cell, metres (the reference's 10 cells per metre).
    pub cell_m: f64,
    /// Observations farther from the camera than this are ignored, metres (reference 30).
    pub max_range_m: f64,
    /// Observations higher than this above the cell's lowest observed point are ignored.
    pub ground_band_m: f64,
    /// Extra ground around the driven poses the grid spans, metres.
    pub margin_m: f64,
}

impl Default for AccumulateConfig {
    fn default() -> Self {
        AccumulateConfig {
            cell_m: 0.1,
            max_range_m: 30.0,
            ground_band_m: 0.5,
            margin_m: 30.0,
        }
    }
}

impl AccumulateConfig {
    /// Refuses values that cannot work, naming the key.
    pub fn validate(&self) -> Result<(), PlanningError> {
        let positive = [
            ("cell_m", self.cell_m),
            ("max_range_m", self.max_range_m),
            ("ground_band_m", self.ground_band_m),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(PlanningError::config(
                    key,
                    format!("must be positive, got {v}"),
                ));
            }
        }
        if !(self.margin_m.is_finite() && self.margin_m >= 0.0) {
            return Err(PlanningError::config(
                "margin_m",
                format!("must be zero or positive, got {}", self.margin_m),
            ));
        }
        Ok(())
    }

    /// The grid spanning `positions` (world x, y) with the margin on every side.
    pub fn grid_around(&self, positions: &[[f64; 2]]) -> GridFrame {
        let (lo, hi) = bounding_box(positions).unwrap_or(([0.0; 2], [0.0; 2]));
        let snap = |v: f64| (v / self.cell_m).floor() * self.cell_m;
        let origin = [snap(lo[0] - self.margin_m), snap(lo[1] - self.margin_m)];
        let count =
            |a: usize| ((hi[a] + self.margin_m - origin[a]) / self.cell_m).ceil() as usize + 1;
        GridFrame {
            cols: count(0),
            rows: count(1),
            cell: self.cell_m,
            origin,
        }
    }
}

/// Where a frame looked from: its depth image, calibration and LiDAR pose (world <- LiDAR).
pub struct FrameGeometry {
    pub depth: DepthImage,
    pub calib: Calibration,
    pub pose: Matrix4<f64>,
}

/// One frame's P(traversable) per pixel of its camera image (the depth image's size); NaN
/// where the method gives no estimate (sky, void, outside the crop the model saw).
pub struct FrameView {
    pub height: usize,
    pub width: usize,
    pub probability: Vec<f32>,
}

/// The world points of a frame's pixels with depth within range: (pixel index, x, y, z, range).
fn world_points<'a>(
    geometry: &'a FrameGeometry,
    max_range: f64,
) -> Result<impl Iterator<Item = (usize, Vector3<f64>, f64)> + 'a, PlanningError> {
    let to_lidar = geometry
        .calib
        .camera_to_lidar()
        .ok_or(PlanningError::SingularCalibration)?;
    let to_world = geometry.pose * to_lidar;
    let depth = &geometry.depth;
    Ok(depth
        .metres
        .iter()
        .enumerate()
        .filter(move |&(_, &d)| d > 0.0 && d.is_finite())
        .filter_map(move |(k, &d)| {
            let (row, col) = (k / depth.width, k % depth.width);
            let cam = geometry.calib.back_project(col, row, d as f64);
            let range = cam.norm();
            (range <= max_range)
                .then(|| ((to_world * cam.push(1.0)).xyz(), range))
                .map(|(p, r)| (k, p, r))
        }))
}

/// Builds one global cost map in two passes (see the module documentation). A clone after
/// the first pass serves each method's second pass.
#[derive(Clone)]
pub struct CostAccumulator {
    frame: GridFrame,
    cfg: AccumulateConfig,
    lowest: Vec<f32>,
    weighted_cost: Vec<f64>,
    weight: Vec<f64>,
}

impl CostAccumulator {
    pub fn new(frame: GridFrame, cfg: &AccumulateConfig) -> Self {
        CostAccumulator {
            frame,
            cfg: cfg.clone(),
            lowest: vec![f32::INFINITY; frame.len()],
            weighted_cost: vec![0.0; frame.len()],
            weight: vec![0.0; frame.len()],
        }
    }

    /// First pass: the lowest point each cell shows in this frame.
    pub fn add_ground(&mut self, geometry: &FrameGeometry) -> Result<(), PlanningError> {
        for (_, p, _) in world_points(geometry, self.cfg.max_range_m)? {
            if let Some(k) = self.frame.index(p.x, p.y) {
                self.lowest[k] = self.lowest[k].min(p.z as f32);
            }
        }
        Ok(())
    }

    /// Second pass: the frame's costs (1 − P(traversable)) where its points are near the
    /// ground. The view must have the depth image's size.
    pub fn add_view(
        &mut self,
        geometry: &FrameGeometry,
        view: &FrameView,
    ) -> Result<(), PlanningError> {
        let depth = &geometry.depth;
        if (view.height, view.width) != (depth.height, depth.width)
            || view.probability.len() != view.height * view.width
        {
            return Err(PlanningError::ViewSize {
                view: (view.height, view.width),
                depth: (depth.height, depth.width),
            });
        }
        let band = self.cfg.ground_band_m as f32;
        for (pixel, p, range) in world_points(geometry, self.cfg.max_range_m)? {
            let prob = view.probability[pixel];
            let Some(k) = self.frame.index(p.x, p.y) else {
                continue;
            };
            if prob.is_nan() || p.z as f32 > self.lowest[k] + band {
                continue;
            }
            let w = 1.0 / range.max(1.0);
            self.weighted_cost[k] += w * (1.0 - prob.clamp(0.0, 1.0) as f64);
            self.weight[k] += w;
        }
        Ok(())
    }

    /// The map: each observed cell's weighted mean cost, NaN where none.
    pub fn finish(self) -> CostGrid {
        let cost = self
            .weighted_cost
            .iter()
            .zip(&self.weight)
            .map(|(&c, &w)| if w > 0.0 { (c / w) as f32 } else { f32::NAN })
            .collect();
        CostGrid {
            frame: self.frame,
            cost,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    /// A camera 2 m above flat ground looking straight down: pixel rows map to world y.
    fn looking_down(depth: f32, size: usize) -> FrameGeometry {
        // LiDAR frame = world frame at height 2; camera x right = world x, y down = -world y,
        // z forward = -world z.
        let cam_from_lidar = Matrix4::new(
            1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        );
        let f = size as f64 / 2.0;
        let mut calib = Calibration::from_pinhole(f, f, f, f, cam_from_lidar);
        calib.intrinsics = Matrix3::new(f, 0.0, f, 0.0, f, f, 0.0, 0.0, 1.0);
        // Off the cell grid by a quarter cell, so that no pixel's ray lands on a cell border.
        let mut pose = Matrix4::identity();
        pose[(0, 3)] = 5.025;
        pose[(1, 3)] = 5.025;
        pose[(2, 3)] = 2.0;
        FrameGeometry {
            depth: DepthImage {
                height: size,
                width: size,
                metres: vec![depth; size * size],
            },
            calib,
            pose,
        }
    }

    fn grid() -> GridFrame {
        GridFrame {
            cols: 101,
            rows: 101,
            cell: 0.1,
            origin: [0.0, 0.0],
        }
    }

    #[test]
    fn observations_average_by_range_instead_of_overwriting() {
        let g = looking_down(2.0, 40);
        let cfg = AccumulateConfig::default();
        let mut acc = CostAccumulator::new(grid(), &cfg);
        acc.add_ground(&g).unwrap();
        let half = |p: f32| FrameView {
            height: 40,
            width: 40,
            probability: vec![p; 1600],
        };
        acc.add_view(&g, &half(1.0)).unwrap();
        acc.add_view(&g, &half(0.0)).unwrap();
        let map = acc.finish();
        // The frame sees [3, 7] x [3, 7] m; both frames count equally there.
        let centre = map.at(5.0, 5.0).unwrap();
        assert!((centre - 0.5).abs() < 1e-6, "{centre}");
        assert!(
            map.at(1.0, 1.0).unwrap().is_nan(),
            "never seen stays unknown"
        );
        let seen = map.seen_fraction();
        assert!(seen > 0.12 && seen < 0.2, "{seen}");
    }

    #[test]
    fn points_above_the_ground_band_do_not_count() {
        let cfg = AccumulateConfig::default();
        // Both put one ray every 0.1 m: the ground from 2 m, a canopy 1 m above it from 1 m.
        let low = looking_down(2.0, 40);
        let high = looking_down(1.0, 20);
        let mut acc = CostAccumulator::new(grid(), &cfg);
        acc.add_ground(&low).unwrap();
        acc.add_ground(&high).unwrap();
        let view = |p: f32, size: usize| FrameView {
            height: size,
            width: size,
            probability: vec![p; size * size],
        };
        acc.add_view(&low, &view(1.0, 40)).unwrap();
        acc.add_view(&high, &view(0.0, 20)).unwrap();
        assert_eq!(acc.finish().at(5.0, 5.0), Some(0.0));
    }

    #[test]
    fn a_view_of_another_size_is_an_error() {
        let g = looking_down(2.0, 10);
        let mut acc = CostAccumulator::new(grid(), &AccumulateConfig::default());
        let view = FrameView {
            height: 5,
            width: 10,
            probability: vec![1.0; 50],
        };
        assert!(matches!(
            acc.add_view(&g, &view),
            Err(PlanningError::ViewSize { .. })
        ));
    }

    #[test]
    fn the_grid_spans_the_poses_with_the_margin() {
        let cfg = AccumulateConfig {
            margin_m: 2.0,
            ..AccumulateConfig::default()
        };
        let f = cfg.grid_around(&[[10.03, 4.0], [14.0, 9.96]]);
        assert!(f.cell_of(8.0, 2.0).is_some() && f.cell_of(16.0, 11.96).is_some());
        assert!(f.cell_of(7.8, 2.0).is_none());
        assert!(cfg.validate().is_ok());
        let bad = AccumulateConfig {
            cell_m: -1.0,
            ..cfg
        };
        assert!(bad.validate().unwrap_err().to_string().contains("cell_m"));
    }
}
