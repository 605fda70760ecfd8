//! Figures with axes, labels and legends: `plotters` drawing into an RGB buffer that is
//! written as PNG through `formats::image`, with a font shipped in the crate (a subset of
//! DejaVu Sans, `assets/fonts/`) so that no system font is needed.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::formats::image::write_rgb_png;
use crate::formats::FormatError;

const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans-subset.ttf");

/// The family every figure's text uses.
pub const FAMILY: &str = "sans-serif";

/// A figure that could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot draw {}: {message}", path.display())]
    Draw {
        path: std::path::PathBuf,
        message: String,
    },
    #[error(transparent)]
    Write(#[from] FormatError),
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in and known good; a failure would be a broken build.
        if plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_err() {
            panic!("the bundled font does not parse");
        }
    });
}

/// The drawing area of a `width x height` figure.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Draws a white `width x height` figure with `draw` and writes it to `path` as PNG.
pub fn draw_png<E: std::fmt::Debug>(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&Area) -> Result<(), E>,
) -> Result<(), PlotError> {
    register_font();
    let mut rgb = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        let failed = |message: String| PlotError::Draw {
            path: path.to_path_buf(),
            message,
        };
        root.fill(&WHITE).map_err(|e| failed(format!("{e:?}")))?;
        draw(&root).map_err(|e| failed(format!("{e:?}")))?;
        root.present().map_err(|e| failed(format!("{e:?}")))?;
    }
    Ok(write_rgb_png(path, &rgb, width, height)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_figure_with_text_is_written() {
        let dir = std::env::temp_dir().join(format!("ftfoot-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.png");
        draw_png(&path, (200, 120), |root| {
            let mut chart = ChartBuilder::on(root)
                .caption("a title", (FAMILY, 16))
                .margin(5)
                .x_label_area_size(20)
                .y_label_area_size(30)
                .build_cartesian_2d(0f64..1f64, 0f64..1f64)?;
            chart.configure_mesh().x_desc("x").y_desc("y").draw()?;
            chart.draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], &RED))?;
            Ok::<(), Box<dyn std::error::Error>>(())
        })
        .unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (200, 120));
        // Text and axes drew dark pixels; the line drew red ones.
        let dark = img.pixels().filter(|p| p.0.iter().all(|&v| v < 80)).count();
        let red = img.pixels().filter(|p| p.0[0] > 200 && p.0[1] < 60).count();
        assert!(dark > 100 && red > 50, "dark {dark}, red {red}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
