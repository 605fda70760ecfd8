//! Experiment 5: the planning benchmark ([`crate::planning::benchmark`]) on one testing world
//! for every variant's `model_best` at each seed, beside the geometry, footprint and truth
//! maps, and its table over seeds (SR, CTE and HD per route as mean ± sd).
//!
//! `<experiment>/planning/seed<k>/` holds one seed's benchmark as `ftfoot
//! benchmark-planning` writes it (table.md, table.csv, results.json, route figures) and
//! `rows.json`, the rows the table over seeds is read from; a seed with `rows.json` is not run
//! again. The baselines do not depend on the model's seed (the planner's seeds are the
//! benchmark's own), so they are benchmarked with the first seed only.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;

use crate::error::{Error, Result};
use crate::experiments::aggregate::Spread;
use crate::experiments::runs::RunDir;
use crate::experiments::spec::ExperimentSpec;
use crate::planning::benchmark::{methods_in_order, run, table_head, BenchmarkConfig, Row};
use crate::planning::report::{rows, write_outputs};
use crate::planning::views::{Method, WorldFrames};
use crate::planning::world_truth::WorldTruth;
use crate::world::PlatformKind;

/// Where one seed's benchmark goes.
fn seed_dir(dir: &Path, seed: u64) -> PathBuf {
    dir.join("planning").join(format!("seed{seed}"))
}

/// Benchmarks seed `seed`'s models on the testing split of `world` (skipped when its rows
/// exist); `with_baselines` adds the geometry, footprint and truth maps.
#[allow(clippy::too_many_arguments)]
pub fn benchmark_seed(
    spec: &ExperimentSpec,
    cfg: &BenchmarkConfig,
    runs: &Path,
    seed: u64,
    with_baselines: bool,
    world: &Path,
    platform: PlatformKind,
    dir: &Path,
) -> Result<bool> {
    let out = seed_dir(dir, seed);
    let done = out.join("rows.json");
    if done.exists() {
        return Ok(false);
    }
    std::fs::create_dir_all(&out).map_err(Error::io("create", &out))?;
    let mut methods = Vec::new();
    let mut trained = None;
    for v in &spec.variants {
        let best = RunDir::new(runs, &v.name, seed)
            .train_dir()
            .join("model_best.safetensors");
        let (method, data) = Method::from_checkpoint(&best, Some(&v.name))?;
        trained.get_or_insert(data);
        methods.push(method);
    }
    if with_baselines {
        methods.extend(Method::baselines(platform));
    }
    let frames = WorldFrames::open(world, "testing", trained.as_ref())?;
    let truth = WorldTruth::read(&frames.extras, platform.name())?;
    let route_runs = run(
        &frames,
        &methods,
        &truth,
        &platform.platform(),
        cfg,
        &ProgressBar::hidden(),
        |r| {
            for row in r.results.iter().map(|res| res.row()) {
                eprintln!(
                    "  planning seed {seed} route {} {}: SR {:.2} ({}/{} paths)",
                    row.route, row.method, row.success_rate, row.paths_found, row.paths
                );
            }
        },
    )?;
    write_outputs(&out, &route_runs, &truth)?;
    let text = serde_json::to_string_pretty(&rows(&route_runs))?;
    std::fs::write(&done, text).map_err(Error::io("write", &done))?;
    Ok(true)
}

/// The rows every benchmarked seed wrote.
pub fn read_rows(dir: &Path, seeds: &[u64]) -> Vec<Row> {
    seeds
        .iter()
        .filter_map(|&s| std::fs::read_to_string(seed_dir(dir, s).join("rows.json")).ok())
        .filter_map(|text| serde_json::from_str::<Vec<Row>>(&text).ok())
        .flatten()
        .collect()
}

/// The table over seeds in the paper's layout: per method, SR (with the share of the path
/// driven), CTE and HD of each route as mean ± sd over the seeds that benchmarked it (a
/// not-found path counts as failed trials that drove nothing; CTE and HD are over the found
/// paths), and the paths found of all asked.
pub fn markdown(rows: &[Row], routes: usize) -> String {
    let mut s = table_head("method (seeds)", routes, &["paths found", "plan s"]);
    for m in methods_in_order(rows) {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.method == m).collect();
        let seeds = mine.iter().filter(|r| r.route == 1).count();
        s.push_str(&format!("| {m} ({seeds}) |"));
        for k in 1..=routes {
            let at: Vec<&&Row> = mine.iter().filter(|r| r.route == k).collect();
            let spread = |f: &dyn Fn(&Row) -> Option<f64>| {
                let v: Vec<f64> = at.iter().filter_map(|r| f(r)).collect();
                Spread::of(&v).show()
            };
            s.push_str(&format!(
                " {} (driven {}) | {} | {} |",
                spread(&|r| Some(r.success_rate)),
                spread(&|r| Some(r.completion)),
                spread(&|r| r.cte_m),
                spread(&|r| r.hd_m)
            ));
        }
        let found: usize = mine.iter().map(|r| r.paths_found).sum();
        let asked: usize = mine.iter().map(|r| r.paths).sum();
        let plan_s: Vec<f64> = mine.iter().filter_map(|r| r.plan_seconds).collect();
        s.push_str(&format!(
            " {found}/{asked} | {} |\n",
            Spread::of(&plan_s).show()
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, route: usize, sr: f64, hd: Option<f64>) -> Row {
        Row {
            method: method.into(),
            route,
            paths_found: usize::from(hd.is_some()) * 10,
            paths: 10,
            success_rate: sr,
            completion: if hd.is_some() { sr.max(0.25) } else { 0.0 },
            cte_m: hd.map(|h| h / 4.0),
            hd_m: hd,
            plan_seconds: hd.map(|_| 0.5),
            method_ms_per_frame: 1.0,
            map_ms_per_frame: 2.0,
            plan_failures: String::new(),
        }
    }

    #[test]
    fn the_table_over_seeds_shows_each_routes_spread() {
        let rows = [
            row("GFL4", 1, 1.0, Some(2.0)),
            row("GFL4", 2, 0.5, Some(4.0)),
            row("GFL4", 1, 0.8, Some(4.0)),
            row("GFL4", 2, 0.0, None),
            row("footprint", 1, 0.0, None),
            row("footprint", 2, 0.0, None),
        ];
        let md = markdown(&rows, 2);
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines.len(), 4, "{md}");
        assert_eq!(
            lines[2],
            "| GFL4 (2) | 0.900 ± 0.141 (driven 0.900 ± 0.141) | 0.750 ± 0.354 | 3.000 ± 1.414 | 0.250 ± 0.354 (driven 0.250 ± 0.354) | 1.000 | 4.000 | 30/40 | 0.500 ± 0.000 |"
        );
        assert_eq!(
            lines[3],
            "| footprint (1) | 0.000 (driven 0.000) | n/a | n/a | 0.000 (driven 0.000) | n/a | n/a | 0/20 | n/a |"
        );
    }
}
