//! Path planners on a configuration-space cost grid (one already inflated by the vehicle, so
//! the vehicle is a point): A*, RRT* and T-RRT*, all minimising the same edge cost
//! (`cost`) and scored with it, so that their plans compare.
//!
//! - `config`: which planner and its settings.
//! - `cost`: the edge-cost measure and the path score.
//! - `astar`: 8-connected A* over the cells.
//! - `buckets`: the spatial hash the tree's nearest and near queries use.
//! - `transition`: T-RRT's transition test and its adaptive temperature.
//! - `rrt_star`: the RRT* tree, with the transition test on for T-RRT*.

pub mod astar;
mod buckets;
pub mod config;
pub mod cost;
pub mod rrt_star;
pub mod transition;

use std::time::Instant;

pub use crate::planning::polyline::path_length;
pub use config::{PlannerConfig, PlannerKind, RrtConfig, TrrtConfig};
pub use cost::path_cost;

use crate::planning::grid::CostGrid;

/// A planned path and what it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// World points from exactly the start to exactly the goal.
    pub path: Vec<[f64; 2]>,
    /// Polyline length, metres.
    pub length_m: f64,
    /// [`path_cost`] of `path` with the config's cost weight: the same score for every
    /// planner.
    pub cost: f64,
    /// A*: cells expanded; RRT*: samples drawn.
    pub iterations: usize,
    /// A*: cells reached; RRT*: tree nodes.
    pub nodes: usize,
    /// Wall time of the search, seconds.
    pub runtime_s: f64,
}

/// Why no plan was made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The start is outside the grid, unknown or costlier than the collision limit.
    #[error("the start ({x}, {y}) is outside the grid, unknown or blocked")]
    StartBlocked { x: f64, y: f64 },
    /// The goal is outside the grid, unknown or costlier than the collision limit.
    #[error("the goal ({x}, {y}) is outside the grid, unknown or blocked")]
    GoalBlocked { x: f64, y: f64 },
    /// The search ended without reaching the goal.
    #[error("no path found after {iterations} iterations")]
    NoPath { iterations: usize },
    /// A setting no planner can work with.
    #[error("bad planner config {key}: {reason}")]
    Config { key: &'static str, reason: String },
    /// A grid whose cost vector does not match its frame, or whose cell is not a positive size.
    #[error("bad cost grid: {reason}")]
    Grid { reason: String },
}

/// What a planner hands back before it is scored.
pub(crate) struct Search {
    pub path: Vec<[f64; 2]>,
    pub iterations: usize,
    pub nodes: usize,
}

/// Plans from `start` to `goal` on `grid` with the planner `cfg.kind`; `seed` fixes the
/// sampling planners' random stream (A* ignores it).
pub fn plan(
    grid: &CostGrid,
    start: [f64; 2],
    goal: [f64; 2],
    cfg: &PlannerConfig,
    seed: u64,
) -> Result<Plan, PlanError> {
    cfg.validate()?;
    let f = &grid.frame;
    if f.cols.checked_mul(f.rows) != Some(grid.cost.len()) {
        return Err(PlanError::Grid {
            reason: format!(
                "{} costs for {} x {} cells",
                grid.cost.len(),
                f.cols,
                f.rows
            ),
        });
    }
    if !(f.cell.is_finite() && f.cell > 0.0) {
        return Err(PlanError::Grid {
            reason: format!("cell size {}", f.cell),
        });
    }
    if !grid.is_free(start[0], start[1], cfg.collision_cost) {
        return Err(PlanError::StartBlocked {
            x: start[0],
            y: start[1],
        });
    }
    if !grid.is_free(goal[0], goal[1], cfg.collision_cost) {
        return Err(PlanError::GoalBlocked {
            x: goal[0],
            y: goal[1],
        });
    }
    let clock = Instant::now();
    let found = match cfg.kind {
        PlannerKind::Astar => astar::search(grid, start, goal, cfg),
        PlannerKind::RrtStar => rrt_star::search(grid, start, goal, cfg, seed, None),
        PlannerKind::TrrtStar => {
            let mut test = transition::Transition::new(&cfg.trrt);
            rrt_star::search(grid, start, goal, cfg, seed, Some(&mut test))
        }
    }?;
    let runtime_s = clock.elapsed().as_secs_f64();
    Ok(Plan {
        length_m: path_length(&found.path),
        cost: path_cost(grid, &found.path, cfg.cost_weight),
        path: found.path,
        iterations: found.iterations,
        nodes: found.nodes,
        runtime_s,
    })
}

#[cfg(test)]
pub(crate) mod test_maps {
    //! Maps the planners' tests share.

    use super::*;
    use crate::planning::grid::GridFrame;

    /// A `w` x `h` metre grid at `cell`, origin (0, 0), every cell at `fill`.
    pub fn open(w: f64, h: f64, cell: f64, fill: f32) -> CostGrid {
        let frame = GridFrame {
            cols: (w / cell).round() as usize + 1,
            rows: (h / cell).round() as usize + 1,
            cell,
            origin: [0.0, 0.0],
        };
        CostGrid::filled(frame, fill)
    }

