//! Training: AdamW with the reference's two parameter groups, MultiStepLR per epoch, a JSONL
//! log of every step and epoch, a checkpoint every epoch and of the best validation metric
//! (written atomically), and exact resumes (model, optimizer, schedule, dropout masks and the
//! per-step random draws, which derive from (seed, epoch, step)).
//!
//! - `config`: what a run is told; `preset`: the reference's protocol per dataset;
//!   `selection`: which metric picks the best model; `validation_loss`: the RELLIS-3D
//!   validation pass.
//! - `batch`, `selfsup`, `step`: one step's inputs, consistency transform and losses.
//! - `optimizer`: AdamW's groups, without the parameters the config holds fixed.
//! - `trainer`: the loop; `log`, `checkpointing`: what it writes.

pub mod batch;
pub mod checkpointing;
pub mod config;
pub mod log;
pub mod look_up;
pub mod optimizer;
pub mod preset;
pub mod recalibrate;
pub mod selection;
pub mod selfsup;
pub mod step;
pub mod trainer;
pub mod validation_loss;

pub use config::{OptimConfig, TrainConfig};
pub use preset::Preset;
pub use selection::SelectionMetric;
pub use trainer::{train, TrainSummary};
