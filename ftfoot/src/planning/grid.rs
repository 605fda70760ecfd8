//! Top-down grids over the world's ground plane, the one geometry every planning step shares.
//!
//! Cell (col i, row j) is centred on world `origin + (i, j) · cell` and covers half a cell to
//! each side; row 0 is the southern edge (y grows north). This is the vertex convention of
//! the procedural world's own cost maps (`world/<set>/costmap/`), so a grid read from there and
//! one accumulated from frames line up cell for cell.

use serde::{Deserialize, Serialize};

/// Where a grid lies: its size, cell and the world position of cell (0, 0).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridFrame {
    pub cols: usize,
    pub rows: usize,
    /// Cell size, metres.
    pub cell: f64,
    /// World (x, y) of the centre of cell (0, 0), metres.
    pub origin: [f64; 2],
}

impl GridFrame {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    /// Whether the grid has no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The cell holding world (x, y), or `None` outside the grid.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let i = ((x - self.origin[0]) / self.cell).round();
        let j = ((y - self.origin[1]) / self.cell).round();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.cols && (j as usize) < self.rows)
            .then_some((i as usize, j as usize))
    }

    /// Flat index of the cell holding world (x, y).
    pub fn index(&self, x: f64, y: f64) -> Option<usize> {
        self.cell_of(x, y).map(|(i, j)| j * self.cols + i)
    }

    /// World (x, y) of the centre of cell (i, j).
    pub fn centre(&self, i: usize, j: usize) -> [f64; 2] {
        [
            self.origin[0] + i as f64 * self.cell,
            self.origin[1] + j as f64 * self.cell,
        ]
    }

    /// The world rectangle the cell centres span: (min, max) corners.
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        (
            self.origin,
            self.centre(self.cols.saturating_sub(1), self.rows.saturating_sub(1)),
        )
    }

    /// The part of this grid whose cell centres lie in the world rectangle [min, max]
    /// (clamped to the grid), with the cell offset (i0, j0) of its first cell.
    pub fn window(&self, min: [f64; 2], max: [f64; 2]) -> (GridFrame, usize, usize) {
        let lo =
            |v: f64, o: f64, n: usize| (((v - o) / self.cell).floor().max(0.0) as usize).min(n);
        let hi = |v: f64, o: f64, n: usize| {
            ((((v - o) / self.cell).ceil() + 1.0).max(0.0) as usize).min(n)
        };
        let (i0, i1) = (
            lo(min[0], self.origin[0], self.cols),
            hi(max[0], self.origin[0], self.cols),
        );
        let (j0, j1) = (
            lo(min[1], self.origin[1], self.rows),
            hi(max[1], self.origin[1], self.rows),
        );
        let frame = GridFrame {
            cols: i1.saturating_sub(i0),
            rows: j1.saturating_sub(j0),
            cell: self.cell,
            origin: self.centre(i0, j0),
        };
        (frame, i0, j0)
    }
}

/// Cost per cell in [0, 1] (0 best, 1 blocked); NaN where nothing was observed (unknown).
#[derive(Clone, Debug, PartialEq)]
pub struct CostGrid {
    pub frame: GridFrame,
    /// `cols * rows` costs, index `j * cols + i`.
    pub cost: Vec<f32>,
}

impl CostGrid {
    /// A grid with every cell at `fill` (NaN for all unknown).
    pub fn filled(frame: GridFrame, fill: f32) -> Self {
        CostGrid {
            frame,
            cost: vec![fill; frame.len()],
        }
    }

    /// Cost at the cell holding world (x, y): `None` outside the grid, NaN where unknown.
    pub fn at(&self, x: f64, y: f64) -> Option<f32> {
        self.frame.index(x, y).map(|k| self.cost[k])
    }

    /// Whether the point is free for a planner whose collision limit is `limit`: inside the
    /// grid, observed, and costing at most `limit`. Unknown counts as blocked.
    pub fn is_free(&self, x: f64, y: f64, limit: f32) -> bool {
        self.at(x, y).is_some_and(|c| c <= limit)
    }

