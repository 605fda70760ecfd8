//! The paper's planning table on the procedural world: every method's global cost map from
//! all of a split's frames; the split's drive cut into routes; per route, paths planned on
//! each map from a pose early in the route to its last pose; every path driven many times by the
//! platform's simulated vehicle on the world's truth. Per method and route: success rate
//! (SR), cross-track error (CTE), Hausdorff distance to the driven route (HD) and runtimes.
//!
//! A path that was not found counts as that many failed trials: a map on which nothing can
//! be planned does not reach the goal.

use std::ops::Range;

use indicatif::ProgressBar;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::accumulate::AccumulateConfig;
use super::costmap::build_maps;
use super::grid::CostGrid;
use super::planners::{plan, Plan, PlannerConfig, PlannerKind};
use super::polyline::{bounding_box, hausdorff, longest_forward_run};
use super::trials::{run_trials, TrialConfig, TrialSummary, Vehicle};
use super::views::{Method, WorldFrames};
use super::world_truth::WorldTruth;
use super::PlanningError;
use crate::world::driving::drive::route_margin;
use crate::world::Platform;

/// Everything a benchmark run is told; every key has a default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BenchmarkConfig {
    /// Consecutive routes the split's frames are cut into (the paper cuts RELLIS-3D
    /// sequence 00004 into three).
    pub routes: usize,
    /// Paths planned per map (seeds differ; A* plans once, its paths are identical).
    pub paths_per_route: usize,
    /// Simulated drives per path.
    pub trials_per_path: usize,
    /// The start is this far into the route's frames (the reference starts 50 frames into
    /// a 500-frame window), so that frames before it have seen the ground around it.
    pub start_fraction: f64,
    /// Extra clearance beyond the platform's route margin (half its width + 0.3 m, the one
    /// the world's own driver keeps from blocked ground) when the map is inflated, metres.
    pub clearance_m: f64,
    /// Unknown gaps up to this wide between observed cells are filled before planning
    /// (see [`CostGrid::fill_gaps`]), metres.
    pub fill_gaps_m: f64,
    /// What an unseen cell costs the planner. 1 (or more, the default) plans it as blocked:
    /// ground no frame showed may hide anything. Below 1 it is crossable at that price.
    pub unknown_cost: f32,
    pub seed: u64,
    pub accumulate: AccumulateConfig,
    pub planner: PlannerConfig,
    pub trial: TrialConfig,
}

impl Default for BenchmarkConfig {
    fn default() -> Self {
        BenchmarkConfig {
            routes: 3,
            paths_per_route: 10,
            trials_per_path: 30,
            start_fraction: 0.1,
            clearance_m: 0.0,
            fill_gaps_m: 0.5,
            unknown_cost: 1.0,
            seed: 0,
            accumulate: AccumulateConfig::default(),
            planner: PlannerConfig {
                kind: PlannerKind::TrrtStar,
                ..PlannerConfig::default()
            },
            trial: TrialConfig::default(),
        }
    }
}

impl BenchmarkConfig {
    /// Refuses, naming the key, what cannot work.
    pub fn validate(&self) -> Result<(), PlanningError> {
        for (key, v) in [
            ("routes", self.routes),
            ("paths_per_route", self.paths_per_route),
            ("trials_per_path", self.trials_per_path),
        ] {
            if v == 0 {
                return Err(PlanningError::config(key, "must be at least 1"));
            }
        }
        if !(0.0..1.0).contains(&self.start_fraction) {
            return Err(PlanningError::config(
                "start_fraction",
                format!("must be in [0, 1), got {}", self.start_fraction),
            ));
        }
        let unknown = self.unknown_cost as f64;
        for (key, v) in [
            ("clearance_m", self.clearance_m),
            ("fill_gaps_m", self.fill_gaps_m),
            ("unknown_cost", unknown),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PlanningError::config(
                    key,
                    format!("must be zero or positive, got {v}"),
                ));
            }
        }
        self.accumulate.validate()?;
        self.planner.validate()?;
        self.trial.validate()?;
        Ok(())
    }

    /// `map` as the planners price it: narrow unknown gaps filled, what stays unseen at
    /// `unknown_cost` (or unknown, planned as blocked, when that is 1 or more).
    pub fn priced(&self, map: &CostGrid) -> CostGrid {
        let mut grid = map.fill_gaps(self.fill_gaps_m);
        if self.unknown_cost < 1.0 {
            for c in grid.cost.iter_mut().filter(|c| c.is_nan()) {
                *c = self.unknown_cost;
            }
        }
        grid
    }

    /// The frame windows of the routes over `frames` frames.
    pub fn route_windows(&self, frames: usize) -> Vec<Range<usize>> {
        let n = self.routes;
        (0..n)
            .map(|r| r * frames / n..(r + 1) * frames / n)
            .collect()
    }
}

