//! `generate`: build a world, drive a platform through it and write a complete sequence in the
//! RELLIS-3D or ORFD layout plus the world's extras. Same configuration, same bytes.

use crate::formats::files::{create_dir, write_file};
use crate::world::driving::drive::{drive, Drive};
use crate::world::driving::platform::{PlatformKind, ALL_PLATFORMS};
use crate::world::driving::traversability::Traversability;
use crate::world::sensors::camera::{CameraConfig, Rig};
use crate::world::sensors::conditions::{Conditions, Lighting};
use crate::world::sensors::lidar::{LidarConfig, LidarPoint};
use crate::world::sensors::render::{render_frame, FrameRender};
use crate::world::terrain::noise::hash2;
use crate::world::terrain::scene::{World, WorldConfig};
use crate::world::writers::extras::{class_table, ExtrasWriter};
use crate::world::writers::orfd_layout::OrfdWriter;
use crate::world::writers::rellis_layout::RellisWriter;
use crate::world::WorldError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Which standard layout to write.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    /// RELLIS-3D sequence folders.
    Rellis,
    /// ORFD `Final_Dataset` split folders.
    Orfd,
}

/// Everything `generate` needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenerateConfig {
    /// World seed.
    pub seed: u64,
    /// The platform that drives (its ground truth is the ORFD `gt_image`).
    pub platform: PlatformKind,
    /// Number of frames written.
    pub frames: usize,
    /// Keep every k-th pose of the 10 Hz drive as a frame (1 = all): the same number of
    /// frames then covers k times the route. Time stamps still step by 100 ms per frame.
    #[serde(default = "one")]
    pub frame_every: usize,
    /// Output layout.
    pub layout: Layout,
    /// World size and resolution.
    pub world: WorldConfig,
    /// Camera and LiDAR mounting.
    pub rig: Rig,
    /// LiDAR model.
    pub lidar: LidarConfig,
    /// Lighting preset.
    pub lighting: Lighting,
    /// Fog extinction per metre added to the haze (0 = clear).
    pub fog: f32,
    /// RELLIS sequence name.
    pub sequence: String,
    /// ORFD split name.
    pub split: String,
}

impl Default for GenerateConfig {
    fn default() -> Self {
        GenerateConfig {
            seed: 0,
            platform: PlatformKind::Warthog,
            frames: 500,
            frame_every: 1,
            layout: Layout::Rellis,
            world: WorldConfig::default(),
            rig: Rig::default(),
            lidar: LidarConfig::default(),
            lighting: Lighting::Day,
            fog: 0.0,
            sequence: "00000".into(),
            split: "training".into(),
        }
    }
}

fn one() -> usize {
    1
}

/// What `generate` produced.
#[derive(Clone, Debug, Serialize)]
pub struct GenerateSummary {
    /// Frames written.
    pub frames: usize,
    /// Length of the driven path, metres.
    pub path_length_m: f32,
    /// Fraction of the map each platform can stand on, by platform name.
    pub passable_fraction: Vec<(String, f32)>,
    /// Fraction of the map covered by each class present, by class name.
    pub class_fraction: Vec<(String, f32)>,
}

/// A world with every platform's ground truth, ready to render.
pub struct PreparedWorld {
    /// The world.
    pub world: World,
    /// Ground truth for each of [`ALL_PLATFORMS`], same order.
    pub travs: Vec<Traversability>,
}

impl PreparedWorld {
    /// Build the world and all platforms' traversability.
    pub fn new(seed: u64, config: &WorldConfig) -> Result<Self, WorldError> {
        let world = World::generate(seed, config)?;
        let travs = ALL_PLATFORMS
            .iter()
            .map(|p| Traversability::compute(&world, &p.platform()))
            .collect();
        Ok(PreparedWorld { world, travs })
    }

    /// Ground truth of one platform.
    pub fn trav(&self, kind: PlatformKind) -> &Traversability {
        let k = ALL_PLATFORMS.iter().position(|&p| p == kind).unwrap_or(0);
        &self.travs[k]
    }

