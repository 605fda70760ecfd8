//! Simulated path-following trials: a platform's vehicle follows a planned path with pure
//! pursuit on the world's ground truth, under actuation and localisation noise, and each
//! trial ends reached or failed (forbidden ground, tipped over, timed out, left the map).
//!
//! - `vehicle`: the vehicle of a platform and its kinematic (curvature-limited) model.
//! - `pure_pursuit`: the path follower, with progress tracked forward along the path.
//! - `trial`: one trial, many in parallel, their config and summary.

pub mod pure_pursuit;
pub mod trial;
pub mod vehicle;

pub use pure_pursuit::PurePursuit;
pub use trial::{
    run_trial, run_trial_outcomes, run_trials, Failure, FailureCounts, TrialConfig,
    TrialConfigError, TrialOutcome, TrialSummary,
};
pub use vehicle::{turning_radius_m, Vehicle, VehicleState};
