//! One method's global cost map over a run of frames, and how well a map agrees with the
//! world's true one.

use std::ops::Range;

use indicatif::ProgressBar;

use super::accumulate::{AccumulateConfig, CostAccumulator};
use super::grid::CostGrid;
use super::polyline::{bounding_box, distance_to_polyline};
use super::views::{Method, WorldFrames};
use crate::error::Result;

/// A built map and what building it cost.
pub struct BuiltMap {
    pub map: CostGrid,
    pub frames: usize,
    /// The method's own time per frame (the model's forward pass), seconds.
    pub method_seconds_per_frame: f64,
    /// Everything per frame: reading, the method, both accumulation passes, seconds.
    pub total_seconds_per_frame: f64,
}

/// Accumulates each method's traversability over `frames` of `world`, on one grid spanning
/// their poses (see [`AccumulateConfig::grid_around`]). The frames' geometry is read once and
/// shared: the lowest point of each cell does not depend on the method.
pub fn build_maps(
    world: &WorldFrames,
    methods: &[Method],
    frames: Range<usize>,
    cfg: &AccumulateConfig,
    progress: &ProgressBar,
) -> Result<Vec<BuiltMap>> {
    cfg.validate()?;
    let t0 = std::time::Instant::now();
    let mut positions = Vec::with_capacity(frames.len());
    let mut geometries = Vec::with_capacity(frames.len());
    for i in frames.clone() {
        let g = world.geometry(i)?;
        positions.push([g.pose[(0, 3)], g.pose[(1, 3)]]);
        geometries.push(g);
    }
    let mut ground = CostAccumulator::new(cfg.grid_around(&positions), cfg);
    for g in &geometries {
        ground.add_ground(g)?;
    }
    let shared = t0.elapsed().as_secs_f64();
    let n = frames.len().max(1) as f64;
    let mut maps = Vec::with_capacity(methods.len());
    for method in methods {
        let t1 = std::time::Instant::now();
        let mut acc = ground.clone();
        let mut method_seconds = 0.0;
        for (i, g) in frames.clone().zip(&geometries) {
            let (view, seconds) = world.view(method, i, (g.depth.height, g.depth.width))?;
            method_seconds += seconds;
            acc.add_view(g, &view)?;
            progress.inc(1);
        }
        maps.push(BuiltMap {
            map: acc.finish(),
            frames: frames.len(),
            method_seconds_per_frame: method_seconds / n,
            total_seconds_per_frame: (shared + t1.elapsed().as_secs_f64()) / n,
        });
    }
    Ok(maps)
}

/// How a map's passable/blocked decision (cost below 0.5) agrees with the truth's over the
/// cells the map saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Agreement {
    pub seen_cells: usize,
    pub agreeing: usize,
    /// Seen cells the truth blocks.
    pub blocked_cells: usize,
    /// Seen cells the map calls passable that the truth blocks.
    pub false_passable: usize,
    /// Seen cells the map blocks that the truth calls passable.
    pub false_blocked: usize,
}

impl Agreement {
    pub fn fraction(&self) -> f64 {
        self.agreeing as f64 / self.seen_cells.max(1) as f64
    }

    /// The share of the truth's blocked cells the map calls passable: the obstacles a
    /// planner on this map would drive into.
    pub fn missed_blocked(&self) -> f64 {
        self.false_passable as f64 / self.blocked_cells.max(1) as f64
    }
}

/// Compares `map` with `truth` cell by cell (by world position, so the grids may differ in
/// extent but not in cell size).
pub fn agreement(map: &CostGrid, truth: &CostGrid) -> Agreement {
    agreement_where(map, truth, |_| true)
}

/// How near the drive a cell is where a planner between its poses looks, metres: the
/// reach [`agreement_near`] is reported at.
pub const NEAR_ROUTE_M: f64 = 5.0;

/// [`agreement`] over the cells whose centre is within `radius_m` of `route`, where a
/// planner between the route's poses looks.
pub fn agreement_near(
    map: &CostGrid,
    truth: &CostGrid,
    route: &[[f64; 2]],
    radius_m: f64,
) -> Agreement {
    let Some((lo, hi)) = bounding_box(route) else {
        return Agreement::default();
    };
    agreement_where(map, truth, |p| {
        let outside_box = p[0] < lo[0] - radius_m
            || p[0] > hi[0] + radius_m
            || p[1] < lo[1] - radius_m
            || p[1] > hi[1] + radius_m;
        !outside_box && distance_to_polyline(p, route) <= radius_m
    })
}

fn agreement_where(map: &CostGrid, truth: &CostGrid, keep: impl Fn([f64; 2]) -> bool) -> Agreement {
    let mut a = Agreement::default();
    for j in 0..map.frame.rows {
        for i in 0..map.frame.cols {
            let c = map.cost[j * map.frame.cols + i];
            let [x, y] = map.frame.centre(i, j);
            let Some(t) = truth.at(x, y) else { continue };
            if c.is_nan() || t.is_nan() || !keep([x, y]) {
                continue;
            }
            a.seen_cells += 1;
            a.blocked_cells += usize::from(t >= 0.5);
            match (c < 0.5, t < 0.5) {
                (p, q) if p == q => a.agreeing += 1,
                (true, false) => a.false_passable += 1,
                _ => a.false_blocked += 1,
            }
        }
    }
    a
}
