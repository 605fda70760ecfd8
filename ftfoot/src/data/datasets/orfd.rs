//! ORFD in the flat layout the reference reads (section 5.2):
//! `<root>/Final_Dataset/<split>/{image_data/<ts>.png, sparse_depth/<ts>.png,
//! gt_image/<ts>_fillcolor.png, calib/<ts>.txt}` with poses in
//! `<root>/ORFD-custom/<split>/pose/pose_<seqkey>.csv`, the sequence key being the first 8
//! characters of the timestamp. Preprocessed files are cached in `<root>/ORFD-custom/<split>/`.
//!
//! The official per-sequence tree `<root>/<split>/<sequence>/{image_data, ...}` is read too;
//! there the sequence key is the folder name.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Matrix4;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cache::{Cache, CacheKey};
use super::report::{bad_frame, keep_good_frames, Problem, ScanReport};
use crate::data::error::{DataError, Result};
use crate::data::loader::{FrameSource, SkippedFrame};
use crate::data::mask::Mask;
use crate::data::preprocess::footprint::{footprint_mask_with_depth, FootprintConfig};
use crate::data::preprocess::normal_file::{read_normals_npy, write_normals_npy};
use crate::data::preprocess::normals::{estimate_normals, NormalConfig, NormalPoint, PixelDepth};
use crate::data::sample::{build_sample, FrameData, Sample, SampleConfig};
use crate::formats::calib::orfd::read_orfd_calibration;
use crate::formats::calib::Calibration;
use crate::formats::depth_png::DepthImage;
use crate::formats::freespace::{TRAVERSABLE, UNREACHABLE};
use crate::formats::image::{image_size, read_gray, read_rgb};
use crate::formats::poses::read_csv_poses;

/// Everything that selects and preprocesses ORFD frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrfdConfig {
    /// `training`, `validation` or `testing`.
    pub split: String,
    pub sample: SampleConfig,
    /// `None`: no footprints (the testing split needs none).
    pub footprint: Option<FootprintConfig>,
    pub normals: NormalConfig,
    /// The depth folder: `sparse_depth` (reference) or `dense_depth`.
    pub depth_folder: String,
    /// Normals skip the top part of the image (reference: rows < 2/5 of the height) ...
    pub normal_skip_top_fraction: f64,
    /// ... and depths beyond this (reference: value/4096 > 8, i.e. 128 m).
    pub normal_max_depth_m: f64,
    pub load_interval: usize,
    pub max_frames: Option<usize>,
    /// Where preprocessed files go; `None` means `<root>/ORFD-custom`.
    pub cache_dir: Option<PathBuf>,
    pub use_cache: bool,
    /// Leave out (and list) frames whose files are missing or bad instead of failing.
    #[serde(default)]
    pub skip_bad_frames: bool,
}

impl OrfdConfig {
    /// The reference's settings for a split.
    pub fn reference(split: &str) -> Self {
        OrfdConfig {
            split: split.to_string(),
            sample: SampleConfig::orfd(),
            footprint: Some(FootprintConfig::orfd()),
            normals: NormalConfig::orfd_reference(),
            depth_folder: "sparse_depth".into(),
            normal_skip_top_fraction: 0.4,
            normal_max_depth_m: 128.0,
            load_interval: 1,
            max_frames: None,
            cache_dir: None,
            use_cache: true,
            skip_bad_frames: false,
        }
    }
}

/// One ORFD frame and its files.
#[derive(Debug, Clone, PartialEq)]
pub struct OrfdFrame {
    /// The 13-digit millisecond timestamp.
    pub timestamp: String,
    /// The pose group: first 8 timestamp characters (flat layout) or the sequence folder.
    pub sequence: String,
    pub image: PathBuf,
    pub depth: PathBuf,
    pub calib: PathBuf,
    pub ground_truth: Option<PathBuf>,
    /// (pose group, line in its pose file); `None` when footprints are off or the group has
    /// no pose file.
    pub pose: Option<(usize, usize)>,
}

/// An ORFD split, scanned.
pub struct OrfdDataset {
    root: PathBuf,
    cfg: OrfdConfig,
    frames: Vec<OrfdFrame>,
    poses: Vec<Vec<Matrix4<f64>>>,
    /// `ORFD-custom/<split>/pose`, where the pose files are.
    pose_dir: PathBuf,
    cache: Cache,
    report: ScanReport,
    skipped: Vec<SkippedFrame>,
}

