//! The figures of an experiment: precision-recall curves of every variant on one pair of axes
//! with the baselines as marked points (`eval::plot`), training curves from a run's log (each
//! loss term and the validation IoU per epoch), and the qualitative grid of testing frames
//! (`eval::figure`).

use std::path::Path;

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::eval::metrics::ThresholdSweep;
use crate::eval::plot::{precision_recall_png, Curve, Marker};
use crate::plotting::{draw_png, Area, FAMILY};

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
    let losses = TERMS.iter().enumerate().map(|(k, term)| {
        let label = match *term {
            "total" => "total".to_string(),
            _ => format!("L_{term}"),
        };
        let points = epochs.iter().map(|e| (e.epoch as i32, e.losses[k]));
        (label, points.filter(|p| p.1.is_finite()).collect())
    });
    let validation = |value: fn(&EpochPoint) -> Option<f64>| -> Vec<(i32, f64)> {
        let points = epochs
            .iter()
            .filter_map(|e| value(e).map(|v| (e.epoch as i32, v)));
        points.collect()
    };
    let checks = [
        (format!("validation {metric}"), validation(|e| e.validation)),
        (
            "prediction sd across frames".to_string(),
            validation(|e| e.prediction_std),
        ),
    ];
    draw_png(path, (1000, 420), |root| {
        let root = root
            .titled(title, (FAMILY, 18))
            .map_err(|e| e.to_string())?;
        let (left, right) = root.split_horizontally(520);
        let panel = Panel {
            caption: "loss terms, mean per epoch",
            y_desc: "loss".into(),
            epochs: last,
            y_max: top.max(1e-6),
            legend: SeriesLabelPosition::UpperRight,
        };
        panel.draw(&left, losses.collect())?;
        let panel = Panel {
            caption: "validation, per epoch",
            y_desc: format!("{metric}; prediction sd"),
            y_max: 1.0,
            legend: SeriesLabelPosition::UpperLeft,
            ..panel
        };
        panel.draw(&right, checks.to_vec())
    })?;
    Ok(())
}

/// One panel of the training figure: a line with a dot per epoch for each series.
struct Panel {
    caption: &'static str,
    y_desc: String,
    epochs: i32,
    y_max: f64,
    legend: SeriesLabelPosition,
}

impl Panel {
    /// Plotters' errors borrow the backend; the figure only needs their message.
    fn draw(
        &self,
        area: &Area<'_>,
        series: Vec<(String, Vec<(i32, f64)>)>,
    ) -> std::result::Result<(), String> {
        self.try_draw(area, series).map_err(|e| e.to_string())
    }

    fn try_draw<'a>(
        &self,
        area: &Area<'a>,
        series: Vec<(String, Vec<(i32, f64)>)>,
    ) -> std::result::Result<(), Box<dyn std::error::Error + 'a>> {
        let mut chart = ChartBuilder::on(area)
            .caption(self.caption, (FAMILY, 15))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(1i32..self.epochs, 0f64..self.y_max)?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc(&self.y_desc)
            .label_style((FAMILY, 12))
            .axis_desc_style((FAMILY, 14))
            .draw()?;
        for (k, (label, points)) in series.into_iter().enumerate() {
            let colour = COLOURS[k];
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
            .position(self.legend.clone())
            .draw()?;
        Ok(())
    }
}
