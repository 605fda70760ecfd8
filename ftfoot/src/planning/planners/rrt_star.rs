//! RRT* (Karaman & Frazzoli, "Sampling-based algorithms for optimal motion planning", 2011)
//! on a cost grid, and T-RRT* when a [`Transition`] is given: the same tree, whose
//! extensions must also pass T-RRT's transition test (Devaurs, Siméon & Cortés).
//!
//! Each iteration samples a point (the goal with probability `goal_bias`), steers from the
//! nearest node towards it by at most `steer_m`, and, if that edge is free, adds the new node
//! under the neighbour that reaches it most cheaply, then rewires every neighbour that the
//! new node reaches more cheaply. Edge costs are the shared measure of `cost`. Nearest and
//! near queries go through a bucket grid.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::buckets::Buckets;
use super::config::PlannerConfig;
use super::cost::edge_cost;
use super::transition::Transition;
use super::{PlanError, Search};
use crate::planning::grid::CostGrid;

/// The tree: per node its point, parent, cost from the root and children.
struct Tree {
    points: Vec<[f64; 2]>,
    parent: Vec<u32>,
    cost: Vec<f64>,
    children: Vec<Vec<u32>>,
}

impl Tree {
    fn add(&mut self, p: [f64; 2], parent: u32, cost: f64) -> u32 {
        let n = self.points.len() as u32;
        self.points.push(p);
        self.parent.push(parent);
        self.cost.push(cost);
        self.children.push(Vec::new());
        if parent != ROOT_PARENT {
            self.children[parent as usize].push(n);
        }
        n
    }

    /// Hangs `node` under `parent` at `cost`, and moves its whole subtree's costs with it.
    fn reparent(&mut self, node: u32, parent: u32, cost: f64) {
        let old = self.parent[node as usize] as usize;
        self.children[old].retain(|&c| c != node);
        self.children[parent as usize].push(node);
        self.parent[node as usize] = parent;
        let delta = cost - self.cost[node as usize];
        let mut stack = vec![node];
        while let Some(k) = stack.pop() {
            self.cost[k as usize] += delta;
            stack.extend_from_slice(&self.children[k as usize]);
        }
    }

    /// Points from the root to `node`.
    fn path_to(&self, node: u32) -> Vec<[f64; 2]> {
        let mut path = vec![self.points[node as usize]];
        let mut k = node;
        while self.parent[k as usize] != ROOT_PARENT {
            k = self.parent[k as usize];
            path.push(self.points[k as usize]);
        }
        path.reverse();
        path
    }
}

const ROOT_PARENT: u32 = u32::MAX;

/// Karaman & Frazzoli's γ for RRT* in the plane: 2 (1 + 1/d)^(1/d) (μ(X_free) / ζ_d)^(1/d)
/// with d = 2, ζ_2 = π and μ the free area.
fn gamma(grid: &CostGrid, limit: f32) -> f64 {
    let free = grid.cost.iter().filter(|&&c| c <= limit).count();
    let area = free as f64 * grid.frame.cell * grid.frame.cell;
    2.0 * 1.5f64.sqrt() * (area / std::f64::consts::PI).sqrt()
}

