//! The one edge-cost measure every planner optimises and every plan is scored with:
//! length + w · ∫ cost along the edge. The integral is exact for the grid's piecewise
//! constant cost: the edge is walked cell by cell (Amanatides & Woo) and each cell weighs
//! the length of edge inside it. So an edge between neighbouring cell centres costs
//! length · (1 + w · mean of the two cells), the A* edge, and an edge that clips the corner
//! of a blocked cell collides, however little it clips.

use crate::planning::grid::CostGrid;

/// Walks longer than this many cells are refused (a segment far outside any real grid).
const MAX_WALK: u64 = 1 << 26;

/// Cost of the straight edge a → b. `step` 0 integrates exactly over the cells crossed;
/// `step` > 0 samples the edge at most `step` apart instead (trapezoid rule), which can miss
/// a cell the edge crosses over less than a step. With `limit`, `None` as soon as a cell is
/// not free (`CostGrid::is_free`); without, a cell that is unknown or outside the grid
/// counts as cost 1 (the worst), so any finite path can be scored.
pub(crate) fn edge_cost(
    grid: &CostGrid,
    a: [f64; 2],
    b: [f64; 2],
    w: f64,
    step: f64,
    limit: Option<f32>,
) -> Option<f64> {
    if !(a.iter().chain(&b).all(|v| v.is_finite())) {
        return None;
    }
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    let mean = if step > 0.0 {
        sampled_mean(grid, a, b, len, step, limit)?
    } else {
        exact_mean(grid, a, b, limit)?
    };
    Some(len + w * len * mean)
}

/// The cell cost as the planners read it: `None` if it collides under `limit`, else the
/// cost with unknown and off-grid as 1.
fn read(c: Option<f32>, limit: Option<f32>) -> Option<f64> {
    let c = c.unwrap_or(f32::NAN);
    match limit {
        Some(limit) if c.is_nan() || c > limit => None,
        _ if c.is_nan() => Some(1.0),
        _ => Some(c as f64),
    }
}

/// Mean cost along a → b by the trapezoid rule over evenly spaced samples.
fn sampled_mean(
    grid: &CostGrid,
    a: [f64; 2],
    b: [f64; 2],
    len: f64,
    step: f64,
    limit: Option<f32>,
) -> Option<f64> {
    let n = (len / step).ceil().max(1.0);
    if n > MAX_WALK as f64 {
        return None;
    }
    let n = n as usize;
    let mut sum = 0.0f64;
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let c = read(
            grid.at(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])),
            limit,
        )?;
        // The two end samples weigh half.
        sum += if k == 0 || k == n { 0.5 * c } else { c };
    }
    Some(sum / n as f64)
}

/// Mean cost along a → b, each crossed cell weighted by the fraction of the edge inside it.
/// Where the edge passes exactly through a cell corner, the two cells beside the corner
/// must be free too (no squeezing between two blocked corners, as in A*).
fn exact_mean(grid: &CostGrid, a: [f64; 2], b: [f64; 2], limit: Option<f32>) -> Option<f64> {
    let f = &grid.frame;
    // Cell coordinates in which cell i covers [i, i + 1).
    let u = |p: [f64; 2]| {
        [
            (p[0] - f.origin[0]) / f.cell + 0.5,
            (p[1] - f.origin[1]) / f.cell + 0.5,
        ]
    };
    let (p, q) = (u(a), u(b));
    let d = [q[0] - p[0], q[1] - p[1]];
    let (mut i, mut j) = (p[0].floor(), p[1].floor());
    let walk = (q[0].floor() - i).abs() + (q[1].floor() - j).abs();
    if walk > MAX_WALK as f64 {
        return None;
    }
    let cell = |i: f64, j: f64| {
        let inside = i >= 0.0 && j >= 0.0 && (i as usize) < f.cols && (j as usize) < f.rows;
        read(
            inside.then(|| grid.cost[j as usize * f.cols + i as usize]),
            limit,
        )
    };
    let step = [d[0].signum(), d[1].signum()];
    // Edge parameter t at which the walk next crosses a column / row boundary, and the
    // t between two such crossings.
    let first = |p: f64, d: f64, i: f64| match d {
        d if d > 0.0 => (i + 1.0 - p) / d,
        d if d < 0.0 => (i - p) / d,
        _ => f64::INFINITY,
    };
    let mut t_next = [first(p[0], d[0], i), first(p[1], d[1], j)];
    let t_delta = [1.0 / d[0].abs(), 1.0 / d[1].abs()];
    let (mut t, mut sum) = (0.0f64, 0.0f64);
    for _ in 0..=(walk as u64 + 2) {
        let until = t_next[0].min(t_next[1]).min(1.0);
        sum += cell(i, j)? * (until - t);
        if until >= 1.0 {
            return Some(sum);
        }
        t = until;
        if (t_next[0] - t_next[1]).abs() <= 1e-12 {
            cell(i + step[0], j)?;
            cell(i, j + step[1])?;
            i += step[0];
            j += step[1];
            t_next[0] += t_delta[0];
            t_next[1] += t_delta[1];
        } else if t_next[0] < t_next[1] {
            i += step[0];
            t_next[0] += t_delta[0];
        } else {
            j += step[1];
            t_next[1] += t_delta[1];
        }
    }
    // Rounding left the walk a cell short of the end: the cells seen are the edge.
    Some(sum / t.max(f64::MIN_POSITIVE))
}

