//! The world's own outputs beside the standard layouts, under `<out>/world/<set>/`, where the
//! set is the ORFD split or the RELLIS sequence: splits generated into one root keep their own
//! (their frames share time stamps, and each has its own map and route):
//!
//! ```text
//! world/<set>/README.md                               this list
//! world/<set>/generate.json                           the configuration that produced the data
//! world/<set>/summary.json                            class fractions, passable fractions, route length
//! world/<set>/traversability/<platform>/<stem>.png    L8 per pixel: 255 traversable, 0 not, 128 sky/void
//! world/<set>/class/<stem>.png                        L8 class id per pixel (RELLIS ids; 35 reeds, 36 rock, 37 gravel)
//! world/<set>/normal/<stem>.png                       RGB8 camera-frame unit normal, (n + 1) / 2 · 255;
//!                                                     0,0,0 where nothing was hit
//! world/<set>/depth/<stem>.png                        uint16 camera depth, metres x 256 (RELLIS layout only;
//!                                                     ORFD has it as dense_depth)
//! world/<set>/costmap/<platform>.png                  L8 top-down ground-truth cost, value = cost · 255:
//!                                                     < 128 passable (0 best), 255 blocked. Pixel (col i,
//!                                                     row j) is world (i · cell, j · cell): row 0 is south.
//! world/<set>/costmap/height.png                      uint16 ground height, (h − min) · 1000 (mm), same grid
//! world/<set>/costmap/meta.json                       cell size, grid size, height offset, file list
//! world/<set>/driven_path.csv                         frame, x, y, z, yaw (world frame), col, row (cost map)
//! ```
//! `<stem>` is the image file's stem in the chosen layout (RELLIS `frame000012-…`, ORFD
//! time stamp). An ORFD split of several drives (`generate --drive k`, each on its own map)
//! keeps every drive's frame images side by side (their stamps differ) and drive k's own files
//! (`generate.json`, `summary.json`, `costmap/`, `driven_path.csv`) in `world/<set>/drive<k>/`
//! for k > 0; drive 0's are where a split of one drive has them. The world frame is x east,
//! y north, z up; RELLIS `poses.txt` is in it.

use crate::formats::cost_map::CostMapMeta;
use crate::formats::depth_png::write_depth_png;
use crate::formats::files::{create_dir, write_file};
use crate::formats::image::{write_gray16_png, write_gray_png, write_rgb_png};
use crate::world::driving::platform::PlatformKind;
use crate::world::driving::traversability::Traversability;
use crate::world::sensors::render::FrameRender;
use crate::world::terrain::classes::{Class, ALL_CLASSES};
use crate::world::terrain::scene::World;
use crate::world::WorldError;
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};

/// The README written into each extras folder.
pub const README: &str = include_str!("extras_readme.md");

/// Writes one set's extras folder.
pub struct ExtrasWriter {
    dir: PathBuf,
    /// Where this drive's own files go: `dir` for drive 0, `dir/drive<k>` for drive k.
    drive_dir: PathBuf,
    platforms: Vec<PlatformKind>,
    write_depth: bool,
}

impl ExtrasWriter {
    /// The extras folder of the set (ORFD split or RELLIS sequence) `set` under `out`.
    pub fn dir(out: &Path, set: &str) -> PathBuf {
        out.join("world").join(set)
    }

    /// The class image of frame `stem` of the set `set` under `out`.
    pub fn class_image(out: &Path, set: &str, stem: &str) -> PathBuf {
        Self::class_image_in(&Self::dir(out, set), stem)
    }

    fn class_image_in(dir: &Path, stem: &str) -> PathBuf {
        dir.join("class").join(format!("{stem}.png"))
    }

    /// The folder of drive `drive`'s own files in the set's extras folder `dir`.
    fn drive_dir(dir: &Path, drive: usize) -> PathBuf {
        match drive {
            0 => dir.to_path_buf(),
            k => dir.join(format!("drive{k}")),
        }
    }

    /// Create [`ExtrasWriter::dir`] and its sub-folders for drive `drive` of the set.
    pub fn create(
        out: &Path,
        set: &str,
        drive: usize,
        platforms: &[PlatformKind],
        write_depth: bool,
    ) -> Result<Self, WorldError> {
        let dir = Self::dir(out, set);
        let drive_dir = Self::drive_dir(&dir, drive);
        for p in platforms {
            create_dir(&dir.join("traversability").join(p.name()))?;
        }
        for sub in ["class", "normal"] {
            create_dir(&dir.join(sub))?;
        }
        create_dir(&drive_dir.join("costmap"))?;
        if write_depth {
            create_dir(&dir.join("depth"))?;
        }
        write_file(&dir.join("README.md"), README.as_bytes())?;
        Ok(ExtrasWriter {
            dir,
            drive_dir,
            platforms: platforms.to_vec(),
            write_depth,
        })
    }

