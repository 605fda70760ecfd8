//! Learning-rate schedules as pure functions of the epoch, `lr(initial_lr, epoch)`, equal to
//! PyTorch's schedulers after `epoch` calls of `scheduler.step()`. Being pure, resuming at an
//! epoch needs no scheduler state.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Schedule {
    /// `ConstantLR`: `initial * factor` for the first `total_iters` epochs, then `initial`.
    /// With factor 1 the rate never changes.
    Constant { factor: f64, total_iters: usize },
    /// `MultiStepLR`: multiplied by `gamma` at each milestone reached.
    MultiStep { milestones: Vec<usize>, gamma: f64 },
    /// `CosineAnnealingLR`: `eta_min + (initial - eta_min) (1 + cos(pi epoch / t_max)) / 2`.
    Cosine { t_max: usize, eta_min: f64 },
}

impl Schedule {
    /// A rate that never changes.
    pub fn constant() -> Self {
        Schedule::Constant {
            factor: 1.0,
            total_iters: 0,
        }
    }

    /// The reference's MultiStepLR: halved after epochs 5, 10 and 20.
    pub fn reference() -> Self {
        Schedule::MultiStep {
            milestones: vec![5, 10, 20],
            gamma: 0.5,
        }
    }

    pub fn lr(&self, initial: f64, epoch: usize) -> f64 {
        match self {
            Schedule::Constant {
                factor,
                total_iters,
            } => {
                if epoch < *total_iters {
                    initial * factor
                } else {
                    initial
                }
            }
            Schedule::MultiStep { milestones, gamma } => {
                let reached = milestones.iter().filter(|&&m| m <= epoch).count();
                initial * gamma.powi(reached as i32)
            }
            Schedule::Cosine { t_max, eta_min } => {
                let t = epoch as f64 / (*t_max).max(1) as f64;
                eta_min + (initial - eta_min) * (1.0 + (std::f64::consts::PI * t).cos()) / 2.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_schedule_matches_the_documented_rates() {
        // Epochs 1-5 at 1e-3, 6-10 at 5e-4, 11-20 at 2.5e-4, then 1.25e-4 (scheduler stepped
        // after each epoch, so epoch e runs at lr(e - 1)).
        let s = Schedule::reference();
        let at = |e: usize| s.lr(1e-3, e - 1);
        assert_eq!(at(1), 1e-3);
        assert_eq!(at(5), 1e-3);
        assert_eq!(at(6), 5e-4);
        assert_eq!(at(11), 2.5e-4);
        assert_eq!(at(20), 2.5e-4);
        assert_eq!(at(21), 1.25e-4);
    }
}
