//! Places the semantic classes on the terrain by seeded noise and rules, and shapes the two
//! height fields: `ground` (what wheels and most LiDAR beams meet: terrain, rocks, bushes,
//! rubble, puddle beds) and `surface` (what the camera sees: ground plus reeds and water).

use crate::world::terrain::classes::Class;
use crate::world::terrain::grid_filter::box_mean;
use crate::world::terrain::noise::{hash2, smoothstep, unit, Noise2};
use crate::world::terrain::trees::Tree;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

const PUDDLES: u64 = 21;
const RUBBLE: u64 = 22;
const REEDS: u64 = 23;
const FOREST: u64 = 24;
const STONES: u64 = 25;
const REED_HEIGHT: u64 = 26;
const LUMPS: u64 = 27;

/// The classes and both height fields on one vertex grid.
pub struct Layout {
    /// Heights wheels and LiDAR meet.
    pub ground: Vec<f32>,
    /// Heights the camera sees.
    pub surface: Vec<f32>,
    /// Class id per vertex.
    pub classes: Vec<u8>,
    /// Trees (trunk cells are also marked [`Class::Tree`]).
    pub trees: Vec<Tree>,
}

struct Grid {
    nx: usize,
    ny: usize,
    cell: f32,
}

impl Grid {
    fn pos(&self, k: usize) -> (f32, f32) {
        (
            (k % self.nx) as f32 * self.cell,
            (k / self.nx) as f32 * self.cell,
        )
    }
    /// Vertex indices within `radius` metres of (x, y), with their distance.
    fn disc(&self, x: f32, y: f32, radius: f32, mut f: impl FnMut(usize, f32)) {
        let r = (radius / self.cell).ceil() as i64;
        let (ci, cj) = (
            (x / self.cell).round() as i64,
            (y / self.cell).round() as i64,
        );
        for j in (cj - r).max(0)..=(cj + r).min(self.ny as i64 - 1) {
            for i in (ci - r).max(0)..=(ci + r).min(self.nx as i64 - 1) {
                let (dx, dy) = (i as f32 * self.cell - x, j as f32 * self.cell - y);
                let d = (dx * dx + dy * dy).sqrt();
                if d <= radius {
                    f(j as usize * self.nx + i as usize, d);
                }
            }
        }
    }
}

/// Lay out classes, rocks, bushes and trees on `terrain` (vertex heights of an nx × ny grid).
pub fn place(seed: u64, terrain: Vec<f32>, nx: usize, ny: usize, cell: f32) -> Layout {
    let grid = Grid { nx, ny, cell };
    let mut rng = ChaCha8Rng::seed_from_u64(hash2(seed, 0x91ACE, 0));
    let trail = trail_mask(&grid, &mut rng);
    let blur_r = (4.0 / cell) as usize;
    let smooth = box_mean(&terrain, nx, ny, blur_r);
    let mut ground = terrain;
    let mut surface = vec![0.0f32; nx * ny];
    let mut classes = vec![Class::Grass as u8; nx * ny];

    // Per-vertex rules, independent across vertices.
    ground
        .par_iter_mut()
        .zip(surface.par_iter_mut())
        .zip(classes.par_iter_mut())
        .enumerate()
        .for_each(|(k, ((g, s), c))| {
            let (x, y) = grid.pos(k);
            let cover = Cover::at(seed, x, y, *g - smooth[k], trail[k]);
            // Trails are smoother and slightly sunken.
            let level = *g + (smooth[k] - *g) * 0.6 * cover.trail - 0.05 * cover.trail;
            let (ground_h, surface_h, class) = cover.shape(seed, x, y, level, smooth[k]);
            *g = ground_h;
            *s = surface_h;
            *c = class as u8;
        });

    let mut layout = Layout {
        ground,
        surface,
        classes,
        trees: Vec::new(),
    };
    scatter_rocks_and_bushes(seed, &grid, &trail, &mut layout, &mut rng);
    scatter_trees(seed, &grid, &trail, &mut layout, &mut rng);
    layout
}