    /// Sets every cell whose centre is in the rectangle [min, max] to `c`.
    pub fn paint(g: &mut CostGrid, min: [f64; 2], max: [f64; 2], c: f32) {
        for j in 0..g.frame.rows {
            for i in 0..g.frame.cols {
                let [x, y] = g.frame.centre(i, j);
                if x >= min[0] - 1e-9
                    && x <= max[0] + 1e-9
                    && y >= min[1] - 1e-9
                    && y <= max[1] + 1e-9
                {
                    g.cost[j * g.frame.cols + i] = c;
                }
            }
        }
    }

    /// Largest distance of a path point from the line through a and b.
    pub fn max_deviation(path: &[[f64; 2]], a: [f64; 2], b: [f64; 2]) -> f64 {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        path.iter()
            .map(|p| ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / len)
            .fold(0.0, f64::max)
    }

    /// Every point of every segment, sampled at a tenth of a cell, is free.
    pub fn all_free(g: &CostGrid, path: &[[f64; 2]], limit: f32) -> bool {
        let step = 0.1 * g.frame.cell;
        path.windows(2)
            .all(|e| cost::edge_cost(g, e[0], e[1], 0.0, step, Some(limit)).is_some())
    }

    /// The y values where the path crosses the vertical line x = `x`.
    pub fn crossings_at_x(path: &[[f64; 2]], x: f64) -> Vec<f64> {
        path.windows(2)
            .filter(|e| (e[0][0] - x) * (e[1][0] - x) <= 0.0 && e[0][0] != e[1][0])
            .map(|e| {
                let t = (x - e[0][0]) / (e[1][0] - e[0][0]);
                e[0][1] + t * (e[1][1] - e[0][1])
            })
            .collect()
    }

    /// A 20 m x 10 m map with a wall at x in [9.5, 10.5] open only for y in [7, 8].
    pub fn wall_with_gap() -> CostGrid {
        let mut g = open(20.0, 10.0, 0.1, 0.05);
        paint(&mut g, [9.5, 0.0], [10.5, 10.0], 1.0);
        paint(&mut g, [9.5, 7.0], [10.5, 8.0], 0.05);
        g
    }

    /// Mean cell cost along a path (its cost integral over its length).
    pub fn mean_cost(g: &CostGrid, path: &[[f64; 2]]) -> f64 {
        (path_cost(g, path, 1.0) - path_length(path)) / path_length(path)
    }
}

#[cfg(test)]
mod tests {
    use super::test_maps::*;
    use super::*;

    const KINDS: [PlannerKind; 3] = [
        PlannerKind::Astar,
        PlannerKind::RrtStar,
        PlannerKind::TrrtStar,
    ];

    fn cfg(kind: PlannerKind) -> PlannerConfig {
        PlannerConfig {
            kind,
            ..PlannerConfig::default()
        }
    }

    #[test]
    fn every_planner_goes_through_the_gap_in_a_wall() {
        let g = wall_with_gap();
        let (start, goal) = ([3.0, 2.0], [17.0, 2.0]);
        for kind in KINDS {
            let p = plan(&g, start, goal, &cfg(kind), 1).expect("a path");
            assert_eq!(p.path.first(), Some(&start), "{kind:?}");
            assert_eq!(p.path.last(), Some(&goal), "{kind:?}");
            assert!(all_free(&g, &p.path, 0.5), "{kind:?} collides");
            let ys = crossings_at_x(&p.path, 10.0);
            assert!(!ys.is_empty(), "{kind:?} never crosses the wall");
            for y in ys {
                assert!(
                    (6.95..=8.05).contains(&y),
                    "{kind:?} crosses the wall at y {y}"
                );
            }
            // Start → gap → goal is the shortest way round: the plan is not much longer.
            let round = (7.0f64).hypot(5.5) * 2.0;
            assert!(p.length_m < 1.1 * round, "{kind:?}: {} m", p.length_m);
            assert!((p.cost - path_cost(&g, &p.path, 10.0)).abs() < 1e-9);
        }
    }

