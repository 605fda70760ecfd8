//! How much memory a model of a given width needs at a given input size, estimated before
//! anything is allocated, so that a size or width the machine cannot hold is refused with the
//! estimate instead of aborting inside the allocator. The input size and the checkpoint's
//! metadata are both user data.
//!
//! The constants are measured (peak resident memory of both forwards and the backward, batch
//! 1, f32, before the optimizer's two slots): 180 x 320 at bc 4 peaked at 185 MB, 360 x 640 at
//! 706 MB, 180 x 320 at bc 8 and 16 at 402 MB and 1.15 GB. With the slots added, the estimate
//! sits below every measurement, so a size that would fit is never refused.

use crate::model::ModelConfig;

/// Training activations (both forwards, the tape, the gradients), bytes per pixel per base
/// channel: 610-720 measured.
const TRAINING_BYTES_PER_PIXEL_CHANNEL: u64 = 600;
/// Inference keeps one forward's live tensors at a time.
const INFERENCE_BYTES_PER_PIXEL_CHANNEL: u64 = 50;

/// The number of parameters, fitted to the exact counts at bc 4, 8 and 16 (2.44 M, 11.95 M,
/// 65.70 M; within 1 %): the dynamic filters' generators grow with the cube of the width.
pub fn parameter_estimate(base_channels: usize) -> u64 {
    let bc = base_channels as u64;
    117_000u64
        .saturating_mul(bc.saturating_mul(bc))
        .saturating_add(8_600u64.saturating_mul(bc.saturating_pow(3)))
}

/// Bytes one step of batch `batch` at `height` x `width` needs at least: in training the
/// parameters, their gradients and two AdamW slots (4 copies) and the activations; in
/// inference the parameters and one forward.
pub fn estimated_bytes(
    model: &ModelConfig,
    batch: usize,
    height: usize,
    width: usize,
    training: bool,
) -> u64 {
    let (per_pixel, copies) = if training {
        (TRAINING_BYTES_PER_PIXEL_CHANNEL, 4)
    } else {
        (INFERENCE_BYTES_PER_PIXEL_CHANNEL, 1)
    };
    let pixels = (batch as u64)
        .saturating_mul(height as u64)
        .saturating_mul(width as u64);
    let activations = pixels
        .saturating_mul(model.base_channels as u64)
        .saturating_mul(per_pixel);
    let parameters = parameter_estimate(model.base_channels).saturating_mul(4 * copies);
    activations.saturating_add(parameters)
}

/// The machine's physical memory in bytes (`MemTotal` of /proc/meminfo), `None` where it
/// cannot be read (then nothing is refused).
pub fn machine_memory_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// `Err(message)` when the estimate exceeds the machine's memory: what was asked, the
/// estimate and the machine's memory, for the caller's error.
pub fn check_fits(
    model: &ModelConfig,
    batch: usize,
    height: usize,
    width: usize,
    training: bool,
) -> Result<(), String> {
    let needed = estimated_bytes(model, batch, height, width, training);
    let Some(available) = machine_memory_bytes() else {
        return Ok(());
    };
    if needed <= available {
        return Ok(());
    }
    let what = if training {
        "a training step"
    } else {
        "a forward pass"
    };
    Err(format!(
        "{what} at {height} x {width}, batch {batch}, base_channels {} needs at least {} \
         (estimated), more than this machine's {}",
        model.base_channels,
        gib(needed),
        gib(available)
    ))
}

fn gib(bytes: u64) -> String {
    format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::FtFoot;
    use layers::Module;

    fn parameters(bc: usize) -> u64 {
        let cfg = ModelConfig {
            base_channels: bc,
            ..ModelConfig::default()
        };
        let model = FtFoot::<f32>::new(cfg).unwrap();
        model
            .named_parameters()
            .iter()
            .map(|(_, p)| p.shape().iter().product::<usize>() as u64)
            .sum()
    }

    #[test]
    fn the_parameter_estimate_follows_the_model_within_five_percent() {
        for bc in [2, 4, 8] {
            let (exact, estimate) = (parameters(bc) as f64, parameter_estimate(bc) as f64);
            assert!(
                (estimate / exact - 1.0).abs() < 0.05,
                "bc {bc}: {estimate} estimated, {exact} exact"
            );
        }
    }

    #[test]
    fn absurd_sizes_saturate_instead_of_overflowing() {
        let cfg = ModelConfig {
            base_channels: usize::MAX,
            ..ModelConfig::default()
        };
        assert_eq!(
            estimated_bytes(&cfg, 1, usize::MAX, usize::MAX, true),
            u64::MAX
        );
        let small = ModelConfig::default();
        let demo = estimated_bytes(&small, 1, 180, 320, true);
        // Measured peak at this size: 185 MB; the estimate stays below it.
        assert!(demo > 100_000_000 && demo < 185_000_000, "{demo}");
    }
}