/// Soft masks in [0, 1] of the class patches at one point.
struct Cover {
    trail: f32,
    water: f32,
    mud: f32,
    rubble: f32,
    reeds: f32,
}

impl Cover {
    fn at(seed: u64, x: f32, y: f32, lowness: f32, trail: f32) -> Cover {
        let wet = (-lowness).clamp(0.0, 0.6);
        let p = Noise2::new(seed, PUDDLES).fbm(x, y, 14.0, 3, 0.5) + 0.8 * wet + 0.15 * trail;
        let rubble = Noise2::new(seed, RUBBLE).fbm(x, y, 16.0, 3, 0.5);
        let reeds = Noise2::new(seed, REEDS).fbm(x, y, 20.0, 3, 0.5) + 0.5 * wet;
        let off_trail = 1.0 - smoothstep(0.2, 0.6, trail);
        Cover {
            trail,
            water: smoothstep(0.42, 0.50, p),
            mud: smoothstep(0.30, 0.36, p),
            rubble: smoothstep(0.40, 0.46, rubble) * off_trail,
            reeds: smoothstep(0.38, 0.50, reeds) * off_trail,
        }
    }

    /// Ground height, visible surface height and class at a point whose trail-adjusted
    /// terrain height is `level` and local mean height is `smooth`.
    fn shape(&self, seed: u64, x: f32, y: f32, level: f32, smooth: f32) -> (f32, f32, Class) {
        if self.water > 0.0 {
            // Water lies flat at the local mean level; its bed is carved below it.
            let water_level = smooth - 0.02;
            let bed = level.min(water_level) - 0.25 * self.water;
            if self.water >= 0.5 {
                return (bed, water_level.max(bed), Class::Puddle);
            }
            let flat = level + (water_level - level) * self.mud;
            return (flat, flat, Class::Mud);
        }
        if self.mud >= 0.5 {
            let flat = level + (smooth - 0.01 - level) * self.mud;
            return (flat, flat, Class::Mud);
        }
        if self.trail >= 0.5 {
            return (level, level, Class::Dirt);
        }
        if self.rubble > 0.0 {
            // Loose stones: sharp bumps up to ~0.15 m.
            let stones = Noise2::new(seed, STONES).at(x / 0.22, y / 0.22).abs();
            let g = level + 0.15 * self.rubble * stones;
            if self.rubble >= 0.5 {
                return (g, g, Class::Rubble);
            }
            return (g, g, Class::Grass);
        }
        if self.reeds > 0.0 {
            let tall = 0.8 + 0.4 * Noise2::new(seed, REED_HEIGHT).fbm(x, y, 3.0, 2, 0.5);
            let s = level + 1.3 * tall * smoothstep(0.5, 0.8, self.reeds);
            let class = if self.reeds >= 0.5 {
                Class::Reeds
            } else {
                Class::Grass
            };
            return (level, s, class);
        }
        (level, level, Class::Grass)
    }
}

/// Winding dirt trails as a soft mask (1 on the trail, 0 off it).
fn trail_mask(grid: &Grid, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let mut mask = vec![0.0f32; grid.nx * grid.ny];
    let (sx, sy) = (
        (grid.nx - 1) as f32 * grid.cell,
        (grid.ny - 1) as f32 * grid.cell,
    );
    let trails = 3 + (sx * sy / 20000.0) as usize;
    for _ in 0..trails {
        // Start somewhere inside and wander with a slowly varying heading.
        let (mut x, mut y) = (rng.gen_range(0.1..0.9) * sx, rng.gen_range(0.1..0.9) * sy);
        let mut heading: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
        let mut turn = 0.0f32;
        let half_width = rng.gen_range(1.0..1.6);
        for _ in 0..(1.5 * sx.max(sy)) as usize {
            turn = 0.9 * turn + rng.gen_range(-0.03..0.03);
            heading += turn;
            x += heading.cos();
            y += heading.sin();
            if x < 0.0 || y < 0.0 || x > sx || y > sy {
                break;
            }
            grid.disc(x, y, half_width + 0.5, |k, d| {
                let m = 1.0 - smoothstep(half_width - 0.3, half_width + 0.5, d);
                mask[k] = mask[k].max(m);
            });
        }
    }
    mask
}