    #[test]
    fn blocked_or_enclosed_goals_and_starts_are_errors() {
        let mut g = open(20.0, 10.0, 0.1, 0.0);
        paint(&mut g, [14.0, 3.0], [18.0, 7.0], 1.0);
        paint(&mut g, [15.0, 4.0], [17.0, 6.0], 0.0);
        let mut enclosed = cfg(PlannerKind::RrtStar);
        enclosed.rrt.max_iterations = 1500;
        for kind in KINDS {
            let c = PlannerConfig {
                kind,
                ..enclosed.clone()
            };
            let err = plan(&g, [2.0, 5.0], [16.0, 5.0], &c, 3).expect_err("enclosed");
            assert!(matches!(err, PlanError::NoPath { .. }), "{kind:?}: {err:?}");
            let err = plan(&g, [2.0, 5.0], [14.0, 5.0], &c, 3).expect_err("in the wall");
            assert_eq!(err, PlanError::GoalBlocked { x: 14.0, y: 5.0 });
            let err = plan(&g, [2.0, 5.0], [25.0, 5.0], &c, 3).expect_err("off the map");
            assert_eq!(err, PlanError::GoalBlocked { x: 25.0, y: 5.0 });
            let err = plan(&g, [f64::NAN, 5.0], [2.0, 5.0], &c, 3).expect_err("not a point");
            assert!(
                matches!(err, PlanError::StartBlocked { .. }),
                "{kind:?}: {err:?}"
            );
        }
        let mut unknown = g.clone();
        paint(&mut unknown, [1.5, 4.5], [2.5, 5.5], f32::NAN);
        let err = plan(
            &unknown,
            [2.0, 5.0],
            [8.0, 5.0],
            &cfg(PlannerKind::Astar),
            0,
        );
        assert_eq!(err, Err(PlanError::StartBlocked { x: 2.0, y: 5.0 }));
        let mut short = g.clone();
        short.cost.pop();
        let err = plan(
            &short,
            [2.0, 5.0],
            [8.0, 5.0],
            &cfg(PlannerKind::RrtStar),
            0,
        );
        assert!(matches!(err, Err(PlanError::Grid { .. })), "{err:?}");
        let mut bad = cfg(PlannerKind::RrtStar);
        bad.rrt.goal_bias = -0.1;
        let err = plan(&g, [2.0, 5.0], [8.0, 5.0], &bad, 0);
        assert!(
            matches!(
                err,
                Err(PlanError::Config {
                    key: "rrt.goal_bias",
                    ..
                })
            ),
            "{err:?}"
        );
    }

    #[test]
    fn a_start_on_the_goal_is_a_path_of_no_length() {
        let g = wall_with_gap();
        for kind in KINDS {
            let mut c = cfg(kind);
            c.rrt.max_iterations = 200;
            let p = plan(&g, [4.0, 4.0], [4.0, 4.0], &c, 0).expect("a path");
            assert_eq!(p.path, vec![[4.0, 4.0]; 2], "{kind:?}");
            assert_eq!((p.length_m, p.cost), (0.0, 0.0), "{kind:?}");
        }
    }

    /// A 100 m x 100 m map at 0.1 m (1000 x 1000 cells) with random round obstacles and a
    /// cost gradient: every planner must find a free path across it. Prints the runtimes
    /// (run with `--release -- --nocapture` to measure).
    #[test]
    fn every_planner_crosses_a_large_map_with_obstacles() {
        use rand::{Rng, SeedableRng};
        let mut g = open(99.9, 99.9, 0.1, 0.0);
        let (start, goal) = ([5.0, 5.0], [95.0, 95.0]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let discs: Vec<([f64; 2], f64)> = (0..80)
            .map(|_| {
                let c = [rng.gen_range(0.0..100.0), rng.gen_range(0.0..100.0)];
                (c, rng.gen_range(1.0..4.0))
            })
            .filter(|(c, r)| {
                let clear = |p: [f64; 2]| (c[0] - p[0]).hypot(c[1] - p[1]) > r + 3.0;
                clear(start) && clear(goal)
            })
            .collect();
        for j in 0..g.frame.rows {
            for i in 0..g.frame.cols {
                let [x, y] = g.frame.centre(i, j);
                let hit = discs.iter().any(|(c, r)| (x - c[0]).hypot(y - c[1]) <= *r);
                // A smooth cost field in [0, 0.4] under the obstacles.
                let rough = (0.2 * (1.0 + (x / 7.0).sin() * (y / 9.0).cos())) as f32;
                g.cost[j * g.frame.cols + i] = if hit { 1.0 } else { rough };
            }
        }
        let g = g.inflate(0.5);
        let direct = (90.0f64).hypot(90.0);
        let mut astar_cost = f64::NAN;
        for kind in KINDS {
            let p = plan(&g, start, goal, &cfg(kind), 5).expect("a path");
            println!(
                "{kind:?} on 1000 x 1000 cells: {:.3} s, {} iterations, {} nodes, {:.1} m, cost {:.1}",
                p.runtime_s, p.iterations, p.nodes, p.length_m, p.cost
            );
            assert_eq!((p.path[0], *p.path.last().expect("points")), (start, goal));
            assert!(all_free(&g, &p.path, 0.5), "{kind:?} collides");
            assert!(p.length_m < 1.25 * direct, "{kind:?}: {} m", p.length_m);
            if kind == PlannerKind::Astar {
                astar_cost = p.cost;
            } else {
                // Any-angle paths should be no worse than the grid-optimal one, give or take.
                assert!(
                    p.cost < 1.05 * astar_cost,
                    "{kind:?}: {} vs A* {astar_cost}",
                    p.cost
                );
            }
        }
    }
}
