//! A deterministic procedural off-road world: terrain, semantic classes, platforms with
//! per-platform ground-truth traversability, a camera and a spinning LiDAR, routes driven by a
//! platform on its own ground truth, and writers for the RELLIS-3D and ORFD layouts.
//!
//! The same seed and options always give the same world and byte-identical files. The world
//! frame is x east, y north, z up, metres, with the map spanning [0, size]² ; every pose and
//! cost map written refers to it.

pub mod camera;
pub mod classes;
pub mod conditions;
pub mod contact_sheet;
pub mod drive;
pub mod extras;
pub mod generate;
pub mod grid_filter;
pub mod heightfield;
pub mod heightfield_ray;
pub mod lidar;
pub mod noise;
pub mod orfd_layout;
pub mod placement;
pub mod platform;
pub mod rellis_layout;
pub mod render;
pub mod scene;
pub mod terrain;
pub mod traversability;
pub mod trees;

pub use camera::{CameraConfig, Rig};
pub use classes::{Class, ALL_CLASSES};
pub use conditions::{Conditions, Lighting};
pub use drive::{drive, Drive};
pub use generate::{generate, GenerateConfig, GenerateSummary, Layout, PreparedWorld};
pub use heightfield::HeightField;
pub use lidar::{LidarConfig, LidarPoint};
pub use platform::{Platform, PlatformKind, ALL_PLATFORMS};
pub use render::{render_frame, FrameRender};
pub use scene::{Layer, SceneHit, World, WorldConfig};
pub use traversability::Traversability;

/// Everything that can go wrong building a world or writing a dataset.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// A configuration value is out of range.
    #[error("invalid {field} configuration: {reason}")]
    InvalidConfig {
        /// Which setting.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// No drivable route between two waypoints, or no place to start.
    #[error("no route for platform {platform}: {reason}")]
    NoRoute {
        /// Platform name.
        platform: &'static str,
        /// Why.
        reason: String,
    },
    /// A file or folder could not be written (or an image not encoded).
    #[error(transparent)]
    Format(#[from] crate::formats::FormatError),
}
