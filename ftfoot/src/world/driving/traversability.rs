//! Per-platform ground-truth traversability of every vertex: the platform can stand there if
//! the class is one it crosses, the slope of the ground averaged over its footprint is within
//! its limit, no wheel-sized step exceeds its step height, and the ground does not rise into
//! its belly.

use crate::world::driving::platform::Platform;
use crate::world::terrain::classes::Class;
use crate::world::terrain::grid_filter::{box_mean, window_max, window_min};
use crate::world::terrain::scene::World;
use rayon::prelude::*;

/// Cost of a cell the platform cannot cross (costs of crossable cells are below 0.5).
pub const BLOCKED_COST: f32 = 1.0;

/// Ground truth for one platform on one world's vertex grid.
#[derive(Clone, Debug)]
pub struct Traversability {
    /// The platform it was computed for.
    pub platform: Platform,
    /// Vertices along x.
    pub nx: usize,
    /// Vertices along y.
    pub ny: usize,
    /// Vertex spacing, metres.
    pub cell: f32,
    /// 1 where the platform can stand, 0 where not.
    pub passable: Vec<u8>,
    /// Cost in [0, 1]: 1 blocked, else 0.45 · (worst ratio of slope, step, relief to limit).
    pub cost: Vec<f32>,
    /// Slope of the footprint-averaged ground, degrees.
    pub slope_deg: Vec<f32>,
}

impl Traversability {
    /// Compute the ground truth of `platform` on `world`.
    pub fn compute(world: &World, platform: &Platform) -> Traversability {
        let g = &world.ground;
        let (nx, ny, cell) = (g.nx, g.ny, g.cell);
        let half = 0.5 * platform.width.max(platform.length);
        let r = ((half / cell).round() as usize).max(1);
        // Wheel-sized window (~0.2 m) for steps; the plane removed from it is fitted over
        // at least a metre so that a step does not explain itself away as slope.
        let w = ((0.1 / cell).round() as usize).max(1);
        let rb = ((1.0 / cell).round() as usize).max(r);
        let mean = box_mean(&g.heights, nx, ny, r);
        let broad = box_mean(&g.heights, nx, ny, rb);
        let hi_wheel = window_max(&g.heights, nx, ny, w);
        let lo_wheel = window_min(&g.heights, nx, ny, w);
        let hi_body = window_max(&g.heights, nx, ny, r);
        let crossable: Vec<bool> = (0..=255u8)
            .map(|id| Class::from_id(id).is_some_and(|c| platform.can_cross(c)))
            .collect();
        let tan_max = platform.max_slope_deg.to_radians().tan();

        let mut passable = vec![0u8; nx * ny];
        let mut cost = vec![BLOCKED_COST; nx * ny];
        let mut slope_deg = vec![0.0f32; nx * ny];
        passable
            .par_chunks_mut(nx)
            .zip(cost.par_chunks_mut(nx))
            .zip(slope_deg.par_chunks_mut(nx))
            .enumerate()
            .for_each(|(j, ((pass, cost), slope))| {
                let (j0, j1) = (j.saturating_sub(r), (j + r).min(ny - 1));
                for i in 0..nx {
                    let (i0, i1) = (i.saturating_sub(r), (i + r).min(nx - 1));
                    let gx = (mean[j * nx + i1] - mean[j * nx + i0]) / ((i1 - i0) as f32 * cell);
                    let gy = (mean[j1 * nx + i] - mean[j0 * nx + i]) / ((j1 - j0) as f32 * cell);
                    let grad = (gx * gx + gy * gy).sqrt();
                    let (b0, b1) = (i.saturating_sub(rb), (i + rb).min(nx - 1));
                    let (c0, c1) = (j.saturating_sub(rb), (j + rb).min(ny - 1));
                    let bx = (broad[j * nx + b1] - broad[j * nx + b0]) / ((b1 - b0) as f32 * cell);
                    let by = (broad[c1 * nx + i] - broad[c0 * nx + i]) / ((c1 - c0) as f32 * cell);
                    let broad_grad = (bx * bx + by * by).sqrt();
                    let k = j * nx + i;
                    slope[i] = grad.atan().to_degrees();
                    // Height change a plane of this slope explains across each window.
                    let planar_wheel =
                        broad_grad * 2.0 * w as f32 * cell * std::f32::consts::SQRT_2;
                    let planar_body = grad * r as f32 * cell * std::f32::consts::SQRT_2;
                    let step = (hi_wheel[k] - lo_wheel[k] - planar_wheel).max(0.0);
                    let relief = (hi_body[k] - mean[k] - planar_body).max(0.0);
                    let ratio = (grad / tan_max)
                        .max(step / platform.max_step)
                        .max(relief / platform.ground_clearance);
                    if crossable[world.classes[k] as usize] && ratio <= 1.0 {
                        pass[i] = 1;
                        cost[i] = 0.45 * ratio;
                    }
                }
            });
        Traversability {
            platform: platform.clone(),
            nx,
            ny,
            cell,
            passable,
            cost,
            slope_deg,
        }
    }

