//! Driving: platforms as data, their per-vertex ground-truth traversability, and the route a platform drives.

pub mod drive;
pub mod platform;
pub mod traversability;
