//! The data side of FtFoot: reading RELLIS-3D and ORFD, the reference's preprocessing (depth
//! from LiDAR, footprints from poses, surface normals) cached to disk, and training samples
//! as plain `f32`/`u8` buffers. Independent of the autograd crates.
//!
//! ```text
//! let dataset = RellisDataset::open(root, RellisConfig::reference())?;   // or OrfdDataset
//! print!("{}", dataset.report());                // what is odd or optional but absent
//! dataset.skipped_at_open();                     // bad frames left out (`skip_bad_frames`)
//! let loader = EpochLoader::new(Arc::new(dataset), &LoaderConfig::default(), epoch);
//! for sample in loader { let sample = sample?; /* rgbd (4,H,W), normals (3,H,W), ... */ }
//! ```
//!
//! Folders, top to bottom of the pipeline (the file formats themselves live in
//! `crate::formats`):
//! - `preprocess/`: `depth` (LiDAR -> sparse depth image, z-buffer or the reference's random
//!   last write), `footprint` (future poses -> footprint mask), `kdtree`, `normals`,
//!   `normal_file`, `normal_image` (PCA normals, their `.npy` cache and the splatted per-pixel
//!   target), `resize` (Pillow-exact bilinear/bicubic resizing).
//! - `datasets/`: `rellis`, `rellis_files`, `orfd`, `report`, `cache`: the two dataset
//!   layouts, their scan report (and the rule for what is an error, a skipped frame or only
//!   reported) and the `-custom` cache of preprocessed files.
//! - `mask`: binary per-pixel labels (footprints, free space).
//! - `sample`: frame data -> training sample (resize, crop, scaling, flip).
//! - `loader`: seeded epochs with parallel prefetch.

pub mod datasets;
pub mod error;
pub mod loader;
pub mod mask;
pub mod preprocess;
pub mod sample;
pub mod source;

pub use crate::formats::{Calibration, DepthImage, ImageU8, LidarPoint};
pub use datasets::orfd::{OrfdConfig, OrfdDataset};
pub use datasets::rellis::{RellisConfig, RellisDataset};
pub use datasets::report::{Problem, ScanReport};
pub use error::{DataError, Result};
pub use loader::{prepare_all, skip_if_bad, EpochLoader, FrameSource, LoaderConfig, SkippedFrame};
pub use mask::Mask;
pub use preprocess::depth::{Collision, DepthScale};
pub use preprocess::footprint::{footprint_mask, FootprintConfig};
pub use preprocess::normal_image::NormalImage;
pub use preprocess::normals::{
    estimate_normals, NormalConfig, NormalPoint, NormalSpace, PixelDepth,
};
pub use preprocess::resize::Filter;
pub use sample::{build_sample, Sample, SampleConfig};
pub use source::{
    DataConfig, DatasetLayout, FootprintHeights, MetricGeometry, NormalTargets, Source, Supervision,
};
