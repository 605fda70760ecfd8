//! Batch-norm recalibration ("precise BN"): running statistics measured over many training
//! frames with the final weights, in place of the momentum average the training steps leave.
//!
//! Why: training uses batch 1, so every step normalises one frame by its own statistics and
//! moves the running ones 10 % of the way (momentum 0.1) towards that frame's. What a
//! checkpoint holds is then an average over the last ten or so frames, taken while the
//! weights changed, and its variance is the mean of per-frame variances, which leaves out how
//! far the frames' means differ from each other. On the procedural world that makes
//! evaluation with running statistics unreliable, and evaluation with each frame's own
//! statistics fails on frames that are mostly sky (the sky becomes the "typical" content of
//! the frame and is called traversable). Recalibrated statistics are the population ones:
//! per channel, the mean of the frames' means, and the mean of their variances plus the
//! variance of their means.
//!
//! Each frame's statistics are read back from the running buffers themselves: they are set to
//! 0 before a training-mode forward, which leaves `(1 - m) 0 + m frame` in them (momentum m).

use autograd::{Tape, Tensor};
use layers::{Buffer, Entry, Module};

use crate::data::FrameSource;
use crate::error::{Error, Result};
use crate::model::FtFoot;

/// One batch norm's running buffers and the sums of its frames' statistics.
struct Tracked<'a> {
    mean: &'a Buffer<f32>,
    var: &'a Buffer<f32>,
    sum_mean: Vec<f64>,
    sum_mean_sq: Vec<f64>,
    sum_var: Vec<f64>,
}

/// Replaces the model's running batch-norm statistics by those of `frames` frames spread
/// evenly over `source` (every frame if it has fewer), measured with the current weights.
/// Returns the number of frames used. The model is left in training mode.
pub fn recalibrate_batch_norm(
    model: &FtFoot<f32>,
    source: &dyn FrameSource,
    frames: usize,
) -> Result<usize> {
    let momentum = model.config.batch_norm().momentum;
    if momentum <= 0.0 {
        return Err(Error::Config(
            "batch-norm recalibration needs a momentum above 0".into(),
        ));
    }
    let mut tracked = running_buffers(model)?;
    let n = frames.min(source.len());
    let tape = Tape::<f32>::new();
    let _no_grad = tape.no_grad();
    model.train();
    Module::<f32>::eval(model.dropout());
    let result = (|| {
        for k in 0..n {
            let index = (2 * k + 1) * source.len() / (2 * n);
            let s = source.load_sample(index, false, 0)?;
            let rgbd = Tensor::from_vec(s.rgbd, &[1, 4, s.height, s.width])?;
            for t in &tracked {
                let c = t.sum_mean.len();
                t.mean.set(Tensor::zeros(&[c]))?;
                t.var.set(Tensor::zeros(&[c]))?;
            }
            model.forward(&tape, &rgbd)?;
            for t in tracked.iter_mut() {
                let (mean, var) = (t.mean.value(), t.var.value());
                for c in 0..t.sum_mean.len() {
                    let m = mean.data()[c] as f64 / momentum;
                    t.sum_mean[c] += m;
                    t.sum_mean_sq[c] += m * m;
                    t.sum_var[c] += var.data()[c] as f64 / momentum;
                }
            }
        }
        Ok::<(), Error>(())
    })();
    model.train();
    result?;
    if n == 0 {
        return Ok(0);
    }
    for t in &tracked {
        let count = n as f64;
        let mean: Vec<f32> = t.sum_mean.iter().map(|s| (s / count) as f32).collect();
        let var: Vec<f32> = (0..mean.len())
            .map(|c| {
                let m = t.sum_mean[c] / count;
                let between = (t.sum_mean_sq[c] / count - m * m).max(0.0);
                (t.sum_var[c] / count + between) as f32
            })
            .collect();
        let c = mean.len();
        t.mean.set(Tensor::from_vec(mean, &[c])?)?;
        t.var.set(Tensor::from_vec(var, &[c])?)?;
    }
    Ok(n)
}

