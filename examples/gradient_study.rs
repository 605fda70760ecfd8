//! Gradient study of FtFoot in f64: for one batch, the gradient norm that each loss term alone
//! sends to each top-level module (a table), and each guide filter layer's confidence map with
//! the gradient of the total loss with respect to it, written as PNGs, so a researcher can see
//! what the fusion attends to.
//!
//! Run: `cargo run --release --example gradient_study -- [DATA_ROOT] [OUT_DIR]`
//! With an ORFD-layout root (e.g. one written by `ftfoot generate --layout orfd`), the first
//! training frame is used at 64 x 96; without one, a synthetic batch.

use std::path::PathBuf;

use autograd::{Tape, Tensor};
use ftfoot::data::FrameSource;
use ftfoot::data::{DataConfig, Source};
use ftfoot::loss::LossWeights;
use ftfoot::model::{FtFoot, ModelConfig};
use ftfoot::train::batch::Batch;
use ftfoot::train::log::gradient_norms;
use ftfoot::train::selfsup::Transform;
use ftfoot::train::step::{step_losses, StepInput};
use image::{GrayImage, Luma};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = PathBuf::from(args.get(1).map_or("runs/gradient_study", String::as_str));
    std::fs::create_dir_all(&out)?;
    let (h, w) = (64, 96);
    let (rgbd, normals, footprint) = match args.first() {
        Some(root) => {
            let cfg = DataConfig {
                root: root.into(),
                height: h,
                width: w,
                ..DataConfig::default()
            };
            let split = Source::open(&cfg, &cfg.train_split, true)?;
            let b = Batch::stack(&[split.load_sample(0, false, 0)?])?;
            (b.rgbd.to_f64(), b.normals.to_f64(), b.ce_target.to_f64())
        }
        None => {
            let foot =
                (0..h * w).map(|i| ((i / w) > h / 2 && (i % w).abs_diff(w / 2) < 12) as u8 as f64);
            (
                Tensor::uniform(&[1, 4, h, w], 0.0, 1.0, 1),
                Tensor::uniform(&[1, 3, h, w], -1.0, 1.0, 2),
                Tensor::from_vec(foot.collect(), &[1, h, w])?,
            )
        }
    };
    let model = FtFoot::<f64>::new(ModelConfig {
        dropout: 0.0,
        ..ModelConfig::default()
    })?;
    let input = StepInput {
        rgbd: &rgbd,
        normals: &normals,
        footprint: &footprint,
        entropy_weight: None,
        ce_negative: LossWeights::RELLIS.ce_negative,
    };
    let weights = LossWeights::RELLIS;
    let tape = Tape::<f64>::new();
    let mut columns = Vec::new();
    for term in ["L_ss", "L_se", "L_ce", "L_sn"] {
        tape.clear();
        let (terms, _) = step_losses(&model, &tape, &input, Transform::Flip)?;
        let (t, weight) = match term {
            "L_ss" => (terms.ss, weights.ss),
            "L_se" => (terms.se, weights.se),
            "L_ce" => (terms.ce, weights.ce),
            _ => (terms.sn, weights.sn),
        };
        let grads = tape.backward(&t.mul_scalar(weight)?)?;
        columns.push((term, gradient_norms(&model, &grads)));
    }
    println!("gradient norm that each weighted loss term alone sends to each module");
    print!("{:<14}", "module");
    for (term, _) in &columns {
        print!("{term:>12}");
    }
    println!();
    for module in columns[0].1.keys() {
        print!("{module:<14}");
        for (_, norms) in &columns {
            print!("{:>12.3e}", norms[module]);
        }
        println!();
    }

    tape.clear();
    let (terms, output) = step_losses(&model, &tape, &input, Transform::Flip)?;
    let total = terms.total(&weights)?;
    let maps: Vec<&Tensor<f64>> = output.confidences.iter().flatten().collect();
    let grads = tape.backward_retaining(&total, &maps)?;
    for (k, m) in maps.iter().enumerate() {
        let (mh, mw) = (m.shape()[2], m.shape()[3]);
        // Channel 0 weights the extraction feature X, channel 1 the guidance G.
        save_plane(
            &m.data()[..mh * mw],
            mw,
            mh,
            &out.join(format!("guide{}_confidence.png", k + 1)),
        )?;
        let g = grads.get(m).map(|g| {
            g.data()[..mh * mw]
                .iter()
                .map(|v| v.abs())
                .collect::<Vec<f64>>()
        });
        if let Some(g) = g {
            let peak = g.iter().cloned().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
            let scaled: Vec<f64> = g.iter().map(|v| v / peak).collect();
            save_plane(
                &scaled,
                mw,
                mh,
                &out.join(format!("guide{}_confidence_grad.png", k + 1)),
            )?;
        }
    }
    println!(
        "wrote the confidence maps and their gradients to {}",
        out.display()
    );
    Ok(())
}

/// A [0, 1] plane as an 8-bit grey PNG.
fn save_plane(v: &[f64], w: usize, h: usize, path: &std::path::Path) -> image::ImageResult<()> {
    GrayImage::from_fn(w as u32, h as u32, |x, y| {
        Luma([(v[y as usize * w + x as usize].clamp(0.0, 1.0) * 255.0) as u8])
    })
    .save(path)
}
