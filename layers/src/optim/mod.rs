//! Optimizers (SGD with momentum/Nesterov/weight decay, Adam, AdamW) over parameter groups,
//! and learning-rate schedules, following PyTorch's update rules exactly.

mod optimizer;
mod schedule;

pub use optimizer::{GroupSettings, Optimizer, ParamGroup, ParamState, Rule};
pub use schedule::Schedule;