    /// Fraction of cells that were observed.
    pub fn seen_fraction(&self) -> f64 {
        let seen = self.cost.iter().filter(|c| !c.is_nan()).count();
        seen as f64 / self.cost.len().max(1) as f64
    }

    /// The sub-grid over the world rectangle [min, max] (see [`GridFrame::window`]).
    pub fn crop(&self, min: [f64; 2], max: [f64; 2]) -> CostGrid {
        let (frame, i0, j0) = self.frame.window(min, max);
        let mut cost = Vec::with_capacity(frame.len());
        for j in 0..frame.rows {
            let start = (j0 + j) * self.frame.cols + i0;
            cost.extend_from_slice(&self.cost[start..start + frame.cols]);
        }
        CostGrid { frame, cost }
    }

    /// Sets every cell within `radius_m` of `centre` to `value`.
    pub fn fill_disc(&mut self, centre: [f64; 2], radius_m: f64, value: f32) {
        let r = [radius_m; 2];
        let (window, i0, j0) = self.frame.window(
            [centre[0] - r[0], centre[1] - r[1]],
            [centre[0] + r[0], centre[1] + r[1]],
        );
        for j in j0..j0 + window.rows {
            for i in i0..i0 + window.cols {
                let [x, y] = self.frame.centre(i, j);
                if (x - centre[0]).hypot(y - centre[1]) <= radius_m {
                    self.cost[j * self.frame.cols + i] = value;
                }
            }
        }
    }

    /// Fills unknown gaps narrower than `max_gap_m` between observed cells: an unknown cell
    /// with observed cells on both sides of it within the gap, along a row or a column, takes
    /// the highest of their costs (so a gap between free cells is free and one beside an
    /// obstacle is blocked). Rows of pixels far from the camera land a few cells apart, and
    /// without this every such stripe would cut a corridor.
    pub fn fill_gaps(&self, max_gap_m: f64) -> CostGrid {
        let GridFrame {
            cols, rows, cell, ..
        } = self.frame;
        let reach = (max_gap_m / cell).floor().max(0.0) as usize;
        let mut cost = self.cost.clone();
        let find = |mut i: usize, mut j: usize, di: isize, dj: isize| -> Option<f32> {
            for _ in 0..reach {
                let (ni, nj) = (i as isize + di, j as isize + dj);
                if ni < 0 || nj < 0 || ni as usize >= cols || nj as usize >= rows {
                    return None;
                }
                (i, j) = (ni as usize, nj as usize);
                let c = self.cost[j * cols + i];
                if !c.is_nan() {
                    return Some(c);
                }
            }
            None
        };
        for j in 0..rows {
            for i in 0..cols {
                if !self.cost[j * cols + i].is_nan() {
                    continue;
                }
                let along =
                    |d: (isize, isize)| Some(find(i, j, d.0, d.1)?.max(find(i, j, -d.0, -d.1)?));
                let filled = match (along((1, 0)), along((0, 1))) {
                    (Some(a), Some(b)) => Some(a.max(b)),
                    (a, b) => a.or(b),
                };
                if let Some(c) = filled {
                    cost[j * cols + i] = c;
                }
            }
        }
        CostGrid {
            frame: self.frame,
            cost,
        }
    }

