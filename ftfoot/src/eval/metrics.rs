//! Freespace metrics as the reference computes them (docs/method.md §6.1): a
//! 2x2 confusion matrix accumulated over every pixel of a split, with class 1 = traversable.

use serde::Serialize;

/// Pixel counts of (ground truth, prediction) pairs over a whole split.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Confusion {
    pub true_pos: u64,
    pub false_pos: u64,
    pub true_neg: u64,
    pub false_neg: u64,
}

/// The scores of the traversable class.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FreespaceScores {
    pub accuracy: f64,
    pub precision: f64,
    pub recall: f64,
    pub f_score: f64,
    pub iou: f64,
}

impl Confusion {
    /// Adds one frame: `truth` and `predicted` are per-pixel traversability (true = traversable).
    pub fn add(&mut self, truth: &[bool], predicted: &[bool]) {
        assert_eq!(truth.len(), predicted.len(), "frames of different sizes");
        for (&t, &p) in truth.iter().zip(predicted) {
            self.count(t, p);
        }
    }

    /// Adds one pixel.
    pub fn count(&mut self, truth: bool, predicted: bool) {
        match (truth, predicted) {
            (true, true) => self.true_pos += 1,
            (false, true) => self.false_pos += 1,
            (false, false) => self.true_neg += 1,
            (true, false) => self.false_neg += 1,
        }
    }

    /// The share of the non-traversable pixels predicted non-traversable (0 if there is none).
    pub fn negatives_found(&self) -> f64 {
        ratio(self.true_neg, self.true_neg + self.false_pos)
    }

    /// Adds the pixels of one frame where `region` holds.
    pub fn add_where(&mut self, truth: &[bool], predicted: &[bool], region: &[bool]) {
        assert_eq!(truth.len(), region.len(), "a region of another size");
        let (t, p): (Vec<bool>, Vec<bool>) = truth
            .iter()
            .zip(predicted)
            .zip(region)
            .filter(|(_, &r)| r)
            .map(|((&t, &p), _)| (t, p))
            .unzip();
        self.add(&t, &p);
    }

    pub fn merge(&mut self, other: &Confusion) {
        self.true_pos += other.true_pos;
        self.false_pos += other.false_pos;
        self.true_neg += other.true_neg;
        self.false_neg += other.false_neg;
    }

    pub fn total(&self) -> u64 {
        self.true_pos + self.false_pos + self.true_neg + self.false_neg
    }

    /// Accuracy, precision, recall, F-score and IoU of the traversable class; a ratio whose
    /// denominator is zero is reported as 0 (nothing predicted / nothing to find).
    pub fn scores(&self) -> FreespaceScores {
        let (tp, fp, tn, fn_) = (self.true_pos, self.false_pos, self.true_neg, self.false_neg);
        let precision = ratio(tp, tp + fp);
        let recall = ratio(tp, tp + fn_);
        let f_score = if precision + recall == 0.0 {
            0.0
        } else {
            2.0 * precision * recall / (precision + recall)
        };
        FreespaceScores {
            accuracy: ratio(tp + tn, self.total()),
            precision,
            recall,
            f_score,
            iou: ratio(tp, tp + fp + fn_),
        }
    }
}

/// `num / den`, or 0 when `den` is 0.
fn ratio(num: u64, den: u64) -> f64 {
    if den == 0 {
        0.0
    } else {
        num as f64 / den as f64
    }
}

/// Confusion matrices at many thresholds on P(traversable), accumulated in one pass: a pixel
/// is predicted traversable at threshold t when `p > t` (so 0.5 reproduces argmax, where a tie
/// goes to class 0).
#[derive(Clone, Debug)]
pub struct ThresholdSweep {
    thresholds: Vec<f64>,
    confusions: Vec<Confusion>,
}

impl ThresholdSweep {
    /// `steps + 1` thresholds evenly spaced over [0, 1].
    pub fn new(steps: usize) -> Self {
        let steps = steps.max(1);
        let thresholds: Vec<f64> = (0..=steps).map(|i| i as f64 / steps as f64).collect();
        let confusions = vec![Confusion::default(); thresholds.len()];
        ThresholdSweep {
            thresholds,
            confusions,
        }
    }

    pub fn add(&mut self, truth: &[bool], prob: &[f32]) {
        assert_eq!(truth.len(), prob.len(), "frames of different sizes");
        for (t, c) in self.thresholds.iter().zip(self.confusions.iter_mut()) {
            let predicted: Vec<bool> = prob.iter().map(|&p| p as f64 > *t).collect();
            c.add(truth, &predicted);
        }
    }

