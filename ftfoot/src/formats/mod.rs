//! The dataset file formats, each with its reader and its writer: the loaders read RELLIS-3D
//! and ORFD through them and the procedural world writes through them, so the two cannot
//! drift apart. Depends on nothing else in the crate.
//!
//! - `kitti_scan`: KITTI `.bin` LiDAR scans and RELLIS `.label` files.
//! - `poses`: RELLIS `poses.txt` (KITTI 3x4) and ORFD pose CSVs (4x4).
//! - `calib`: RELLIS `camera_info.txt` + `transforms.yaml`, ORFD `calib/<ts>.txt`.
//! - `depth_png`: uint16 PNGs of metres x 256.
//! - `cost_map`: top-down cost and height maps with the `meta.json` that places them.
//! - `freespace`: the values of ORFD ground-truth images.
//! - `image`: 8-bit images in memory and as JPEG/PNG files.
//! - `pinhole`: the camera model and its projection rule.
//! - `files`, `error`: whole-file plumbing and the error that names the file.

pub mod calib;
pub mod cost_map;
pub mod depth_png;
pub mod error;
pub mod files;
pub mod freespace;
pub mod image;
pub mod kitti_scan;
pub mod pinhole;
pub mod poses;

pub use calib::Calibration;
pub use depth_png::DepthImage;
pub use error::FormatError;
pub use image::ImageU8;
pub use kitti_scan::LidarPoint;
pub use pinhole::{Pinhole, Projected};
