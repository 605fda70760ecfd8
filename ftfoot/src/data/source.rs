//! The datasets a run can read, and where they are, behind one type the epoch loader serves
//! to training and evaluation alike.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::data::{FrameSource, OrfdConfig, OrfdDataset, RellisConfig, RellisDataset, Sample};

/// Which layout a dataset root holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DatasetLayout {
    Orfd,
    Rellis,
}

/// Where the data is and how it becomes samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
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
    /// Skip frames that fail to load and count them, instead of stopping.
    pub skip_bad_frames: bool,
    /// Negate the horizontal normal component of flipped samples (the reference does not).
    pub negate_flipped_normals: bool,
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
                c.sequences = split
                    .split(',')
                    .map(str::trim)
                    .filter(|s| !s.is_empty())
                    .map(String::from)
                    .collect();
                c.max_frames = max;
                Ok(Source::Rellis(RellisDataset::open(&cfg.root, c)?))
            }
        }
    }

    pub fn root(&self) -> &Path {
        match self {
            Source::Orfd(d) => d.root(),
            Source::Rellis(d) => d.root(),
        }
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
