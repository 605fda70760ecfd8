//! Per-frame traversability of each method a map can be built from, at the camera's full
//! resolution and aligned pixel for pixel with the depth image: a trained model, the
//! geometry baseline, the footprint mask alone, or the world's ground truth.
//!
//! Frames come from the procedural world in the ORFD layout (`ftfoot generate --layout
//! orfd`); the map reads each frame's dense depth (`dense_depth/`, one depth per pixel) rather
//! than the 32-beam scan the model sees, so that a map has no holes between beams.

use std::path::{Path, PathBuf};
use std::time::Instant;

use autograd::{Tape, Tensor};

use super::accumulate::{FrameGeometry, FrameView};
use crate::data::{
    DataConfig, DatasetLayout, FootprintHeights, FrameSource, OrfdDataset, SampleConfig, Source,
};
use crate::error::{Error, Result};
use crate::eval::geometry::slope_plane;
use crate::eval::normalisation::Normalisation;
use crate::eval::run::{footprint_plane, nearest_up, traversable_probability};
use crate::formats::freespace;
use crate::formats::image::read_gray;
use crate::formats::DepthImage;
use crate::model::FtFoot;
use crate::world::writers::extras::ExtrasWriter;
use crate::world::PlatformKind;

/// Where a map's per-frame traversability comes from.
pub enum Method {
    /// A trained checkpoint, with the batch-norm statistics it validated with.
    Model {
        name: String,
        model: Box<FtFoot<f32>>,
        frame_statistics: bool,
    },
    /// Traversable where the LiDAR normals are within the platform's slope limit.
    Geometry { max_slope_deg: f64 },
    /// Traversable only on the frame's footprint (where the platform is about to drive).
    Footprint,
    /// The world's per-pixel truth for `platform` (`world/<set>/traversability/`).
    Truth { platform: String },
}

impl Method {
    /// A trained checkpoint as a method, named `name` (default: its variant, `GFL4`), with
    /// the data config its frames must be served with.
    pub fn from_checkpoint(path: &Path, name: Option<&str>) -> Result<(Method, DataConfig)> {
        let (model, cfg) = crate::train::checkpointing::load_trained(path)?;
        let name = name.map_or_else(
            || format!("{:?}", cfg.model.variant).to_uppercase(),
            str::to_string,
        );
        let method = Method::Model {
            name,
            model: Box::new(model),
            frame_statistics: cfg.frame_statistics,
        };
        Ok((method, cfg.data))
    }

    /// Traversable where the LiDAR normals are within `platform`'s slope limit.
    pub fn geometry(platform: PlatformKind) -> Method {
        Method::Geometry {
            max_slope_deg: platform.platform().max_slope_deg as f64,
        }
    }

    /// `platform`'s ground truth.
    pub fn truth(platform: PlatformKind) -> Method {
        Method::Truth {
            platform: platform.name().into(),
        }
    }

    /// What every benchmark compares a model with: geometry, the footprint mask, the truth.
    pub fn baselines(platform: PlatformKind) -> Vec<Method> {
        vec![
            Method::geometry(platform),
            Method::Footprint,
            Method::truth(platform),
        ]
    }

    /// The name in tables and legends.
    pub fn name(&self) -> String {
        match self {
            Method::Model { name, .. } => name.clone(),
            Method::Geometry { .. } => "geometry".into(),
            Method::Footprint => "footprint".into(),
            Method::Truth { .. } => "ground truth".into(),
        }
    }
}

/// The frames of one ORFD-layout split of the world, with its extras folder.
pub struct WorldFrames {
    pub source: Source,
    pub extras: PathBuf,
}

/// The layout planning reads, the only one whose frames carry dense depth and poses.
fn orfd_only() -> Error {
    Error::Config(
        "planning reads the procedural world in the ORFD layout (generate --layout orfd)".into(),
    )
}

impl WorldFrames {
    /// Opens a world split for maps: served as `trained` was (its sample size), or at the
    /// demo's 180 x 320 with footprints under each future pose (the ground actually driven).
    pub fn open(root: &Path, split: &str, trained: Option<&DataConfig>) -> Result<WorldFrames> {
        let mut data = trained.cloned().unwrap_or_else(|| DataConfig {
            layout: DatasetLayout::Orfd,
            footprint_heights: FootprintHeights::Poses,
            height: 180,
            width: 320,
            ..DataConfig::default()
        });
        data.root = root.to_path_buf();
        data.max_frames = 0;
        if data.layout != DatasetLayout::Orfd {
            return Err(orfd_only());
        }
        let source = Source::open(&data, split, false)?;
        let extras = ExtrasWriter::dir(root, split);
        if !extras.join("costmap").join("meta.json").exists() {
            return Err(Error::Config(format!(
                "{} holds no world extras: planning needs a procedural world (ftfoot generate)",
                extras.display()
            )));
        }
        Ok(WorldFrames { source, extras })
    }