/// A route: the data platform's drive from where its plans start to where they end.
pub struct Route {
    pub index: usize,
    pub frames: Range<usize>,
    /// At least two points: the start, then the drive, then the goal.
    pub driven: Vec<[f64; 2]>,
}

impl Route {
    /// Route `index` over `frames` of `truth`'s drive.
    pub fn new(
        truth: &WorldTruth,
        index: usize,
        frames: Range<usize>,
        start_fraction: f64,
    ) -> Result<Route, PlanningError> {
        let points: Vec<[f64; 2]> = truth
            .route
            .iter()
            .filter(|p| frames.contains(&p.frame))
            .map(|p| [p.x, p.y])
            .collect();
        if points.len() < 2 {
            return Err(PlanningError::bad_file(
                &truth.dir.join("driven_path.csv"),
                format!("fewer than two poses in frames {frames:?}"),
            ));
        }
        // The world's driver turns on the spot at some waypoints and drives back the way it
        // came; a route is the longest stretch of its window without such a reversal.
        let points = &points[longest_forward_run(&points)];
        if points.len() < 2 {
            return Err(PlanningError::bad_file(
                &truth.dir.join("driven_path.csv"),
                format!("no two poses in frames {frames:?} without a reversal between them"),
            ));
        }
        let first = ((points.len() as f64 * start_fraction) as usize).min(points.len() - 2);
        Ok(Route {
            index,
            frames,
            driven: points[first..].to_vec(),
        })
    }

    /// The rectangle around the drive, `margin_m` wider on every side.
    pub fn bounds(&self, margin_m: f64) -> ([f64; 2], [f64; 2]) {
        let (lo, hi) = bounding_box(&self.driven).expect("a route has at least two points");
        (lo.map(|v| v - margin_m), hi.map(|v| v + margin_m))
    }

    pub fn start(&self) -> [f64; 2] {
        self.driven[0]
    }

    pub fn goal(&self) -> [f64; 2] {
        self.driven[self.driven.len() - 1]
    }

    /// Moves the start forward and the goal back along the drive to the nearest poses where
    /// `grid` (the ground truth's planning grid, before its start and goal are cleared) has
    /// the vehicle free: a camera-only map has not seen the ground just past a U-turn or
    /// inside a sharp turn, and no method can plan from a pose whose surroundings no frame
    /// showed. Leaves the route as it is when no such pair exists.
    pub fn settle(&mut self, grid: &CostGrid, collision_cost: f32) {
        let free = |p: &[f64; 2]| grid.is_free(p[0], p[1], collision_cost);
        let Some(first) = self.driven.iter().position(free) else {
            return;
        };
        let Some(last) = self.driven.iter().rposition(free) else {
            return;
        };
        if last <= first {
            return;
        }
        self.driven = self.driven[first..=last].to_vec();
    }
}

/// The map a planner searches: narrow unknown gaps filled, the start and goal discs known
/// free (the platform stands at the start, and the goal is where it went), then inflated by
/// the vehicle's clearance radius.
pub fn planning_grid(
    map: &CostGrid,
    route: &Route,
    radius_m: f64,
    cfg: &BenchmarkConfig,
) -> CostGrid {
    let mut grid = cfg.priced(map);
    for centre in [route.start(), route.goal()] {
        grid.fill_disc(centre, radius_m + grid.frame.cell, 0.0);
    }
    grid.inflate(radius_m)
}

/// How far a plan keeps the vehicle's centre from blocked ground: the margin the world's
/// own driver keeps ([`route_margin`], measured between vertices) less one cell of 0.1 m
/// (inflation blocks a cell whose centre is within the radius, so a route at exactly the
/// margin would be blocked), plus `extra_m`.
pub fn clearance_radius(platform: &Platform, extra_m: f64) -> f64 {
    route_margin(platform) as f64 - 0.1 + extra_m
}

/// One planned path, driven.
#[derive(Clone)]
pub struct DrivenPlan {
    pub plan: Plan,
    pub trials: TrialSummary,
    pub hausdorff_m: f64,
}

/// A method's results on one route.
pub struct RouteResult {
    pub method: String,
    pub route: usize,
    pub paths_asked: usize,
    pub plans: Vec<DrivenPlan>,
    /// Why plans failed, with how many times.
    pub plan_failures: Vec<(String, usize)>,
    pub trials_per_path: usize,
    pub seen_fraction: f64,
    pub map_seconds_per_frame: f64,
    pub method_seconds_per_frame: f64,
}

