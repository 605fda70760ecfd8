//! The on-disk form of estimated normals: an (N, 5) `.npy` array of rows
//! [int(row), int(col), n_row, n_col, n_depth], the reference's own format, so that files
//! made by its `data_prep` scripts (float64) can be read too.

use std::path::Path;

use super::normals::NormalPoint;
use crate::data::error::{DataError, Result};

const MAGIC: &[u8] = b"\x93NUMPY";

/// Writes normals as a version 1.0 float64 `.npy` of shape (N, 5).
pub fn write_normals_npy(path: &Path, points: &[NormalPoint]) -> Result<()> {
    let mut header = format!(
        "{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, 5), }}",
        points.len()
    );
    // Magic (6) + version (2) + length (2) + header + '\n' is padded to a multiple of 64.
    let unpadded = MAGIC.len() + 4 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut bytes = Vec::with_capacity(10 + header.len() + points.len() * 40);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&[1, 0]);
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for p in points {
        let row = [
            p.row as f64,
            p.col as f64,
            p.normal[0] as f64,
            p.normal[1] as f64,
            p.normal[2] as f64,
        ];
        for v in row {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(path, bytes).map_err(|e| DataError::io(path, e))
}

/// Reads an (N, 5) `.npy` of little-endian float32 or float64 in C order.
pub fn read_normals_npy(path: &Path) -> Result<Vec<NormalPoint>> {
    let bytes = std::fs::read(path).map_err(|e| DataError::io(path, e))?;
    let bad = |message: &str| DataError::Npy {
        path: path.to_path_buf(),
        message: message.into(),
    };
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad("not an .npy file (bad magic)"));
    }
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return Err(bad("unsupported .npy version")),
    };
    let header = bytes
        .get(start..start + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| bad("truncated or non-text header"))?;
    let width = if header.contains("'<f8'") {
        8
    } else if header.contains("'<f4'") {
        4
    } else {
        return Err(bad("dtype must be little-endian float32 or float64"));
    };
    if !header.contains("'fortran_order': False") {
        return Err(bad("only C-order arrays are supported"));
    }
    let rows = parse_shape(header).ok_or_else(|| bad("shape must be (N, 5)"))?;
    let data = &bytes[start + header_len..];
    if data.len() != rows * 5 * width {
        return Err(bad(&format!(
            "{} data bytes for shape ({rows}, 5)",
            data.len()
        )));
    }
    let value = |i: usize| -> f64 {
        let b = &data[i * width..(i + 1) * width];
        if width == 8 {
            f64::from_le_bytes(b.try_into().expect("8 bytes"))
        } else {
            f32::from_le_bytes(b.try_into().expect("4 bytes")) as f64
        }
    };
    (0..rows)
        .map(|r| {
            let (row, col) = (value(r * 5), value(r * 5 + 1));
            if !(row >= 0.0 && col >= 0.0 && row < u32::MAX as f64 && col < u32::MAX as f64) {
                return Err(bad(&format!(
                    "row {r}: pixel ({row}, {col}) is not a valid index"
                )));
            }
            Ok(NormalPoint {
                row: row as u32,
                col: col as u32,
                normal: [
                    value(r * 5 + 2) as f32,
                    value(r * 5 + 3) as f32,
                    value(r * 5 + 4) as f32,
                ],
            })
        })
        .collect()
}

/// The N of a `'shape': (N, 5)` entry.
fn parse_shape(header: &str) -> Option<usize> {
    let after = &header[header.find("'shape':")? + 8..];
    let inner = &after[after.find('(')? + 1..after.find(')')?];
    let dims: Vec<&str> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect();
    match dims[..] {
        [n, "5"] => n.parse().ok(),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_corruption() {
        let dir = std::env::temp_dir().join(format!("ftfoot-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("n.npy");
        let points = vec![
            NormalPoint {
                row: 3,
                col: 1919,
                normal: [0.0, 0.6, -0.8],
            },
            NormalPoint {
                row: 1199,
                col: 0,
                normal: [1.0, 0.0, 0.0],
            },
        ];
        write_normals_npy(&path, &points).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(
            (10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize) % 64,
            0
        );
        assert_eq!(read_normals_npy(&path).unwrap(), points);
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        assert!(matches!(
            read_normals_npy(&path),
            Err(DataError::Npy { .. })
        ));
        std::fs::write(&path, b"garbage").unwrap();
        assert!(matches!(
            read_normals_npy(&path),
            Err(DataError::Npy { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