    /// The ORFD dataset behind the source (the only layout planning reads).
    pub fn orfd(&self) -> Result<&OrfdDataset> {
        match &self.source {
            Source::Orfd(ds) => Ok(ds),
            Source::Rellis(_) => Err(orfd_only()),
        }
    }

    pub fn len(&self) -> usize {
        self.source.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Frame `index`'s time stamp, the stem of its files.
    pub fn stem(&self, index: usize) -> Result<String> {
        Ok(self.orfd()?.frames()[index].timestamp.clone())
    }

    /// Frame `index`'s dense depth, calibration and LiDAR pose.
    pub fn geometry(&self, index: usize) -> Result<FrameGeometry> {
        let ds = self.orfd()?;
        let frame = &ds.frames()[index];
        let split_dir = frame.image.parent().and_then(Path::parent).ok_or_else(|| {
            Error::Config(format!(
                "{} is not in a split folder",
                frame.image.display()
            ))
        })?;
        let depth_path = split_dir
            .join("dense_depth")
            .join(format!("{}.png", frame.timestamp));
        let depth = DepthImage::read_png(&depth_path).map_err(crate::data::DataError::from)?;
        let pose = ds.pose(index)?.ok_or_else(|| {
            Error::Config(format!(
                "frame {} has no pose (ORFD-custom/<split>/pose/): a map needs every frame's pose",
                frame.timestamp
            ))
        })?;
        Ok(FrameGeometry {
            depth,
            calib: ds.calibration(index)?,
            pose,
        })
    }

    /// Frame `index`'s traversability under `method`, at the depth image's size, and the
    /// time the method took (the model's forward pass; zero for the others).
    pub fn view(
        &self,
        method: &Method,
        index: usize,
        size: (usize, usize),
    ) -> Result<(FrameView, f64)> {
        let (height, width) = size;
        let ds = self.orfd()?;
        let (probability, seconds) = match method {
            Method::Model {
                model,
                frame_statistics,
                ..
            } => {
                let sample = self.source.load_sample(index, false, 0)?;
                // Held over the forward: dropping it puts the running statistics back.
                let normalisation = Normalisation::new(model);
                normalisation.by_frame(*frame_statistics)?;
                let tape = Tape::<f32>::new();
                let _no_grad = tape.no_grad();
                let rgbd = Tensor::from_vec(sample.rgbd, &[1, 4, sample.height, sample.width])?;
                let t0 = Instant::now();
                let out = model.forward(&tape, &rgbd)?;
                let p = to_camera(&out.trav, &ds.config().sample, size)?;
                (p, t0.elapsed().as_secs_f64())
            }
            Method::Geometry { max_slope_deg } => {
                let g = self
                    .source
                    .metric_geometry(index)?
                    .ok_or_else(|| Error::Config("no normals for the geometry baseline".into()))?;
                let flat = slope_plane(&g.normals, &g.up, *max_slope_deg, height, width);
                let p = flat
                    .iter()
                    .map(|f| f.map_or(f32::NAN, |f| f32::from(u8::from(f))));
                (p.collect(), 0.0)
            }
            Method::Footprint => {
                let sample = self.source.load_sample(index, false, 0)?;
                let plane = nearest_up(&footprint_plane(&sample), &sample, height, width);
                (plane.iter().map(|&f| f32::from(u8::from(f))).collect(), 0.0)
            }
            Method::Truth { platform } => {
                let path = self
                    .extras
                    .join("traversability")
                    .join(platform)
                    .join(format!("{}.png", self.stem(index)?));
                let image = read_gray(&path).map_err(crate::data::DataError::from)?;
                if (image.height, image.width) != size {
                    return Err(Error::Config(format!(
                        "{} is {}x{}, its depth image {height}x{width}",
                        path.display(),
                        image.height,
                        image.width
                    )));
                }
                let p = image
                    .data
                    .iter()
                    .map(|&v| match v {
                        freespace::TRAVERSABLE => 1.0,
                        freespace::UNREACHABLE => f32::NAN,
                        _ => 0.0,
                    })
                    .collect();
                (p, 0.0)
            }
        };
        Ok((
            FrameView {
                height,
                width,
                probability,
            },
            seconds,
        ))
    }
}

/// The model's P(traversable) brought back to the camera's full `size` through the exact
/// resize and crop the sample went through: bilinearly upsampled over the rows the sample
/// kept (all of them for ORFD; the bottom ones for a RELLIS crop), NaN above them.
pub fn to_camera(
    trav: &Tensor<f32>,
    sample: &SampleConfig,
    (height, width): (usize, usize),
) -> Result<Vec<f32>> {
    let kept_rows = if sample.crop_bottom {
        let (resized_h, _) = sample.resized_size(height, width)?;
        // The sample's rows are the bottom `sample.height` of `resized_h`.
        ((sample.height * height) as f64 / resized_h as f64).round() as usize
    } else {
        height
    }
    .min(height);
    let p = traversable_probability(trav, (kept_rows, width))?;
    let mut out = vec![f32::NAN; (height - kept_rows) * width];
    out.extend(p);
    Ok(out)
}
