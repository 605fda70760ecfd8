//! Binary per-pixel labels: footprints (computed, cached as PNG) and ORFD's free space.

use std::path::Path;

use crate::formats::error::Result;
use crate::formats::image::{read_label_channel0, ImageU8};

/// A binary mask, row-major, 1 = set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    pub height: usize,
    pub width: usize,
    pub data: Vec<u8>,
}

impl Mask {
    pub fn zeros(height: usize, width: usize) -> Self {
        Mask {
            height,
            width,
            data: vec![0; height * width],
        }
    }

    /// The pixels of a single-channel image for which `set` holds.
    pub fn from_image(image: &ImageU8, set: impl Fn(u8) -> bool) -> Self {
        assert_eq!(
            image.channels, 1,
            "a mask from a {}-channel image",
            image.channels
        );
        Mask {
            height: image.height,
            width: image.width,
            data: image.data.iter().map(|&v| u8::from(set(v))).collect(),
        }
    }

    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&v| v != 0).count()
    }

    pub fn at(&self, row: usize, col: usize) -> u8 {
        self.data[row * self.width + col]
    }

    /// Reads a mask PNG (or any label image): set where channel 0 is not 0.
    pub fn read_png(path: &Path) -> Result<Mask> {
        Ok(Mask::from_image(&read_label_channel0(path)?, |v| v > 0))
    }

    /// Writes the mask as an 8-bit grayscale PNG, 255 where set.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let data = self
            .data
            .iter()
            .map(|&v| if v != 0 { 255 } else { 0 })
            .collect();
        ImageU8::new(self.width, self.height, 1, data).write_png(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_keeps_every_pixel() {
        let dir = std::env::temp_dir().join(format!("ftfoot-mask-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("mask.png");
        let mut mask = Mask::zeros(3, 5);
        mask.data[1] = 1;
        mask.data[13] = 1;
        mask.write_png(&path).unwrap();
        let back = Mask::read_png(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(back, mask);
        assert_eq!(back.count(), 2);
    }
}