/// The row of the table this result gives.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Row {
    pub method: String,
    pub route: usize,
    pub paths_found: usize,
    pub paths: usize,
    /// Successful trials over all trials asked, not-found paths counting as failures.
    pub success_rate: f64,
    /// Mean share of its path a trial drove before it ended, over all trials asked
    /// (not-found paths count as 0): how far the platform gets where SR counts only arrivals.
    #[serde(default)]
    pub completion: f64,
    /// Mean cross-track error over the trials of found paths, metres.
    pub cte_m: Option<f64>,
    /// Mean Hausdorff distance of found paths to the driven route, metres.
    pub hd_m: Option<f64>,
    pub plan_seconds: Option<f64>,
    pub method_ms_per_frame: f64,
    pub map_ms_per_frame: f64,
    pub plan_failures: String,
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = values.collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

impl RouteResult {
    pub fn row(&self) -> Row {
        let asked = (self.paths_asked * self.trials_per_path).max(1) as f64;
        let successes: usize = self.plans.iter().map(|p| p.trials.successes).sum();
        let driven: f64 = self
            .plans
            .iter()
            .filter(|p| p.trials.trials > 0)
            .map(|p| p.trials.mean_completion * p.trials.trials as f64)
            .fold(0.0, |a, b| a + b); // not sum(): an empty f64 sum is -0.0
        let failures: Vec<String> = self
            .plan_failures
            .iter()
            .map(|(why, n)| format!("{n}x {why}"))
            .collect();
        Row {
            method: self.method.clone(),
            route: self.route,
            paths_found: self.plans.len(),
            paths: self.paths_asked,
            success_rate: successes as f64 / asked,
            completion: driven / asked,
            cte_m: mean(self.plans.iter().map(|p| p.trials.mean_cte_m)),
            hd_m: mean(self.plans.iter().map(|p| p.hausdorff_m)),
            plan_seconds: mean(self.plans.iter().map(|p| p.plan.runtime_s)),
            method_ms_per_frame: 1e3 * self.method_seconds_per_frame,
            map_ms_per_frame: 1e3 * self.map_seconds_per_frame,
            plan_failures: failures.join("; "),
        }
    }
}

/// Plans `cfg.paths_per_route` paths on `grid` (in parallel, each seeded by its index) and
/// drives each `cfg.trials_per_path` times on the truth.
pub fn plan_and_drive(
    grid: &CostGrid,
    route: &Route,
    truth: &WorldTruth,
    vehicle: &Vehicle,
    cfg: &BenchmarkConfig,
) -> (Vec<DrivenPlan>, Vec<(String, usize)>) {
    let count = if cfg.planner.kind == PlannerKind::Astar {
        1
    } else {
        cfg.paths_per_route
    };
    let seed = |k: usize| cfg.seed * 1_000_003 + (route.index * 1000 + k) as u64;
    let outcomes: Vec<_> = (0..count)
        .into_par_iter()
        .map(|k| plan(grid, route.start(), route.goal(), &cfg.planner, seed(k)))
        .collect();
    let mut driven = Vec::new();
    let mut failures: Vec<(String, usize)> = Vec::new();
    for (k, outcome) in outcomes.into_iter().enumerate() {
        match outcome {
            Ok(plan) => {
                let trials = run_trials(
                    &plan.path,
                    &truth.cost,
                    &truth.ground,
                    vehicle,
                    &cfg.trial,
                    cfg.trials_per_path,
                    seed(k),
                );
                let hausdorff_m = hausdorff(&plan.path, &route.driven);
                driven.push(DrivenPlan {
                    plan,
                    trials,
                    hausdorff_m,
                });
            }
            Err(e) => {
                let why = e.to_string();
                match failures.iter_mut().find(|(w, _)| *w == why) {
                    Some((_, n)) => *n += 1,
                    None => failures.push((why, 1)),
                }
            }
        }
    }
    if cfg.planner.kind == PlannerKind::Astar {
        // A* is deterministic: its one path stands for all of them.
        let copies = cfg.paths_per_route;
        driven = driven
            .into_iter()
            .flat_map(|d| std::iter::repeat_n(d, copies))
            .collect();
        for f in &mut failures {
            f.1 = copies;
        }
    }
    (driven, failures)
}

