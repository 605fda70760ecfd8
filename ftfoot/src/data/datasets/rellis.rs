//! RELLIS-3D as the reference reads it (section 5.1): `<root>/<seq 5 digits>/` with
//! `pylon_camera_node/frame<6>-<stamp>.jpg`, `os1_cloud_node_kitti_bin/<6>.bin`, `poses.txt`,
//! `camera_info.txt` and `transforms.yaml` (the last two may also sit in the calibration
//! download's `<root>/../Rellis_3D/<seq>/`). Preprocessed files are cached in
//! `<root>-custom/<seq>/` like the reference's `Rellis-3D-custom`.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix4, Vector3};
use serde::{Deserialize, Serialize};

use super::cache::{Cache, CacheKey};
use super::rellis_files::{
    file_name, first_existing, list_dir, list_images, list_scans, read_poses, scan_path,
};
use super::report::{bad_frame, keep_good_frames, Problem, ScanReport};
use crate::data::error::{DataError, Result};
use crate::data::loader::{FrameSource, SkippedFrame};
use crate::data::mask::Mask;
use crate::data::preprocess::depth::{project_depth, Collision};
use crate::data::preprocess::footprint::{footprint_mask_with_depth, FootprintConfig};
use crate::data::preprocess::normal_file::{read_normals_npy, write_normals_npy};
use crate::data::preprocess::normals::{estimate_normals, NormalConfig, NormalPoint, PixelDepth};
use crate::data::sample::{build_sample, FrameData, Sample, SampleConfig};
use crate::formats::calib::rellis::read_rellis_calibration;
use crate::formats::calib::Calibration;
use crate::formats::depth_png::DepthImage;
use crate::formats::files::check_not_empty;
use crate::formats::image::{image_size, read_rgb};
use crate::formats::kitti_scan::read_scan;
use crate::formats::pinhole::project_homogeneous;

/// The reference's frame windows (slices of the sorted scan list) of sequences 0..4.
pub const REFERENCE_WINDOWS: [(usize, usize); 5] = [
    (100, 2535),
    (50, 2045),
    (130, 4035),
    (20, 1855),
    (100, 1860),
];

/// Everything that selects and preprocesses RELLIS frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RellisConfig {
    pub sample: SampleConfig,
    /// `None`: no footprints (and no pose file needed).
    pub footprint: Option<FootprintConfig>,
    pub normals: NormalConfig,
    pub collision: Collision,
    /// Sequences to use (e.g. "00000"); empty means every sequence found.
    pub sequences: Vec<String>,
    /// Keep only the reference's frame windows of sequences 0..4.
    pub reference_windows: bool,
    /// Stride over the frame list (reference `load_interval`).
    pub load_interval: usize,
    /// Truncate the frame list (applied before any shuffle, as the reference does).
    pub max_frames: Option<usize>,
    /// Where preprocessed files go; `None` means `<root>-custom` beside the root.
    pub cache_dir: Option<PathBuf>,
    /// Off: recompute everything on every load.
    pub use_cache: bool,
    /// Leave out (and list) frames whose files are missing or bad instead of failing.
    #[serde(default)]
    pub skip_bad_frames: bool,
}

impl RellisConfig {
    /// The reference's settings, with the z-buffer improvement on.
    pub fn reference() -> Self {
        RellisConfig {
            sample: SampleConfig::rellis(),
            footprint: Some(FootprintConfig::rellis()),
            normals: NormalConfig::rellis_reference(),
            collision: Collision::Nearest,
            sequences: Vec::new(),
            reference_windows: false,
            load_interval: 1,
            max_frames: None,
            cache_dir: None,
            use_cache: true,
            skip_bad_frames: false,
        }
    }
}

struct Sequence {
    name: String,
    calib: Calibration,
    /// One pose per scan; `None` when footprints are off.
    poses: Option<Vec<Matrix4<f64>>>,
    cache: Cache,
}

/// One RELLIS frame: a scan with its camera image.
#[derive(Debug, Clone, PartialEq)]
pub struct RellisFrame {
    pub sequence: usize,
    /// The 6-digit scan number, which is also its pose line.
    pub scan_id: usize,
    pub image: PathBuf,
    pub scan: PathBuf,
}

