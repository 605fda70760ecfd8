//! An augmentation the reference does not have: a training sample replaced by a zoom into its
//! upper part, so that the horizon lands lower in the image, as when the robot looks up a
//! crest. Without it, a model trained on a gentle world learns where the sky is from the row
//! alone and calls a crest view, mostly sky, traversable (README, "Where the remaining errors
//! are").
//!
//! The zoom keeps the top `keep` of the rows (drawn from [`MIN_KEEP`, 1)) and a window of the
//! same aspect at a random column, and resamples it to the full size by the nearest pixel, so
//! that labels stay labels and invalid normals (-1) stay invalid.

use autograd::{Result, Tensor};
use rand::Rng;

use crate::train::batch::Batch;

/// The smallest share of the rows a zoom keeps.
pub const MIN_KEEP: f64 = 0.6;

/// With probability `probability`, `batch` zoomed into its upper part (every sample the same
/// window); otherwise `None`.
pub fn maybe_look_up(batch: &Batch, probability: f64, rng: &mut impl Rng) -> Result<Option<Batch>> {
    if probability <= 0.0 || !rng.gen_bool(probability.min(1.0)) {
        return Ok(None);
    }
    let keep = rng.gen_range(MIN_KEEP..1.0);
    let shift: f64 = rng.gen();
    let s = batch.rgbd.shape();
    let (h, w) = (s[2], s[3]);
    let rows = ((h as f64 * keep).round() as usize).clamp(1, h);
    let cols = ((w as f64 * keep).round() as usize).clamp(1, w);
    let window = Window {
        rows,
        cols,
        col0: ((w - cols) as f64 * shift).floor() as usize,
        height: h,
        width: w,
    };
    Ok(Some(Batch {
        rgbd: window.resample(&batch.rgbd)?,
        normals: window.resample(&batch.normals)?,
        ce_target: window.resample(&batch.ce_target)?,
        names: batch.names.clone(),
    }))
}

/// The top `rows` rows and `cols` columns from `col0`, stretched back to `height` x `width`.
struct Window {
    rows: usize,
    cols: usize,
    col0: usize,
    height: usize,
    width: usize,
}

impl Window {
    /// Nearest-pixel resampling of every (.., H, W) plane of `t`.
    fn resample(&self, t: &Tensor<f32>) -> Result<Tensor<f32>> {
        let (h, w) = (self.height, self.width);
        let source_row: Vec<usize> = (0..h)
            .map(|r| (r * self.rows + self.rows / 2) / h)
            .collect();
        let source_col: Vec<usize> = (0..w)
            .map(|c| self.col0 + (c * self.cols + self.cols / 2) / w)
            .collect();
        let mut out = Vec::with_capacity(t.data().len());
        for plane in t.data().chunks_exact(h * w) {
            for &r in &source_row {
                out.extend(source_col.iter().map(|&c| plane[r * w + c]));
            }
        }
        Tensor::from_vec(out, t.shape())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn batch(h: usize, w: usize) -> Batch {
        // Every value encodes its own (plane, row, column).
        let plane = |p: usize, n: usize| -> Vec<f32> {
            (0..n * h * w)
                .map(|i| (p * 1_000_000 + (i / (h * w)) * 100_000 + i % (h * w)) as f32)
                .collect()
        };
        Batch {
            rgbd: Tensor::from_vec(plane(1, 4), &[1, 4, h, w]).unwrap(),
            normals: Tensor::from_vec(plane(2, 3), &[1, 3, h, w]).unwrap(),
            ce_target: Tensor::from_vec(plane(3, 1), &[1, h, w]).unwrap(),
            names: vec!["f".into()],
        }
    }

    #[test]
    fn a_zoom_shows_only_the_upper_part_stretched_to_full_size() {
        let (h, w) = (40, 60);
        let b = batch(h, w);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut zooms, mut smallest_bottom) = (0, h);
        for _ in 0..50 {
            let Some(z) = maybe_look_up(&b, 0.5, &mut rng).unwrap() else {
                continue;
            };
            zooms += 1;
            for t in [&z.rgbd, &z.normals, &z.ce_target] {
                let row = |v: f32| v as usize % 100_000 / w;
                let bottom = t.data()[..h * w].iter().map(|&v| row(v)).max().unwrap();
                assert!(
                    bottom as f64 >= h as f64 * MIN_KEEP - 1.0,
                    "kept {bottom} rows"
                );
                smallest_bottom = smallest_bottom.min(bottom);
                assert_eq!(row(t.data()[0]), 0, "the top row stays the top row");
                for (i, &v) in t.data().iter().enumerate() {
                    // Each plane keeps its own values; a pixel comes from its row or above.
                    let plane_start = t.data()[i - i % (h * w)] as usize / 100_000;
                    assert_eq!(v as usize / 100_000, plane_start);
                    assert!(row(v) <= (i % (h * w)) / w);
                }
            }
        }
        assert!(
            smallest_bottom < h * 8 / 10,
            "no zoom cut a fifth of the rows"
        );
        assert!(
            (10..=40).contains(&zooms),
            "{zooms} zooms in 50 draws at 0.5"
        );
        assert!(maybe_look_up(&b, 0.0, &mut rng).unwrap().is_none());
    }
}
