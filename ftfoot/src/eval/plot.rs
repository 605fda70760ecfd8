//! The precision-recall figure: every swept method as a curve and every single-threshold
//! method (baselines, the model at its operating point) as a marked point, on one pair of
//! labelled axes with a legend.

use std::path::Path;

use plotters::prelude::*;

use crate::plotting::{draw_png, PlotError, FAMILY};

/// A swept method: its (recall, precision) points in threshold order.
pub struct Curve<'a> {
    pub label: &'a str,
    pub points: Vec<(f64, f64)>,
}

/// A method scored at one threshold: its (recall, precision).
pub struct Marker<'a> {
    pub label: &'a str,
    pub point: (f64, f64),
}

const CURVE_COLOURS: [RGBColor; 6] = [
    RGBColor(200, 30, 30),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
    RGBColor(31, 31, 120),
];
const MARKER_COLOURS: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Draws `curves` and `markers` to `path`. Points outside [0, 1]² or not finite (a threshold
/// at which nothing is predicted traversable has no precision) are left out.
pub fn precision_recall_png(
    curves: &[Curve],
    markers: &[Marker],
    path: &Path,
) -> Result<(), PlotError> {
    let valid = |&(r, p): &(f64, f64)| (0.0..=1.0).contains(&r) && (0.0..=1.0).contains(&p);
    draw_png(path, (640, 560), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption("precision-recall of the traversable class", (FAMILY, 20))
            .margin(14)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(0f64..1f64, 0f64..1.02f64)?;
        chart
            .configure_mesh()
            .x_desc("recall")
            .y_desc("precision")
            .x_labels(11)
            .y_labels(11)
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 15))
            .draw()?;
        for (k, curve) in curves.iter().enumerate() {
            let colour = CURVE_COLOURS[k % CURVE_COLOURS.len()];
            let points: Vec<(f64, f64)> = curve.points.iter().copied().filter(valid).collect();
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(2)))?
                .label(curve.label)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                });
        }
        for (k, marker) in markers.iter().enumerate() {
            let colour = MARKER_COLOURS[k % MARKER_COLOURS.len()];
            let point = [marker.point].into_iter().filter(valid);
            chart
                .draw_series(point.map(|p| TriangleMarker::new(p, 7, colour.filled())))?
                .label(marker.label)
                .legend(move |(x, y)| TriangleMarker::new((x + 8, y), 6, colour.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FAMILY, 13))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()?;
        Ok::<(), Box<dyn std::error::Error + '_>>(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_and_markers_are_drawn_where_their_points_are() {
        let dir = std::env::temp_dir().join(format!("ftfoot-pr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("pr.png");
        let curve = Curve {
            label: "model",
            points: vec![(0.0, 0.0), (0.0, 1.0), (1.0, 0.0)],
        };
        let marker = Marker {
            label: "baseline",
            point: (0.9, 0.9),
        };
        precision_recall_png(&[curve], &[marker], &path).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        let colour_near = |rgb: [u8; 3], x0: u32, y0: u32, x1: u32, y1: u32| {
            (x0..x1).any(|x| (y0..y1).any(|y| img.get_pixel(x, y).0 == rgb))
        };
        // The model's red curve and the black baseline triangle, and the legend's text.
        let reds = img.pixels().filter(|p| p.0 == [200, 30, 30]).count();
        assert!(reds > 300, "{reds} red pixels");
        // The plotting area spans about x 70..626, y 50..515: (0.9, 0.9) is near the top right.
        assert!(
            colour_near([0, 0, 0], 540, 80, 600, 130),
            "no baseline marker near (0.9, 0.9)"
        );
        assert!(
            !colour_near([200, 30, 30], 300, 400, 340, 440),
            "no curve near (0.45, 0.15)"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
