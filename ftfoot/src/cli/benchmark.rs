//! `ftfoot benchmark-planning`: the paper's planning table on a procedural split, for every
//! checkpoint given beside the geometry baseline, the footprint mask and the ground truth.

use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use super::planning::platform_named;
use super::writable_folder;
use crate::error::{Error, Result};
use crate::planning::benchmark::{run, BenchmarkConfig, RouteRun};
use crate::planning::report::write_outputs;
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
        let (method, data_cfg) = Method::from_checkpoint(path, name)?;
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
    methods.extend(Method::baselines(platform));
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
                    "route {} {:<14} SR {:.2} ({}/{} paths, {:.0} % driven)  CTE {}  HD {}  {}",
                    row.route,
                    row.method,
                    row.success_rate,
                    row.paths_found,
                    row.paths,
                    100.0 * row.completion,
                    row.cte_m.map_or("-".into(), |v| format!("{v:.2} m")),
                    row.hd_m.map_or("-".into(), |v| format!("{v:.2} m")),
                    row.plan_failures
                ));
            }
        },
    )?;
    bar.finish_and_clear();
    let table = write_outputs(&a.out, &runs, &truth)?;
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