    /// Drive `frames` frames with `kind`.
    pub fn drive(
        &self,
        kind: PlatformKind,
        rig: &Rig,
        frames: usize,
        seed: u64,
    ) -> Result<Drive, WorldError> {
        drive(&self.world, self.trav(kind), rig.lidar_height, frames, seed)
    }

    /// Render the camera and scan the LiDAR at frame `index` of `drive`.
    pub fn sense(
        &self,
        cfg: &GenerateConfig,
        drive: &Drive,
        index: usize,
    ) -> (FrameRender, Vec<LidarPoint>) {
        let pose = drive.poses[index];
        let camera_pose = pose * cfg.rig.camera_in_lidar();
        let cond = Conditions::preset(cfg.lighting, cfg.fog);
        let render = render_frame(&self.world, &camera_pose, &cfg.rig.camera, &cond);
        let cloud = cfg
            .lidar
            .scan(&self.world, &pose, hash2(cfg.seed, index as i64, 0x11DA));
        (render, cloud)
    }
}

impl GenerateConfig {
    /// Defaults for `layout`. For ORFD the LiDAR sits 1.25 m above the ground (camera 1.1 m),
    /// because the reference's ORFD footprints put the ground 1.25 m below the LiDAR; for
    /// RELLIS-3D it sits 1 m up, matching the reference's disc 1 m below the LiDAR.
    pub fn for_layout(layout: Layout) -> Self {
        let mut cfg = GenerateConfig {
            layout,
            ..GenerateConfig::default()
        };
        if layout == Layout::Orfd {
            cfg.rig.lidar_height = 1.25;
            cfg.rig.camera.mount_height = 1.1;
        }
        cfg
    }

    /// This config with `preset`'s camera resized to `width x height` (the preset's field of
    /// view) at this config's mounting height.
    pub fn with_camera(mut self, preset: CameraConfig, width: u32, height: u32) -> Self {
        self.rig.camera = CameraConfig {
            mount_height: self.rig.camera.mount_height,
            ..preset.resized(width, height)
        };
        self
    }

    /// A small world that generates in seconds, for tests and quick looks: `size_m` metres
    /// square at 10 cm cells, a 160x90 camera of the ORFD kind and a 32 x 256 LiDAR.
    pub fn small(layout: Layout, frames: usize, seed: u64, size_m: f32) -> Self {
        let mut cfg = Self::for_layout(layout);
        cfg.seed = seed;
        cfg.frames = frames;
        cfg.world = WorldConfig {
            size_m,
            cell_m: 0.1,
        };
        cfg.lidar = LidarConfig {
            beams: 32,
            columns: 256,
            ..LidarConfig::default()
        };
        cfg.rig.camera = crate::world::CameraConfig {
            mount_height: cfg.rig.camera.mount_height,
            ..crate::world::CameraConfig::orfd_like(160, 90)
        };
        cfg
    }
}

fn validate(cfg: &GenerateConfig) -> Result<(), WorldError> {
    let bad = |field, reason: String| Err(WorldError::InvalidConfig { field, reason });
    if cfg.frames == 0 || cfg.frames > 100_000 {
        return bad("frames", format!("{} frames: need 1..=100000", cfg.frames));
    }
    if cfg.frame_every == 0 || cfg.frame_every > 100 {
        return bad(
            "frame_every",
            format!("every {} poses: need 1..=100", cfg.frame_every),
        );
    }
    let c = &cfg.rig.camera;
    if c.width == 0
        || c.height == 0
        || c.width > 8192
        || c.height > 8192
        || c.fx <= 0.0
        || c.fy <= 0.0
    {
        return bad(
            "camera",
            format!("{}x{} fx {} fy {}", c.width, c.height, c.fx, c.fy),
        );
    }
    if cfg.lidar.beams == 0 || cfg.lidar.columns == 0 {
        return bad(
            "lidar",
            format!("{} beams x {} columns", cfg.lidar.beams, cfg.lidar.columns),
        );
    }
    if !(0.0..=1.0).contains(&cfg.fog) {
        return bad("fog", format!("{}: need 0..=1 per metre", cfg.fog));
    }
    Ok(())
}

