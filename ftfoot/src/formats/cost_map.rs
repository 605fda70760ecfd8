//! Top-down cost maps on disk: a PNG per map beside a `meta.json` that places the grid.
//!
//! Pixel (col i, row j) is world `origin_m + (i, j) · cell_m`: row 0 is the southern edge,
//! so the file shows the map upside down in an image viewer. Two codings:
//! - the world's ground truth, `L8`: value = cost · 255 (below 128 passable, 255 blocked);
//! - accumulated maps, `L16`: value = cost · 65534, and 65535 where no frame saw the cell.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::{FormatError, Result};
use super::files::{read_text, write_file};
use super::image::{read_gray, read_gray16, write_gray16_png};

/// The 16-bit value of a cell no frame saw.
pub const UNKNOWN_L16: u16 = u16::MAX;

/// Where a cost map's pixels are in the world, and what else the folder holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CostMapMeta {
    pub cell_m: f64,
    pub cols: usize,
    pub rows: usize,
    pub origin_m: [f64; 2],
    /// The pixel convention, for a human reader.
    pub pixel: String,
    /// The value coding, for a human reader.
    pub cost: String,
    /// The world's height map: height_m = value / 1000 + height_offset_m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_offset_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cost_maps: Vec<String>,
}

impl CostMapMeta {
    /// The text of [`CostMapMeta::pixel`].
    pub const PIXEL: &'static str =
        "col i, row j = world origin_m + (i, j) * cell_m; row 0 is south";

    pub fn read(path: &Path) -> Result<CostMapMeta> {
        let text = read_text(path)?;
        let meta: CostMapMeta = serde_json::from_str(&text).map_err(|e| FormatError::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            message: e.to_string(),
        })?;
        if !(meta.cell_m.is_finite() && meta.cell_m > 0.0) || meta.cols == 0 || meta.rows == 0 {
            return Err(FormatError::Invalid {
                path: path.to_path_buf(),
                message: format!(
                    "a {}x{} grid of {} m cells",
                    meta.cols, meta.rows, meta.cell_m
                ),
            });
        }
        Ok(meta)
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(|e| FormatError::Invalid {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        write_file(path, text.as_bytes())
    }

    /// Checks that an image read for this grid has its size.
    fn check_size(&self, path: &Path, width: usize, height: usize) -> Result<()> {
        if (width, height) == (self.cols, self.rows) {
            return Ok(());
        }
        Err(FormatError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "{width}x{height} pixels, its meta.json says {}x{}",
                self.cols, self.rows
            ),
        })
    }
}

/// Reads an `L8` ground-truth cost map as costs in [0, 1].
pub fn read_cost_l8(path: &Path, meta: &CostMapMeta) -> Result<Vec<f32>> {
    let image = read_gray(path)?;
    meta.check_size(path, image.width, image.height)?;
    Ok(image.data.iter().map(|&v| v as f32 / 255.0).collect())
}

/// Reads an `L16` accumulated cost map: costs in [0, 1], NaN where unknown.
pub fn read_cost_l16(path: &Path, meta: &CostMapMeta) -> Result<Vec<f32>> {
    let (width, height, values) = read_gray16(path)?;
    meta.check_size(path, width, height)?;
    Ok(values
        .iter()
        .map(|&v| {
            if v == UNKNOWN_L16 {
                f32::NAN
            } else {
                v as f32 / (UNKNOWN_L16 - 1) as f32
            }
        })
        .collect())
}

/// Writes costs in [0, 1] (NaN unknown) as an `L16` cost map.
pub fn write_cost_l16(path: &Path, cost: &[f32], cols: usize, rows: usize) -> Result<()> {
    let scale = (UNKNOWN_L16 - 1) as f32;
    let values: Vec<u16> = cost
        .iter()
        .map(|&c| {
            if c.is_nan() {
                UNKNOWN_L16
            } else {
                (c.clamp(0.0, 1.0) * scale).round() as u16
            }
        })
        .collect();
    write_gray16_png(path, &values, cols as u32, rows as u32)
}

/// Reads the world's `L16` height map in metres.
pub fn read_heights(path: &Path, meta: &CostMapMeta) -> Result<Vec<f32>> {
    let (width, height, values) = read_gray16(path)?;
    meta.check_size(path, width, height)?;
    let offset = meta
        .height_offset_m
        .ok_or_else(|| FormatError::MissingKey {
            path: path.with_file_name("meta.json"),
            key: "height_offset_m".into(),
        })?;
    Ok(values
        .iter()
        .map(|&v| (v as f64 / 1000.0 + offset) as f32)
        .collect())
}
