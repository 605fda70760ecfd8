//! A figure of a few frames of a split, one row per frame, four panels per row: the RGB input,
//! the footprint (red over the RGB), the model's P(traversable) (black 0 to white 1) and the
//! ground truth (white traversable, black not, grey sky and void). Panels are separated by
//! white gaps; a header names the columns and each row's frame.

use std::path::Path;

use autograd::{Tape, Tensor};
use image::{Rgb, RgbImage};
use plotters::prelude::*;

use crate::data::{FrameSource, Sample};
use crate::error::Result;
use crate::eval::normalisation::Normalisation;
use crate::eval::run::traversable_probability;
use crate::model::FtFoot;
use crate::plotting::{draw_png, FAMILY};

const GAP: u32 = 4;

/// Writes the figure of `count` frames spread evenly over `split` to `path`, each predicted
/// with the batch-norm statistics `frame_statistics` selects (as they are scored); returns the
/// names of the frames shown, top to bottom.
pub fn frames_figure(
    model: &FtFoot<f32>,
    split: &dyn FrameSource,
    count: usize,
    frame_statistics: bool,
    path: &Path,
) -> Result<Vec<String>> {
    let n = split.len();
    let picks: Vec<usize> = (0..count.min(n))
        .map(|k| (2 * k + 1) * n / (2 * count))
        .collect();
    let normalisation = Normalisation::new(model);
    normalisation.by_frame(frame_statistics)?;
    let tape = Tape::<f32>::new();
    let _no_grad = tape.no_grad();
    let mut rows = Vec::new();
    for &i in &picks {
        let s = split.load_sample(i, false, 0)?;
        let rgbd = Tensor::from_vec(s.rgbd.clone(), &[1, 4, s.height, s.width])?;
        let p = traversable_probability(&model.forward(&tape, &rgbd)?.trav, (s.height, s.width))?;
        rows.push((s, p));
    }
    drop(normalisation);
    let Some((first, _)) = rows.first() else {
        return Ok(Vec::new());
    };
    let (w, h) = (first.width as u32, first.height as u32);
    let mut fig = RgbImage::from_pixel(
        4 * w + 3 * GAP,
        rows.len() as u32 * (h + GAP) - GAP,
        Rgb([255, 255, 255]),
    );
    for (r, (s, p)) in rows.iter().enumerate() {
        if (s.width as u32, s.height as u32) != (w, h) {
            continue;
        }
        let y0 = r as u32 * (h + GAP);
        for x in 0..w {
            for y in 0..h {
                let i = (y * w + x) as usize;
                let rgb = pixel_rgb(s, i);
                let foot = s.footprint.as_ref().is_some_and(|f| f[i] > 0);
                let panels = [
                    rgb,
                    if foot {
                        [230, 30, 30]
                    } else {
                        rgb.map(|c| c / 2)
                    },
                    [(p[i].clamp(0.0, 1.0) * 255.0) as u8; 3],
                    truth_colour(s, i),
                ];
                for (k, colour) in panels.into_iter().enumerate() {
                    fig.put_pixel(k as u32 * (w + GAP) + x, y0 + y, Rgb(colour));
                }
            }
        }
    }
    let names: Vec<String> = rows.into_iter().map(|(s, _)| s.name).collect();
    titled(&fig, w, h, &names, path)?;
    Ok(names)
}

/// Height of the title band above the panels, pixels.
pub const HEADER: u32 = 26;
const COLUMNS: [&str; 4] = [
    "RGB input",
    "footprint (red)",
    "P(traversable), black 0 to white 1",
    "truth: white yes, black no, grey sky",
];

const SHORT_COLUMNS: [&str; 4] = ["RGB", "footprint", "P(trav.)", "truth"];

/// The mosaic under a header of column titles, each row's frame name in its first panel.
fn titled(mosaic: &RgbImage, w: u32, h: u32, names: &[String], path: &Path) -> Result<()> {
    let (fw, fh) = mosaic.dimensions();
    draw_png(path, (fw, fh + HEADER), |root| {
        let image = BitMapElement::with_owned_buffer((0, HEADER as i32), (fw, fh), mosaic.to_vec());
        if let Some(image) = image {
            root.draw(&image)?;
        }
        let size = (w / 16).clamp(10, 16) as f64;
        let text = TextStyle::from((FAMILY, size)).color(&BLACK);
        // Panels too narrow for the full titles (small test sizes) get the short ones.
        let titles = if w >= 200 { COLUMNS } else { SHORT_COLUMNS };
        for (k, title) in titles.iter().enumerate() {
            root.draw_text(title, &text, ((k as u32 * (w + GAP) + 4) as i32, 6))?;
        }
        let label = TextStyle::from((FAMILY, size)).color(&WHITE);
        for (r, name) in names.iter().enumerate() {
            let y = HEADER + r as u32 * (h + GAP) + 4;
            root.draw_text(name, &label, (4, y as i32))?;
        }
        Ok::<(), Box<dyn std::error::Error + '_>>(())
    })?;
    Ok(())
}

fn pixel_rgb(s: &Sample, i: usize) -> [u8; 3] {
    let plane = s.height * s.width;
    [0, 1, 2].map(|c| (s.rgbd[c * plane + i] * 256.0).clamp(0.0, 255.0) as u8)
}

/// Ground truth at sample pixel `i` (nearest pixel of the full-size truth).
fn truth_colour(s: &Sample, i: usize) -> [u8; 3] {
    let Some(t) = &s.freespace else {
        return [255, 0, 255];
    };
    let (r, c) = (i / s.width, i % s.width);
    let (tr, tc) = (r * t.height / s.height, c * t.width / s.width);
    let k = tr * t.width + tc;
    let ground = s.ground_region.as_ref().is_none_or(|g| g.data[k] > 0);
    match (ground, t.data[k] > 0) {
        (false, _) => [128, 128, 128],
        (true, true) => [255, 255, 255],
        (true, false) => [0, 0, 0],
    }
}
