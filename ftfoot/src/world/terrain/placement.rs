//! Places the semantic classes on the terrain by seeded noise and rules, and shapes the two
//! height fields: `ground` (what wheels and most LiDAR beams meet: terrain, rocks, bushes,
//! rubble, puddle beds) and `surface` (what the camera sees: ground plus reeds and water).

use crate::world::terrain::classes::Class;
use crate::world::terrain::grid_filter::box_mean;
use crate::world::terrain::noise::{hash2, smoothstep, unit, Noise2};
use crate::world::terrain::obstacles::{block_trails, line_trails, scatter_open_ground, Fields};
use crate::world::terrain::trails::{draw_trails, Trails};
use crate::world::terrain::trees::Tree;
use crate::world::terrain::vertex_grid::VertexGrid;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

const PUDDLES: u64 = 21;
const RUBBLE: u64 = 22;
const REEDS: u64 = 23;
const FOREST: u64 = 24;
const STONES: u64 = 25;
const REED_HEIGHT: u64 = 26;
const GRAVEL: u64 = 29;

/// Metres of trail per obstacle lying on it.
const TRAIL_OBSTACLE_SPACING: f32 = 18.0;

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

/// Lay out classes, rocks, bushes and trees on `terrain` (vertex heights of an nx × ny grid).
pub fn place(seed: u64, terrain: Vec<f32>, nx: usize, ny: usize, cell: f32) -> Layout {
    let grid = VertexGrid { nx, ny, cell };
    let mut rng = ChaCha8Rng::seed_from_u64(hash2(seed, 0x91ACE, 0));
    let trails = draw_trails(&grid, &mut rng);
    let trail = &trails.mask;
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

    let mut fields = Fields {
        ground: &mut ground,
        surface: &mut surface,
        classes: &mut classes,
    };
    line_trails(seed, &grid, &trails, &mut fields, &mut rng);
    scatter_open_ground(seed, &grid, &trails, &mut fields, &mut rng);
    block_trails(seed, &grid, &trails, &mut fields, TRAIL_OBSTACLE_SPACING);
    let mut layout = Layout {
        ground,
        surface,
        classes,
        trees: Vec::new(),
    };
    scatter_trees(seed, &grid, &trails, &mut layout, &mut rng);
    layout
}

/// Soft masks in [0, 1] of the class patches at one point.
struct Cover {
    trail: f32,
    water: f32,
    deep: f32,
    mud: f32,
    rubble: f32,
    gravel: f32,
    reeds: f32,
}

impl Cover {
    fn at(seed: u64, x: f32, y: f32, lowness: f32, trail: f32) -> Cover {
        let wet = (-lowness).clamp(0.0, 0.6);
        let p = Noise2::new(seed, PUDDLES).fbm(x, y, 14.0, 3, 0.5) + 0.8 * wet + 0.15 * trail;
        let rubble = Noise2::new(seed, RUBBLE).fbm(x, y, 16.0, 3, 0.5);
        let reeds = Noise2::new(seed, REEDS).fbm(x, y, 20.0, 3, 0.5) + 0.5 * wet;
        let gravel = Noise2::new(seed, GRAVEL).fbm(x, y, 18.0, 3, 0.5);
        let off_trail = 1.0 - smoothstep(0.2, 0.6, trail);
        Cover {
            trail,
            water: smoothstep(0.42, 0.50, p),
            deep: smoothstep(0.54, 0.60, p) * off_trail,
            mud: smoothstep(0.30, 0.36, p),
            rubble: smoothstep(0.40, 0.46, rubble) * off_trail,
            gravel: smoothstep(0.36, 0.40, gravel) * off_trail,
            reeds: smoothstep(0.38, 0.50, reeds) * off_trail,
        }
    }

    /// Ground height, visible surface height and class at a point whose trail-adjusted
    /// terrain height is `level` and local mean height is `smooth`.
    fn shape(&self, seed: u64, x: f32, y: f32, level: f32, smooth: f32) -> (f32, f32, Class) {
        if self.water > 0.0 {
            // Water lies flat at the local mean level; its bed is carved below it.
            let water_level = smooth - 0.02;
            let bed = level.min(water_level) - 0.25 * self.water - 0.6 * self.deep;
            if self.deep >= 0.5 {
                return (bed, water_level.max(bed), Class::Water);
            }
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
        if self.gravel >= 0.5 {
            // Fine gravel: flat to a couple of centimetres.
            let stones = Noise2::new(seed, STONES).at(x / 0.06, y / 0.06).abs();
            let g = level + 0.015 * stones;
            return (g, g, Class::Gravel);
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

/// Trees, clustered in forest patches, scattered sparsely elsewhere, and some beside the
/// trails (crowns high enough to leave the trail open beneath them).
fn scatter_trees(
    seed: u64,
    grid: &VertexGrid,
    trails: &Trails,
    layout: &mut Layout,
    rng: &mut ChaCha8Rng,
) {
    let forest = Noise2::new(seed, FOREST);
    let (sx, sy) = grid.size();
    let mut sites = Vec::new();
    for n in 0..(sx * sy * 0.03) as usize {
        let (x, y) = (rng.gen_range(0.0..sx), rng.gen_range(0.0..sy));
        let density = smoothstep(0.05, 0.35, forest.fbm(x, y, 45.0, 2, 0.5));
        if unit(hash2(seed, n as i64, 0x7EE)) <= 0.01 + 0.35 * density {
            sites.push((x, y, 0.0));
        }
    }
    for point in trails.lines.iter().flatten().step_by(5) {
        if rng.gen::<f32>() < 0.2 {
            let side = if rng.gen::<bool>() { 1.0 } else { -1.0 };
            let offset = side * (point.half_width + rng.gen_range(1.2..4.0));
            let (x, y) = point.beside(offset);
            if grid.contains(x, y) {
                sites.push((x, y, 2.5));
            }
        }
    }
    for (x, y, min_crown_bottom) in sites {
        let k = grid.nearest(x, y);
        let class = Class::from_id(layout.classes[k]).unwrap_or(Class::Grass);
        if trails.mask[k] > 0.05 || class.is_wet() || class == Class::Reeds {
            continue;
        }
        let crown_half_height = rng.gen_range(1.5..3.0);
        let tree = Tree {
            x,
            y,
            base_z: layout.ground[k],
            trunk_radius: rng.gen_range(0.12..0.35),
            crown_height: rng
                .gen_range(3.5f32..7.0)
                .max(min_crown_bottom + crown_half_height),
            crown_radius: rng.gen_range(1.5..3.5),
            crown_half_height,
        };
        grid.disc(x, y, tree.trunk_radius, |v, _| {
            layout.classes[v] = Class::Tree as u8;
        });
        layout.trees.push(tree);
    }
}
