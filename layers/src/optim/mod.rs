//! Optimizers (SGD with momentum/Nesterov/weight decay, Adam, AdamW) over parameter groups,
//! gradient clipping by total norm, and learning-rate schedules, following PyTorch's update
//! rules exactly.

mod optimizer;
mod schedule;

pub use optimizer::{clip_factor, GroupSettings, Optimizer, ParamGroup, ParamState, Rule};
pub use schedule::Schedule;
