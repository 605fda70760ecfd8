//! The data side of FtFoot: reading RELLIS-3D and ORFD, the reference's preprocessing (depth
//! from LiDAR, footprints from poses, surface normals) cached to disk, and training samples
//! as plain `f32`/`u8` buffers. Independent of the autograd crates.

pub mod cache;
pub mod calib;
pub mod depth;
pub mod error;
pub mod footprint;
pub mod image_io;
pub mod kdtree;
pub mod lidar;
pub mod loader;
pub mod normal_file;
pub mod normal_image;
pub mod normals;
pub mod orfd;
pub mod poses;
pub mod rellis;
pub mod report;
pub mod resize;
pub mod sample;

pub use calib::Calibration;
pub use depth::{Collision, DepthImage, DepthScale};
pub use error::{DataError, Result};
pub use footprint::{footprint_mask, FootprintConfig, Mask};
pub use lidar::LidarPoint;
pub use loader::{EpochLoader, FrameSource, LoaderConfig};
pub use normal_image::NormalImage;
pub use normals::{estimate_normals, NormalConfig, NormalPoint, NormalSpace, PixelDepth};
pub use orfd::{OrfdConfig, OrfdDataset};
pub use rellis::{RellisConfig, RellisDataset};
pub use report::{Problem, ScanReport};
pub use resize::{Filter, ImageU8};
pub use sample::{build_sample, Sample, SampleConfig};
