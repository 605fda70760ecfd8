//! Binary LiDAR files: KITTI-style `.bin` scans (little-endian float32 records; RELLIS has 4
//! values per point x, y, z, intensity, ORFD's Hesai scans 5, the fifth the ring) and RELLIS
//! `.label` files.

use std::path::Path;

use super::error::{FormatError, Result};
use super::files::{read_file, write_file};

/// One LiDAR return in the sensor frame, metres, as a scan record stores it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LidarPoint {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub intensity: f32,
}

impl LidarPoint {
    /// RELLIS keeps the beams with no return as all-zero points.
    pub fn is_empty_return(&self) -> bool {
        self.x == 0.0 && self.y == 0.0 && self.z == 0.0
    }

    /// The 4-value record `[x, y, z, intensity]`.
    pub fn record(&self) -> [f32; 4] {
        [self.x, self.y, self.z, self.intensity]
    }
}

/// No LiDAR return is farther than this, metres (the Ouster's range is 120 m): anything beyond
/// is a corrupt record, and it would otherwise project to a valid-looking pixel.
pub const MAX_COORDINATE_M: f32 = 1e4;

/// Reads a `.bin` scan with `values_per_point` float32 values per point (4 or more; the first
/// four are x, y, z, intensity). An empty file, a length that is not a whole number of points
/// or a point that is not finite or beyond [`MAX_COORDINATE_M`] is an error.
pub fn read_scan(path: &Path, values_per_point: usize) -> Result<Vec<LidarPoint>> {
    assert!(
        values_per_point >= 4,
        "a point record has at least x, y, z, intensity"
    );
    let bytes = read_file(path)?;
    let point_bytes = 4 * values_per_point;
    if bytes.len() % point_bytes != 0 {
        return Err(FormatError::TruncatedScan {
            path: path.to_path_buf(),
            bytes: bytes.len() as u64,
            point_bytes,
        });
    }
    let value = |chunk: &[u8], i: usize| {
        f32::from_le_bytes([
            chunk[4 * i],
            chunk[4 * i + 1],
            chunk[4 * i + 2],
            chunk[4 * i + 3],
        ])
    };
    let points: Vec<LidarPoint> = bytes
        .chunks_exact(point_bytes)
        .map(|c| LidarPoint {
            x: value(c, 0),
            y: value(c, 1),
            z: value(c, 2),
            intensity: value(c, 3),
        })
        .collect();
    let plausible = |v: f32| v.is_finite() && v.abs() <= MAX_COORDINATE_M;
    if let Some(i) = points
        .iter()
        .position(|p| !(plausible(p.x) && plausible(p.y) && plausible(p.z)))
    {
        let p = points[i];
        return Err(FormatError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "point {} of {} is at ({:?}, {:?}, {:?}): coordinates must be finite and within {MAX_COORDINATE_M} m",
                i + 1,
                points.len(),
                p.x,
                p.y,
                p.z
            ),
        });
    }
    Ok(points)
}

/// Writes a `.bin` scan of `N`-value records (4 for RELLIS, 5 for ORFD).
pub fn write_scan<const N: usize>(path: &Path, records: &[[f32; N]]) -> Result<()> {
    let bytes: Vec<u8> = records
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    write_file(path, &bytes)
}

/// Reads a RELLIS `.label` file: one uint32 per point, the low 16 bits being the class id.
pub fn read_point_labels(path: &Path) -> Result<Vec<u16>> {
    let bytes = read_file(path)?;
    if bytes.len() % 4 != 0 {
        return Err(FormatError::TruncatedScan {
            path: path.to_path_buf(),
            bytes: bytes.len() as u64,
            point_bytes: 4,
        });
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|c| (u32::from_le_bytes([c[0], c[1], c[2], c[3]]) & 0xFFFF) as u16)
        .collect())
}
