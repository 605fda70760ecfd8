//! The row-only oracle: P(traversable | image row) fitted on ground-truth masks, predicting
//! traversable where that probability exceeds 0.5. It sees no pixel, only its row, so it is a
//! horizon line; a world or a model that it beats is not showing that it reads the image.
//!
//! Fitted on the very split it scores, it is an upper bound for any fixed-row predictor.

use crate::eval::metrics::Confusion;

/// Masks that cannot be fitted or scored together.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RowPriorError {
    /// No mask to fit on.
    #[error("no ground-truth masks to fit the row prior on")]
    Empty,
    /// A mask's pixel count is not height x width.
    #[error("a mask of {len} pixels is not {height} x {width}")]
    Size {
        height: usize,
        width: usize,
        len: usize,
    },
    /// A mask's height differs from the fitted one.
    #[error("a mask of {got} rows, the prior has {expected}")]
    Height { expected: usize, got: usize },
}

/// P(traversable | row), one probability per image row.
#[derive(Debug, Clone, PartialEq)]
pub struct RowPrior {
    probability: Vec<f64>,
}

/// The threshold of the reference's argmax: traversable where P > 0.5.
pub const THRESHOLD: f64 = 0.5;

fn checked(height: usize, width: usize, mask: &[u8]) -> Result<(), RowPriorError> {
    if mask.len() != height * width {
        return Err(RowPriorError::Size {
            height,
            width,
            len: mask.len(),
        });
    }
    Ok(())
}

impl RowPrior {
    /// Fits the share of traversable pixels in each row over `(height, width, mask)` frames
    /// (row-major 0/1 masks as the data side holds them, non-zero = traversable; widths may
    /// differ, heights may not).
    pub fn fit<'a>(
        masks: impl IntoIterator<Item = (usize, usize, &'a [u8])>,
    ) -> Result<Self, RowPriorError> {
        let mut counts: Option<(Vec<u64>, Vec<u64>)> = None;
        for (height, width, mask) in masks {
            checked(height, width, mask)?;
            let (traversable, total) =
                counts.get_or_insert_with(|| (vec![0; height], vec![0; height]));
            if traversable.len() != height {
                return Err(RowPriorError::Height {
                    expected: traversable.len(),
                    got: height,
                });
            }
            for (row, pixels) in mask.chunks(width.max(1)).enumerate() {
                traversable[row] += pixels.iter().filter(|&&p| p != 0).count() as u64;
                total[row] += width as u64;
            }
        }
        let (traversable, total) = counts.ok_or(RowPriorError::Empty)?;
        let probability = traversable
            .iter()
            .zip(&total)
            .map(|(&t, &n)| if n == 0 { 0.0 } else { t as f64 / n as f64 })
            .collect();
        Ok(RowPrior { probability })
    }

    /// P(traversable) of each row, top to bottom.
    pub fn probability(&self) -> &[f64] {
        &self.probability
    }

    /// Rows of the masks it was fitted on.
    pub fn height(&self) -> usize {
        self.probability.len()
    }

    /// The predicted mask of a frame `width` pixels wide: whole rows, traversable where
    /// P > 0.5.
    pub fn predict(&self, width: usize) -> Vec<bool> {
        self.probability
            .iter()
            .flat_map(|&p| std::iter::repeat_n(p > THRESHOLD, width))
            .collect()
    }

    /// The confusion matrix of its predictions against `masks`.
    pub fn score<'a>(
        &self,
        masks: impl IntoIterator<Item = (usize, usize, &'a [u8])>,
    ) -> Result<Confusion, RowPriorError> {
        let mut confusion = Confusion::default();
        for (height, width, mask) in masks {
            checked(height, width, mask)?;
            if height != self.height() {
                return Err(RowPriorError::Height {
                    expected: self.height(),
                    got: height,
                });
            }
            let truth: Vec<bool> = mask.iter().map(|&p| p != 0).collect();
            confusion.add(&truth, &self.predict(width));
        }
        Ok(confusion)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_row_shares_and_scores_its_horizon_line() {
        // 3 rows x 2 columns. Row 0 never traversable, row 1 in 1 of 4 pixels (below the
        // threshold), row 2 in 3 of 4.
        let a: [u8; 6] = [0, 0, 1, 0, 1, 1];
        let b: [u8; 6] = [0, 0, 0, 0, 1, 0];
        let frames = [(3, 2, &a[..]), (3, 2, &b[..])];
        let prior = RowPrior::fit(frames).unwrap();
        assert_eq!(prior.probability(), &[0.0, 0.25, 0.75]);
        assert_eq!(
            prior.predict(2),
            vec![false, false, false, false, true, true]
        );
        let c = prior.score(frames).unwrap();
        // Row 2 predicted traversable: 3 true positives, 1 false positive; row 1's one
        // traversable pixel is a false negative.
        assert_eq!(
            (c.true_pos, c.false_pos, c.true_neg, c.false_neg),
            (3, 1, 7, 1)
        );
        assert!((c.scores().iou - 3.0 / 5.0).abs() < 1e-12);
    }

    #[test]
    fn exactly_one_half_is_not_traversable() {
        let m = [1u8, 0, 1, 1];
        let prior = RowPrior::fit([(2, 2, &m[..])]).unwrap();
        assert_eq!(prior.probability(), &[0.5, 1.0]);
        // Exactly 0.5 is not above the threshold, as in the evaluation's argmax.
        assert_eq!(prior.predict(1), vec![false, true]);
    }

    #[test]
    fn mismatched_masks_are_errors() {
        let m = [1u8; 4];
        assert_eq!(RowPrior::fit(std::iter::empty()), Err(RowPriorError::Empty));
        assert_eq!(
            RowPrior::fit([(3, 2, &m[..])]),
            Err(RowPriorError::Size {
                height: 3,
                width: 2,
                len: 4
            })
        );
        let prior = RowPrior::fit([(2, 2, &m[..])]).unwrap();
        assert_eq!(
            prior.score([(1, 4, &m[..])]),
            Err(RowPriorError::Height {
                expected: 2,
                got: 1
            })
        );
    }
}