    /// (threshold, confusion, scores) for every threshold, in increasing order.
    pub fn rows(&self) -> impl Iterator<Item = (f64, Confusion, FreespaceScores)> + '_ {
        self.thresholds
            .iter()
            .zip(&self.confusions)
            .map(|(t, c)| (*t, *c, c.scores()))
    }

    /// (recall, precision) at every threshold at which something is called traversable (at
    /// the others precision is undefined): the sweep's precision-recall curve.
    pub fn pr_points(&self) -> Vec<(f64, f64)> {
        self.rows()
            .filter(|(_, c, _)| c.true_pos + c.false_pos > 0)
            .map(|(_, _, s)| (s.recall, s.precision))
            .collect()
    }

    /// Reads back what [`ThresholdSweep::to_csv`] wrote (the counts; the scores follow from
    /// them); the error says which line is wrong.
    pub fn from_csv(text: &str) -> Result<Self, String> {
        let mut sweep = ThresholdSweep {
            thresholds: Vec::new(),
            confusions: Vec::new(),
        };
        for (k, line) in text.lines().enumerate().skip(1) {
            let cells: Vec<&str> = line.split(',').collect();
            let bad = || {
                format!(
                    "line {}: expected threshold,tp,fp,tn,fn,...: {line:?}",
                    k + 1
                )
            };
            if cells.len() < 5 {
                return Err(bad());
            }
            let count = |i: usize| cells[i].parse::<u64>().map_err(|_| bad());
            sweep
                .thresholds
                .push(cells[0].parse::<f64>().map_err(|_| bad())?);
            sweep.confusions.push(Confusion {
                true_pos: count(1)?,
                false_pos: count(2)?,
                true_neg: count(3)?,
                false_neg: count(4)?,
            });
        }
        Ok(sweep)
    }

    /// The sweep as CSV: threshold, counts and scores.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("threshold,tp,fp,tn,fn,accuracy,precision,recall,f_score,iou\n");
        for (t, c, m) in self.rows() {
            s.push_str(&format!(
                "{t:.4},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
                c.true_pos,
                c.false_pos,
                c.true_neg,
                c.false_neg,
                m.accuracy,
                m.precision,
                m.recall,
                m.f_score,
                m.iou
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sweep_reads_back_from_its_csv() {
        let mut sweep = ThresholdSweep::new(4);
        sweep.add(&[true, false, true, false], &[0.9, 0.6, 0.3, 0.1]);
        let back = ThresholdSweep::from_csv(&sweep.to_csv()).unwrap();
        assert_eq!(back.to_csv(), sweep.to_csv());
        // At threshold 1 nothing is called traversable: no point there.
        assert_eq!(back.pr_points().len(), 4);
        assert_eq!(back.pr_points()[2], (0.5, 0.5));
        let e = ThresholdSweep::from_csv("header\n0.5,1,x,3,4\n").unwrap_err();
        assert!(e.starts_with("line 2:"), "{e}");
    }

    #[test]
    fn a_region_leaves_the_other_pixels_out() {
        let truth = [true, false, true, false];
        let predicted = [true, true, false, false];
        let mut c = Confusion::default();
        c.add_where(&truth, &predicted, &[true, false, true, true]);
        let expected = Confusion {
            true_pos: 1,
            false_pos: 0,
            true_neg: 1,
            false_neg: 1,
        };
        assert_eq!(c, expected);
    }

    #[test]
    fn scores_follow_their_definitions() {
        let mut c = Confusion::default();
        // tp=2, fp=1, tn=3, fn=4
        let truth = [
            true, true, false, false, false, false, true, true, true, true,
        ];
        let pred = [
            true, true, true, false, false, false, false, false, false, false,
        ];
        c.add(&truth, &pred);
        assert_eq!(
            (c.true_pos, c.false_pos, c.true_neg, c.false_neg),
            (2, 1, 3, 4)
        );
        let s = c.scores();
        assert!((s.accuracy - 0.5).abs() < 1e-12);
        assert!((s.precision - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.recall - 2.0 / 6.0).abs() < 1e-12);
        assert!((s.iou - 2.0 / 7.0).abs() < 1e-12);
        let f = 2.0 * (2.0 / 3.0) * (1.0 / 3.0) / (2.0 / 3.0 + 1.0 / 3.0);
        assert!((s.f_score - f).abs() < 1e-12);
    }

    #[test]
    fn empty_classes_give_zero_not_nan() {
        let mut c = Confusion::default();
        c.add(&[false, false], &[false, false]);
        let s = c.scores();
        assert_eq!(
            (s.precision, s.recall, s.iou, s.f_score),
            (0.0, 0.0, 0.0, 0.0)
        );
        assert_eq!(s.accuracy, 1.0);
    }

    #[test]
    fn sweep_at_one_half_is_argmax_and_recall_falls_with_threshold() {
        let truth = [true, false, true, false, true];
        let prob = [0.9f32, 0.5, 0.5, 0.2, 0.7];
        let mut sweep = ThresholdSweep::new(10);
        sweep.add(&truth, &prob);
        let rows: Vec<_> = sweep.rows().collect();
        let half = rows.iter().find(|r| (r.0 - 0.5).abs() < 1e-9).unwrap();
        let mut argmax = Confusion::default();
        argmax.add(&truth, &prob.map(|p| p > 0.5));
        assert_eq!(half.1, argmax);
        assert!(rows.windows(2).all(|w| w[0].2.recall >= w[1].2.recall));
        assert!(sweep.to_csv().lines().count() == 12);
    }
}