/// Generate a sequence into `out`; `progress` is called with the number of frames done.
pub fn generate(
    cfg: &GenerateConfig,
    out: &Path,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<GenerateSummary, WorldError> {
    validate(cfg)?;
    create_dir(out)?;
    let prepared = PreparedWorld::new(cfg.seed, &cfg.world)?;
    let drive = prepared
        .drive(
            cfg.platform,
            &cfg.rig,
            cfg.frames * cfg.frame_every,
            cfg.seed,
        )?
        .every(cfg.frame_every);
    let set = match cfg.layout {
        Layout::Orfd => &cfg.split,
        Layout::Rellis => &cfg.sequence,
    };
    let extras = ExtrasWriter::create(out, set, &ALL_PLATFORMS, cfg.layout == Layout::Rellis)?;
    let config_text = serde_json::to_string_pretty(cfg).unwrap_or_default();
    write_file(&extras.path("generate.json"), config_text.as_bytes())?;
    extras.write_costmaps(&prepared.world, &prepared.travs)?;
    extras.write_path(&prepared.world, &drive.poses, &drive.path)?;

    let rellis = match cfg.layout {
        Layout::Rellis => Some(RellisWriter::create(out, &cfg.sequence, &cfg.rig)?),
        Layout::Orfd => None,
    };
    let orfd = match cfg.layout {
        Layout::Orfd => Some(OrfdWriter::create(out, &cfg.split, &cfg.rig)?),
        Layout::Rellis => None,
    };
    let driver = ALL_PLATFORMS
        .iter()
        .position(|&p| p == cfg.platform)
        .unwrap_or(0);
    let done = AtomicUsize::new(0);
    (0..cfg.frames).into_par_iter().try_for_each(|index| {
        let (render, cloud) = prepared.sense(cfg, &drive, index);
        let travs: Vec<Vec<u8>> = prepared
            .travs
            .iter()
            .map(|t| render.traversability(t))
            .collect();
        let stem = match (&rellis, &orfd) {
            (Some(w), _) => {
                w.write_frame(index, &render, &cloud)?;
                RellisWriter::image_stem(index)
            }
            (None, Some(w)) => {
                w.write_frame(index, &render, &cloud, cfg.lidar.beams, &travs[driver])?;
                OrfdWriter::stamp(index)
            }
            (None, None) => unreachable!("one layout writer always exists"),
        };
        extras.write_frame(&stem, &render, &travs)?;
        progress(done.fetch_add(1, Ordering::Relaxed) + 1);
        Ok::<(), WorldError>(())
    })?;
    if let Some(w) = &rellis {
        w.write_poses(&drive.poses)?;
    }
    if let Some(w) = &orfd {
        w.write_poses(&drive.poses)?;
    }

    let summary = summarise(&prepared, &drive);
    let mut json = serde_json::to_value(&summary).unwrap_or_default();
    json["classes"] = class_table();
    let text = serde_json::to_string_pretty(&json).unwrap_or_default();
    write_file(&extras.path("summary.json"), text.as_bytes())?;
    Ok(summary)
}

fn summarise(prepared: &PreparedWorld, drive: &Drive) -> GenerateSummary {
    let path_length_m = drive
        .path
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum();
    let fractions = prepared.world.class_fractions();
    GenerateSummary {
        frames: drive.poses.len(),
        path_length_m,
        passable_fraction: prepared
            .travs
            .iter()
            .map(|t| (t.platform.kind.name().to_string(), t.passable_fraction()))
            .collect(),
        class_fraction: crate::world::terrain::classes::ALL_CLASSES
            .iter()
            .filter(|c| fractions[**c as usize] > 0.0)
            .map(|c| (c.name().to_string(), fractions[*c as usize]))
            .collect(),
    }
}