impl OrfdDataset {
    /// Whether `root` holds the split's folder at all (an optional split may be absent).
    pub fn has_split(root: &Path, split: &str) -> bool {
        split_folders(root, split).is_ok()
    }

    /// Scans `<root>/Final_Dataset/<split>` (or `<root>/<split>/<sequence>`) and checks every
    /// frame's files: image, depth and calibration present and readable (headers, and the
    /// calibration parsed and checked). A frame is named by its image or its calibration
    /// file, so a frame that lost either is still found. Errors: a missing split folder, and
    /// with footprints wanted a pose file that does not parse or does not match its frames.
    /// A bad frame is an error too, unless `cfg.skip_bad_frames`: then it is left out and
    /// listed in [`OrfdDataset::skipped_at_open`]. A missing ground-truth image or pose file
    /// (ORFD ships no poses) is only reported; training refuses the latter
    /// ([`OrfdDataset::retain_frames_with_footprint`]).
    pub fn open(root: &Path, cfg: OrfdConfig) -> Result<Self> {
        let folders = split_folders(root, &cfg.split)?;
        let mut report = ScanReport {
            root: root.to_path_buf(),
            ..ScanReport::default()
        };
        let mut skipped = Vec::new();
        // (sequence key, timestamp, folder), in natural order within each folder. Every
        // frame counts, bad or not: line i of a pose file is its key's i-th frame.
        let mut names = Vec::new();
        for (sequence, dir) in &folders {
            let mut stems = frame_stems(&dir.join("image_data"), "png", &mut report)?;
            stems.extend(frame_stems(&dir.join("calib"), "txt", &mut report)?);
            // Natural order of digit strings: shorter first, then lexicographic.
            stems.sort_by(|a, b| a.len().cmp(&b.len()).then(a.cmp(b)));
            stems.dedup();
            for ts in stems {
                let key = sequence.clone().unwrap_or_else(|| ts[..8].to_string());
                names.push((key, ts, dir.clone()));
            }
        }

        let custom = root.join("ORFD-custom").join(&cfg.split);
        let cache = Cache::new(
            cfg.cache_dir
                .clone()
                .map(|d| d.join(&cfg.split))
                .unwrap_or_else(|| custom.clone()),
        );
        let mut frames = Vec::new();
        for (key, ts, dir) in &names {
            let gt = dir.join("gt_image").join(format!("{ts}_fillcolor.png"));
            let ground_truth = if gt.is_file() {
                Some(gt)
            } else {
                report.problems.push(Problem::MissingOptional {
                    frame: ts.clone(),
                    missing: gt,
                });
                None
            };
            frames.push(OrfdFrame {
                timestamp: ts.clone(),
                sequence: key.clone(),
                image: dir.join("image_data").join(format!("{ts}.png")),
                depth: dir.join(&cfg.depth_folder).join(format!("{ts}.png")),
                calib: dir.join("calib").join(format!("{ts}.txt")),
                ground_truth,
                pose: None,
            });
        }
        let pose_dir = custom.join("pose");
        let poses = match cfg.footprint {
            Some(_) => Self::attach_poses(&names, &mut frames, &pose_dir, &mut report)?,
            None => Vec::new(),
        };
        let mut frames: Vec<OrfdFrame> = frames
            .into_iter()
            .step_by(cfg.load_interval.max(1))
            .collect();
        if let Some(max) = cfg.max_frames {
            frames.truncate(max);
        }
        // Headers and a small text file per frame: what a bad frame would fail on at load.
        let frames = keep_good_frames(
            frames,
            cfg.skip_bad_frames,
            &mut skipped,
            |f| f.timestamp.clone(),
            |f| {
                image_size(&f.image)?;
                image_size(&f.depth)?;
                read_orfd_calibration(&f.calib)?;
                if let Some(gt) = &f.ground_truth {
                    image_size(gt)?;
                }
                Ok(())
            },
        )?;
        report.frames = frames.len();
        report.frames_with_poses = frames.iter().filter(|f| f.pose.is_some()).count();
        Ok(OrfdDataset {
            root: root.to_path_buf(),
            cfg,
            frames,
            poses,
            pose_dir,
            cache,
            report,
            skipped,
        })
    }