/// Cost of a polyline: the sum of its edges' exact [`edge_cost`] (infinite if a point is
/// not finite).
pub fn path_cost(grid: &CostGrid, path: &[[f64; 2]], cost_weight: f64) -> f64 {
    path.windows(2)
        .map(|e| edge_cost(grid, e[0], e[1], cost_weight, 0.0, None).unwrap_or(f64::INFINITY))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::grid::GridFrame;
    use crate::planning::polyline::path_length;

    fn uniform(c: f32) -> CostGrid {
        CostGrid::filled(
            GridFrame {
                cols: 100,
                rows: 80,
                cell: 0.25,
                origin: [-5.0, 2.0],
            },
            c,
        )
    }

    #[test]
    fn a_two_segment_path_on_uniform_cost_costs_length_times_one_plus_wc() {
        let (c, w) = (0.3f32, 7.0);
        let g = uniform(c);
        let path = [[-4.0, 3.0], [10.0, 3.7], [12.5, 18.1]];
        let len = (14.0f64).hypot(0.7) + (2.5f64).hypot(14.4);
        assert!((path_length(&path) - len).abs() < 1e-12);
        let want = len * (1.0 + w * c as f64);
        let got = path_cost(&g, &path, w);
        assert!((got - want).abs() < 1e-6 * want, "{got} vs {want}");
        assert!((path_cost(&g, &path, 0.0) - len).abs() < 1e-9);
    }

    #[test]
    fn edges_through_blocked_or_unknown_cells_collide() {
        let mut g = uniform(0.1);
        let k = g.frame.index(5.0, 10.0).expect("inside");
        g.cost[k] = 0.9;
        let (a, b) = ([0.0, 10.0], [10.0, 10.0]);
        for step in [0.0, 0.1] {
            assert!(edge_cost(&g, a, b, 1.0, step, Some(0.5)).is_none());
            assert!(edge_cost(&g, a, b, 1.0, step, Some(0.95)).is_some());
        }
        g.cost[k] = f32::NAN;
        assert!(edge_cost(&g, a, b, 1.0, 0.0, Some(0.95)).is_none());
        // Unknown weighs as cost 1 when only scoring.
        let free = edge_cost(&g, [0.0, 5.0], [10.0, 5.0], 1.0, 0.0, None).expect("scored");
        let through = edge_cost(&g, a, b, 1.0, 0.0, None).expect("scored");
        assert!(
            (through - free - 0.25 * 0.9).abs() < 1e-9,
            "{through} vs {free}"
        );
        assert!(edge_cost(&g, [0.0, 10.0], [50.0, 10.0], 1.0, 0.0, Some(0.5)).is_none());
        assert!(edge_cost(&g, [f64::NAN, 10.0], a, 1.0, 0.0, None).is_none());
    }

    #[test]
    fn the_exact_walk_sees_a_clipped_corner_that_samples_miss() {
        let mut g = uniform(0.0);
        // Blocked cell centred on (5, 10), covering [4.875, 5.125] x [9.875, 10.125].
        let k = g.frame.index(5.0, 10.0).expect("inside");
        g.cost[k] = 1.0;
        // Just south-east of its north-west corner: inside the cell for 0.03 · √2 m.
        let (a, b) = ([4.0, 9.22], [6.0, 11.22]);
        assert!(edge_cost(&g, a, b, 1.0, 0.0, Some(0.5)).is_none());
        assert!(edge_cost(&g, a, b, 1.0, 0.125, Some(0.5)).is_some());
        // Exactly through the corner between two free cells, with a blocked cell beside it.
        let corner = [5.125, 10.125];
        let (a, b) = (
            [corner[0] - 1.0, corner[1] + 1.0],
            [corner[0] + 1.0, corner[1] - 1.0],
        );
        assert!(edge_cost(&g, a, b, 1.0, 0.0, Some(0.5)).is_none());
        // The same diagonal one row up passes.
        let up = |p: [f64; 2]| [p[0], p[1] + 0.25];
        assert!(edge_cost(&g, up(a), up(b), 1.0, 0.0, Some(0.5)).is_some());
    }

    #[test]
    fn exact_cost_weights_each_cell_by_the_length_inside_it() {
        let mut g = uniform(0.0);
        // A column of cost 0.8 cells, 0.25 m wide, centred on x = 5.
        for j in 0..g.frame.rows {
            let k = j * g.frame.cols + g.frame.cell_of(5.0, 3.0).expect("inside").0;
            g.cost[k] = 0.8;
        }
        // Crossing at 45°: the length inside the column is 0.25 · √2.
        let (a, b) = ([3.0, 5.0], [7.0, 9.0]);
        let len = 4.0 * std::f64::consts::SQRT_2;
        let want = len + 2.0 * 0.8f32 as f64 * 0.25 * std::f64::consts::SQRT_2;
        let got = edge_cost(&g, a, b, 2.0, 0.0, None).expect("scored");
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
}
