//! The datasets a run can read, and where they are, behind one type the epoch loader serves
//! to training and evaluation alike.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use nalgebra::Vector3;

use crate::data::preprocess::depth::{Collision, DepthScale};
use crate::data::preprocess::footprint::{FootprintConfig, HorizontalAxis, PlatformWidth};
use crate::data::preprocess::normals::{NormalConfig, NormalPoint};
use crate::data::{
    DepthImage, FrameSource, OrfdConfig, OrfdDataset, RellisConfig, RellisDataset, Sample,
    SkippedFrame,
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

/// The space the surface-normal targets of L_sn are estimated in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormalTargets {
    /// The reference's pseudo cloud (row/100, col/100, scaled depth): a plane fitted there
    /// mixes pixel distance with depth, so the same slope gives a different normal at each
    /// range and row.
    #[default]
    Reference,
    /// Camera space in metres (the paper's surface normals): a slope reads the same at every
    /// range.
    Metric,
}

/// What the footprint cross-entropy L_ce is trained against.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Supervision {
    /// The footprint mask (the method: self-supervised from the path driven).
    #[default]
    Footprint,
    /// The split's freespace ground truth (ORFD layout only): the supervised upper bound.
    /// Traversable (255) is the positive class; everything else, non-traversable (0) and sky
    /// or void (128), is negative, as the evaluation scores them: the headline IoU counts
    /// traversable predictions on the sky as false positives, so an upper bound that ignored
    /// the sky would be trained on a different task than the one it is scored on. L_ce keeps
    /// its form (mean over positives + 0.1 x mean over negatives) and every other term is
    /// unchanged, so the target is the only difference from the footprint runs.
    GroundTruth,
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
    /// The space of the surface-normal targets.
    pub normal_targets: NormalTargets,
    /// Footprints as a rectangle this many metres wide across the direction of travel (the
    /// platform's width) instead of the reference's 0.5 m disk; `None`: the disk.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub footprint_width_m: Option<f64>,
    /// RELLIS-3D: keep only the reference's frame windows of sequences 00000-00004
    /// ([`crate::data::datasets::rellis::REFERENCE_WINDOWS`]); the ends of its sequences
    /// have no footprint.
    pub reference_windows: bool,
    /// Validation uses at most this many frames, the first of its list (0 = all); the
    /// reference validates RELLIS-3D on 1000. Applied after the windows and `max_frames`.
    pub val_frames: usize,
    /// ORFD: validation keeps only the frames that have a footprint, as the reference's
    /// validation list does.
    pub val_footprint_frames_only: bool,
    /// RELLIS-3D depth channel: the reference's rule (the scan's points written in random
    /// order, the last one winning a pixel) instead of the z-buffer (the nearest point wins).
    pub shuffled_depth: bool,
    /// The depth channel's scaling; absent: the layout's reference value (RELLIS-3D metres /
    /// 48 clipped to [0, 1], ORFD metres / 256).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth_scale: Option<DepthScale>,
    /// The target of L_ce in training (validation and model selection are unchanged).
    pub supervision: Supervision,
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
            normal_targets: NormalTargets::Reference,
            footprint_width_m: None,
            reference_windows: false,
            val_frames: 0,
            val_footprint_frames_only: false,
            shuffled_depth: false,
            depth_scale: None,
            supervision: Supervision::Footprint,
        }
    }
}

/// Applies the label options both layouts share (`normal_targets`, `footprint_width_m`) to a
/// layout's normal and footprint settings; `lateral_axis` is its LiDAR's sideways axis.
fn apply_label_options(
    cfg: &DataConfig,
    normals: &mut NormalConfig,
    footprint: Option<&mut FootprintConfig>,
    lateral_axis: HorizontalAxis,
) {
    if cfg.normal_targets == NormalTargets::Metric {
        *normals = NormalConfig::metric();
    }
    if let (Some(f), Some(width)) = (footprint, cfg.footprint_width_m) {
        f.platform = Some(PlatformWidth {
            width,
            lateral_axis,
        });
    }
}

/// What a frame's LiDAR says about its geometry, in the camera's full resolution.
pub struct MetricGeometry {
    /// Depth per pixel, metres (0 = no return).
    pub depth: DepthImage,
    /// Metric camera-space normals estimated from `depth`.
    pub normals: Vec<NormalPoint>,
    /// The up direction in camera coordinates (x right, y down, z forward): the world's up
    /// axis through the frame's pose, or the LiDAR's own up axis without one.
    pub up: Vector3<f64>,
}

/// RELLIS-3D or ORFD, opened for one split.
pub enum Source {
    Orfd(OrfdDataset),
    Rellis(RellisDataset),
}

/// How a split is served: with the reference's random flips or as it is, and for ORFD with
/// every frame or only those with a footprint.
#[derive(Clone, Copy)]
struct Serving {
    flips: bool,
    footprint_frames_only: bool,
    max_frames: Option<usize>,
    /// Count `max_frames` in the list of frames with a footprint (the reference's validation
    /// list) rather than before footprints are computed (cheaper, for training).
    limit_after_footprints: bool,
}

