//! A deterministic procedural off-road world: terrain, semantic classes, platforms with
//! per-platform ground-truth traversability, a camera and a spinning LiDAR, routes driven by a
//! platform on its own ground truth, and writers for the RELLIS-3D and ORFD layouts.
//!
//! The same seed and options always give the same world and byte-identical files. The world
//! frame is x east, y north, z up, metres, with the map spanning [0, size]² ; every pose and
//! cost map written refers to it.
//!
//! Folders in pipeline order: `terrain` (the ground and what stands on it), `sensors` (camera,
//! LiDAR, lighting), `driving` (platforms, their ground truth, the route), `writers` (the
//! dataset layouts and extras, through `crate::formats`); `generate` ties them together and
//! `contact_sheet` draws a preview.

pub mod contact_sheet;
pub mod driving;
pub mod generate;
pub mod sensors;
pub mod terrain;
pub mod writers;

pub use driving::drive::{drive, Drive};
pub use driving::platform::{Platform, PlatformKind, ALL_PLATFORMS};
pub use driving::traversability::Traversability;
pub use generate::{generate, GenerateConfig, GenerateSummary, Layout, PreparedWorld};
pub use sensors::camera::{CameraConfig, Rig};
pub use sensors::conditions::{Conditions, Lighting};
pub use sensors::lidar::{LidarConfig, LidarPoint};
pub use sensors::render::{render_frame, FrameRender};
pub use terrain::classes::{Class, ALL_CLASSES};
pub use terrain::heightfield::HeightField;
pub use terrain::scene::{Layer, SceneHit, World, WorldConfig};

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
