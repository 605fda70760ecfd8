//! Global cost maps on disk (see `formats::cost_map`): an accumulated map is `cost.png`
//! (L16, unknown kept) beside its `meta.json`; the world's truth folder holds one L8 map per
//! platform.

use std::path::Path;

use super::error::PlanningError;
use super::grid::{CostGrid, GridFrame};
use crate::formats::cost_map::{read_cost_l16, read_cost_l8, write_cost_l16, CostMapMeta};

/// The file name of an accumulated map.
pub const COST_FILE: &str = "cost.png";

/// Writes `map` into `dir` as `cost.png` and `meta.json`.
pub fn write_map(dir: &Path, map: &CostGrid) -> Result<(), PlanningError> {
    let f = map.frame;
    write_cost_l16(&dir.join(COST_FILE), &map.cost, f.cols, f.rows)?;
    let meta = CostMapMeta {
        cell_m: f.cell,
        cols: f.cols,
        rows: f.rows,
        origin_m: f.origin,
        pixel: CostMapMeta::PIXEL.into(),
        cost: "L16 value / 65534 = cost = 1 - P(traversable); 65535 unknown (never seen)".into(),
        height_offset_m: None,
        cost_maps: vec![COST_FILE.into()],
    };
    Ok(meta.write(&dir.join("meta.json"))?)
}

/// Reads the map in `dir`: its `cost.png` when there is one, else the world's truth map
/// of `platform` (`<platform>.png`).
pub fn read_map(dir: &Path, platform: &str) -> Result<CostGrid, PlanningError> {
    let meta = CostMapMeta::read(&dir.join("meta.json"))?;
    let frame = GridFrame {
        cols: meta.cols,
        rows: meta.rows,
        cell: meta.cell_m,
        origin: meta.origin_m,
    };
    let accumulated = dir.join(COST_FILE);
    let cost = if accumulated.exists() {
        read_cost_l16(&accumulated, &meta)?
    } else {
        read_cost_l8(&dir.join(format!("{platform}.png")), &meta)?
    };
    Ok(CostGrid { frame, cost })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_round_trips_with_its_unknown_cells() {
        let dir = std::env::temp_dir().join(format!("ftfoot-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let frame = GridFrame {
            cols: 3,
            rows: 2,
            cell: 0.25,
            origin: [-4.0, 7.5],
        };
        let map = CostGrid {
            frame,
            cost: vec![0.0, 0.25, f32::NAN, 1.0, 0.5, 0.75],
        };
        write_map(&dir, &map).unwrap();
        let back = read_map(&dir, "warthog").unwrap();
        assert_eq!(back.frame, frame);
        for (a, b) in map.cost.iter().zip(&back.cost) {
            assert!(a.is_nan() && b.is_nan() || (a - b).abs() < 1e-4, "{a} {b}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
