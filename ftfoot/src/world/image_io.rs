//! Writing images and raw files with errors that name the file.

use super::WorldError;
use image::codecs::jpeg::JpegEncoder;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Create `dir` and its parents.
pub fn create_dir(dir: &Path) -> Result<(), WorldError> {
    std::fs::create_dir_all(dir).map_err(|source| WorldError::Io {
        path: dir.to_path_buf(),
        source,
    })
}

fn open(path: &Path) -> Result<BufWriter<File>, WorldError> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|source| WorldError::Io {
            path: path.to_path_buf(),
            source,
        })
}

/// Write `bytes` to `path`.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), WorldError> {
    let mut f = open(path)?;
    f.write_all(bytes)
        .and_then(|_| f.flush())
        .map_err(|source| WorldError::Io {
            path: path.to_path_buf(),
            source,
        })
}

fn png(
    path: &Path,
    data: &[u8],
    w: u32,
    h: u32,
    colour: ExtendedColorType,
) -> Result<(), WorldError> {
    let f = open(path)?;
    // Fast compression: generation speed matters more than a few percent of disk.
    PngEncoder::new_with_quality(f, CompressionType::Fast, FilterType::Sub)
        .write_image(data, w, h, colour)
        .map_err(|source| WorldError::Image {
            path: path.to_path_buf(),
            source,
        })
}

/// 8-bit RGB PNG.
pub fn save_rgb_png(path: &Path, rgb: &[u8], w: u32, h: u32) -> Result<(), WorldError> {
    png(path, rgb, w, h, ExtendedColorType::Rgb8)
}

/// 8-bit single-channel PNG.
pub fn save_gray_png(path: &Path, gray: &[u8], w: u32, h: u32) -> Result<(), WorldError> {
    png(path, gray, w, h, ExtendedColorType::L8)
}

/// 16-bit single-channel PNG.
pub fn save_gray16_png(path: &Path, values: &[u16], w: u32, h: u32) -> Result<(), WorldError> {
    // The encoder takes native-endian samples and writes PNG's big-endian itself.
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_ne_bytes()).collect();
    png(path, &bytes, w, h, ExtendedColorType::L16)
}

/// JPEG at quality 92.
pub fn save_jpeg(path: &Path, rgb: &[u8], w: u32, h: u32) -> Result<(), WorldError> {
    let mut f = open(path)?;
    JpegEncoder::new_with_quality(&mut f, 92)
        .write_image(rgb, w, h, ExtendedColorType::Rgb8)
        .map_err(|source| WorldError::Image {
            path: path.to_path_buf(),
            source,
        })?;
    f.flush().map_err(|source| WorldError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Depth in metres as uint16 metres × 256 (0 = no depth), saturating at 255.99 m.
pub fn depth_to_u16(depth: &[f32]) -> Vec<u16> {
    depth
        .iter()
        .map(|&d| (d * 256.0).round().clamp(0.0, 65535.0) as u16)
        .collect()
}

/// Float32 little-endian bytes of `values`.
pub fn f32_bytes(values: impl Iterator<Item = f32>) -> Vec<u8> {
    values.flat_map(|v| v.to_le_bytes()).collect()
}