    /// Configuration space of a disc-shaped vehicle of radius `radius_m`: each cell takes the
    /// highest cost within that radius; an unknown cell within it makes the cell unknown (an
    /// unseen cell may hide an obstacle, so no plan brushes past one), and cells nearer the
    /// edge than the radius are unknown too (the vehicle would leave the map).
    pub fn inflate(&self, radius_m: f64) -> CostGrid {
        let GridFrame {
            cols, rows, cell, ..
        } = self.frame;
        let r = (radius_m / cell).ceil().max(0.0) as isize;
        let offsets: Vec<(isize, isize)> = (-r..=r)
            .flat_map(|dj| (-r..=r).map(move |di| (di, dj)))
            .filter(|&(di, dj)| ((di * di + dj * dj) as f64).sqrt() * cell <= radius_m + 1e-9)
            .collect();
        let mut cost = vec![f32::NAN; self.cost.len()];
        for j in 0..rows as isize {
            for i in 0..cols as isize {
                if i < r || j < r || i + r >= cols as isize || j + r >= rows as isize {
                    continue;
                }
                let mut worst = 0.0f32;
                for &(di, dj) in &offsets {
                    let c = self.cost[((j + dj) as usize) * cols + (i + di) as usize];
                    if c.is_nan() {
                        worst = f32::NAN;
                        break;
                    }
                    worst = worst.max(c);
                }
                cost[j as usize * cols + i as usize] = worst;
            }
        }
        CostGrid {
            frame: self.frame,
            cost,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(cols: usize, rows: usize) -> GridFrame {
        GridFrame {
            cols,
            rows,
            cell: 0.5,
            origin: [10.0, -2.0],
        }
    }

    #[test]
    fn cells_round_trip_through_their_centres() {
        let f = frame(7, 5);
        for j in 0..5 {
            for i in 0..7 {
                let [x, y] = f.centre(i, j);
                assert_eq!(f.cell_of(x, y), Some((i, j)));
                assert_eq!(f.cell_of(x + 0.24, y - 0.24), Some((i, j)));
            }
        }
        assert_eq!(f.cell_of(9.7, -2.0), None);
        assert_eq!(f.cell_of(10.0, -2.0 + 5.0 * 0.5), None);
    }

    #[test]
    fn a_crop_keeps_world_positions() {
        let f = frame(20, 10);
        let mut g = CostGrid::filled(f, 0.0);
        for (k, c) in g.cost.iter_mut().enumerate() {
            *c = k as f32;
        }
        let part = g.crop([12.0, -1.0], [14.0, 1.0]);
        assert_eq!((part.frame.cols, part.frame.rows), (5, 5));
        for j in 0..part.frame.rows {
            for i in 0..part.frame.cols {
                let [x, y] = part.frame.centre(i, j);
                assert_eq!(part.at(x, y), g.at(x, y));
            }
        }
    }

    #[test]
    fn narrow_gaps_fill_with_their_worst_side_and_wide_ones_stay_unknown() {
        let mut g = CostGrid::filled(frame(12, 3), f32::NAN);
        let row = [
            0.0,
            f32::NAN,
            f32::NAN,
            0.2,
            f32::NAN,
            1.0,
            f32::NAN,
            f32::NAN,
            f32::NAN,
            f32::NAN,
            0.0,
            f32::NAN,
        ];
        g.cost[12..24].copy_from_slice(&row);
        let filled = g.fill_gaps(1.0); // two cells of 0.5 m
        let got = &filled.cost[12..24];
        assert_eq!(&got[..6], &[0.0, 0.2, 0.2, 0.2, 1.0, 1.0]);
        assert!(
            got[6..10].iter().all(|c| c.is_nan()),
            "a four-cell gap stays: {got:?}"
        );
        assert!(got[11].is_nan(), "an open end stays");
        assert!(filled.cost[0].is_nan(), "nothing observed above or below");
    }

    #[test]
    fn inflation_spreads_the_worst_cost_and_unknown() {
        let mut g = CostGrid::filled(frame(21, 21), 0.1);
        g.cost[10 * 21 + 10] = 1.0;
        g.cost[3 * 21 + 15] = f32::NAN;
        let inflated = g.inflate(1.0);
        let at = |i: usize, j: usize| inflated.cost[j * 21 + i];
        assert_eq!(at(10, 12), 1.0, "two cells = 1 m away");
        assert_eq!(at(10, 13), 0.1, "three cells = 1.5 m away");
        assert!(at(15, 5).is_nan(), "unknown spreads");
        assert_eq!(at(15, 6), 0.1, "as far as the radius");
        assert!(at(1, 10).is_nan(), "too near the edge");
        assert!(inflated.is_free(g.frame.centre(5, 16)[0], g.frame.centre(5, 16)[1], 0.5));
    }
}
