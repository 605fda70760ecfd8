//! `ftfoot plan`: one path on one map (an accumulated `cost.png` or the world's truth), with
//! its figure.

use std::path::PathBuf;

use clap::Args;

use super::planning::platform_named;
use super::writable_folder;
use crate::error::{Error, Result};
use crate::planning::benchmark::{clearance_radius, BenchmarkConfig};
use crate::planning::figure::{cost_map_figure, MapLayer};
use crate::planning::map_files::read_map;
use crate::planning::planners::{plan, PlannerConfig, PlannerKind};
use crate::train::config::read_toml;

#[derive(Args)]
pub struct PlanArgs {
    /// A folder with `meta.json` and `cost.png` (from `ftfoot costmap`), or the world's
    /// `world/<set>/costmap` (then the `--platform` truth map is planned on).
    #[arg(long)]
    pub map: PathBuf,
    /// Start, world metres: `X,Y`.
    #[arg(long)]
    pub start: String,
    /// Goal, world metres: `X,Y`.
    #[arg(long)]
    pub goal: String,
    /// The platform whose footprint the map is inflated by.
    #[arg(long, default_value = "warthog")]
    pub platform: String,
    /// A TOML file of planner settings (`ftfoot plan --print-config` shows them all).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// `astar`, `rrt_star` or `trrt_star`; overrides the config's `kind`.
    #[arg(long)]
    pub planner: Option<String>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the planner settings as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Where path.csv, plan.json and plan.png go.
    #[arg(long, default_value = "runs/plan")]
    pub out: PathBuf,
}

fn point(spec: &str, flag: &str) -> Result<[f64; 2]> {
    let bad = || Error::Config(format!("--{flag} {spec:?}: expected X,Y in metres"));
    let (x, y) = spec.split_once(',').ok_or_else(bad)?;
    let v = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(bad)
    };
    Ok([v(x)?, v(y)?])
}

pub fn run_plan(a: &PlanArgs) -> Result<()> {
    let mut cfg: PlannerConfig = match &a.config {
        Some(path) => read_toml(path)?,
        None => PlannerConfig::default(),
    };
    if let Some(kind) = &a.planner {
        cfg.kind = toml::Value::String(kind.clone())
            .try_into::<PlannerKind>()
            .map_err(|_| {
                Error::Config(format!("--planner {kind:?}: astar, rrt_star or trrt_star"))
            })?;
    }
    if a.print_config {
        print!("{}", toml::to_string_pretty(&cfg)?);
        return Ok(());
    }
    let (start, goal) = (point(&a.start, "start")?, point(&a.goal, "goal")?);
    let platform = platform_named(&a.platform)?.platform();
    writable_folder(&a.out)?;
    let map = read_map(&a.map, &a.platform)?;
    let radius = clearance_radius(&platform, 0.0);
    let grid = BenchmarkConfig::default().priced(&map).inflate(radius);
    let planned = plan(&grid, start, goal, &cfg, a.seed)
        .map_err(|e| Error::Config(format!("no plan on {}: {e}", a.map.display())))?;
    let mut csv = String::from("x,y\n");
    for p in &planned.path {
        csv.push_str(&format!("{:.3},{:.3}\n", p[0], p[1]));
    }
    let write = |name: &str, text: &str| {
        let path = a.out.join(name);
        std::fs::write(&path, text).map_err(Error::io("write", path))
    };
    write("path.csv", &csv)?;
    let summary = serde_json::json!({
        "planner": cfg.kind, "seed": a.seed, "start": start, "goal": goal,
        "length_m": planned.length_m, "cost": planned.cost, "iterations": planned.iterations,
        "nodes": planned.nodes, "runtime_s": planned.runtime_s, "inflation_radius_m": radius,
    });
    write("plan.json", &serde_json::to_string_pretty(&summary)?)?;
    let title = format!(
        "{:?} plan, {:.1} m, {:.2} s",
        cfg.kind, planned.length_m, planned.runtime_s
    );
    let layers = [MapLayer::path("planned path", &planned.path, 0)];
    cost_map_figure(&a.out.join("plan.png"), &title, &map, &layers)?;
    println!(
        "{:?}: {:.1} m, cost {:.1}, {} iterations in {:.2} s; wrote {}",
        cfg.kind,
        planned.length_m,
        planned.cost,
        planned.iterations,
        planned.runtime_s,
        a.out.display()
    );
    Ok(())
}