    /// Path of one of this drive's own files.
    pub fn path(&self, name: &str) -> PathBuf {
        self.drive_dir.join(name)
    }

    /// Per-frame extras; `trav` holds one traversability image per platform, same order.
    pub fn write_frame(
        &self,
        stem: &str,
        render: &FrameRender,
        trav: &[Vec<u8>],
    ) -> Result<(), WorldError> {
        let (w, h) = (render.width, render.height);
        for (p, img) in self.platforms.iter().zip(trav) {
            let path = self
                .dir
                .join("traversability")
                .join(p.name())
                .join(format!("{stem}.png"));
            write_gray_png(&path, img, w, h)?;
        }
        write_gray_png(&Self::class_image_in(&self.dir, stem), &render.class, w, h)?;
        let normals: Vec<u8> = render
            .normal
            .iter()
            .flat_map(|n| {
                if *n == [0.0; 3] {
                    [0; 3]
                } else {
                    n.map(|v| ((v + 1.0) * 127.5).round().clamp(0.0, 255.0) as u8)
                }
            })
            .collect();
        write_rgb_png(
            &self.dir.join("normal").join(format!("{stem}.png")),
            &normals,
            w,
            h,
        )?;
        if self.write_depth {
            write_depth_png(
                &self.dir.join("depth").join(format!("{stem}.png")),
                &render.depth,
                w,
                h,
            )?;
        }
        Ok(())
    }

    /// Top-down cost maps of every platform, the height map and their metadata.
    pub fn write_costmaps(
        &self,
        world: &World,
        travs: &[Traversability],
    ) -> Result<(), WorldError> {
        let g = &world.ground;
        let (nx, ny) = (g.nx as u32, g.ny as u32);
        let mut files = Vec::new();
        for t in travs {
            let bytes: Vec<u8> = t.cost.iter().map(|&c| (c * 255.0).round() as u8).collect();
            let name = format!("{}.png", t.platform.kind.name());
            write_gray_png(&self.path("costmap").join(&name), &bytes, nx, ny)?;
            files.push(name);
        }
        let (lo, _) = g.range();
        let mm: Vec<u16> = g
            .heights
            .iter()
            .map(|&h| ((h - lo) * 1000.0).round().clamp(0.0, 65535.0) as u16)
            .collect();
        write_gray16_png(&self.path("costmap").join("height.png"), &mm, nx, ny)?;
        let meta = CostMapMeta {
            cell_m: g.cell as f64,
            cols: g.nx,
            rows: g.ny,
            origin_m: [0.0, 0.0],
            pixel: CostMapMeta::PIXEL.into(),
            cost: "L8 value / 255; below 0.5 passable, 1.0 blocked. height.png: L16, \
                   height_m = value / 1000 + height_offset_m"
                .into(),
            height_offset_m: Some(lo as f64),
            cost_maps: files,
        };
        Ok(meta.write(&self.path("costmap").join("meta.json"))?)
    }

    /// The driven path as CSV, one row per frame.
    pub fn write_path(
        &self,
        world: &World,
        poses: &[Isometry3<f32>],
        path: &[[f32; 2]],
    ) -> Result<(), WorldError> {
        let cell = world.ground.cell;
        let mut text = String::from("frame,x,y,z,yaw,col,row\n");
        for (k, (pose, p)) in poses.iter().zip(path).enumerate() {
            let t = pose.translation.vector;
            let yaw = pose.rotation.euler_angles().2;
            let (col, row) = ((p[0] / cell).round() as i64, (p[1] / cell).round() as i64);
            text.push_str(&format!(
                "{k},{:.4},{:.4},{:.4},{yaw:.5},{col},{row}\n",
                t.x, t.y, t.z
            ));
        }
        Ok(write_file(&self.path("driven_path.csv"), text.as_bytes())?)
    }
}

/// Class table as JSON (id, name, palette) for the summary.
pub fn class_table() -> serde_json::Value {
    serde_json::Value::Array(
        ALL_CLASSES
            .iter()
            .map(|c: &Class| serde_json::json!({"id": *c as u8, "name": c.name(), "rgb": c.palette()}))
            .collect(),
    )
}
