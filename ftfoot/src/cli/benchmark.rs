//! `ftfoot benchmark-planning`: the paper's planning table on a procedural split, for every
//! checkpoint given beside the geometry baseline, the footprint mask and the ground truth.

use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use super::planning::{method_for, platform_named, MethodArg};
use super::writable_folder;
use crate::error::{Error, Result};
use crate::planning::benchmark::{csv, markdown, run, BenchmarkConfig, RouteRun, Row};
use crate::planning::figure::{cost_map_figure, MapLayer};
use crate::planning::views::{Method, WorldFrames};
use crate::planning::world_truth::WorldTruth;
use crate::train::config::read_toml;

#[derive(Args)]
pub struct BenchmarkArgs {
    /// A procedural world root in the ORFD layout.
    #[arg(long)]
    pub data: Option<PathBuf>,
    #[arg(long, default_value = "testing")]
    pub split: String,
    /// A trained checkpoint to benchmark (repeatable), as PATH or NAME=PATH.
    #[arg(long)]
    pub checkpoint: Vec<String>,
    /// The platform whose vehicle drives and whose truth judges.
    #[arg(long, default_value = "warthog")]
    pub platform: String,
    /// A TOML file of benchmark settings (`--print-config` shows them all).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// 2 paths per route and 5 trials per path: the whole pipeline in a few minutes.
    #[arg(long)]
    pub quick: bool,
    /// Print the settings as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Where table.md, table.csv, results.json and the route figures go.
    #[arg(long, default_value = "runs/benchmark")]
    pub out: PathBuf,
}

/// `PATH` or `NAME=PATH`.
fn named_checkpoint(spec: &str) -> (Option<&str>, &Path) {
    match spec.split_once('=') {
        Some((name, path)) if !name.is_empty() && !Path::new(spec).exists() => {
            (Some(name), Path::new(path))
        }
        _ => (None, Path::new(spec)),
    }
}

