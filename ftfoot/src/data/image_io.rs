//! Reading camera images and label masks into [`ImageU8`], writing masks as PNG.

use std::path::Path;

use super::error::{DataError, Result};
use super::footprint::Mask;
use super::resize::ImageU8;

fn open(path: &Path) -> Result<image::DynamicImage> {
    let reader = image::ImageReader::open(path).map_err(|e| DataError::io(path, e))?;
    let reader = reader
        .with_guessed_format()
        .map_err(|e| DataError::io(path, e))?;
    reader.decode().map_err(|source| DataError::Image {
        path: path.to_path_buf(),
        source,
    })
}

/// The size (height, width) of an image, read from its header only.
pub fn image_size(path: &Path) -> Result<(usize, usize)> {
    let (w, h) = image::image_dimensions(path).map_err(|source| DataError::Image {
        path: path.to_path_buf(),
        source,
    })?;
    Ok((h as usize, w as usize))
}

/// Reads a colour image (JPEG or PNG, any 8-bit layout) as 3-channel RGB.
pub fn read_rgb(path: &Path) -> Result<ImageU8> {
    let image = open(path)?;
    if image.color().bytes_per_pixel() / image.color().channel_count() != 1 {
        return Err(DataError::ImageFormat {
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
            return Err(DataError::ImageFormat {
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

/// Writes a mask as an 8-bit grayscale PNG, 255 where set.
pub fn write_mask_png(path: &Path, mask: &Mask) -> Result<()> {
    let data: Vec<u8> = mask
        .data
        .iter()
        .map(|&v| if v != 0 { 255 } else { 0 })
        .collect();
    write_gray_png(path, &ImageU8::new(mask.width, mask.height, 1, data))
}

/// Writes a single-channel 8-bit image as PNG.
pub fn write_gray_png(path: &Path, image: &ImageU8) -> Result<()> {
    assert_eq!(
        image.channels, 1,
        "grayscale PNG from a {}-channel image",
        image.channels
    );
    image::save_buffer(
        path,
        &image.data,
        image.width as u32,
        image.height as u32,
        image::ExtendedColorType::L8,
    )
    .map_err(|source| DataError::Image {
        path: path.to_path_buf(),
        source,
    })
}