    /// Reads one pose file per sequence key; line i belongs to the key's i-th frame (every
    /// frame of the split counts, as the reference's pose estimation saw them all). A missing
    /// file is reported (those frames get no footprint); one that does not parse or whose
    /// line count differs from the key's frames is an error.
    fn attach_poses(
        names: &[(String, String, PathBuf)],
        frames: &mut [OrfdFrame],
        pose_dir: &Path,
        report: &mut ScanReport,
    ) -> Result<Vec<Vec<Matrix4<f64>>>> {
        let mut groups: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for (key, ts, _) in names {
            groups.entry(key).or_default().push(ts);
        }
        let mut poses = Vec::new();
        for (key, members) in groups {
            let path = pose_file(pose_dir, key);
            if !path.is_file() {
                report.problems.push(Problem::MissingPoses { path });
                continue;
            }
            let p = read_csv_poses(&path)?;
            if p.len() != members.len() {
                return Err(DataError::PoseCount {
                    path,
                    poses: p.len(),
                    frames: members.len(),
                    frame_kind: "images",
                    first_missing: None,
                });
            }
            for frame in frames.iter_mut() {
                if frame.sequence != key {
                    continue;
                }
                if let Some(line) = members.iter().position(|m| *m == frame.timestamp) {
                    frame.pose = Some((poses.len(), line));
                }
            }
            poses.push(p);
        }
        Ok(poses)
    }