/// Rocks (solid, varied size, more in rubble) and bushes, added to both height fields.
fn scatter_rocks_and_bushes(
    seed: u64,
    grid: &Grid,
    trail: &[f32],
    layout: &mut Layout,
    rng: &mut ChaCha8Rng,
) {
    let area = (grid.nx as f32 * grid.cell) * (grid.ny as f32 * grid.cell);
    let lumps = Noise2::new(seed, LUMPS);
    for n in 0..(area * 0.012) as usize {
        let is_rock = n % 3 != 0;
        let x = rng.gen_range(0.0..(grid.nx - 1) as f32 * grid.cell);
        let y = rng.gen_range(0.0..(grid.ny - 1) as f32 * grid.cell);
        let k = (y / grid.cell).round() as usize * grid.nx + (x / grid.cell).round() as usize;
        let class = Class::from_id(layout.classes[k]).unwrap_or(Class::Grass);
        let near_rubble = class == Class::Rubble;
        if trail[k] > 0.1 || matches!(class, Class::Puddle | Class::Mud) {
            continue;
        }
        if is_rock && !near_rubble && rng.gen::<f32>() < 0.5 {
            continue;
        }
        // Log-uniform sizes: many small, a few large.
        let (radius, height, class) = if is_rock {
            let r = 0.15 * (8.0f32).powf(rng.gen::<f32>());
            (r, r * rng.gen_range(0.5..0.9), Class::Rock)
        } else {
            let r = rng.gen_range(0.5..1.4);
            (r, r * rng.gen_range(0.7..1.1), Class::Bush)
        };
        let base = layout.ground[k] - 0.1 * height;
        grid.disc(x, y, radius * 1.3, |v, d| {
            let (vx, vy) = grid.pos(v);
            // Lumpy outline: the radius varies with direction and position.
            let wobble = 1.0 + 0.25 * lumps.at(vx * 2.0 + n as f32, vy * 2.0);
            let q = d / (radius * wobble);
            if q >= 1.0 {
                return;
            }
            let h = base + height * (1.0 - q * q).sqrt();
            if h > layout.ground[v] + 0.02 {
                layout.ground[v] = h;
                layout.surface[v] = layout.surface[v].max(h);
                layout.classes[v] = class as u8;
            }
        });
    }
}

/// Trees, clustered in forest patches, scattered sparsely elsewhere.
fn scatter_trees(seed: u64, grid: &Grid, trail: &[f32], layout: &mut Layout, rng: &mut ChaCha8Rng) {
    let forest = Noise2::new(seed, FOREST);
    let area = (grid.nx as f32 * grid.cell) * (grid.ny as f32 * grid.cell);
    for n in 0..(area * 0.03) as usize {
        let x = rng.gen_range(0.0..(grid.nx - 1) as f32 * grid.cell);
        let y = rng.gen_range(0.0..(grid.ny - 1) as f32 * grid.cell);
        let density = smoothstep(0.05, 0.35, forest.fbm(x, y, 45.0, 2, 0.5));
        let keep = 0.01 + 0.35 * density;
        if unit(hash2(seed, n as i64, 0x7EE)) > keep {
            continue;
        }
        let k = (y / grid.cell).round() as usize * grid.nx + (x / grid.cell).round() as usize;
        let class = Class::from_id(layout.classes[k]).unwrap_or(Class::Grass);
        if trail[k] > 0.05 || matches!(class, Class::Puddle | Class::Mud | Class::Reeds) {
            continue;
        }
        let tree = Tree {
            x,
            y,
            base_z: layout.ground[k],
            trunk_radius: rng.gen_range(0.12..0.35),
            crown_height: rng.gen_range(3.5..7.0),
            crown_radius: rng.gen_range(1.5..3.5),
            crown_half_height: rng.gen_range(1.5..3.0),
        };
        grid.disc(x, y, tree.trunk_radius, |v, _| {
            layout.classes[v] = Class::Tree as u8;
        });
        layout.trees.push(tree);
    }
}