/// Every batch norm's `running_mean` and `running_var`, paired by module name.
fn running_buffers(model: &FtFoot<f32>) -> Result<Vec<Tracked<'_>>> {
    let entries = model.state_entries();
    let buffer = |name: &str| {
        entries.iter().find_map(|(n, e)| match e {
            Entry::Buffer(b) if n == name => Some(*b),
            _ => None,
        })
    };
    let mut tracked = Vec::new();
    for (name, _) in &entries {
        let Some(prefix) = name.strip_suffix("running_mean") else {
            continue;
        };
        let (Some(mean), Some(var)) = (buffer(name), buffer(&format!("{prefix}running_var")))
        else {
            return Err(Error::Config(format!(
                "{name} has no running_var beside it"
            )));
        };
        let c = mean.value().data().len();
        tracked.push(Tracked {
            mean,
            var,
            sum_mean: vec![0.0; c],
            sum_mean_sq: vec![0.0; c],
            sum_var: vec![0.0; c],
        });
    }
    Ok(tracked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Result as DataResult, Sample};
    use crate::model::ModelConfig;

    /// `len` fixed 40 x 48 frames of smooth content, different for each index.
    struct Frames {
        len: usize,
        first: usize,
    }

    impl FrameSource for Frames {
        fn len(&self) -> usize {
            self.len
        }
        fn frame_name(&self, index: usize) -> String {
            format!("f{index}")
        }
        fn flip_probability(&self) -> f64 {
            0.0
        }
        fn load_sample(&self, index: usize, _: bool, _: u64) -> DataResult<Sample> {
            let (h, w, k) = (40, 48, (self.first + index) as f32);
            let rgbd = (0..4 * h * w)
                .map(|i| ((i as f32 * (0.37 + 0.1 * k)).sin() * 0.5 + 0.5) * (1.0 + k))
                .collect();
            Ok(Sample {
                name: format!("f{index}"),
                height: h,
                width: w,
                rgbd,
                normals: vec![-1.0; 3 * h * w],
                normal_valid: vec![0; h * w],
                footprint: None,
                freespace: None,
                ground_region: None,
                flipped: false,
            })
        }
    }

    fn model() -> FtFoot<f32> {
        FtFoot::<f32>::new(ModelConfig::default()).unwrap()
    }

    fn statistics(model: &FtFoot<f32>) -> Vec<(Vec<f32>, Vec<f32>)> {
        running_buffers(model)
            .unwrap()
            .iter()
            .map(|t| (t.mean.value().into_vec(), t.var.value().into_vec()))
            .collect()
    }

    fn logits(model: &FtFoot<f32>) -> Vec<f32> {
        let s = Frames { len: 1, first: 0 }
            .load_sample(0, false, 0)
            .unwrap();
        let tape = Tape::new();
        let _no_grad = tape.no_grad();
        let x = Tensor::from_vec(s.rgbd, &[1, 4, s.height, s.width]).unwrap();
        model.forward(&tape, &x).unwrap().trav.into_vec()
    }

    #[test]
    fn two_frames_pool_to_the_mean_of_means_and_variances_plus_the_spread_of_means() {
        let m = model();
        let mut single = Vec::new();
        for first in [0, 1] {
            recalibrate_batch_norm(&m, &Frames { len: 1, first }, 1).unwrap();
            single.push(statistics(&m));
        }
        assert_eq!(
            recalibrate_batch_norm(&m, &Frames { len: 2, first: 0 }, 9).unwrap(),
            2
        );
        let pooled = statistics(&m);
        let close = |a: f32, b: f64| (a as f64 - b).abs() <= 1e-5 * (1.0 + b.abs());
        for (layer, (mean, var)) in pooled.iter().enumerate() {
            let ((m0, v0), (m1, v1)) = (&single[0][layer], &single[1][layer]);
            for c in 0..mean.len() {
                let (a, b) = (m0[c] as f64, m1[c] as f64);
                let half_gap = (a - b) / 2.0;
                let expected_var = (v0[c] as f64 + v1[c] as f64) / 2.0 + half_gap * half_gap;
                assert!(
                    close(mean[c], (a + b) / 2.0),
                    "layer {layer} channel {c} mean"
                );
                assert!(close(var[c], expected_var), "layer {layer} channel {c} var");
            }
        }
    }

    #[test]
    fn statistics_of_one_frame_bring_evaluation_to_that_frames_own_normalisation() {
        let m = model();
        Module::<f32>::eval(m.dropout());
        let own = logits(&m); // training mode: the frame's own statistics
        m.eval();
        let before = logits(&m); // the running statistics after one momentum step
        recalibrate_batch_norm(&m, &Frames { len: 1, first: 0 }, 1).unwrap();
        m.eval();
        let after = logits(&m);
        let gap = |a: &[f32]| {
            a.iter()
                .zip(&own)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max)
        };
        // An untrained network is chaotic here (a 1e-6 relative change of every running
        // variance moves its logits by about 10 %), so float rounding alone leaves a gap.
        assert!(
            gap(&after) < 0.1 * gap(&before),
            "{} vs {}",
            gap(&after),
            gap(&before)
        );
    }
}
