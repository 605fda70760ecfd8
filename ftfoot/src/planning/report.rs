//! What a planning benchmark writes into its folder: `table.md` and `table.csv` (the paper's
//! layout), `results.json` (every plan with its trials), and per route `route_<k>.png` (the
//! true cost map under every method's first path) and `maps/route_<k>_<method>.png` (each
//! method's own map under all its paths), with a cross wherever a trial touched forbidden
//! ground. The command line and the experiments share it.

use std::path::Path;

use super::benchmark::{csv, markdown, RouteRun, Row};
use super::figure::{cost_map_figure, MapLayer};
use super::world_truth::WorldTruth;
use crate::error::{Error, Result};

/// Every route's rows, in route then method order.
pub fn rows(runs: &[RouteRun]) -> Vec<Row> {
    runs.iter()
        .flat_map(|r| r.results.iter().map(|res| res.row()))
        .collect()
}

/// Writes the tables, `results.json` and every route's figures into `out`; returns the
/// Markdown table.
pub fn write_outputs(out: &Path, runs: &[RouteRun], truth: &WorldTruth) -> Result<String> {
    for r in runs {
        route_figures(out, r, truth)?;
    }
    let write = |name: &str, text: &str| {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(Error::io("write", path))
    };
    let rows = rows(runs);
    let table = markdown(&rows, runs.len());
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
    Ok(table)
}

/// `route_<k>.png` and `maps/route_<k>_<method>.png` for route `r`.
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
            let path = MapLayer::path(&result.method, &p.plan.path, m);
            layers.push(path.with_marks(p.trials.contacts.clone()));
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
            let path = MapLayer::path(label, &p.plan.path, 0);
            layers.push(path.with_marks(p.trials.contacts.clone()));
        }
        let file = format!("route_{k}_{}.png", name.replace(' ', "_").to_lowercase());
        let title = format!("route {k}: {name} cost map and its paths");
        cost_map_figure(&maps.join(file), &title, map, &layers)?;
    }
    Ok(())
}