/// The methods of `rows` in the order they first appear.
pub fn methods_in_order(rows: &[Row]) -> Vec<&str> {
    let mut methods: Vec<&str> = Vec::new();
    for r in rows {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    methods
}

/// The head of a table in the paper's layout: `first`, SR / CTE / HD per route, then `tail`.
pub fn table_head(first: &str, routes: usize, tail: &[&str]) -> String {
    let mut s = format!("| {first} |");
    for k in 1..=routes {
        s.push_str(&format!(" route {k} SR | CTE (m) | HD (m) |"));
    }
    for t in tail {
        s.push_str(&format!(" {t} |"));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|---|---|".repeat(routes));
    s.push_str(&"---|".repeat(tail.len()));
    s.push('\n');
    s
}

/// The table as Markdown, in the paper's layout: one row per method, SR / CTE / HD per
/// route, then the runtimes.
pub fn markdown(rows: &[Row], routes: usize) -> String {
    let methods = methods_in_order(rows);
    let mut s = table_head(
        "method",
        routes,
        &["method ms/frame", "map ms/frame", "plan s"],
    );
    let opt = |v: Option<f64>, digits: usize| v.map_or("-".into(), |v| format!("{v:.digits$}"));
    for m in methods {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.method == m).collect();
        s.push_str(&format!("| {m} |"));
        for k in 0..routes {
            match mine.iter().find(|r| r.route == k + 1) {
                Some(r) => s.push_str(&format!(
                    " {:.2} ({}/{} paths, {:.0} % driven) | {} | {} |",
                    r.success_rate,
                    r.paths_found,
                    r.paths,
                    100.0 * r.completion,
                    opt(r.cte_m, 2),
                    opt(r.hd_m, 2)
                )),
                None => s.push_str(" - | - | - |"),
            }
        }
        let avg = |f: fn(&Row) -> Option<f64>| mean(mine.iter().filter_map(|r| f(r)));
        s.push_str(&format!(
            " {} | {} | {} |\n",
            opt(avg(|r| Some(r.method_ms_per_frame)), 1),
            opt(avg(|r| Some(r.map_ms_per_frame)), 1),
            opt(avg(|r| r.plan_seconds), 2)
        ));
    }
    s
}

/// The rows as CSV.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "method,route,paths_found,paths,success_rate,completion,cte_m,hd_m,plan_seconds,method_ms_per_frame,map_ms_per_frame,plan_failures\n",
    );
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.4}"));
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{:.4},{:.4},{},{},{},{:.2},{:.2},\"{}\"\n",
            r.method,
            r.route,
            r.paths_found,
            r.paths,
            r.success_rate,
            r.completion,
            opt(r.cte_m),
            opt(r.hd_m),
            opt(r.plan_seconds),
            r.method_ms_per_frame,
            r.map_ms_per_frame,
            r.plan_failures.replace('"', "'")
        ));
    }
    s
}

/// One route of the benchmark: every method's map, its plans and their trials.
pub struct RouteRun {
    pub route: Route,
    pub maps: Vec<(String, CostGrid)>,
    pub results: Vec<RouteResult>,
}

/// Runs the whole benchmark over `world`'s frames for `methods`, reporting each route's
/// rows to `report` as they are done.
pub fn run(
    world: &WorldFrames,
    methods: &[Method],
    truth: &WorldTruth,
    platform: &Platform,
    cfg: &BenchmarkConfig,
    progress: &ProgressBar,
    mut report: impl FnMut(&RouteRun),
) -> crate::Result<Vec<RouteRun>> {
    cfg.validate()?;
    let vehicle = &Vehicle::from_platform(platform);
    let radius = clearance_radius(platform, cfg.clearance_m);
    // One global map per method from every frame of the split, as the paper accumulates
    // its maps over the whole sequence; each route plans on its part of them. A route's own
    // frames alone never see the ground behind its first pose, nor, past a sharp turn, the
    // ground the turn hid: later passes of the drive do.
    let built = build_maps(world, methods, 0..world.len(), &cfg.accumulate, progress)?;
    let reference = methods
        .iter()
        .position(|m| matches!(m, Method::Truth { .. }));
    let mut runs = Vec::new();
    for (index, frames) in cfg.route_windows(world.len()).into_iter().enumerate() {
        let mut route = Route::new(truth, index, frames, cfg.start_fraction)?;
        let (lo, hi) = route.bounds(cfg.accumulate.margin_m);
        if let Some(b) = reference.and_then(|k| built.get(k)) {
            let seen = b
                .map
                .crop(lo, hi)
                .fill_gaps(cfg.fill_gaps_m)
                .inflate(radius);
            route.settle(&seen, cfg.planner.collision_cost);
        }
        let mut results = Vec::new();
        let mut maps = Vec::new();
        for (method, b) in methods.iter().zip(&built) {
            let map = b.map.crop(lo, hi);
            let grid = planning_grid(&map, &route, radius, cfg);
            let (plans, plan_failures) = plan_and_drive(&grid, &route, truth, vehicle, cfg);
            results.push(RouteResult {
                method: method.name(),
                route: index + 1,
                paths_asked: cfg.paths_per_route,
                plans,
                plan_failures,
                trials_per_path: cfg.trials_per_path,
                seen_fraction: map.seen_fraction(),
                map_seconds_per_frame: b.total_seconds_per_frame,
                method_seconds_per_frame: b.method_seconds_per_frame,
            });
            maps.push((method.name(), map));
        }
        let run = RouteRun {
            route,
            maps,
            results,
        };
        report(&run);
        runs.push(run);
    }
    Ok(runs)
}
