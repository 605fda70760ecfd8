//! Trees as analytic shapes (a vertical cylinder trunk and an ellipsoid canopy), found by rays
//! through a coarse 2-D grid of tree lists.

use nalgebra::Vector3;

/// One tree standing on the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tree {
    /// Trunk axis position, metres.
    pub x: f32,
    /// Trunk axis position, metres.
    pub y: f32,
    /// Ground height at the trunk.
    pub base_z: f32,
    /// Trunk radius.
    pub trunk_radius: f32,
    /// Height of the canopy centre above `base_z`; the trunk reaches it.
    pub crown_height: f32,
    /// Horizontal canopy semi-axis.
    pub crown_radius: f32,
    /// Vertical canopy semi-axis.
    pub crown_half_height: f32,
}

/// Which part of a tree a ray hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TreePart {
    /// The trunk cylinder.
    Trunk,
    /// The canopy ellipsoid.
    Crown,
}

/// A ray's hit on a tree.
#[derive(Clone, Copy, Debug)]
pub struct TreeHit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Outward unit normal.
    pub normal: Vector3<f32>,
    /// Trunk or canopy.
    pub part: TreePart,
    /// Index of the tree.
    pub tree: usize,
}

/// Trees plus a uniform grid of per-cell tree lists.
#[derive(Clone, Debug, Default)]
pub struct Forest {
    /// All trees.
    pub trees: Vec<Tree>,
    grid_cell: f32,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

const GRID_CELL: f32 = 8.0;

impl Forest {
    /// Index `trees` over a `size_x` × `size_y` m area.
    pub fn new(trees: Vec<Tree>, size_x: f32, size_y: f32) -> Self {
        let nx = (size_x / GRID_CELL).ceil().max(1.0) as usize;
        let ny = (size_y / GRID_CELL).ceil().max(1.0) as usize;
        let mut cells = vec![Vec::new(); nx * ny];
        for (k, t) in trees.iter().enumerate() {
            let r = t.crown_radius.max(t.trunk_radius);
            let (x0, x1) = (Self::clamp_cell(t.x - r, nx), Self::clamp_cell(t.x + r, nx));
            let (y0, y1) = (Self::clamp_cell(t.y - r, ny), Self::clamp_cell(t.y + r, ny));
            for cy in y0..=y1 {
                for cx in x0..=x1 {
                    cells[cy * nx + cx].push(k as u32);
                }
            }
        }
        Forest {
            trees,
            grid_cell: GRID_CELL,
            nx,
            ny,
            cells,
        }
    }

    fn clamp_cell(v: f32, n: usize) -> usize {
        ((v / GRID_CELL).floor().max(0.0) as usize).min(n - 1)
    }

    /// Nearest tree hit with t in (t_min, t_max).
    pub fn intersect(
        &self,
        origin: Vector3<f32>,
        dir: Vector3<f32>,
        t_min: f32,
        t_max: f32,
    ) -> Option<TreeHit> {
        if self.trees.is_empty() {
            return None;
        }
        // Walk the grid cells along the ray's ground track.
        let horizontal = (dir.x * dir.x + dir.y * dir.y).sqrt();
        let mut best: Option<TreeHit> = None;
        let step = 0.5 * self.grid_cell / horizontal.max(1e-6);
        let mut t = t_min.max(0.0);
        let mut last_cell = usize::MAX;
        while t < t_max {
            let t_end = (t + step).min(t_max);
            for probe in [t, t_end] {
                let p = origin + dir * probe;
                if p.x < 0.0 || p.y < 0.0 {
                    continue;
                }
                let (cx, cy) = (
                    (p.x / self.grid_cell) as usize,
                    (p.y / self.grid_cell) as usize,
                );
                if cx >= self.nx || cy >= self.ny {
                    continue;
                }
                let cell = cy * self.nx + cx;
                if cell == last_cell {
                    continue;
                }
                last_cell = cell;
                for &k in &self.cells[cell] {
                    if let Some(hit) = self.hit_tree(k as usize, origin, dir, t_min, t_max) {
                        if best.is_none_or(|b| hit.t < b.t) {
                            best = Some(hit);
                        }
                    }
                }
            }
            // A hit found so far cannot be beaten by trees listed only in later cells.
            if best.is_some_and(|b| b.t <= t_end) {
                break;
            }
            t = t_end;
        }
        best
    }

