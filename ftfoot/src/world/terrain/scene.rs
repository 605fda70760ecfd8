//! The world: terrain, classes and objects, built from a seed, and ray casting against it.

use crate::world::terrain::classes::Class;
use crate::world::terrain::heightfield::HeightField;
use crate::world::terrain::heightfield_ray::{intersect, MaxMip};
use crate::world::terrain::hills::terrain_grid;
use crate::world::terrain::placement::place;
use crate::world::terrain::trees::{Forest, TreePart};
use crate::world::WorldError;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Size and resolution of the world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldConfig {
    /// Side of the square world, metres.
    pub size_m: f32,
    /// Height-field vertex spacing, metres.
    pub cell_m: f32,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            size_m: 200.0,
            cell_m: 0.1,
        }
    }
}

/// A procedural off-road world.
pub struct World {
    /// The seed it was built from.
    pub seed: u64,
    /// Its size and resolution.
    pub config: WorldConfig,
    /// What wheels and LiDAR beams meet: terrain, rocks, bushes, stones, puddle beds.
    pub ground: HeightField,
    /// What the camera sees: the ground plus reeds and water surfaces.
    pub surface: HeightField,
    /// Class id per vertex (index `j * nx + i`).
    pub classes: Vec<u8>,
    /// Trees with their ray-lookup grid.
    pub forest: Forest,
    ground_mip: MaxMip,
    surface_mip: MaxMip,
}

/// Where a ray meets the world.
#[derive(Clone, Copy, Debug)]
pub struct SceneHit {
    /// Ray parameter (`origin + t * dir`).
    pub t: f32,
    /// Hit point, world frame.
    pub point: Vector3<f32>,
    /// Exact unit surface normal, world frame.
    pub normal: Vector3<f32>,
    /// Class of the surface hit.
    pub class: Class,
    /// Set when a tree was hit.
    pub tree_part: Option<TreePart>,
}

/// Which of the two height fields a ray should meet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layer {
    /// The visible surface (camera rays).
    Surface,
    /// The solid ground under penetrable vegetation (LiDAR beams that pass through reeds).
    Ground,
}

impl World {
    /// Build the world for `seed`.
    pub fn generate(seed: u64, config: &WorldConfig) -> Result<World, WorldError> {
        let valid = config.cell_m > 0.0
            && config.size_m >= 10.0 * config.cell_m
            && config.size_m / config.cell_m <= 20_000.0;
        if !valid {
            return Err(WorldError::InvalidConfig {
                field: "world",
                reason: format!(
                    "size {} m at cell {} m: need cell > 0, at least 10 and at most 20000 cells",
                    config.size_m, config.cell_m
                ),
            });
        }
        let n = (config.size_m / config.cell_m).round() as usize + 1;
        let terrain = terrain_grid(seed, n, n, config.cell_m);
        let layout = place(seed, terrain, n, n, config.cell_m);
        let make = |heights| HeightField {
            nx: n,
            ny: n,
            cell: config.cell_m,
            heights,
        };
        Ok(World::from_parts(
            seed,
            config.clone(),
            make(layout.ground),
            make(layout.surface),
            layout.classes,
            layout.trees,
        ))
    }

    /// Assemble a world from explicit parts (tests use flat planes and slopes).
    pub fn from_parts(
        seed: u64,
        config: WorldConfig,
        ground: HeightField,
        surface: HeightField,
        classes: Vec<u8>,
        trees: Vec<crate::world::terrain::trees::Tree>,
    ) -> World {
        let (sx, sy) = ground.size();
        World {
            seed,
            config,
            ground_mip: MaxMip::new(&ground),
            surface_mip: MaxMip::new(&surface),
            forest: Forest::new(trees, sx, sy),
            ground,
            surface,
            classes,
        }
    }

    /// Index of the vertex nearest (x, y), clamped to the map.
    pub fn vertex_index(&self, x: f32, y: f32) -> usize {
        let c = self.ground.cell;
        let i = ((x / c).round().max(0.0) as usize).min(self.ground.nx - 1);
        let j = ((y / c).round().max(0.0) as usize).min(self.ground.ny - 1);
        j * self.ground.nx + i
    }

    /// Class of the ground at (x, y).
    pub fn class_at(&self, x: f32, y: f32) -> Class {
        Class::from_id(self.classes[self.vertex_index(x, y)]).unwrap_or(Class::Void)
    }

    /// Nearest hit of `origin + t * dir` with t in (t_min, t_max), or None.
    pub fn cast(
        &self,
        origin: Vector3<f32>,
        dir: Vector3<f32>,
        t_min: f32,
        t_max: f32,
        layer: Layer,
    ) -> Option<SceneHit> {
        // A sensor standing inside reeds sees through them, as the vehicle pushes them aside.
        let inside = layer == Layer::Surface
            && self.ground.contains(origin.x, origin.y)
            && origin.z < self.surface.height(origin.x, origin.y);
        let (field, mip) = match (layer, inside) {
            (Layer::Surface, false) => (&self.surface, &self.surface_mip),
            _ => (&self.ground, &self.ground_mip),
        };
        let field_hit = intersect(field, mip, origin, dir, t_min, t_max);
        let t_field = field_hit.map_or(t_max, |h| h.t);
        if let Some(tree) = self.forest.intersect(origin, dir, t_min, t_field) {
            return Some(SceneHit {
                t: tree.t,
                point: origin + dir * tree.t,
                normal: tree.normal,
                class: Class::Tree,
                tree_part: Some(tree.part),
            });
        }
        let hit = field_hit?;
        let point = origin + dir * hit.t;
        let n = field.normal(point.x, point.y);
        Some(SceneHit {
            t: hit.t,
            point,
            normal: Vector3::new(n[0], n[1], n[2]),
            class: self.class_at(point.x, point.y),
            tree_part: None,
        })
    }

    /// Fraction of vertices of each class id (index = id).
    pub fn class_fractions(&self) -> [f32; 256] {
        let mut counts = [0usize; 256];
        for &c in &self.classes {
            counts[c as usize] += 1;
        }
        let total = self.classes.len() as f32;
        let mut out = [0.0f32; 256];
        for (o, c) in out.iter_mut().zip(counts) {
            *o = c as f32 / total;
        }
        out
    }
}
