//! Training samples: the full-resolution frame data of either dataset turned into what the
//! model eats, at the configured resolution, with the consistent horizontal flip.

use serde::{Deserialize, Serialize};

use super::error::{DataError, Result};
use super::mask::Mask;
use super::preprocess::depth::{downscale_sparse, DepthScale};
use super::preprocess::normal_image::NormalImage;
use super::preprocess::normals::NormalPoint;
use super::preprocess::resize::Filter;
use crate::formats::depth_png::DepthImage;
use crate::formats::image::ImageU8;

/// How a frame becomes a sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleConfig {
    /// Sample size (reference 360 x 640; 180 x 320 is a good CPU size).
    pub height: usize,
    pub width: usize,
    /// RELLIS: resize to `width` keeping the aspect ratio (1920x1200 -> 640x400), then keep
    /// the bottom `height` rows. ORFD: resize straight to `height x width`.
    pub crop_bottom: bool,
    /// Pillow filter for the camera image (reference: bicubic).
    pub image_filter: Filter,
    /// Pillow filter for label masks such as footprints (reference: bicubic, then > 0).
    pub label_filter: Filter,
    /// Depth channel scaling (RELLIS /48 clipped, ORFD /256 metres).
    pub depth_scale: DepthScale,
    /// Half-size of the square each normal is splatted into (RELLIS 7, ORFD 3).
    pub normal_splat: usize,
    /// Probability of the horizontal flip (reference 0.5; 0 for evaluation).
    pub flip_probability: f64,
    /// Negate the horizontal normal component of flipped samples (the reference does not).
    pub negate_flipped_normals: bool,
}

impl SampleConfig {
    /// The reference's RELLIS settings.
    pub fn rellis() -> Self {
        SampleConfig {
            height: 360,
            width: 640,
            crop_bottom: true,
            image_filter: Filter::Bicubic,
            label_filter: Filter::Bicubic,
            depth_scale: DepthScale::RELLIS,
            normal_splat: 7,
            flip_probability: 0.5,
            negate_flipped_normals: false,
        }
    }

    /// The reference's ORFD settings.
    pub fn orfd() -> Self {
        SampleConfig {
            crop_bottom: false,
            depth_scale: DepthScale::ORFD,
            normal_splat: 3,
            ..SampleConfig::rellis()
        }
    }

    /// The size (height, width) a raw `raw_height x raw_width` frame is resized to before
    /// the crop.
    pub fn resized_size(&self, raw_height: usize, raw_width: usize) -> Result<(usize, usize)> {
        if self.height == 0 || self.width == 0 || raw_height == 0 || raw_width == 0 {
            return Err(DataError::Config(format!(
                "sample {}x{} from a {raw_height}x{raw_width} frame",
                self.height, self.width
            )));
        }
        if !self.crop_bottom {
            return Ok((self.height, self.width));
        }
        let resized = (raw_height * self.width + raw_width / 2) / raw_width;
        if resized < self.height {
            return Err(DataError::Config(format!(
                "a {raw_height}x{raw_width} frame resized to width {} is {resized} rows, fewer than the {} to keep",
                self.width, self.height
            )));
        }
        Ok((resized, self.width))
    }
}

/// Everything preprocessing yields for one frame, at the camera's full resolution.
#[derive(Debug, Clone)]
pub struct FrameData {
    pub name: String,
    pub rgb: ImageU8,
    pub depth: DepthImage,
    pub normals: Vec<NormalPoint>,
    /// Footprint mask (1 = footprint), when poses are available.
    pub footprint: Option<Mask>,
    /// ORFD freespace ground truth (1 = traversable), when present.
    pub freespace: Option<Mask>,
    /// Where that ground truth shows ground (1) rather than sky or void (0).
    pub ground_region: Option<Mask>,
}

/// One training sample; all planes are row-major `height x width`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub name: String,
    pub height: usize,
    pub width: usize,
    /// (4, H, W): R, G, B (value / 256) and scaled depth (0 = no measurement).
    pub rgbd: Vec<f32>,
    /// (3, H, W): (n_row, n_col, n_depth), −1 where there is no ground truth.
    pub normals: Vec<f32>,
    /// (H, W): 1 where `normals` holds a ground-truth normal.
    pub normal_valid: Vec<u8>,
    /// (H, W): 1 = footprint, 0 = everything else; `None` without poses.
    pub footprint: Option<Vec<u8>>,
    /// ORFD freespace ground truth at the camera's full resolution (the reference evaluates
    /// there), 1 = traversable; flipped with the sample.
    pub freespace: Option<Mask>,
    /// Where `freespace` shows ground (1) rather than sky or void (0); flipped with it.
    pub ground_region: Option<Mask>,
    pub flipped: bool,
}

fn flip_rows<T>(data: &mut [T], width: usize) {
    for row in data.chunks_mut(width) {
        row.reverse();
    }
}

fn crop_rows<T: Copy>(plane: &[T], width: usize, keep: usize) -> Vec<T> {
    plane[plane.len() - keep * width..].to_vec()
}