pub fn run_benchmark(a: &BenchmarkArgs) -> Result<()> {
    let mut cfg: BenchmarkConfig = match &a.config {
        Some(path) => read_toml(path)?,
        None => BenchmarkConfig::default(),
    };
    if a.quick {
        cfg.paths_per_route = cfg.paths_per_route.min(2);
        cfg.trials_per_path = cfg.trials_per_path.min(5);
    }
    if a.print_config {
        print!("{}", toml::to_string_pretty(&cfg)?);
        return Ok(());
    }
    cfg.validate()?;
    let data = a
        .data
        .as_ref()
        .ok_or_else(|| Error::Config("--data (a procedural world root) is required".into()))?;
    let platform = platform_named(&a.platform)?;
    writable_folder(&a.out)?;
    let mut methods = Vec::new();
    let mut trained = None;
    for spec in &a.checkpoint {
        let (name, path) = named_checkpoint(spec);
        let (mut method, data_cfg) = method_for(MethodArg::Model, Some(path), platform)?;
        if let (Some(n), Method::Model { name, .. }) = (name, &mut method) {
            *name = n.to_string();
        }
        let data_cfg = data_cfg.expect("a model comes with its data config");
        match &trained {
            None => trained = Some(data_cfg),
            Some(first) if (first.height, first.width) != (data_cfg.height, data_cfg.width) => {
                return Err(Error::Config(format!(
                    "{} was trained at {}x{}, the first checkpoint at {}x{}: benchmark models of one size",
                    path.display(),
                    data_cfg.height,
                    data_cfg.width,
                    first.height,
                    first.width
                )))
            }
            Some(_) => {}
        }
        methods.push(method);
    }
    for arg in [MethodArg::Geometry, MethodArg::Footprint, MethodArg::Truth] {
        methods.push(method_for(arg, None, platform)?.0);
    }
    let world = WorldFrames::open(data, &a.split, trained.as_ref())?;
    let truth = WorldTruth::read(&world.extras, platform.name())?;
    let config_path = a.out.join("config.toml");
    std::fs::write(&config_path, toml::to_string_pretty(&cfg)?)
        .map_err(Error::io("write", &config_path))?;

    let bar = ProgressBar::new((world.len() * methods.len()) as u64);
    bar.set_style(ProgressStyle::with_template(
        "{msg} [{bar:30}] {pos}/{len} frame views, {elapsed} elapsed, {eta} left",
    )?);
    bar.set_message("maps");
    let t0 = std::time::Instant::now();
    let mut rows: Vec<Row> = Vec::new();
    let mut figure_error = None;
    let runs = run(
        &world,
        &methods,
        &truth,
        &platform.platform(),
        &cfg,
        &bar,
        |r: &RouteRun| {
            for result in &r.results {
                let row = result.row();
                bar.println(format!(
                    "route {} {:<14} SR {:.2} ({}/{} paths)  CTE {}  HD {}  {}",
                    row.route,
                    row.method,
                    row.success_rate,
                    row.paths_found,
                    row.paths,
                    row.cte_m.map_or("-".into(), |v| format!("{v:.2} m")),
                    row.hd_m.map_or("-".into(), |v| format!("{v:.2} m")),
                    row.plan_failures
                ));
                rows.push(row);
            }
            if let Err(e) = route_figures(&a.out, r, &truth) {
                figure_error.get_or_insert(e);
            }
        },
    )?;
    bar.finish_and_clear();
    if let Some(e) = figure_error {
        return Err(e);
    }
    let write = |name: &str, text: &str| {
        let path = a.out.join(name);
        std::fs::write(&path, text).map_err(Error::io("write", path))
    };
    let table = markdown(&rows, cfg.routes);
    write("table.md", &table)?;
    write("table.csv", &csv(&rows))?;
    let detail: Vec<_> = runs
        .iter()
        .flat_map(|r| {
            r.results.iter().map(|res| {
                serde_json::json!({
                    "route": res.route, "method": res.method, "frames": [r.route.frames.start, r.route.frames.end],
                    "start": r.route.start(), "goal": r.route.goal(), "seen_fraction": res.seen_fraction,
                    "row": res.row(),
                    "plans": res.plans.iter().map(|p| serde_json::json!({
                        "length_m": p.plan.length_m, "cost": p.plan.cost, "runtime_s": p.plan.runtime_s,
                        "hausdorff_m": p.hausdorff_m, "trials": p.trials,
                    })).collect::<Vec<_>>(),
                })
            })
        })
        .collect();
    write("results.json", &serde_json::to_string_pretty(&detail)?)?;
    println!("{table}");
    println!(
        "{} routes x {} methods in {:.0} s; wrote {}",
        cfg.routes,
        methods.len(),
        t0.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(())
}

/// `route_<k>.png`: the truth map under every method's first path and the driven route;
/// `maps/route_<k>_<method>.png`: each method's own map under all its paths.
fn route_figures(out: &Path, r: &RouteRun, truth: &WorldTruth) -> Result<()> {
    let k = r.route.index + 1;
    let Some((_, first_map)) = r.maps.first() else {
        return Ok(());
    };
    let (lo, hi) = first_map.frame.bounds();
    let background = truth.cost.crop(lo, hi);
    let mut layers = vec![MapLayer::route("driven route", &r.route.driven)];
    for (m, result) in r.results.iter().enumerate() {
        if let Some(p) = result.plans.first() {
            layers.push(MapLayer::path(&result.method, &p.plan.path, m));
        }
    }
    let title = format!("route {k}: the true cost map, one path per method");
    cost_map_figure(
        &out.join(format!("route_{k}.png")),
        &title,
        &background,
        &layers,
    )?;
    let maps = out.join("maps");
    std::fs::create_dir_all(&maps).map_err(Error::io("create", &maps))?;
    for ((name, map), result) in r.maps.iter().zip(&r.results) {
        let mut layers = vec![MapLayer::route("driven route", &r.route.driven)];
        for (j, p) in result.plans.iter().enumerate() {
            let label = if j == 0 { "planned paths" } else { "" };
            layers.push(MapLayer::path(label, &p.plan.path, 0));
        }
        let file = format!("route_{k}_{}.png", name.replace(' ', "_").to_lowercase());
        let title = format!("route {k}: {name} cost map and its paths");
        cost_map_figure(&maps.join(file), &title, map, &layers)?;
    }
    Ok(())
}