/// Grows the tree from `start` (both ends already known free) and returns the cheapest path
/// to `goal` it found.
pub(crate) fn search(
    grid: &CostGrid,
    start: [f64; 2],
    goal: [f64; 2],
    cfg: &PlannerConfig,
    seed: u64,
    mut transition: Option<&mut Transition>,
) -> Result<Search, PlanError> {
    let r = &cfg.rrt;
    let limit = cfg.collision_cost;
    let w = cfg.cost_weight;
    let step = r.edge_step_m;
    let edge = |a: [f64; 2], b: [f64; 2]| edge_cost(grid, a, b, w, step, Some(limit));
    let cell_cost = |p: [f64; 2]| grid.at(p[0], p[1]).map_or(1.0, |c| c as f64);
    let (min, max) = grid.frame.bounds();
    let gamma = gamma(grid, limit);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut buckets = Buckets::new(min, max, r.neighbour_radius_m);
    let mut tree = Tree {
        points: Vec::new(),
        parent: Vec::new(),
        cost: Vec::new(),
        children: Vec::new(),
    };
    buckets.insert(start, tree.add(start, ROOT_PARENT, 0.0));
    // Nodes that reach the goal, with the cost of their last edge to it.
    let mut at_goal: Vec<(u32, f64)> = Vec::new();
    if (goal[0] - start[0]).hypot(goal[1] - start[1]) <= r.goal_tolerance_m {
        if let Some(e) = edge(start, goal) {
            at_goal.push((0, e));
        }
    }
    let mut near = Vec::new();
    let mut near_edges: Vec<Option<f64>> = Vec::new();
    let clock = Instant::now();
    let mut iterations = 0;
    // Until the budget is spent, or the first solution if that is enough.
    while iterations < r.max_iterations && (!r.stop_at_first_solution || at_goal.is_empty()) {
        if r.time_limit_s > 0.0
            && iterations % 32 == 0
            && clock.elapsed().as_secs_f64() > r.time_limit_s
        {
            break;
        }
        iterations += 1;
        let sample = if rng.gen::<f64>() < r.goal_bias {
            goal
        } else {
            [
                min[0] + rng.gen::<f64>() * (max[0] - min[0]),
                min[1] + rng.gen::<f64>() * (max[1] - min[1]),
            ]
        };
        let Some(nearest) = buckets.nearest(&tree.points, sample) else {
            continue;
        };
        let from = tree.points[nearest as usize];
        let d = (sample[0] - from[0]).hypot(sample[1] - from[1]);
        // A sample on a node adds nothing (the goal, once reached, is sampled again and again).
        if d < 1e-9 {
            continue;
        }
        let s = (r.steer_m / d).min(1.0);
        let new = [
            from[0] + s * (sample[0] - from[0]),
            from[1] + s * (sample[1] - from[1]),
        ];
        if !grid.is_free(new[0], new[1], limit) {
            continue;
        }
        let Some(nearest_edge) = edge(from, new) else {
            continue;
        };
        if let Some(t) = transition.as_deref_mut() {
            if !t.accept(cell_cost(from), cell_cost(new), &mut rng) {
                continue;
            }
        }
        // The shrinking radius of RRT*, never above the configured bound.
        let n = tree.points.len() as f64;
        let radius = if n > 1.0 {
            (gamma * (n.ln() / n).sqrt()).min(r.neighbour_radius_m)
        } else {
            r.neighbour_radius_m
        };
        buckets.near(&tree.points, new, radius, &mut near);
        // Choose the parent: the neighbour (or the nearest node) reaching `new` most cheaply.
        near_edges.clear();
        let mut parent = nearest;
        let mut best = tree.cost[nearest as usize] + nearest_edge;
        for &k in &near {
            let e = if k == nearest {
                Some(nearest_edge)
            } else {
                edge(tree.points[k as usize], new)
            };
            near_edges.push(e);
            if let Some(e) = e {
                let c = tree.cost[k as usize] + e;
                if c < best {
                    best = c;
                    parent = k;
                }
            }
        }
        let node = tree.add(new, parent, best);
        buckets.insert(new, node);
        // Rewire: the edge cost is symmetric (up to rounding), so the edges just measured serve
        // both ways.
        for (&k, &e) in near.iter().zip(&near_edges) {
            let Some(e) = e else { continue };
            if k == parent {
                continue;
            }
            let via = best + e;
            if via < tree.cost[k as usize] {
                tree.reparent(k, node, via);
            }
        }
        let to_goal = (goal[0] - new[0]).hypot(goal[1] - new[1]);
        if to_goal <= r.goal_tolerance_m {
            if let Some(e) = edge(new, goal) {
                at_goal.push((node, e));
            }
        }
    }
    let nodes = tree.points.len();
    let Some(&(end, _)) = at_goal
        .iter()
        .min_by(|a, b| (tree.cost[a.0 as usize] + a.1).total_cmp(&(tree.cost[b.0 as usize] + b.1)))
    else {
        return Err(PlanError::NoPath { iterations });
    };
    let mut path = tree.path_to(end);
    if path.last() != Some(&goal) {
        path.push(goal);
    }
    if path.len() == 1 {
        // Start and goal are one point.
        path.push(goal);
    }
    if r.shortcut {
        path = shortcut(&path, &edge);
    }
    Ok(Search {
        path,
        iterations,
        nodes,
    })
}

