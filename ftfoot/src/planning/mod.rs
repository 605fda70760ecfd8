//! Planning on traversability: per-frame predictions accumulated into a global cost map,
//! paths planned on it, and simulated platforms driving them.
//!
//! - `grid`: the top-down grid geometry and cost grids every step shares.
//! - `planners`: A*, RRT* and T-RRT* on a cost grid, scored by one shared edge cost.

pub mod grid;
pub mod planners;
