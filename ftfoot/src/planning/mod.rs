//! Planning on traversability: per-frame predictions accumulated into a global cost map,
//! paths planned on it, and simulated platforms driving them.
//!
//! - `grid`: the top-down grid geometry and cost grids every step shares.
//! - `trials`: simulated platforms following a path on the ground truth, and path metrics.

pub mod grid;
pub mod trials;
