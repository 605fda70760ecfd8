//! Evaluation: freespace metrics from a confusion matrix, threshold sweeps, and baselines.

pub mod by_range;
pub mod figure;
pub mod geometry;
pub mod metrics;
pub mod normalisation;
pub mod plot;
pub mod predict;
pub mod row_prior;
pub mod run;
pub mod scoring;

pub use metrics::{Confusion, FreespaceScores, ThresholdSweep};