    /// Frames left out while opening (or while [`OrfdDataset::retain_frames_with_footprint`]
    /// computed footprints) because a file they need is missing or bad, each with its error;
    /// only with `skip_bad_frames`, otherwise the first bad frame is an error.
    pub fn skipped_at_open(&self) -> &[SkippedFrame] {
        &self.skipped
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn config(&self) -> &OrfdConfig {
        &self.cfg
    }

    pub fn report(&self) -> &ScanReport {
        &self.report
    }

    pub fn frames(&self) -> &[OrfdFrame] {
        &self.frames
    }

    fn frame(&self, index: usize) -> Result<&OrfdFrame> {
        self.frames.get(index).ok_or(DataError::FrameIndex {
            index,
            len: self.frames.len(),
        })
    }

    fn cached<T>(
        &self,
        key: CacheKey,
        compute: impl FnOnce() -> Result<T>,
        read: impl Fn(&Path) -> Result<T>,
        write: impl Fn(&Path, &T) -> Result<()>,
    ) -> Result<T> {
        if !self.cfg.use_cache {
            return compute();
        }
        self.cache.load_or_compute(&key, read, compute, write)
    }

    pub fn calibration(&self, index: usize) -> Result<Calibration> {
        Ok(read_orfd_calibration(&self.frame(index)?.calib)?)
    }

    /// The frame's depth image (`depth_folder`), metres.
    pub fn depth(&self, index: usize) -> Result<DepthImage> {
        Ok(DepthImage::read_png(&self.frame(index)?.depth)?)
    }

    /// The frame's LiDAR pose (LiDAR to world), when its sequence has poses.
    pub fn pose(&self, index: usize) -> Result<Option<Matrix4<f64>>> {
        Ok(self
            .frame(index)?
            .pose
            .map(|(group, line)| self.poses[group][line]))
    }

    /// Normals estimated from the frame's depth in `normals`' space, over the rows and
    /// depths the reference uses.
    pub fn normals_with(&self, index: usize, normals: &NormalConfig) -> Result<Vec<NormalPoint>> {
        self.normals_from(index, &self.depth(index)?, normals)
    }

    /// [`Self::normals_with`] from frame `index`'s depth image when it is already read.
    pub fn normals_from(
        &self,
        index: usize,
        depth: &DepthImage,
        normals: &NormalConfig,
    ) -> Result<Vec<NormalPoint>> {
        let calib = self.calibration(index)?;
        let first_row = (self.cfg.normal_skip_top_fraction * depth.height as f64).ceil() as usize;
        let mut pixels = Vec::new();
        for row in first_row..depth.height {
            for col in 0..depth.width {
                let d = depth.at(row, col) as f64;
                if d > 0.0 && d <= self.cfg.normal_max_depth_m {
                    pixels.push(PixelDepth {
                        row: row as f64,
                        col: col as f64,
                        depth: d,
                    });
                }
            }
        }
        Ok(estimate_normals(&pixels, &calib.intrinsics, normals))
    }

    /// Normals from the sparse depth (reference `orfd_surface_normal_from_depth`); cached.
    pub fn normals(&self, index: usize) -> Result<Vec<NormalPoint>> {
        let frame = self.frame(index)?;
        let compute = || self.normals_with(index, &self.cfg.normals);
        let key = CacheKey {
            kind: "surface_normal",
            settings: format!(
                "{} {} top {} max {}",
                self.cfg.normals.cache_tag(),
                self.cfg.depth_folder,
                self.cfg.normal_skip_top_fraction,
                self.cfg.normal_max_depth_m
            ),
            default_settings: format!(
                "{} sparse_depth top 0.4 max 128",
                NormalConfig::orfd_reference().cache_tag()
            ),
            file: format!("{}.npy", frame.timestamp),
        };
        self.cached(key, compute, read_normals_npy, |p, n| {
            write_normals_npy(p, n)
        })
    }

    /// The frame's footprint at full resolution, `None` without poses; cached.
    pub fn footprint(&self, index: usize) -> Result<Option<Mask>> {
        let frame = self.frame(index)?;
        let (Some(cfg), Some((group, line))) = (&self.cfg.footprint, frame.pose) else {
            return Ok(None);
        };
        let compute = || -> Result<Mask> {
            let size = image_size(&frame.image)?;
            let depth = match cfg.occlusion {
                Some(_) => Some(self.depth(index)?),
                None => None,
            };
            let calib = self.calibration(index)?;
            footprint_mask_with_depth(&self.poses[group], line, &calib, size, cfg, depth.as_ref())
        };
        let key = CacheKey {
            kind: "foot_print",
            settings: cfg.cache_tag(),
            default_settings: FootprintConfig::orfd().cache_tag(),
            file: format!("{}.png", frame.timestamp),
        };
        self.cached(
            key,
            compute,
            |p| Ok(Mask::read_png(p)?),
            |p, m| Ok(m.write_png(p)?),
        )
        .map(Some)
    }

    /// The freespace ground truth, 1 where the PNG is exactly 255 (the reference's rule).
    pub fn freespace(&self, index: usize) -> Result<Option<Mask>> {
        Ok(self.ground_truth(index)?.map(|(free, _)| free))
    }

    /// The freespace ground truth and its ground region: 1 wherever the PNG is not
    /// [`UNREACHABLE`] (the procedural world's value for sky and rays that leave the map).
    pub fn ground_truth(&self, index: usize) -> Result<Option<(Mask, Mask)>> {
        let Some(path) = &self.frame(index)?.ground_truth else {
            return Ok(None);
        };
        let gray = read_gray(path)?;
        Ok(Some((
            Mask::from_image(&gray, |v| v == TRAVERSABLE),
            Mask::from_image(&gray, |v| v != UNREACHABLE),
        )))
    }

    /// Keeps only frames with a non-empty footprint, as the reference's training and
    /// validation lists do (computing and caching every footprint, in parallel). Returns how
    /// many frames were dropped. A frame whose sequence has no pose file is an error (it
    /// would silently leave training); a footprint that fails is a bad frame (an error, or
    /// skipped and listed with `skip_bad_frames`).
    pub fn retain_frames_with_footprint(&mut self) -> Result<usize> {
        if self.cfg.footprint.is_some() {
            if let Some(frame) = self.frames.iter().find(|f| f.pose.is_none()) {
                return Err(DataError::MissingPoses {
                    path: pose_file(&self.pose_dir, &frame.sequence),
                });
            }
        }
        let footprints = (0..self.frames.len())
            .into_par_iter()
            .map(|i| Ok(self.footprint(i)?.is_some_and(|m| m.count() > 0)))
            .collect::<Vec<Result<bool>>>();
        let mut keep = Vec::with_capacity(footprints.len());
        for (frame, footprint) in self.frames.iter().zip(footprints) {
            keep.push(match footprint {
                Ok(non_empty) => non_empty,
                Err(e) => {
                    let name = frame.timestamp.clone();
                    bad_frame(self.cfg.skip_bad_frames, &mut self.skipped, name, e)?;
                    false
                }
            });
        }
        let before = self.frames.len();
        let mut flags = keep.into_iter();
        self.frames.retain(|_| flags.next().unwrap_or(false));
        self.report.frames = self.frames.len();
        self.report.frames_with_poses = self.frames.len();
        Ok(before - self.frames.len())
    }

    /// Keeps the first `max` frames.
    pub fn truncate(&mut self, max: usize) {
        self.frames.truncate(max);
        self.report.frames = self.frames.len();
        self.report.frames_with_poses = self.report.frames_with_poses.min(self.frames.len());
    }

    /// All preprocessing of a frame at full resolution.
    pub fn frame_data(&self, index: usize) -> Result<FrameData> {
        let frame = self.frame(index)?;
        let truth = self.ground_truth(index)?;
        Ok(FrameData {
            name: frame.timestamp.clone(),
            rgb: read_rgb(&frame.image)?,
            depth: self.depth(index)?,
            normals: self.normals(index)?,
            footprint: self.footprint(index)?,
            freespace: truth.as_ref().map(|t| t.0.clone()),
            ground_region: truth.map(|t| t.1),
        })
    }
}

/// The pose file of a sequence key.
fn pose_file(pose_dir: &Path, key: &str) -> PathBuf {
    pose_dir.join(format!("pose_{key}.csv"))
}

/// The frame time stamps (file stems of 8 or more digits) of the `.ext` files in `dir`; other
/// names go to the report. A missing folder has none (its frames then lack that file).
fn frame_stems(dir: &Path, ext: &str, report: &mut ScanReport) -> Result<Vec<String>> {
    let mut stems = Vec::new();
    if !dir.is_dir() {
        return Ok(stems);
    }
    for entry in std::fs::read_dir(dir).map_err(|e| DataError::io(dir, e))? {
        let path = entry.map_err(|e| DataError::io(dir, e))?.path();
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        if path.extension().is_some_and(|e| e == ext)
            && stem.len() >= 8
            && stem.bytes().all(|b| b.is_ascii_digit())
        {
            stems.push(stem.to_string());
        } else {
            report.problems.push(Problem::UnexpectedName { path });
        }
    }
    Ok(stems)
}

/// The folders of a split: the flat `Final_Dataset/<split>` (no sequence key of its own) or
/// every sequence folder of `<split>/` holding `image_data`.
fn split_folders(root: &Path, split: &str) -> Result<Vec<(Option<String>, PathBuf)>> {
    let flat = root.join("Final_Dataset").join(split);
    if flat.join("image_data").is_dir() {
        return Ok(vec![(None, flat)]);
    }
    let tree = root.join(split);
    let mut folders = Vec::new();
    if tree.is_dir() {
        for entry in std::fs::read_dir(&tree).map_err(|e| DataError::io(&tree, e))? {
            let dir = entry.map_err(|e| DataError::io(&tree, e))?.path();
            if dir.join("image_data").is_dir() {
                let name = dir.file_name().map(|n| n.to_string_lossy().into_owned());
                folders.push((name, dir));
            }
        }
    }
    folders.sort();
    if folders.is_empty() {
        return Err(DataError::Layout {
            path: root.to_path_buf(),
            message: format!(
                "no ORFD split `{split}`: expected Final_Dataset/{split}/image_data or {split}/<sequence>/image_data"
            ),
        });
    }
    Ok(folders)
}

impl FrameSource for OrfdDataset {
    fn len(&self) -> usize {
        self.frames.len()
    }

    fn frame_name(&self, index: usize) -> String {
        self.frames
            .get(index)
            .map_or_else(|| format!("#{index}"), |f| f.timestamp.clone())
    }

    fn flip_probability(&self) -> f64 {
        self.cfg.sample.flip_probability
    }

    fn load_sample(&self, index: usize, flip: bool, _seed: u64) -> Result<Sample> {
        build_sample(&self.frame_data(index)?, &self.cfg.sample, flip)
    }

    fn prepare(&self, index: usize) -> Result<()> {
        self.normals(index)?;
        self.footprint(index)?;
        Ok(())
    }
}
