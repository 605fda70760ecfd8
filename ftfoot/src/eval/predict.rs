//! Prediction to images: per frame, P(traversable) as a grey PNG at the sample's size and an
//! overlay on the RGB input (green where traversable), with the model's forward time.

use std::path::Path;
use std::time::Instant;

use autograd::{Tape, Tensor};
use image::{GrayImage, Luma, Rgb, RgbImage};

use crate::data::{FrameSource, Sample};
use crate::error::{Error, Result};
use crate::eval::normalisation::Normalisation;
use crate::eval::run::traversable_probability;
use crate::model::FtFoot;

pub struct PredictSummary {
    pub frames: usize,
    /// Median forward time per frame in milliseconds, after one warm-up frame.
    pub median_forward_ms: f64,
}

/// Writes `<out>/<frame>_trav.png` and `<out>/<frame>_overlay.png` for every frame of `split`
/// (at most `max_frames` if non-zero), with the batch-norm statistics `frame_statistics`
/// selects.
pub fn predict_to_pngs(
    model: &FtFoot<f32>,
    split: &dyn FrameSource,
    out: &Path,
    max_frames: usize,
    frame_statistics: bool,
) -> Result<PredictSummary> {
    std::fs::create_dir_all(out).map_err(Error::io("create", out))?;
    let normalisation = Normalisation::new(model);
    normalisation.by_frame(frame_statistics)?;
    let tape = Tape::<f32>::new();
    let _no_grad = tape.no_grad();
    let n = if max_frames == 0 {
        split.len()
    } else {
        max_frames.min(split.len())
    };
    let mut times = Vec::with_capacity(n);
    for i in 0..n {
        let s = split.load_sample(i, false, 0)?;
        let rgbd = Tensor::from_vec(s.rgbd.clone(), &[1, 4, s.height, s.width])?;
        let t0 = Instant::now();
        let o = model.forward(&tape, &rgbd)?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        let p = traversable_probability(&o.trav, (s.height, s.width))?;
        let name = s.name.replace(['/', '\\'], "_");
        save(
            probability_image(&s, &p).into(),
            &out.join(format!("{name}_trav.png")),
        )?;
        save(
            overlay_image(&s, &p).into(),
            &out.join(format!("{name}_overlay.png")),
        )?;
    }
    if times.len() > 1 {
        times.remove(0);
    }
    times.sort_by(|a, b| a.total_cmp(b));
    Ok(PredictSummary {
        frames: n,
        median_forward_ms: times.get(times.len() / 2).copied().unwrap_or(0.0),
    })
}

fn save(img: image::DynamicImage, path: &Path) -> Result<()> {
    img.save(path).map_err(|source| Error::Image {
        path: path.to_path_buf(),
        source,
    })
}

fn probability_image(s: &Sample, p: &[f32]) -> GrayImage {
    GrayImage::from_fn(s.width as u32, s.height as u32, |x, y| {
        let v = p[y as usize * s.width + x as usize];
        Luma([(v.clamp(0.0, 1.0) * 255.0) as u8])
    })
}

fn overlay_image(s: &Sample, p: &[f32]) -> RgbImage {
    let plane = s.height * s.width;
    RgbImage::from_fn(s.width as u32, s.height as u32, |x, y| {
        let i = y as usize * s.width + x as usize;
        let rgb = [0, 1, 2].map(|c| (s.rgbd[c * plane + i] * 256.0).clamp(0.0, 255.0));
        let a = p[i].clamp(0.0, 1.0) * 0.5;
        let tint = [40.0, 220.0, 60.0];
        Rgb([0, 1, 2].map(|c| (rgb[c] * (1.0 - a) + tint[c] * a) as u8))
    })
}
