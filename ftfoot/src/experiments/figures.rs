//! The figures of an experiment: precision-recall curves of every variant on one pair of axes
//! with the baselines as marked points (`eval::plot`), training curves from a run's log (each
//! loss term and the validation IoU per epoch), and the qualitative grid of testing frames
//! (`eval::figure`).

use std::path::Path;

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::eval::metrics::ThresholdSweep;
use crate::eval::plot::{precision_recall_png, Curve, Marker};
use crate::plotting::{draw_png, FAMILY};

/// The precision-recall curve of a run's `sweep.csv`.
pub fn read_sweep(path: &Path) -> Result<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).map_err(Error::io("read", path))?;
    let sweep = ThresholdSweep::from_csv(&text)
        .map_err(|e| Error::Config(format!("{}: {e}", path.display())))?;
    Ok(sweep.pr_points())
}

/// The PR figure of one testing world: `curves` (label, points), `markers` (label, (recall,
/// precision)).
pub fn pr_figure(
    curves: &[(String, Vec<(f64, f64)>)],
    markers: &[(String, (f64, f64))],
    path: &Path,
) -> Result<()> {
    let curves: Vec<Curve> = curves
        .iter()
        .map(|(label, points)| Curve {
            label,
            points: points.clone(),
        })
        .collect();
    let markers: Vec<Marker> = markers
        .iter()
        .map(|(label, point)| Marker {
            label,
            point: *point,
        })
        .collect();
    Ok(precision_recall_png(&curves, &markers, path)?)
}

/// One epoch of a run's log: the mean of each loss term and the validation metric.
#[derive(Clone, Debug, Default)]
pub struct EpochPoint {
    pub epoch: usize,
    /// L_ss, L_se, L_ce, L_sn, total.
    pub losses: [f64; 5],
    pub validation: Option<f64>,
    /// The prediction's spread across the validation frames (near 0: one map for all).
    pub prediction_std: Option<f64>,
}

pub const TERMS: [&str; 5] = ["ss", "se", "ce", "sn", "total"];

/// The epoch records of a `log.jsonl`.
pub fn read_epochs(path: &Path) -> Result<Vec<EpochPoint>> {
    let text = std::fs::read_to_string(path).map_err(Error::io("read", path))?;
    let mut out = Vec::new();
    for line in text.lines() {
        let Ok(r) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        if r["kind"] != "epoch" {
            continue;
        }
        let loss = &r["mean_loss"];
        out.push(EpochPoint {
            epoch: r["epoch"].as_u64().unwrap_or(0) as usize + 1,
            losses: TERMS.map(|t| loss[t].as_f64().unwrap_or(f64::NAN)),
            validation: r["value"].as_f64(),
            prediction_std: r["validation"]["prediction_std"].as_f64(),
        });
    }
    Ok(out)
}

const COLOURS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(0, 0, 0),
];

/// Two panels: each loss term per epoch, and the validation metric per epoch beside the
/// spread of the prediction across the validation frames.
pub fn training_figure(
    title: &str,
    epochs: &[EpochPoint],
    metric: &str,
    path: &Path,
) -> Result<()> {
    // Whole epochs on the x axis: an integer range gets integer ticks.
    let last = epochs.iter().map(|e| e.epoch).max().unwrap_or(1).max(2) as i32;
    let finite = |v: &f64| v.is_finite();
    let top = epochs
        .iter()
        .flat_map(|e| e.losses)
        .filter(finite)
        .fold(0.0f64, f64::max)
        * 1.1;
    draw_png(path, (1000, 420), |root| {
        let root = root.titled(title, (FAMILY, 18))?;
        let (left, right) = root.split_horizontally(520);
        let mut chart = ChartBuilder::on(&left)
            .caption("loss terms, mean per epoch", (FAMILY, 15))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(1i32..last, 0f64..top.max(1e-6))?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc("loss")
            .label_style((FAMILY, 12))
            .axis_desc_style((FAMILY, 14))
            .draw()?;
        for (k, term) in TERMS.iter().enumerate() {
            let colour = COLOURS[k];
            let points: Vec<(i32, f64)> = epochs
                .iter()
                .map(|e| (e.epoch as i32, e.losses[k]))
                .filter(|p| p.1.is_finite())
                .collect();
            let label = if *term == "total" {
                "total".to_string()
            } else {
                format!("L_{term}")
            };
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                });
            chart.draw_series(
                points
                    .into_iter()
                    .map(|p| Circle::new(p, 3, colour.filled())),
            )?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FAMILY, 12))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        let mut chart = ChartBuilder::on(&right)
            .caption("validation, per epoch", (FAMILY, 15))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(1i32..last, 0f64..1f64)?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc(format!("{metric}; prediction sd"))
            .label_style((FAMILY, 12))
            .axis_desc_style((FAMILY, 14))
            .draw()?;
        let values = |e: &EpochPoint, k: usize| [e.validation, e.prediction_std][k];
        let labels = [
            format!("validation {metric}"),
            "prediction sd across frames".into(),
        ];
        for (k, label) in labels.into_iter().enumerate() {
            let colour = COLOURS[k];
            let points: Vec<(i32, f64)> = epochs
                .iter()
                .filter_map(|e| values(e, k).map(|v| (e.epoch as i32, v)))
                .collect();
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                });
            chart.draw_series(
                points
                    .into_iter()
                    .map(|p| Circle::new(p, 4, colour.filled())),
            )?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FAMILY, 12))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
        Ok::<(), Box<dyn std::error::Error + '_>>(())
    })?;
    Ok(())
}