/// A RELLIS-3D root, scanned.
pub struct RellisDataset {
    root: PathBuf,
    cfg: RellisConfig,
    sequences: Vec<Sequence>,
    frames: Vec<RellisFrame>,
    report: ScanReport,
    skipped: Vec<SkippedFrame>,
}

impl RellisDataset {
    /// Scans `root` (the folder holding the sequence folders) and checks every frame's files
    /// (scan present and not empty, image header readable). Errors: an unreadable root, a
    /// requested sequence that does not exist, a sequence without its scan or image folder or
    /// with unreadable calibration, and, when footprints are wanted, a missing or unreadable
    /// pose file or one whose lines do not match the scans. A bad frame (an image without its
    /// scan, an empty scan, an unreadable image) is an error too, unless
    /// `cfg.skip_bad_frames`: then it is left out and listed in
    /// [`RellisDataset::skipped_at_open`]. Scans without images are normal for RELLIS and
    /// only reported.
    pub fn open(root: &Path, cfg: RellisConfig) -> Result<Self> {
        let mut report = ScanReport {
            root: root.to_path_buf(),
            ..ScanReport::default()
        };
        let mut skipped = Vec::new();
        let found: Vec<String> = list_dir(root)?
            .iter()
            .filter(|p| p.is_dir())
            .map(|p| file_name(p).to_string())
            .filter(|n| n.len() == 5 && n.bytes().all(|b| b.is_ascii_digit()))
            .collect();
        let wanted = if cfg.sequences.is_empty() {
            found.clone()
        } else {
            cfg.sequences.clone()
        };
        if wanted.is_empty() {
            return Err(DataError::Layout {
                path: root.to_path_buf(),
                message: "no sequence folders (5 digits, e.g. 00000) found".into(),
            });
        }
        let cache_root = cfg.cache_dir.clone().unwrap_or_else(|| {
            let name = root
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "rellis".into());
            root.with_file_name(format!("{name}-custom"))
        });
        let calibration_tree = root.with_file_name("Rellis_3D");
        let mut sequences = Vec::new();
        let mut frames = Vec::new();
        for name in wanted {
            if !found.contains(&name) {
                return Err(DataError::Layout {
                    path: root.join(&name),
                    message: "requested sequence folder does not exist".into(),
                });
            }
            let dir = root.join(&name);
            let camera_info = first_existing(&[
                dir.join("camera_info.txt"),
                calibration_tree.join(&name).join("camera_info.txt"),
            ]);
            let transforms = first_existing(&[
                dir.join("transforms.yaml"),
                calibration_tree.join(&name).join("transforms.yaml"),
            ]);
            // Calibration, scans and poses serve the whole sequence: no skipping them.
            let calib = read_rellis_calibration(&camera_info, &transforms)?;
            let scans = list_scans(&dir, &mut report)?;
            let images = list_images(&dir, &mut report)?;
            let poses = match &cfg.footprint {
                None => None,
                Some(_) => Some(read_poses(&dir, &calibration_tree.join(&name), &scans)?),
            };
            let window = match (cfg.reference_windows, name.parse::<usize>()) {
                (true, Ok(i)) if i < REFERENCE_WINDOWS.len() => REFERENCE_WINDOWS[i],
                _ => (0, usize::MAX),
            };
            let sequence_index = sequences.len();
            let mut without_image = Vec::new();
            for (position, (scan_id, scan)) in scans.iter().enumerate() {
                if position < window.0 || position >= window.1 {
                    continue;
                }
                match images.iter().find(|(id, _)| id == scan_id) {
                    Some((_, image)) => frames.push(RellisFrame {
                        sequence: sequence_index,
                        scan_id: *scan_id,
                        image: image.clone(),
                        scan: scan.clone(),
                    }),
                    None => without_image.push(scan.clone()),
                }
            }
            // An image without its scan is a frame that lost a file (the missing scan is
            // named by the error).
            for (id, _) in &images {
                if scans.iter().any(|(s, _)| s == id) {
                    continue;
                }
                if let Err(e) = check_not_empty(&scan_path(&dir, *id)) {
                    let frame = format!("{name}_{id:06}");
                    bad_frame(cfg.skip_bad_frames, &mut skipped, frame, e.into())?;
                }
            }
            if !without_image.is_empty() {
                report.problems.push(Problem::ScansWithoutImage {
                    sequence: name.clone(),
                    count: without_image.len(),
                    first: without_image.into_iter().take(5).collect(),
                });
            }
            sequences.push(Sequence {
                cache: Cache::new(cache_root.join(&name)),
                name,
                calib,
                poses,
            });
        }
        let mut frames: Vec<RellisFrame> = frames
            .into_iter()
            .step_by(cfg.load_interval.max(1))
            .collect();
        if let Some(max) = cfg.max_frames {
            frames.truncate(max);
        }
        // Only the selected frames are checked: a header read per image, a stat per scan.
        // The scan's points are checked when it is read (it is 2 MB; its depth is cached).
        let frames = keep_good_frames(
            frames,
            cfg.skip_bad_frames,
            &mut skipped,
            |f| format!("{}_{:06}", sequences[f.sequence].name, f.scan_id),
            |f| {
                check_not_empty(&f.scan)?;
                image_size(&f.image)?;
                Ok(())
            },
        )?;
        report.frames = frames.len();
        report.frames_with_poses = frames
            .iter()
            .filter(|f| sequences[f.sequence].poses.is_some())
            .count();
        Ok(RellisDataset {
            root: root.to_path_buf(),
            cfg,
            sequences,
            frames,
            report,
            skipped,
        })
    }

    /// Frames left out while opening because a file they need is missing or bad (only with
    /// `skip_bad_frames`; otherwise opening fails on the first), each with its error.
    pub fn skipped_at_open(&self) -> &[SkippedFrame] {
        &self.skipped
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn config(&self) -> &RellisConfig {
        &self.cfg
    }

    /// What the scan found.
    pub fn report(&self) -> &ScanReport {
        &self.report
    }

    pub fn frames(&self) -> &[RellisFrame] {
        &self.frames
    }

    fn frame(&self, index: usize) -> Result<(&RellisFrame, &Sequence)> {
        let frame = self.frames.get(index).ok_or(DataError::FrameIndex {
            index,
            len: self.frames.len(),
        })?;
        Ok((frame, &self.sequences[frame.sequence]))
    }

    /// The calibration of a frame's sequence.
    pub fn calibration(&self, index: usize) -> Result<&Calibration> {
        Ok(&self.frame(index)?.1.calib)
    }

    /// The poses of a frame's sequence, when they match its scans.
    pub fn poses(&self, index: usize) -> Result<Option<&[Matrix4<f64>]>> {
        Ok(self.frame(index)?.1.poses.as_deref())
    }

    fn cached<T>(
        &self,
        seq: &Sequence,
        key: CacheKey,
        compute: impl FnOnce() -> Result<T>,
        read: impl Fn(&Path) -> Result<T>,
        write: impl Fn(&Path, &T) -> Result<()>,
    ) -> Result<T> {
        if !self.cfg.use_cache {
            return compute();
        }
        seq.cache.load_or_compute(&key, read, compute, write)
    }

    /// The z-buffered (or reference-shuffled) depth image at the camera's full resolution;
    /// cached (as metres x 256 PNG) only for the deterministic z-buffer.
    pub fn depth(&self, index: usize, seed: u64) -> Result<DepthImage> {
        let (frame, seq) = self.frame(index)?;
        let size = image_size(&frame.image)?;
        let compute = |collision: Collision| -> Result<DepthImage> {
            let points = read_scan(&frame.scan, 4)?;
            Ok(project_depth(
                &points, &seq.calib, size.0, size.1, collision,
            ))
        };
        match self.cfg.collision {
            Collision::ShuffledLastWrite { seed: base } => {
                compute(Collision::ShuffledLastWrite { seed: base ^ seed })
            }
            Collision::Nearest => self.cached(
                seq,
                CacheKey {
                    kind: "depth",
                    settings: "nearest".into(),
                    default_settings: "nearest".into(),
                    file: format!("{:06}.png", frame.scan_id),
                },
                || compute(Collision::Nearest).map(DepthImage::quantized),
                |p| Ok(DepthImage::read_png(p)?),
                |p, d| Ok(d.write_png(p)?),
            ),
        }
    }

    /// The frame's normals (reference: every projected point of the scan, PCA in the mixed
    /// or metric space); cached as `.npy`.
    pub fn normals(&self, index: usize) -> Result<Vec<NormalPoint>> {
        let (frame, seq) = self.frame(index)?;
        let compute = || -> Result<Vec<NormalPoint>> {
            let (h, w) = image_size(&frame.image)?;
            let points = read_scan(&frame.scan, 4)?;
            let projection = seq.calib.projection();
            let pixels: Vec<PixelDepth> = points
                .iter()
                .filter(|p| !p.is_empty_return())
                .filter_map(|p| {
                    project_homogeneous(
                        &projection,
                        &Vector3::new(p.x as f64, p.y as f64, p.z as f64),
                        h,
                        w,
                    )
                })
                .map(|hit| PixelDepth {
                    row: hit.v,
                    col: hit.u,
                    depth: hit.depth,
                })
                .collect();
            Ok(estimate_normals(
                &pixels,
                &seq.calib.intrinsics,
                &self.cfg.normals,
            ))
        };
        let key = CacheKey {
            kind: "surface_normal",
            settings: self.cfg.normals.cache_tag(),
            default_settings: NormalConfig::rellis_reference().cache_tag(),
            file: format!("{:06}.npy", frame.scan_id),
        };
        self.cached(seq, key, compute, read_normals_npy, |p, n| {
            write_normals_npy(p, n)
        })
    }

    /// The frame's footprint at the camera's full resolution, `None` without matching poses
    /// or with footprints switched off; cached as a PNG mask.
    pub fn footprint(&self, index: usize) -> Result<Option<Mask>> {
        let (frame, seq) = self.frame(index)?;
        let (Some(cfg), Some(poses)) = (&self.cfg.footprint, &seq.poses) else {
            return Ok(None);
        };
        let compute = || -> Result<Mask> {
            let size = image_size(&frame.image)?;
            let depth = match cfg.occlusion {
                Some(_) => Some(self.depth(index, 0)?),
                None => None,
            };
            footprint_mask_with_depth(poses, frame.scan_id, &seq.calib, size, cfg, depth.as_ref())
        };
        let key = CacheKey {
            kind: "foot_print",
            settings: cfg.cache_tag(),
            default_settings: FootprintConfig::rellis().cache_tag(),
            file: format!("{:06}.png", frame.scan_id),
        };
        self.cached(
            seq,
            key,
            compute,
            |p| Ok(Mask::read_png(p)?),
            |p, m| Ok(m.write_png(p)?),
        )
        .map(Some)
    }

    /// All preprocessing of a frame at full resolution.
    pub fn frame_data(&self, index: usize, seed: u64) -> Result<FrameData> {
        let (frame, seq) = self.frame(index)?;
        Ok(FrameData {
            name: format!("{}_{:06}", seq.name, frame.scan_id),
            rgb: read_rgb(&frame.image)?,
            depth: self.depth(index, seed)?,
            normals: self.normals(index)?,
            footprint: self.footprint(index)?,
            freespace: None,
            ground_region: None,
        })
    }
}

impl FrameSource for RellisDataset {
    fn len(&self) -> usize {
        self.frames.len()
    }

    fn frame_name(&self, index: usize) -> String {
        match self.frame(index) {
            Ok((frame, seq)) => format!("{}_{:06}", seq.name, frame.scan_id),
            Err(_) => format!("#{index}"),
        }
    }

    fn flip_probability(&self) -> f64 {
        self.cfg.sample.flip_probability
    }

    fn load_sample(&self, index: usize, flip: bool, seed: u64) -> Result<Sample> {
        build_sample(&self.frame_data(index, seed)?, &self.cfg.sample, flip)
    }

    fn prepare(&self, index: usize) -> Result<()> {
        self.depth(index, 0)?;
        self.normals(index)?;
        self.footprint(index)?;
        Ok(())
    }
}
