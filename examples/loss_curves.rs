//! One loss term of several training runs on one set of axes, against reference levels: the
//! figure of docs/world.md, "What footprints reward".
//!
//! Each run's `log.jsonl` (written by `ftfoot train`) gives the term per step; the figure draws
//! its mean over a sliding window of steps. A reference level is a horizontal dashed line
//! (for L_ce: what the best constant prediction, or the position-only optimum of
//! `examples/footprint_prior`, reaches).
//!
//! Run: `cargo run --release --example loss_curves -- <out.png> <term> <window>
//! run:<label>=<log.jsonl>... level:<label>=<value>...`

use std::path::Path;

use ftfoot::plotting::{draw_png, FAMILY};
use plotters::prelude::*;

type Error = Box<dyn std::error::Error>;

/// The term's value at every step of a training log, in order.
fn read_term(path: &Path, term: &str) -> Result<Vec<f64>, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut values = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let record: serde_json::Value = serde_json::from_str(line)
            .map_err(|e| format!("{} line {}: {e}", path.display(), n + 1))?;
        if record["kind"] == "step" {
            let v = record["loss"][term]
                .as_f64()
                .ok_or_else(|| format!("{} line {}: no loss term {term}", path.display(), n + 1))?;
            values.push(v);
        }
    }
    if values.is_empty() {
        return Err(format!("{}: no training step", path.display()).into());
    }
    Ok(values)
}

/// The mean of each full window of `w` consecutive values, at the window's last step.
fn sliding_mean(values: &[f64], w: usize) -> Vec<(f64, f64)> {
    values
        .windows(w.max(1))
        .enumerate()
        .map(|(i, win)| {
            (
                (i + win.len()) as f64,
                win.iter().sum::<f64>() / win.len() as f64,
            )
        })
        .collect()
}

fn split_label(arg: &str, prefix: &str) -> Option<(String, String)> {
    let (label, value) = arg.strip_prefix(prefix)?.split_once('=')?;
    Some((label.to_string(), value.to_string()))
}

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: loss_curves <out.png> <term> <window> run:<label>=<log.jsonl>... \
                 level:<label>=<value>...";
    if args.len() < 5 {
        return Err(usage.into());
    }
    let (out, term) = (Path::new(&args[1]), args[2].as_str());
    let window: usize = args[3].parse().map_err(|_| usage)?;
    let (mut runs, mut levels) = (Vec::new(), Vec::new());
    for arg in &args[4..] {
        if let Some((label, path)) = split_label(arg, "run:") {
            runs.push((
                label,
                sliding_mean(&read_term(Path::new(&path), term)?, window),
            ));
        } else if let Some((label, value)) = split_label(arg, "level:") {
            levels.push((label, value.parse::<f64>().map_err(|_| usage)?));
        } else {
            return Err(format!("{arg}: neither run:... nor level:...; {usage}").into());
        }
    }
    let steps = runs
        .iter()
        .flat_map(|(_, s)| s.last().map(|p| p.0))
        .fold(1.0, f64::max);
    let all = runs.iter().flat_map(|(_, s)| s.iter().map(|p| p.1));
    let top = all.chain(levels.iter().map(|l| l.1)).fold(0.0, f64::max) * 1.1;
    let palette = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    draw_png(out, (760, 420), |root| -> Result<(), String> {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("L_{term} per training step (mean over {window} steps)"),
                (FAMILY, 16),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(0.0..steps, 0.0..top)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("training step")
            .y_desc(format!("L_{term}"))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .label_style((FAMILY, 12))
            .draw()
            .map_err(|x| e(&x))?;
        for (i, (label, series)) in runs.iter().enumerate() {
            let colour = palette[i % palette.len()];
            chart
                .draw_series(LineSeries::new(
                    series.iter().copied(),
                    colour.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour));
        }
        for (i, (label, value)) in levels.iter().enumerate() {
            let colour = palette[(runs.len() + i) % palette.len()];
            let dashes = (0..(steps as i64 / 20).max(1)).map(|k| {
                let x = k as f64 * 20.0;
                PathElement::new([(x, *value), ((x + 10.0).min(steps), *value)], colour)
            });
            chart
                .draw_series(dashes)
                .map_err(|x| e(&x))?
                .label(format!("{label}: {value:.3}"))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 8, y)], colour));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 12))
            .draw()
            .map_err(|x| e(&x))?;
        Ok(())
    })?;
    println!("wrote {}", out.display());
    Ok(())
}