impl Source {
    /// Opens `split`; `training` selects the reference's training behaviour (flips, and for
    /// ORFD only frames that have a footprint), otherwise frames are served as they are.
    pub fn open(cfg: &DataConfig, split: &str, training: bool) -> crate::data::Result<Source> {
        let serving = Serving {
            flips: training,
            footprint_frames_only: training,
            max_frames: (cfg.max_frames > 0).then_some(cfg.max_frames),
            limit_after_footprints: false,
        };
        Source::open_serving(cfg, split, serving)
    }

    /// Opens the validation split as the reference validates: flipped at random like
    /// training (its loader flips in every mode but testing), at most `val_frames` frames
    /// and, with `val_footprint_frames_only`, only ORFD frames that have a footprint. `None`
    /// when the dataset has no such split.
    pub fn open_validation(cfg: &DataConfig) -> crate::data::Result<Option<Source>> {
        let split = &cfg.val_split;
        if !Source::has_split(cfg, split) {
            return Ok(None);
        }
        let limits = [cfg.max_frames, cfg.val_frames];
        let serving = Serving {
            flips: true,
            footprint_frames_only: cfg.val_footprint_frames_only,
            max_frames: limits.into_iter().filter(|&n| n > 0).min(),
            limit_after_footprints: true,
        };
        Source::open_serving(cfg, split, serving).map(Some)
    }

    fn open_serving(
        cfg: &DataConfig,
        split: &str,
        serving: Serving,
    ) -> crate::data::Result<Source> {
        let flip_probability = if serving.flips { 0.5 } else { 0.0 };
        match cfg.layout {
            DatasetLayout::Orfd => {
                let mut c = OrfdConfig::reference(split);
                c.sample.height = cfg.height;
                c.sample.width = cfg.width;
                c.sample.negate_flipped_normals = cfg.negate_flipped_normals;
                c.sample.flip_probability = flip_probability;
                c.sample.depth_scale = cfg.depth_scale.unwrap_or(DepthScale::ORFD);
                c.skip_bad_frames = cfg.skip_bad_frames;
                // ORFD's LiDAR looks along +y, so x is sideways.
                apply_label_options(cfg, &mut c.normals, c.footprint.as_mut(), HorizontalAxis::X);
                if let (FootprintHeights::Poses, Some(f)) =
                    (cfg.footprint_heights, c.footprint.as_mut())
                {
                    if let Some(z) = f.flatten_z.take() {
                        f.centre[2] = z;
                    }
                }
                let limit_later = serving.limit_after_footprints && serving.footprint_frames_only;
                c.max_frames = serving.max_frames.filter(|_| !limit_later);
                let mut ds = OrfdDataset::open(&cfg.root, c)?;
                if serving.footprint_frames_only {
                    ds.retain_frames_with_footprint()?;
                }
                if let (true, Some(max)) = (limit_later, serving.max_frames) {
                    ds.truncate(max);
                }
                Ok(Source::Orfd(ds))
            }
            DatasetLayout::Rellis => {
                let mut c = RellisConfig::reference();
                c.sample.height = cfg.height;
                c.sample.width = cfg.width;
                c.sample.negate_flipped_normals = cfg.negate_flipped_normals;
                c.sample.flip_probability = flip_probability;
                c.sample.depth_scale = cfg.depth_scale.unwrap_or(DepthScale::RELLIS);
                if cfg.shuffled_depth {
                    // The seed of each load is mixed in, so every epoch draws a new order.
                    c.collision = Collision::ShuffledLastWrite { seed: 0 };
                }
                c.sequences = rellis_sequences(split).map(String::from).collect();
                c.reference_windows = cfg.reference_windows;
                // The Ouster's x axis points backwards, so y is sideways.
                apply_label_options(cfg, &mut c.normals, c.footprint.as_mut(), HorizontalAxis::Y);
                c.max_frames = serving.max_frames;
                c.skip_bad_frames = cfg.skip_bad_frames;
                Ok(Source::Rellis(RellisDataset::open(&cfg.root, c)?))
            }
        }
    }

    /// Whether the dataset root holds `split` at all (an optional split may be absent).
    pub fn has_split(cfg: &DataConfig, split: &str) -> bool {
        match cfg.layout {
            DatasetLayout::Orfd => OrfdDataset::has_split(&cfg.root, split),
            DatasetLayout::Rellis => {
                let mut sequences = rellis_sequences(split).peekable();
                sequences.peek().is_some() && sequences.all(|s| cfg.root.join(s).is_dir())
            }
        }
    }

    /// Opens an optional split (validation) for evaluation: `None` when the dataset has no
    /// such split, an error when it has one that cannot be opened.
    pub fn open_if_present(cfg: &DataConfig, split: &str) -> crate::data::Result<Option<Source>> {
        match Source::has_split(cfg, split) {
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

    /// Frame `index`'s LiDAR depth, the metric camera-space normals estimated from it, and the
    /// up direction; `None` for RELLIS-3D, whose evaluation has no freespace ground truth.
    pub fn metric_geometry(&self, index: usize) -> crate::data::Result<Option<MetricGeometry>> {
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
        let depth = ds.depth(index)?;
        let normals = ds.normals_from(index, &depth, &NormalConfig::metric())?;
        Ok(Some(MetricGeometry { depth, normals, up }))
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
