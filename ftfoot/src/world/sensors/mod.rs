//! Sensors: the camera rig and its renderer, the spinning LiDAR, lighting and weather.

pub mod camera;
pub mod conditions;
pub mod lidar;
pub mod render;
