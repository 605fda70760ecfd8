//! The worlds an experiment trains and scores on, generated once into `<out>/worlds/` and
//! reused: the demo's three splits (training seed 1, validation seed 2, testing seed 3, ORFD
//! layout, Warthog-driven, day) and a testing world per condition (lighting, fog, platform).
//! A split counts as there once its `<split>.done` marker is written after the generation
//! returned; a split without one (an interrupted generation) is generated again.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::experiments::spec::{Conditions, WorldSizes};
use crate::world::{generate, CameraConfig, GenerateConfig, Layout, Lighting, PlatformKind};

/// The three ORFD splits and the map seed of each.
pub const SPLITS: [(&str, u64); 3] = [("training", 1), ("validation", 2), ("testing", 3)];

/// A world root: its folder and what is generated into it.
pub struct WorldRoot {
    pub dir: PathBuf,
    platform: PlatformKind,
    lighting: Lighting,
    fog: f32,
}

impl WorldRoot {
    /// The root for `conditions` at `sizes` under `worlds` (one folder per platform,
    /// lighting, fog and size, so that no two settings share one).
    pub fn new(worlds: &Path, conditions: &Conditions, sizes: &WorldSizes) -> WorldRoot {
        let lighting = conditions.lighting.name();
        let platform = conditions.platform.name();
        let z = sizes;
        let key = format!(
            "{platform}-{lighting}-fog{}-{}x{}-every{}-{}m-{}-{}-{}{}",
            conditions.fog,
            z.width,
            z.height,
            z.frame_every,
            z.size_m,
            z.train_frames,
            z.val_frames,
            z.test_frames,
            if z.small_lidar { "-small-lidar" } else { "" }
        );
        WorldRoot {
            dir: worlds.join(key),
            platform: conditions.platform,
            lighting: conditions.lighting,
            fog: conditions.fog,
        }
    }

    /// Generates `split` unless it is already there; true if it was generated now.
    pub fn ensure(&self, split: &str, sizes: &WorldSizes) -> Result<bool> {
        let done = self.dir.join(format!("{split}.done"));
        if done.exists() {
            return Ok(false);
        }
        let (seed, frames) = match split {
            "training" => (SPLITS[0].1, sizes.train_frames),
            "validation" => (SPLITS[1].1, sizes.val_frames),
            "testing" => (SPLITS[2].1, sizes.test_frames),
            other => return Err(Error::Config(format!("no world split {other:?}"))),
        };
        for partial in [
            self.dir.join("Final_Dataset").join(split),
            self.dir.join("world").join(split),
        ] {
            if partial.exists() {
                std::fs::remove_dir_all(&partial).map_err(Error::io("remove", &partial))?;
            }
        }
        let cfg = self.generate_config(split, seed, frames, sizes);
        eprintln!(
            "generating {} {split} (seed {seed}, {frames} frames)",
            self.dir.display()
        );
        generate(&cfg, &self.dir, &|_| {})?;
        let text = serde_json::to_string_pretty(&cfg)?;
        std::fs::write(&done, text).map_err(Error::io("write", &done))?;
        Ok(true)
    }

    /// What `ftfoot generate --layout orfd --frame-every k --width W --height H` builds.
    fn generate_config(
        &self,
        split: &str,
        seed: u64,
        frames: usize,
        sizes: &WorldSizes,
    ) -> GenerateConfig {
        let mut cfg = GenerateConfig {
            seed,
            frames,
            frame_every: sizes.frame_every,
            platform: self.platform,
            lighting: self.lighting,
            fog: self.fog,
            split: split.into(),
            ..GenerateConfig::for_layout(Layout::Orfd)
        }
        .with_camera(
            CameraConfig::orfd_like(640, 360),
            sizes.width as u32,
            sizes.height as u32,
        );
        cfg.world.size_m = sizes.size_m;
        if sizes.small_lidar {
            cfg.lidar.beams = 32;
            cfg.lidar.columns = 256;
        }
        cfg
    }
}