/// Greedy shortcutting: from each kept point, jump to the farthest later point whose
/// straight edge is free and costs no more than the stretch it replaces, so the path gets
/// straighter without paying for it in terrain cost.
fn shortcut(path: &[[f64; 2]], edge: &impl Fn([f64; 2], [f64; 2]) -> Option<f64>) -> Vec<[f64; 2]> {
    // Cost of the path up to each point.
    let mut upto = vec![0.0; path.len()];
    for k in 1..path.len() {
        upto[k] = upto[k - 1] + edge(path[k - 1], path[k]).unwrap_or(f64::INFINITY);
    }
    let mut out = vec![path[0]];
    let mut i = 0;
    while i + 1 < path.len() {
        let mut next = i + 1;
        for j in (i + 2..path.len()).rev() {
            if edge(path[i], path[j]).is_some_and(|c| c <= upto[j] - upto[i] + 1e-9) {
                next = j;
                break;
            }
        }
        out.push(path[next]);
        i = next;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::test_maps::*;
    use super::super::{path_cost, plan, PlannerKind};
    use super::*;

    fn rrt(kind: PlannerKind) -> PlannerConfig {
        PlannerConfig {
            kind,
            ..PlannerConfig::default()
        }
    }

    #[test]
    fn rrt_star_plans_a_straight_corridor_nearly_straight() {
        let mut g = open(20.0, 4.0, 0.1, 0.2);
        paint(&mut g, [0.0, 0.0], [20.0, 0.5], 1.0);
        paint(&mut g, [0.0, 3.5], [20.0, 4.0], 1.0);
        let (a, b) = ([0.5, 2.0], [19.5, 2.0]);
        let d = b[0] - a[0];
        for kind in [PlannerKind::RrtStar, PlannerKind::TrrtStar] {
            for shortcut in [false, true] {
                let mut c = rrt(kind);
                c.rrt.shortcut = shortcut;
                c.rrt.max_iterations = 4000;
                let p = plan(&g, a, b, &c, 2).expect("a path");
                assert_eq!(p.path[0], a);
                assert_eq!(*p.path.last().expect("points"), b);
                let dev = max_deviation(&p.path, a, b);
                assert!(dev <= 0.5, "{kind:?} shortcut {shortcut}: deviation {dev}");
                assert!(
                    p.length_m < 1.03 * d,
                    "{kind:?} {shortcut}: {} m",
                    p.length_m
                );
                assert!(all_free(&g, &p.path, 0.5));
            }
        }
    }

    #[test]
    fn a_seed_reproduces_its_plan_and_other_seeds_differ() {
        let g = wall_with_gap();
        let (a, b) = ([3.0, 2.0], [17.0, 2.0]);
        for kind in [PlannerKind::RrtStar, PlannerKind::TrrtStar] {
            let c = rrt(kind);
            let first = plan(&g, a, b, &c, 42).expect("a path");
            let again = plan(&g, a, b, &c, 42).expect("a path");
            assert_eq!(first.path, again.path, "{kind:?}");
            assert_eq!(first.nodes, again.nodes, "{kind:?}");
            let differ = (0..4)
                .map(|s| plan(&g, a, b, &c, s).expect("a path"))
                .filter(|p| p.path != first.path)
                .count();
            assert!(differ >= 3, "{kind:?}: only {differ} of 4 seeds differ");
        }
    }

    /// A 30 m x 20 m map whose straight line crosses a costly (but passable) block: T-RRT*
    /// with the default weight goes round it, RRT* with weight 0 goes straight through.
    #[test]
    fn trrt_star_keeps_to_cheap_ground_and_weight_zero_is_shortest() {
        let mut g = open(30.0, 20.0, 0.1, 0.0);
        paint(&mut g, [8.0, 4.0], [22.0, 16.0], 0.45);
        let (a, b) = ([3.0, 10.0], [27.0, 10.0]);
        let straight = [a, b];
        let p = plan(&g, a, b, &rrt(PlannerKind::TrrtStar), 8).expect("a path");
        let (ours, line) = (mean_cost(&g, &p.path), mean_cost(&g, &straight));
        assert!(
            ours < 0.5 * line,
            "T-RRT* mean cost {ours} vs the line's {line}"
        );
        assert!(p.cost < path_cost(&g, &straight, 10.0));
        let mut short = rrt(PlannerKind::RrtStar);
        short.cost_weight = 0.0;
        let q = plan(&g, a, b, &short, 8).expect("a path");
        assert!(q.length_m < 1.03 * 24.0, "{} m", q.length_m);
        assert!(
            p.length_m > 1.1 * 24.0,
            "the cheap way round is longer: {} m",
            p.length_m
        );
    }

    #[test]
    fn stopping_at_the_first_solution_stops_early_with_a_worse_path() {
        let g = wall_with_gap();
        let (a, b) = ([3.0, 2.0], [17.0, 2.0]);
        let mut first = rrt(PlannerKind::RrtStar);
        first.rrt.stop_at_first_solution = true;
        first.rrt.shortcut = false;
        let quick = plan(&g, a, b, &first, 3).expect("a path");
        assert!(
            quick.iterations < first.rrt.max_iterations,
            "{}",
            quick.iterations
        );
        assert!(all_free(&g, &quick.path, 0.5));
        first.rrt.stop_at_first_solution = false;
        let full = plan(&g, a, b, &first, 3).expect("a path");
        assert_eq!(full.iterations, first.rrt.max_iterations);
        assert!(full.cost < quick.cost, "{} vs {}", full.cost, quick.cost);
    }

    #[test]
    fn shortcut_keeps_costlier_detours_and_drops_free_zig_zags() {
        let mut g = open(10.0, 10.0, 0.1, 0.0);
        paint(&mut g, [4.0, 4.0], [6.0, 6.0], 0.4);
        let edge = |a, b| edge_cost(&g, a, b, 10.0, 0.05, Some(0.5));
        // Round the costly square: cheaper than across it, so it stays.
        let round = [[2.0, 5.0], [5.0, 2.0], [8.0, 5.0]];
        assert_eq!(shortcut(&round, &edge), round.to_vec());
        let zig = [[1.0, 1.0], [2.0, 1.5], [3.0, 1.0], [4.0, 1.5], [9.0, 1.0]];
        assert_eq!(shortcut(&zig, &edge), vec![[1.0, 1.0], [9.0, 1.0]]);
    }
}
