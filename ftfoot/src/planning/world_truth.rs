//! What the procedural world knows and the real datasets do not, read back from a split's
//! extras folder (`world/<set>/`): each platform's true cost map, the ground's height and
//! the route the data platform drove.

use std::path::{Path, PathBuf};

use super::error::PlanningError;
use super::grid::{CostGrid, GridFrame};
use crate::formats::cost_map::{read_cost_l8, read_heights, CostMapMeta};
use crate::formats::files::read_text;
use crate::world::terrain::heightfield::HeightField;

/// One row of `driven_path.csv`: the data platform's LiDAR pose at a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoutePoint {
    pub frame: usize,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub yaw: f64,
}

/// A split's ground truth for one platform.
pub struct WorldTruth {
    pub dir: PathBuf,
    /// The platform's true cost (below 0.5 passable, 1 blocked), per vertex.
    pub cost: CostGrid,
    /// The ground under the map, on the same vertices.
    pub ground: HeightField,
    /// The driven route, one point per frame, in frame order.
    pub route: Vec<RoutePoint>,
}

impl WorldTruth {
    /// Reads `<extras>/costmap/{<platform>.png, height.png, meta.json}` and
    /// `<extras>/driven_path.csv`.
    pub fn read(extras: &Path, platform: &str) -> Result<WorldTruth, PlanningError> {
        let dir = extras.join("costmap");
        let meta_path = dir.join("meta.json");
        let meta = CostMapMeta::read(&meta_path)?;
        if meta.origin_m != [0.0, 0.0] {
            return Err(PlanningError::bad_file(
                &meta_path,
                "the world's maps start at the origin; this one does not",
            ));
        }
        let frame = GridFrame {
            cols: meta.cols,
            rows: meta.rows,
            cell: meta.cell_m,
            origin: meta.origin_m,
        };
        let cost = read_cost_l8(&dir.join(format!("{platform}.png")), &meta)?;
        let heights = read_heights(&dir.join("height.png"), &meta)?;
        let ground = HeightField {
            nx: meta.cols,
            ny: meta.rows,
            cell: meta.cell_m as f32,
            heights,
        };
        let route = read_route(&extras.join("driven_path.csv"))?;
        Ok(WorldTruth {
            dir: extras.to_path_buf(),
            cost: CostGrid { frame, cost },
            ground,
            route,
        })
    }
}

/// Parses `driven_path.csv` (`frame,x,y,z,yaw,col,row`); a bad line is an error naming it.
pub fn read_route(path: &Path) -> Result<Vec<RoutePoint>, PlanningError> {
    let text = read_text(path)?;
    let mut route = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let bad = |why: &str| PlanningError::bad_file(path, format!("line {}: {why}", k + 1));
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() < 5 {
            return Err(bad("expected frame,x,y,z,yaw,..."));
        }
        let number = |s: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("`{s}` is not a finite number")))
        };
        let frame = fields[0]
            .trim()
            .parse::<usize>()
            .map_err(|_| bad(&format!("`{}` is not a frame number", fields[0])))?;
        route.push(RoutePoint {
            frame,
            x: number(fields[1])?,
            y: number(fields[2])?,
            z: number(fields[3])?,
            yaw: number(fields[4])?,
        });
    }
    if route.is_empty() {
        return Err(PlanningError::bad_file(path, "no route points"));
    }
    Ok(route)
}