    fn hit_tree(
        &self,
        k: usize,
        origin: Vector3<f32>,
        dir: Vector3<f32>,
        t_min: f32,
        t_max: f32,
    ) -> Option<TreeHit> {
        let tree = &self.trees[k];
        let trunk = trunk_hit(tree, origin, dir).filter(|&(t, _)| t > t_min && t < t_max);
        let crown = crown_hit(tree, origin, dir).filter(|&(t, _)| t > t_min && t < t_max);
        let pick = |(t, normal), part| TreeHit {
            t,
            normal,
            part,
            tree: k,
        };
        match (trunk, crown) {
            (Some(a), Some(b)) if a.0 < b.0 => Some(pick(a, TreePart::Trunk)),
            (_, Some(b)) => Some(pick(b, TreePart::Crown)),
            (Some(a), None) => Some(pick(a, TreePart::Trunk)),
            (None, None) => None,
        }
    }
}

/// Entry of the ray into the trunk's vertical cylinder between the ground and the crown centre.
fn trunk_hit(tree: &Tree, o: Vector3<f32>, d: Vector3<f32>) -> Option<(f32, Vector3<f32>)> {
    let (px, py) = (o.x - tree.x, o.y - tree.y);
    let a = d.x * d.x + d.y * d.y;
    if a < 1e-12 {
        return None;
    }
    let b = 2.0 * (px * d.x + py * d.y);
    let c = px * px + py * py - tree.trunk_radius * tree.trunk_radius;
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / (2.0 * a);
    let z = o.z + d.z * t - tree.base_z;
    if t <= 0.0 || !(-0.5..=tree.crown_height).contains(&z) {
        return None;
    }
    let n = Vector3::new(px + d.x * t, py + d.y * t, 0.0) / tree.trunk_radius;
    Some((t, n))
}

/// Entry of the ray into the canopy ellipsoid.
fn crown_hit(tree: &Tree, o: Vector3<f32>, d: Vector3<f32>) -> Option<(f32, Vector3<f32>)> {
    let (r, h) = (tree.crown_radius, tree.crown_half_height);
    let centre = Vector3::new(tree.x, tree.y, tree.base_z + tree.crown_height);
    // Scale space so the ellipsoid becomes the unit sphere.
    let scale = Vector3::new(1.0 / r, 1.0 / r, 1.0 / h);
    let p = (o - centre).component_mul(&scale);
    let q = d.component_mul(&scale);
    let a = q.dot(&q);
    let b = 2.0 * p.dot(&q);
    let c = p.dot(&p) - 1.0;
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / (2.0 * a);
    if t <= 0.0 {
        return None;
    }
    let s = p + q * t;
    let n = Vector3::new(s.x / r, s.y / r, s.z / h).normalize();
    Some((t, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(x: f32, y: f32) -> Tree {
        Tree {
            x,
            y,
            base_z: 0.0,
            trunk_radius: 0.3,
            crown_height: 5.0,
            crown_radius: 2.0,
            crown_half_height: 1.5,
        }
    }

    #[test]
    fn horizontal_ray_hits_the_trunk_at_the_analytic_distance() {
        let forest = Forest::new(vec![tree(20.0, 10.0), tree(40.0, 10.0)], 64.0, 64.0);
        let o = Vector3::new(2.0, 10.0, 1.0);
        let hit = forest
            .intersect(o, Vector3::new(1.0, 0.0, 0.0), 0.0, 100.0)
            .expect("trunk hit");
        assert_eq!(hit.part, TreePart::Trunk);
        assert_eq!(hit.tree, 0);
        assert!((hit.t - (20.0 - 0.3 - 2.0)).abs() < 1e-4);
        assert!((hit.normal.x + 1.0).abs() < 1e-4);
    }

    #[test]
    fn ray_at_crown_height_hits_the_crown_and_misses_beside_it() {
        let forest = Forest::new(vec![tree(20.0, 10.0)], 64.0, 64.0);
        let hit = forest
            .intersect(
                Vector3::new(2.0, 10.0, 5.0),
                Vector3::new(1.0, 0.0, 0.0),
                0.0,
                100.0,
            )
            .expect("crown hit");
        assert_eq!(hit.part, TreePart::Crown);
        assert!((hit.t - 16.0).abs() < 1e-4);
        let miss = forest.intersect(
            Vector3::new(2.0, 13.0, 5.0),
            Vector3::new(1.0, 0.0, 0.0),
            0.0,
            100.0,
        );
        assert!(miss.is_none());
    }
}
