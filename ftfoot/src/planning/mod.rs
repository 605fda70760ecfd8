//! Planning on traversability: per-frame predictions accumulated into a global cost map,
//! paths planned on it, and simulated platforms driving them.
//!
//! - `grid`: the top-down grid geometry and cost grids every step shares.
//! - `world_truth`: the procedural world's true cost maps, ground and driven route.
//! - `views`: each method's per-frame traversability (model, geometry, footprint, truth).
//! - `accumulate`: per-frame traversability, depth and pose -> the global cost map.
//! - `costmap`: one method's map over a run of frames, and its agreement with the truth.
//! - `map_files`: accumulated maps written and read back, the world's truth maps read.
//! - `planners`: A*, RRT* and T-RRT* on an inflated cost grid.
//! - `polyline`: length, cross-track error and Hausdorff distance of ground-plane polylines.
//! - `trials`: simulated path-following trials (vehicle, pure pursuit, failures).
//! - `benchmark`: routes, every method's map, plans and trials, and the table.
//! - `report`: the benchmark's tables, per-plan results and route figures, written.
//! - `figure`: a cost map with paths over it, axes in metres and a legend.
//! - `error`: what can go wrong, naming the file or setting.

pub mod accumulate;
pub mod benchmark;
pub mod costmap;
pub mod error;
pub mod figure;
pub mod grid;
pub mod map_files;
pub mod planners;
pub mod polyline;
pub mod report;
pub mod trials;
pub mod views;
pub mod world_truth;

pub use error::PlanningError;
