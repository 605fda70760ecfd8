//! 8-bit images in memory ([`ImageU8`]) and their files: camera images and label masks read
//! as JPEG or PNG, images written as PNG (8- or 16-bit) or JPEG.

use std::io::Write;
use std::path::Path;

use image::codecs::jpeg::JpegEncoder;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};

use super::error::{FormatError, Result};
use super::files::{check_not_empty, create_file};

/// An interleaved 8-bit image (`channels` values per pixel, row-major).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImageU8 {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub data: Vec<u8>,
}

impl ImageU8 {
    /// Wraps a buffer; panics (a bug, not bad data) when its length does not match.
    pub fn new(width: usize, height: usize, channels: usize, data: Vec<u8>) -> Self {
        assert_eq!(data.len(), width * height * channels, "image buffer length");
        ImageU8 {
            width,
            height,
            channels,
            data,
        }
    }

    /// One channel as its own single-channel image.
    pub fn channel(&self, channel: usize) -> ImageU8 {
        assert!(
            channel < self.channels,
            "channel {channel} of {}",
            self.channels
        );
        let data = self
            .data
            .iter()
            .skip(channel)
            .step_by(self.channels)
            .copied()
            .collect();
        ImageU8::new(self.width, self.height, 1, data)
    }

    /// Writes a 1-channel image as grayscale PNG, a 3-channel one as RGB PNG.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let (w, h) = (self.width as u32, self.height as u32);
        match self.channels {
            1 => write_gray_png(path, &self.data, w, h),
            3 => write_rgb_png(path, &self.data, w, h),
            n => panic!("PNG from a {n}-channel image"),
        }
    }
}

fn open(path: &Path) -> Result<image::DynamicImage> {
    check_not_empty(path)?;
    let reader = image::ImageReader::open(path).map_err(|e| FormatError::read(path, e))?;
    let reader = reader
        .with_guessed_format()
        .map_err(|e| FormatError::read(path, e))?;
    reader.decode().map_err(|source| FormatError::Decode {
        path: path.to_path_buf(),
        source,
    })
}

/// The size (height, width) of an image, read from its header only.
pub fn image_size(path: &Path) -> Result<(usize, usize)> {
    check_not_empty(path)?;
    let (w, h) = image::image_dimensions(path).map_err(|source| FormatError::Decode {
        path: path.to_path_buf(),
        source,
    })?;
    Ok((h as usize, w as usize))
}

/// Reads a colour image (JPEG or PNG, any 8-bit layout) as 3-channel RGB.
pub fn read_rgb(path: &Path) -> Result<ImageU8> {
    let image = open(path)?;
    if image.color().bytes_per_pixel() / image.color().channel_count() != 1 {
        return Err(FormatError::ImageFormat {
            path: path.to_path_buf(),
            found: format!("{:?}", image.color()),
            expected: "an 8-bit colour image".into(),
        });
    }
    let rgb = image.to_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    Ok(ImageU8::new(w, h, 3, rgb.into_raw()))
}

/// Reads channel 0 of an 8-bit label image (L, RGB or RGBA), as the reference's label loading
/// does after `convert('RGB')`.
pub fn read_label_channel0(path: &Path) -> Result<ImageU8> {
    let image = open(path)?;
    let image = match image {
        image::DynamicImage::ImageLuma8(_)
        | image::DynamicImage::ImageRgb8(_)
        | image::DynamicImage::ImageRgba8(_) => image,
        image::DynamicImage::ImageLumaA8(_) => image::DynamicImage::ImageRgba8(image.to_rgba8()),
        other => {
            return Err(FormatError::ImageFormat {
                path: path.to_path_buf(),
                found: format!("{:?}", other.color()),
                expected: "an 8-bit L, RGB or RGBA label image".into(),
            })
        }
    };
    let (w, h) = (image.width() as usize, image.height() as usize);
    let channels = image.color().channel_count() as usize;
    Ok(ImageU8::new(w, h, channels, image.into_bytes()).channel(0))
}

/// Reads a single-channel 8-bit grayscale image (RGB is converted to luma).
pub fn read_gray(path: &Path) -> Result<ImageU8> {
    let image = open(path)?;
    let gray = image.to_luma8();
    let (w, h) = (gray.width() as usize, gray.height() as usize);
    Ok(ImageU8::new(w, h, 1, gray.into_raw()))
}

/// Reads a single-channel 16-bit PNG: (width, height, samples row-major).
pub fn read_gray16(path: &Path) -> Result<(usize, usize, Vec<u16>)> {
    match open(path)? {
        image::DynamicImage::ImageLuma16(gray) => {
            let (w, h) = (gray.width() as usize, gray.height() as usize);
            Ok((w, h, gray.into_raw()))
        }
        other => Err(FormatError::ImageFormat {
            path: path.to_path_buf(),
            found: format!("{:?}", other.color()),
            expected: "a 16-bit grayscale PNG".into(),
        }),
    }
}

fn png(path: &Path, data: &[u8], w: u32, h: u32, colour: ExtendedColorType) -> Result<()> {
    let file = create_file(path)?;
    // Fast compression: generation speed matters more than a few percent of disk.
    PngEncoder::new_with_quality(file, CompressionType::Fast, FilterType::Sub)
        .write_image(data, w, h, colour)
        .map_err(|source| FormatError::Encode {
            path: path.to_path_buf(),
            source,
        })
}

/// Writes 8-bit RGB samples (3 per pixel, row-major) as PNG.
pub fn write_rgb_png(path: &Path, rgb: &[u8], width: u32, height: u32) -> Result<()> {
    png(path, rgb, width, height, ExtendedColorType::Rgb8)
}

/// Writes 8-bit single-channel samples as PNG.
pub fn write_gray_png(path: &Path, gray: &[u8], width: u32, height: u32) -> Result<()> {
    png(path, gray, width, height, ExtendedColorType::L8)
}

/// Writes 16-bit single-channel samples as PNG.
pub fn write_gray16_png(path: &Path, values: &[u16], width: u32, height: u32) -> Result<()> {
    // The encoder takes native-endian samples and writes PNG's big-endian itself.
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_ne_bytes()).collect();
    png(path, &bytes, width, height, ExtendedColorType::L16)
}

/// Writes 8-bit RGB samples as JPEG at quality 92.
pub fn write_jpeg(path: &Path, rgb: &[u8], width: u32, height: u32) -> Result<()> {
    let mut file = create_file(path)?;
    JpegEncoder::new_with_quality(&mut file, 92)
        .write_image(rgb, width, height, ExtendedColorType::Rgb8)
        .map_err(|source| FormatError::Encode {
            path: path.to_path_buf(),
            source,
        })?;
    file.flush().map_err(|e| FormatError::write(path, e))
}
