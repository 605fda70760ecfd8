//! The reference's RELLIS-3D validation (docs/method.md §4): the weighted total training loss
//! over the validation frames, with the model in evaluation mode (running batch-norm
//! statistics, no dropout) and no gradients. Like the reference it stays random: each frame
//! is flipped with the split's probability and draws its own consistency transform, from
//! (seed, epoch, frame) so that a resumed run measures what a straight one would.

use autograd::Tape;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::data::loader::epoch_plan;
use crate::data::{skip_if_bad, FrameSource, LoaderConfig, SkippedFrame, Source};
use crate::error::Result;
use crate::eval::normalisation::Normalisation;
use crate::loss::LossWeights;
use crate::model::FtFoot;
use crate::train::batch::Batch;
use crate::train::selfsup::Transform;
use crate::train::step::{step_losses, LossSums, LossValues, StepInput};

/// What one validation pass measured.
#[derive(Clone, Debug)]
pub struct ValidationLoss {
    /// The mean over frames of each term and of the weighted total.
    pub mean: LossValues,
    pub frames: usize,
    /// Frames that failed to load and were left out (`skip_bad_frames`).
    pub skipped: Vec<SkippedFrame>,
}

/// How the pass is run.
#[derive(Clone, Copy, Debug)]
pub struct ValidationLossConfig {
    pub weights: LossWeights,
    /// Each frame's own batch-norm statistics instead of the running ones (the reference's).
    pub frame_statistics: bool,
    pub seed: u64,
    pub epoch: usize,
    pub skip_bad_frames: bool,
}

/// The mean losses of `model` over `split`; the model leaves in training mode with its
/// running statistics as they came.
pub fn validation_loss(
    model: &FtFoot<f32>,
    split: &Source,
    cfg: &ValidationLossConfig,
) -> Result<ValidationLoss> {
    let normalisation = Normalisation::new(model);
    normalisation.by_frame(cfg.frame_statistics)?;
    let tape = Tape::<f32>::new();
    let _no_grad = tape.no_grad();
    let loader = LoaderConfig {
        seed: cfg.seed,
        shuffle: false,
        prefetch: 1,
        skip_bad_frames: cfg.skip_bad_frames,
    };
    let plan = epoch_plan(
        split.len(),
        split.flip_probability(),
        &loader,
        cfg.epoch as u64,
    );
    let (mut sums, mut skipped) = (LossSums::default(), Vec::new());
    for (index, flip, load_seed) in plan {
        let loaded = split.load_sample(index, flip, load_seed);
        let skip = cfg.skip_bad_frames;
        let Some(sample) = skip_if_bad(split, index, loaded, skip, &mut skipped)? else {
            continue;
        };
        let batch = Batch::stack(std::slice::from_ref(&sample))?;
        // Another stream than the training steps' (which mix the step count into the seed).
        let mut rng = ChaCha8Rng::seed_from_u64(load_seed ^ 0x5641_4C49_4441_5445);
        let transform = Transform::draw(&mut rng, sample.height, sample.width);
        tape.clear();
        let input = StepInput {
            rgbd: &batch.rgbd,
            normals: &batch.normals,
            footprint: &batch.ce_target,
            entropy_weight: None,
            ce_negative: cfg.weights.ce_negative,
        };
        let (terms, _) = step_losses(model, &tape, &input, transform)?;
        sums.add(&terms.values(&cfg.weights)?);
    }
    Ok(ValidationLoss {
        mean: sums.mean(),
        frames: sums.count,
        skipped,
    })
}