/// Builds the sample of a frame: resize, (RELLIS) bottom crop, scaling, optional flip.
pub fn build_sample(frame: &FrameData, cfg: &SampleConfig, flip: bool) -> Result<Sample> {
    let (raw_h, raw_w) = (frame.rgb.height, frame.rgb.width);
    let (rh, rw) = cfg.resized_size(raw_h, raw_w)?;
    let (h, w) = (cfg.height, cfg.width);
    let check = |what: &str, size: (usize, usize)| {
        if size == (raw_h, raw_w) {
            Ok(())
        } else {
            Err(DataError::Config(format!(
                "{}: {what} is {}x{} but the image is {raw_h}x{raw_w}",
                frame.name, size.0, size.1
            )))
        }
    };
    check("the depth image", (frame.depth.height, frame.depth.width))?;

    let rgb = frame.rgb.resize(rw, rh, cfg.image_filter);
    let depth = cfg
        .depth_scale
        .apply_image(&downscale_sparse(&frame.depth, rh, rw));
    let mut rgbd = Vec::with_capacity(4 * h * w);
    for c in 0..3 {
        let plane = rgb.channel(c).data;
        rgbd.extend(
            crop_rows(&plane, w, h)
                .into_iter()
                .map(|v| v as f32 / 256.0),
        );
    }
    rgbd.extend(crop_rows(&depth, w, h));

    let mut normals = NormalImage::splat(&frame.normals, raw_h, raw_w, cfg.normal_splat)
        .block_resize(rh, rw)
        .crop_bottom(h);

    let footprint = match &frame.footprint {
        Some(mask) => {
            check("the footprint mask", (mask.height, mask.width))?;
            let data = mask
                .data
                .iter()
                .map(|&v| if v != 0 { 255 } else { 0 })
                .collect();
            let resized = ImageU8::new(raw_w, raw_h, 1, data).resize(rw, rh, cfg.label_filter);
            let binary: Vec<u8> = resized.data.iter().map(|&v| u8::from(v > 0)).collect();
            Some(crop_rows(&binary, w, h))
        }
        None => None,
    };
    let mut sample = Sample {
        name: frame.name.clone(),
        height: h,
        width: w,
        rgbd,
        normals: Vec::new(),
        normal_valid: Vec::new(),
        footprint,
        freespace: frame.freespace.clone(),
        ground_region: frame.ground_region.clone(),
        flipped: flip,
    };
    if flip {
        normals.flip_horizontal(cfg.negate_flipped_normals);
        for plane in sample.rgbd.chunks_mut(h * w) {
            flip_rows(plane, w);
        }
        if let Some(f) = sample.footprint.as_mut() {
            flip_rows(f, w);
        }
        for g in [sample.freespace.as_mut(), sample.ground_region.as_mut()]
            .into_iter()
            .flatten()
        {
            flip_rows(&mut g.data, g.width);
        }
    }
    sample.normals = normals.data;
    sample.normal_valid = normals.valid;
    Ok(sample)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> FrameData {
        // A 12x18 frame; RELLIS-style sample of 3x6 keeps the bottom 3 of 4 resized rows.
        let (h, w) = (12, 18);
        let rgb: Vec<u8> = (0..h * w)
            .flat_map(|i| [(i % w * 10) as u8, 7, 200])
            .collect();
        let mut depth = DepthImage::empty(h, w);
        depth.metres[11 * w + 2] = 24.0;
        let mut footprint = Mask::zeros(h, w);
        for r in 9..12 {
            for c in 0..3 {
                footprint.data[r * w + c] = 1;
            }
        }
        FrameData {
            name: "f".into(),
            rgb: ImageU8::new(w, h, 3, rgb),
            depth,
            normals: vec![NormalPoint {
                row: 8,
                col: 2,
                normal: [0.0, 0.6, -0.8],
            }],
            footprint: Some(footprint),
            freespace: None,
            ground_region: None,
        }
    }

    fn cfg() -> SampleConfig {
        SampleConfig {
            height: 3,
            width: 6,
            normal_splat: 0,
            ..SampleConfig::rellis()
        }
    }

    #[test]
    fn crop_keeps_the_bottom_and_flip_mirrors_everything_together() {
        let plain = build_sample(&frame(), &cfg(), false).unwrap();
        assert_eq!(plain.rgbd.len(), 4 * 18);
        // Depth 24 m at (11, 2) -> resized (3, 0) -> cropped (2, 0), scaled 24/48.
        assert_eq!(plain.rgbd[3 * 18 + 2 * 6], 0.5);
        // Blue is constant 200 -> 200/256.
        assert!(plain.rgbd[2 * 18..3 * 18]
            .iter()
            .all(|&v| v == 200.0 / 256.0));
        let fp = plain.footprint.clone().unwrap();
        assert_eq!(fp[2 * 6], 1);
        assert_eq!(fp[2 * 6 + 5], 0);
        // Normal at source (8, 2) -> block row 8*4/12 = 2, col 0 -> cropped row 1.
        assert_eq!(plain.normal_valid[6], 1);
        let flipped = build_sample(&frame(), &cfg(), true).unwrap();
        for plane in 0..4 {
            for r in 0..3 {
                for c in 0..6 {
                    let a = plain.rgbd[plane * 18 + r * 6 + c];
                    let b = flipped.rgbd[plane * 18 + r * 6 + (5 - c)];
                    assert_eq!(a, b);
                }
            }
        }
        assert_eq!(flipped.footprint.unwrap()[2 * 6 + 5], 1);
        assert_eq!(flipped.normal_valid[6 + 5], 1);
        assert_eq!(
            flipped.normals[18 + 6 + 5],
            0.6,
            "reference flip keeps the sign"
        );
        let negating = SampleConfig {
            negate_flipped_normals: true,
            ..cfg()
        };
        let negated = build_sample(&frame(), &negating, true).unwrap();
        assert_eq!(negated.normals[18 + 6 + 5], -0.6);
    }

    #[test]
    fn bad_sizes_are_config_errors() {
        let mut f = frame();
        f.depth = DepthImage::empty(5, 5);
        assert!(matches!(
            build_sample(&f, &cfg(), false),
            Err(DataError::Config(_))
        ));
        let tall = SampleConfig { height: 5, ..cfg() };
        assert!(matches!(
            build_sample(&frame(), &tall, false),
            Err(DataError::Config(_))
        ));
    }
}
