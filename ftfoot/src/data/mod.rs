//! The data side of FtFoot: reading RELLIS-3D and ORFD, the reference's preprocessing (depth
//! from LiDAR, footprints from poses, surface normals) cached to disk, and training samples
//! as plain `f32`/`u8` buffers. Independent of the autograd crates.
//!
//! ```text
//! let dataset = RellisDataset::open(root, RellisConfig::reference())?;   // or OrfdDataset
//! print!("{}", dataset.report());                // what is present and what is missing
//! let loader = EpochLoader::new(Arc::new(dataset), &LoaderConfig::default(), epoch);
//! for sample in loader { let sample = sample?; /* rgbd (4,H,W), normals (3,H,W), ... */ }
//! ```
//!
//! Files, top to bottom of the pipeline:
//! - `calib`, `poses`, `lidar`, `image_io`: the file formats of both datasets.
//! - `depth`: LiDAR -> sparse depth image (z-buffer or the reference's random last write).
//! - `footprint`: future poses -> footprint mask (reference disk, width and occlusion options).
//! - `kdtree`, `normals`, `normal_file`, `normal_image`: PCA normals, their `.npy` cache and
//!   the splatted per-pixel target.
//! - `resize`: Pillow-exact bilinear/bicubic resizing.
//! - `sample`: frame data -> training sample (resize, crop, scaling, flip).
//! - `rellis`, `orfd`, `report`, `cache`: the two dataset layouts, their scan report and the
//!   `-custom` cache of preprocessed files.
//! - `loader`: seeded epochs with parallel prefetch.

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
mod rellis_files;
pub mod report;
pub mod resize;
pub mod sample;
pub mod source;

pub use calib::Calibration;
pub use depth::{Collision, DepthImage, DepthScale};
pub use error::{DataError, Result};
pub use footprint::{footprint_mask, FootprintConfig, Mask};
pub use lidar::LidarPoint;
pub use loader::{prepare_all, EpochLoader, FrameSource, LoaderConfig, SkippedFrame};
pub use normal_image::NormalImage;
pub use normals::{estimate_normals, NormalConfig, NormalPoint, NormalSpace, PixelDepth};
pub use orfd::{OrfdConfig, OrfdDataset};
pub use rellis::{RellisConfig, RellisDataset};
pub use report::{Problem, ScanReport};
pub use resize::{Filter, ImageU8};
pub use sample::{build_sample, Sample, SampleConfig};
pub use source::{DataConfig, DatasetLayout, Source};
