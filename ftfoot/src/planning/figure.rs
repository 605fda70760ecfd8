//! The figure of a cost map: the map north up with metre axes (the scale), unknown cells in
//! their own colour, and paths drawn over it with a legend, each path with crosses where its
//! trials touched forbidden ground.

use std::path::Path;

use plotters::prelude::*;

use super::grid::CostGrid;
use crate::plotting::{draw_png, PlotError, FAMILY};

/// A polyline over the map, with crosses at `marks`.
pub struct MapLayer<'a> {
    pub label: String,
    pub points: &'a [[f64; 2]],
    pub marks: Vec<[f64; 2]>,
    pub colour: RGBColor,
    pub width: u32,
}

impl<'a> MapLayer<'a> {
    /// The driven route: a thick black line.
    pub fn route(label: &str, points: &'a [[f64; 2]]) -> Self {
        MapLayer {
            label: label.into(),
            points,
            marks: Vec::new(),
            colour: BLACK,
            width: 3,
        }
    }

    /// A planned path in the `k`-th colour of the palette.
    pub fn path(label: &str, points: &'a [[f64; 2]], k: usize) -> Self {
        MapLayer {
            label: label.into(),
            points,
            marks: Vec::new(),
            colour: PALETTE[k % PALETTE.len()],
            width: 2,
        }
    }

    /// The same layer with crosses at `marks` (where its trials failed).
    pub fn with_marks(self, marks: Vec<[f64; 2]>) -> Self {
        MapLayer { marks, ..self }
    }
}

/// Distinct colours that read on green-to-red ground.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(148, 0, 211),
    RGBColor(255, 255, 255),
    RGBColor(0, 200, 255),
    RGBColor(255, 140, 0),
    RGBColor(255, 0, 255),
];

const UNKNOWN: RGBColor = RGBColor(150, 150, 150);

/// Cost 0 green, 0.5 yellow, 1 dark red.
fn cost_colour(c: f32) -> RGBColor {
    if c.is_nan() {
        return UNKNOWN;
    }
    let c = c.clamp(0.0, 1.0) as f64;
    let mix = |a: f64, b: f64, t: f64| (a + (b - a) * t).round() as u8;
    if c < 0.5 {
        let t = c / 0.5;
        RGBColor(
            mix(40.0, 240.0, t),
            mix(170.0, 220.0, t),
            mix(60.0, 60.0, t),
        )
    } else {
        let t = (c - 0.5) / 0.5;
        RGBColor(
            mix(240.0, 140.0, t),
            mix(220.0, 20.0, t),
            mix(60.0, 20.0, t),
        )
    }
}

/// Draws `map` with `layers` over it to `path`.
pub fn cost_map_figure(
    path: &Path,
    title: &str,
    map: &CostGrid,
    layers: &[MapLayer],
) -> Result<(), PlotError> {
    let (lo, hi) = map.frame.bounds();
    let half = 0.5 * map.frame.cell;
    let (x0, x1, y0, y1) = (lo[0] - half, hi[0] + half, lo[1] - half, hi[1] + half);
    let plot_w = 820u32;
    let plot_h = ((plot_w as f64) * (y1 - y0) / (x1 - x0).max(1e-9)).clamp(200.0, 1400.0) as u32;
    draw_png(path, (plot_w + 110, plot_h + 100), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_desc("east (m)")
            .y_desc("north (m)")
            .label_style((FAMILY, 13))
            .draw()?;
        let (w, h) = chart.plotting_area().dim_in_pixel();
        let mut rgb = Vec::with_capacity((w * h * 3) as usize);
        for py in 0..h {
            let y = y1 - (py as f64 + 0.5) / h as f64 * (y1 - y0);
            for px in 0..w {
                let x = x0 + (px as f64 + 0.5) / w as f64 * (x1 - x0);
                let c = cost_colour(map.at(x, y).unwrap_or(f32::NAN));
                rgb.extend([c.0, c.1, c.2]);
            }
        }
        if let Some(image) = BitMapElement::with_owned_buffer((x0, y1), (w, h), rgb) {
            chart.draw_series(std::iter::once(image))?;
        }
        let swatches = [
            ("passable (cost 0)", cost_colour(0.0)),
            ("cost 0.5", cost_colour(0.5)),
            ("blocked (cost 1)", cost_colour(1.0)),
            ("unknown", UNKNOWN),
        ];
        for (label, colour) in swatches {
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                .label(label)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                });
        }
        for layer in layers {
            let colour = layer.colour;
            let style = colour.stroke_width(layer.width);
            let points = layer.points.iter().map(|p| (p[0], p[1]));
            let series = chart.draw_series(LineSeries::new(points, style))?;
            if !layer.label.is_empty() {
                series.label(layer.label.as_str()).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 14, y)], colour.stroke_width(3))
                });
            }
            let crosses = layer
                .marks
                .iter()
                .map(|p| Cross::new((p[0], p[1]), 5, colour.stroke_width(2)));
            chart.draw_series(crosses)?;
        }
        if layers.iter().any(|l| !l.marks.is_empty()) {
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                .label("x: a trial touched forbidden ground")
                .legend(|(x, y)| Cross::new((x + 7, y), 5, BLACK.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        Ok::<(), Box<dyn std::error::Error + '_>>(())
    })
}
