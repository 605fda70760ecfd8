//! The datasets a run can read, and where they are, behind one type the epoch loader serves
//! to training and evaluation alike.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use nalgebra::Vector3;

use crate::data::preprocess::normals::{NormalConfig, NormalPoint};
use crate::data::{
    FrameSource, OrfdConfig, OrfdDataset, RellisConfig, RellisDataset, Sample, SkippedFrame,
};

/// Which layout a dataset root holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DatasetLayout {
    Orfd,
    Rellis,
}

/// Where the ORFD footprint's template sits in height.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FootprintHeights {
    /// The reference's: every template point forced to 1.25 m below the current LiDAR, a flat
    /// ground plane. On hills the footprint then leaves the ground (over a crest, into the sky).
    #[default]
    Flat,
    /// 1.25 m below each future LiDAR pose: the ground the platform actually stood on, as the
    /// reference's RELLIS-3D footprint does.
    Poses,
}

/// Where the data is and how it becomes samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DataConfig {
    pub layout: DatasetLayout,
    pub root: PathBuf,
    /// ORFD: split folders. RELLIS: comma-separated sequences.
    pub train_split: String,
    pub val_split: String,
    /// Sample size (the reference trains at 360 x 640).
    pub height: usize,
    pub width: usize,
    /// Use at most this many frames per split (0 = all).
    pub max_frames: usize,
    /// Leave out frames whose files are missing or bad, when the dataset opens
    /// ([`Source::skipped_at_open`]) and when they load, and list them, instead of stopping.
    /// Problems of a whole sequence (no poses for footprints, poses that do not match) stay
    /// errors.
    pub skip_bad_frames: bool,
    /// Negate the horizontal normal component of flipped samples (the reference does not).
    pub negate_flipped_normals: bool,
    /// ORFD: where the footprint template sits in height.
    pub footprint_heights: FootprintHeights,
}

impl Default for DataConfig {
    fn default() -> Self {
        DataConfig {
            layout: DatasetLayout::Orfd,
            root: PathBuf::from("runs/world"),
            train_split: "training".into(),
            val_split: "validation".into(),
            height: 360,
            width: 640,
            max_frames: 0,
            skip_bad_frames: false,
            negate_flipped_normals: false,
            footprint_heights: FootprintHeights::Flat,
        }
    }
}

/// RELLIS-3D or ORFD, opened for one split.
pub enum Source {
    Orfd(OrfdDataset),
    Rellis(RellisDataset),
}

impl Source {
    /// Opens `split`; `training` selects the reference's training behaviour (flips, and for
    /// ORFD only frames that have a footprint), otherwise frames are served as they are.
    pub fn open(cfg: &DataConfig, split: &str, training: bool) -> crate::data::Result<Source> {
        let max = (cfg.max_frames > 0).then_some(cfg.max_frames);
        match cfg.layout {
            DatasetLayout::Orfd => {
                let mut c = OrfdConfig::reference(split);
                c.sample.height = cfg.height;
                c.sample.width = cfg.width;
                c.sample.negate_flipped_normals = cfg.negate_flipped_normals;
                c.sample.flip_probability = if training { 0.5 } else { 0.0 };
                c.max_frames = max;
                c.skip_bad_frames = cfg.skip_bad_frames;
                if let (FootprintHeights::Poses, Some(f)) =
                    (cfg.footprint_heights, c.footprint.as_mut())
                {
                    if let Some(z) = f.flatten_z.take() {
                        f.centre[2] = z;
                    }
                }
                let mut ds = OrfdDataset::open(&cfg.root, c)?;
                if training {
                    ds.retain_frames_with_footprint()?;
                }
                Ok(Source::Orfd(ds))
            }
            DatasetLayout::Rellis => {
                let mut c = RellisConfig::reference();
                c.sample.height = cfg.height;
                c.sample.width = cfg.width;
                c.sample.negate_flipped_normals = cfg.negate_flipped_normals;
                c.sample.flip_probability = if training { 0.5 } else { 0.0 };
                c.sequences = rellis_sequences(split).map(String::from).collect();
                c.max_frames = max;
                c.skip_bad_frames = cfg.skip_bad_frames;
                Ok(Source::Rellis(RellisDataset::open(&cfg.root, c)?))
            }
        }
    }

