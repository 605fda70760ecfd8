//! Depth images as uint16 PNGs holding metres x 256 (0 = no depth, saturating at 255.99 m):
//! ORFD's `sparse_depth`/`dense_depth`, the world's depth and this crate's depth cache.

use std::path::Path;

use super::error::Result;
use super::image::{read_gray16, write_gray16_png};

/// Steps of the encoding per metre.
pub const STEPS_PER_METRE: f32 = 256.0;

/// Metres to the stored value, rounded; negative and NaN give 0, beyond 255.99 m saturates.
pub fn encode(metres: f32) -> u16 {
    (metres * STEPS_PER_METRE)
        .round()
        .clamp(0.0, u16::MAX as f32) as u16
}

/// The stored value in metres.
pub fn decode(value: u16) -> f32 {
    value as f32 / STEPS_PER_METRE
}

/// A depth image in metres, row-major; 0 means "no measurement".
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    pub height: usize,
    pub width: usize,
    pub metres: Vec<f32>,
}

impl DepthImage {
    pub fn empty(height: usize, width: usize) -> Self {
        DepthImage {
            height,
            width,
            metres: vec![0.0; height * width],
        }
    }

    pub fn at(&self, row: usize, col: usize) -> f32 {
        self.metres[row * self.width + col]
    }

    /// Number of pixels holding a measurement.
    pub fn count_valid(&self) -> usize {
        self.metres.iter().filter(|&&d| d > 0.0).count()
    }

    /// Depths rounded to the steps of the encoding, so that a computed image and its stored
    /// copy are identical.
    pub fn quantized(mut self) -> DepthImage {
        for d in &mut self.metres {
            *d = decode(encode(*d));
        }
        self
    }

    /// Reads a depth PNG.
    pub fn read_png(path: &Path) -> Result<DepthImage> {
        let (width, height, values) = read_gray16(path)?;
        Ok(DepthImage {
            height,
            width,
            metres: values.into_iter().map(decode).collect(),
        })
    }

    /// Writes the image as a depth PNG.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        write_depth_png(path, &self.metres, self.width as u32, self.height as u32)
    }
}

/// Writes row-major depths in metres as a depth PNG.
pub fn write_depth_png(path: &Path, metres: &[f32], width: u32, height: u32) -> Result<()> {
    let values: Vec<u16> = metres.iter().map(|&d| encode(d)).collect();
    write_gray16_png(path, &values, width, height)
}
