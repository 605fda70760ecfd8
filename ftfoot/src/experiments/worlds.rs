//! The worlds an experiment trains and scores on, generated once into `<out>/worlds/` and
//! reused: the demo's three splits (training: one drive on each of the maps of seeds 1, 9 and
//! 10; validation seed 2; testing seed 3; ORFD layout, Warthog-driven, day) and a testing world
//! per condition (lighting, fog, platform).
//! A split counts as there once its `<split>.done` marker is written after the generation
//! returned; a split without one (an interrupted generation) is generated again.
//!
//! A world scored against another platform's ground truth (`Conditions::truth`,
//! `disagreeing_with`) is a relabelled view of the world as driven: the same files,
//! hard-linked, with `gt_image/` rewritten from the world's per-platform truth
//! (`world/<split>/traversability/<platform>/`), so that every model is scored on the same
//! frames against each platform's truth.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::experiments::spec::{Conditions, WorldSizes};
use crate::formats::files::link_tree;
use crate::formats::freespace::UNREACHABLE;
use crate::formats::image::{read_gray, write_gray_png};
use crate::world::{generate, CameraConfig, GenerateConfig, Layout, Lighting, PlatformKind};

/// The three ORFD splits and the map seeds of each (one drive per map), as `scripts/demo.sh`
/// generates them.
pub const SPLITS: [(&str, &[u64]); 3] = [
    ("training", &[1, 9, 10]),
    ("validation", &[2]),
    ("testing", &[3]),
];

/// A world root: its folder and what is generated into it.
pub struct WorldRoot {
    pub dir: PathBuf,
    platform: PlatformKind,
    lighting: Lighting,
    fog: f32,
    relabel: Option<Relabel>,
}

/// Another platform's ground truth over the frames of `base` (the world as driven).
struct Relabel {
    base: Box<WorldRoot>,
    truth: PlatformKind,
    /// Pixels where `truth` and this platform agree are marked [`UNREACHABLE`]: left out of
    /// the ground-only scores.
    disagreeing_with: Option<PlatformKind>,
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
        let as_driven = conditions.as_driven();
        if *conditions != as_driven {
            let base = WorldRoot::new(worlds, &as_driven, sizes);
            let (truth, other) = (conditions.truth(), conditions.disagreeing_with);
            let vs = other.map_or(String::new(), |o| format!("-where-{}-differs", o.name()));
            return WorldRoot {
                dir: worlds.join(format!("{key}-{}-truth{vs}", truth.name())),
                relabel: Some(Relabel {
                    base: Box::new(base),
                    truth,
                    disagreeing_with: other,
                }),
                ..as_driven_root(worlds, key, conditions)
            };
        }
        as_driven_root(worlds, key, conditions)
    }

    /// Generates `split` unless it is already there; true if it was generated now.
    pub fn ensure(&self, split: &str, sizes: &WorldSizes) -> Result<bool> {
        let done = self.dir.join(format!("{split}.done"));
        if done.exists() {
            return Ok(false);
        }
        if let Some(r) = &self.relabel {
            r.base.ensure(split, sizes)?;
            r.write(&self.dir, split)?;
            let text = format!(
                "relabelled from {} with the {} truth\n",
                r.base.dir.display(),
                r.truth.name()
            );
            std::fs::write(&done, text).map_err(Error::io("write", &done))?;
            return Ok(true);
        }
        let (seeds, frames) = match split {
            "training" => (SPLITS[0].1, sizes.train_frames),
            "validation" => (SPLITS[1].1, sizes.val_frames),
            "testing" => (SPLITS[2].1, sizes.test_frames),
            other => return Err(Error::Config(format!("no world split {other:?}"))),
        };
        for partial in [
            self.dir.join("Final_Dataset").join(split),
            self.dir.join("ORFD-custom").join(split),
            self.dir.join("world").join(split),
        ] {
            if partial.exists() {
                std::fs::remove_dir_all(&partial).map_err(Error::io("remove", &partial))?;
            }
        }
        let mut configs = Vec::new();
        for (drive, &seed) in seeds.iter().enumerate() {
            let cfg = GenerateConfig {
                drive,
                ..self.generate_config(split, seed, frames, sizes)
            };
            eprintln!(
                "generating {} {split} drive {drive} (seed {seed}, {frames} frames)",
                self.dir.display()
            );
            generate(&cfg, &self.dir, &|_| {})?;
            configs.push(cfg);
        }
        let text = serde_json::to_string_pretty(&configs)?;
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

fn as_driven_root(worlds: &Path, key: String, conditions: &Conditions) -> WorldRoot {
    WorldRoot {
        dir: worlds.join(key),
        platform: conditions.platform,
        lighting: conditions.lighting,
        fog: conditions.fog,
        relabel: None,
    }
}

impl Relabel {
    /// `split` of the base world at `dir`, its ground truth replaced.
    fn write(&self, dir: &Path, split: &str) -> Result<()> {
        let base = &self.base.dir;
        let images = base.join("Final_Dataset").join(split);
        let to = dir.join("Final_Dataset").join(split);
        if to.exists() {
            std::fs::remove_dir_all(&to).map_err(Error::io("remove", &to))?;
        }
        link_tree(&images, &to, &["gt_image"])?;
        let poses = |root: &Path| root.join("ORFD-custom").join(split);
        link_tree(&poses(base), &poses(dir), &[])?;
        let truth_dir = base.join("world").join(split).join("traversability");
        let gt_from = images.join("gt_image");
        let gt_to = to.join("gt_image");
        std::fs::create_dir_all(&gt_to).map_err(Error::io("create", &gt_to))?;
        let entries = std::fs::read_dir(&gt_from).map_err(Error::io("read", &gt_from))?;
        for entry in entries {
            let name = entry.map_err(Error::io("read", &gt_from))?.file_name();
            let name = name.to_string_lossy();
            let Some(stem) = name.strip_suffix("_fillcolor.png") else {
                continue;
            };
            let own = |p: PlatformKind| truth_dir.join(p.name()).join(format!("{stem}.png"));
            let mut gt = read_gray(&own(self.truth))?;
            if let Some(other) = self.disagreeing_with {
                let path = own(other);
                let theirs = read_gray(&path)?;
                if theirs.data.len() != gt.data.len() {
                    return Err(Error::Config(format!(
                        "{}: another size than {}",
                        path.display(),
                        own(self.truth).display()
                    )));
                }
                for (v, w) in gt.data.iter_mut().zip(&theirs.data) {
                    if v == w {
                        *v = UNREACHABLE;
                    }
                }
            }
            let (w, h) = (gt.width as u32, gt.height as u32);
            write_gray_png(&gt_to.join(&*name), &gt.data, w, h)?;
        }
        Ok(())
    }
}