    /// Index of the vertex nearest (x, y), or None off the map.
    pub fn index(&self, x: f32, y: f32) -> Option<usize> {
        let (i, j) = ((x / self.cell).round(), (y / self.cell).round());
        let inside = i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny;
        inside.then(|| j as usize * self.nx + i as usize)
    }

    /// Whether the platform can stand at (x, y); false off the map.
    pub fn passable_at(&self, x: f32, y: f32) -> bool {
        self.index(x, y).is_some_and(|k| self.passable[k] == 1)
    }

    /// Fraction of the map it can stand on.
    pub fn passable_fraction(&self) -> f32 {
        self.passable.iter().map(|&p| p as usize).sum::<usize>() as f32 / self.passable.len() as f32
    }

    /// Distance in metres from every vertex to the nearest blocked vertex or the map edge
    /// (two-pass 3-4 chamfer transform, within a few percent of Euclidean).
    pub fn clearance(&self) -> Vec<f32> {
        let (nx, ny) = (self.nx, self.ny);
        let big = u32::MAX / 4;
        let mut d: Vec<u32> = self
            .passable
            .iter()
            .enumerate()
            .map(|(k, &p)| {
                let (i, j) = (k % nx, k / nx);
                let edge = i == 0 || j == 0 || i == nx - 1 || j == ny - 1;
                if p == 1 && !edge {
                    big
                } else {
                    0
                }
            })
            .collect();
        for j in 1..ny {
            for i in 1..nx - 1 {
                let k = j * nx + i;
                let best = (d[k - 1] + 3)
                    .min(d[k - nx] + 3)
                    .min(d[k - nx - 1] + 4)
                    .min(d[k - nx + 1] + 4);
                d[k] = d[k].min(best);
            }
        }
        for j in (0..ny - 1).rev() {
            for i in (1..nx - 1).rev() {
                let k = j * nx + i;
                let best = (d[k + 1] + 3)
                    .min(d[k + nx] + 3)
                    .min(d[k + nx + 1] + 4)
                    .min(d[k + nx - 1] + 4);
                d[k] = d[k].min(best);
            }
        }
        d.iter().map(|&v| v as f32 / 3.0 * self.cell).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::driving::platform::PlatformKind;
    use crate::world::terrain::heightfield::HeightField;
    use crate::world::terrain::scene::WorldConfig;

    fn world_of(f: impl Fn(f32, f32) -> f32, classes: impl Fn(f32, f32) -> Class) -> World {
        let (n, cell) = (201, 0.1);
        let field = HeightField::from_fn(n, n, cell, f);
        let ids = (0..n * n)
            .map(|k| classes((k % n) as f32 * cell, (k / n) as f32 * cell) as u8)
            .collect();
        let config = WorldConfig {
            size_m: 20.0,
            cell_m: cell,
        };
        World::from_parts(0, config, field.clone(), field, ids, Vec::new())
    }

    #[test]
    fn slope_limit_separates_platforms() {
        // 22 degrees: above the small UGV's 20, below the Warthog's 25.
        let tan = 22f32.to_radians().tan();
        let world = world_of(|x, _| tan * x, |_, _| Class::Grass);
        let small = Traversability::compute(&world, &PlatformKind::Small.platform());
        let warthog = Traversability::compute(&world, &PlatformKind::Warthog.platform());
        assert!(!small.passable_at(10.0, 10.0));
        assert!(warthog.passable_at(10.0, 10.0));
        assert!((warthog.slope_deg[100 * 201 + 100] - 22.0).abs() < 0.1);
    }

    #[test]
    fn step_and_class_block_where_expected() {
        // A 0.15 m kerb at x = 10: too high for the small UGV only.
        let world = world_of(
            |x, _| if x > 10.0 { 0.15 } else { 0.0 },
            |_, y| {
                if y > 15.0 {
                    Class::Rubble
                } else {
                    Class::Grass
                }
            },
        );
        let small = Traversability::compute(&world, &PlatformKind::Small.platform());
        let atv = Traversability::compute(&world, &PlatformKind::Atv.platform());
        let warthog = Traversability::compute(&world, &PlatformKind::Warthog.platform());
        assert!(!small.passable_at(10.0, 5.0) && small.passable_at(5.0, 5.0));
        assert!(atv.passable_at(10.0, 5.0));
        assert!(atv.passable_at(5.0, 17.0) && !warthog.passable_at(5.0, 17.0));
        let clearance = small.clearance();
        let k = small.index(5.0, 5.0).unwrap();
        assert!(
            (clearance[k] - 4.9).abs() < 0.3,
            "clearance {}",
            clearance[k]
        );
    }
}
