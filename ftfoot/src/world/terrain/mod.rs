//! Terrain: noise, height fields and their ray casting, grid filters, the semantic classes, their placement, trails, obstacles, trees, and the scene that holds them.

pub mod classes;
pub mod grid_filter;
pub mod heightfield;
pub mod heightfield_ray;
pub mod hills;
pub mod noise;
pub mod obstacles;
pub mod placement;
pub mod scene;
pub mod trails;
pub mod trees;
pub mod vertex_grid;
