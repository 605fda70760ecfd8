//! Evaluation: freespace metrics from a confusion matrix, threshold sweeps, and baselines.

pub mod metrics;
pub mod plot;

pub use metrics::{Confusion, FreespaceScores, ThresholdSweep};