    /// Opens an optional split (validation) for evaluation: `None` when the dataset has no
    /// such split, an error when it has one that cannot be opened.
    pub fn open_if_present(cfg: &DataConfig, split: &str) -> crate::data::Result<Option<Source>> {
        let present = match cfg.layout {
            DatasetLayout::Orfd => OrfdDataset::has_split(&cfg.root, split),
            DatasetLayout::Rellis => {
                let mut sequences = rellis_sequences(split).peekable();
                sequences.peek().is_some() && sequences.all(|s| cfg.root.join(s).is_dir())
            }
        };
        match present {
            true => Source::open(cfg, split, false).map(Some),
            false => Ok(None),
        }
    }

    pub fn root(&self) -> &Path {
        match self {
            Source::Orfd(d) => d.root(),
            Source::Rellis(d) => d.root(),
        }
    }

    /// Frames left out while opening because a file they need is missing or bad (only with
    /// `skip_bad_frames`), each with an error that names the file.
    pub fn skipped_at_open(&self) -> &[SkippedFrame] {
        match self {
            Source::Orfd(d) => d.skipped_at_open(),
            Source::Rellis(d) => d.skipped_at_open(),
        }
    }

    /// Metric camera-space normals of frame `index` (from its depth) and the up direction in
    /// camera coordinates (x right, y down, z forward): the world's up axis through the
    /// frame's pose, or the LiDAR's own up axis without one. `None` for RELLIS-3D, whose
    /// evaluation has no freespace ground truth.
    pub fn metric_normals_and_up(
        &self,
        index: usize,
    ) -> crate::data::Result<Option<(Vec<NormalPoint>, Vector3<f64>)>> {
        let Source::Orfd(ds) = self else {
            return Ok(None);
        };
        let calib = ds.calibration(index)?;
        let lidar_to_camera = calib.lidar_to_camera.fixed_view::<3, 3>(0, 0).into_owned();
        // The world's z axis in LiDAR coordinates is the third row of the LiDAR's rotation.
        let up_lidar = match ds.pose(index)? {
            Some(pose) => Vector3::new(pose[(2, 0)], pose[(2, 1)], pose[(2, 2)]),
            None => Vector3::z(),
        };
        let up = (lidar_to_camera * up_lidar).normalize();
        Ok(Some((ds.normals_with(index, &NormalConfig::metric())?, up)))
    }

    /// Whether frames carry freespace ground truth (then validation measures IoU).
    pub fn has_freespace(&self) -> bool {
        matches!(self, Source::Orfd(_))
    }
}

impl FrameSource for Source {
    fn len(&self) -> usize {
        match self {
            Source::Orfd(d) => d.len(),
            Source::Rellis(d) => d.len(),
        }
    }

    fn frame_name(&self, index: usize) -> String {
        match self {
            Source::Orfd(d) => d.frame_name(index),
            Source::Rellis(d) => d.frame_name(index),
        }
    }

    fn flip_probability(&self) -> f64 {
        match self {
            Source::Orfd(d) => d.flip_probability(),
            Source::Rellis(d) => d.flip_probability(),
        }
    }

    fn load_sample(&self, index: usize, flip: bool, seed: u64) -> crate::data::Result<Sample> {
        match self {
            Source::Orfd(d) => d.load_sample(index, flip, seed),
            Source::Rellis(d) => d.load_sample(index, flip, seed),
        }
    }
}

/// The sequences of a RELLIS split: its comma-separated names.
fn rellis_sequences(split: &str) -> impl Iterator<Item = &str> {
    split.split(',').map(str::trim).filter(|s| !s.is_empty())
}
