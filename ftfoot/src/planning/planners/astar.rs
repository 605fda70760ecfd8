//! 8-connected A* over the grid cells. An edge between neighbouring cells costs
//! length · (1 + w · mean cost of the two cells), the shared measure of `cost` at one
//! sample per cell; the heuristic, the straight distance, never overestimates since every
//! edge costs at least its length. A diagonal step needs both cells beside it free, so the
//! path never squeezes between two blocked corners.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::config::PlannerConfig;
use super::{PlanError, Search};
use crate::planning::grid::CostGrid;

/// An open-list entry; the heap pops the least f, then the greatest g (deeper first, fewer
/// re-expansions on plateaus), then the least cell index, so the search is deterministic.
#[derive(PartialEq)]
struct Open {
    f: f64,
    g: f64,
    cell: usize,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .total_cmp(&self.f)
            .then(self.g.total_cmp(&other.g))
            .then(other.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

const NONE: u32 = u32::MAX;

/// The cheapest 8-connected path from the start's cell to the goal's (both already known
/// free), as cell centres with the first and last replaced by the exact start and goal.
pub(crate) fn search(
    grid: &CostGrid,
    start: [f64; 2],
    goal: [f64; 2],
    cfg: &PlannerConfig,
) -> Result<Search, PlanError> {
    let f = &grid.frame;
    let (cols, rows) = (f.cols, f.rows);
    let blocked = |k: usize| {
        let c = grid.cost[k];
        c.is_nan() || c > cfg.collision_cost
    };
    let cell_index = |p: [f64; 2]| {
        f.index(p[0], p[1])
            .ok_or(PlanError::NoPath { iterations: 0 })
    };
    let (s, t) = (cell_index(start)?, cell_index(goal)?);
    let centre = |k: usize| f.centre(k % cols, k / cols);
    let goal_c = centre(t);
    let h = |k: usize| {
        let p = centre(k);
        (p[0] - goal_c[0]).hypot(p[1] - goal_c[1])
    };
    let w = cfg.cost_weight;
    let mut g = vec![f64::INFINITY; f.len()];
    let mut parent = vec![NONE; f.len()];
    let mut closed = vec![false; f.len()];
    let mut open = BinaryHeap::new();
    g[s] = 0.0;
    open.push(Open {
        f: h(s),
        g: 0.0,
        cell: s,
    });
    let (mut expanded, mut reached) = (0usize, 1usize);
    const STEPS: [(isize, isize); 8] = [
        (1, 0),
        (-1, 0),
        (0, 1),
        (0, -1),
        (1, 1),
        (1, -1),
        (-1, 1),
        (-1, -1),
    ];
    while let Some(Open { g: gk, cell: k, .. }) = open.pop() {
        if closed[k] || gk > g[k] {
            continue;
        }
        closed[k] = true;
        expanded += 1;
        if k == t {
            break;
        }
        let (i, j) = ((k % cols) as isize, (k / cols) as isize);
        for (di, dj) in STEPS {
            let (ni, nj) = (i + di, j + dj);
            if ni < 0 || nj < 0 || ni >= cols as isize || nj >= rows as isize {
                continue;
            }
            let n = nj as usize * cols + ni as usize;
            if closed[n] || blocked(n) {
                continue;
            }
            let diagonal = di != 0 && dj != 0;
            if diagonal
                && (blocked(j as usize * cols + ni as usize)
                    || blocked(nj as usize * cols + i as usize))
            {
                continue;
            }
            let len = if diagonal {
                std::f64::consts::SQRT_2 * f.cell
            } else {
                f.cell
            };
            let mean = 0.5 * (grid.cost[k] + grid.cost[n]) as f64;
            let gn = gk + len * (1.0 + w * mean);
            if gn < g[n] {
                if g[n].is_infinite() {
                    reached += 1;
                }
                g[n] = gn;
                parent[n] = k as u32;
                open.push(Open {
                    f: gn + h(n),
                    g: gn,
                    cell: n,
                });
            }
        }
    }
    if !closed[t] {
        return Err(PlanError::NoPath {
            iterations: expanded,
        });
    }
    let mut cells = vec![t];
    while let Some(&k) = cells.last() {
        if k == s {
            break;
        }
        cells.push(parent[k] as usize);
    }
    cells.reverse();
    let mut path: Vec<[f64; 2]> = cells.iter().map(|&k| centre(k)).collect();
    // The start and goal cells' centres give way to the exact points (the same point twice
    // when start and goal share a cell).
    path[0] = start;
    if cells.len() == 1 {
        path.push(goal);
    } else {
        *path.last_mut().expect("two cells at least") = goal;
    }
    Ok(Search {
        path,
        iterations: expanded,
        nodes: reached,
    })
}

#[cfg(test)]
mod tests {
    use super::super::test_maps::*;
    use super::super::{path_cost, plan, PlannerKind};
    use super::*;

    fn astar() -> PlannerConfig {
        PlannerConfig {
            kind: PlannerKind::Astar,
            ..PlannerConfig::default()
        }
    }

    #[test]
    fn astar_plans_a_straight_corridor_straight() {
        let mut g = open(20.0, 4.0, 0.1, 0.2);
        paint(&mut g, [0.0, 0.0], [20.0, 0.5], 1.0);
        paint(&mut g, [0.0, 3.5], [20.0, 4.0], 1.0);
        // Start and goal off the cell centres, on one row.
        let (a, b) = ([0.52, 2.03], [19.46, 1.98]);
        let p = plan(&g, a, b, &astar(), 0).expect("a path");
        assert_eq!(p.path[0], a);
        assert_eq!(*p.path.last().expect("points"), b);
        let dev = max_deviation(&p.path, a, b);
        assert!(dev <= g.frame.cell, "deviation {dev}");
        let d = (b[0] - a[0]).hypot(b[1] - a[1]);
        assert!(p.length_m < 1.01 * d, "{} vs {d}", p.length_m);
        assert!(all_free(&g, &p.path, 0.5));
    }

    #[test]
    fn astar_is_optimal_on_its_graph_and_pays_for_cost() {
        // A cheap lane along the south and costly ground between: with w = 10 the detour
        // along the lane is worth it, with w = 0 the straight line wins.
        let mut g = open(20.0, 10.0, 0.1, 0.4);
        paint(&mut g, [0.0, 0.0], [20.0, 1.0], 0.0);
        let (a, b) = ([1.0, 5.0], [19.0, 5.0]);
        let costly = plan(&g, a, b, &astar(), 0).expect("a path");
        let short = plan(
            &g,
            a,
            b,
            &PlannerConfig {
                cost_weight: 0.0,
                ..astar()
            },
            0,
        )
        .expect("a path");
        assert!((short.length_m - 18.0).abs() < 1e-9, "{}", short.length_m);
        assert!(
            costly.length_m > short.length_m + 4.0,
            "{}",
            costly.length_m
        );
        assert!(mean_cost(&g, &costly.path) < 0.5 * mean_cost(&g, &short.path));
        assert!(costly.cost < path_cost(&g, &short.path, 10.0));
        let again = plan(&g, a, b, &astar(), 7).expect("a path");
        assert_eq!(again.path, costly.path, "deterministic");
    }
}
