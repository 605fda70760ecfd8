//! Obstacles stamped into both height fields: rocks, bushes, fallen logs and steep grassy
//! berms, scattered over the open ground and lined along the trails, close enough to the
//! driven line that they fill the lower half of the camera image.
//!
//! Some obstacles lie on the trails themselves, so that a platform following a trail has to
//! swerve around them: the obstacle then sits in the image region where footprints usually
//! fall, and the footprint bends away from it, the only way footprints can teach that such a
//! thing is not traversable (docs/world.md, "What footprints reward").
//!
//! A berm keeps the grass class: it looks like the ground around it and only its slope
//! (beyond every platform's limit) makes it impassable, which is what the geometric branch
//! of the network has to detect.

use crate::world::terrain::classes::Class;
use crate::world::terrain::noise::{hash2, smoothstep, Noise2};
use crate::world::terrain::trails::Trails;
use crate::world::terrain::vertex_grid::VertexGrid;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::ops::Range;

const LUMPS: u64 = 27;
const SCRUB: u64 = 28;

/// The two height fields and the classes, as obstacles are stamped into them.
pub struct Fields<'a> {
    /// Heights wheels and LiDAR meet.
    pub ground: &'a mut [f32],
    /// Heights the camera sees.
    pub surface: &'a mut [f32],
    /// Class id per vertex.
    pub classes: &'a mut [u8],
}

impl Fields<'_> {
    /// Raise vertex `v` to `h` (if that is higher) with `class`.
    fn raise(&mut self, v: usize, h: f32, class: Class) {
        if h > self.ground[v] + 0.02 {
            self.ground[v] = h;
            self.surface[v] = self.surface[v].max(h);
            self.classes[v] = class as u8;
        }
    }

    fn class(&self, k: usize) -> Class {
        Class::from_id(self.classes[k]).unwrap_or(Class::Grass)
    }
}

/// One obstacle to stamp.
#[derive(Clone, Copy, Debug)]
enum Obstacle {
    /// A lumpy dome (rock or bush) of this radius and height.
    Dome {
        class: Class,
        radius: f32,
        height: f32,
    },
    /// A fallen trunk: a half-buried cylinder `length` long along `angle`.
    Log {
        angle: f32,
        length: f32,
        radius: f32,
    },
    /// An elongated grassy mound whose sides are `slope_deg` steep at their steepest.
    Berm {
        angle: f32,
        length: f32,
        height: f32,
        slope_deg: f32,
    },
}

impl Obstacle {
    /// A dome of `radius` whose height is `radius` times a ratio drawn from `ratio`.
    fn dome(rng: &mut ChaCha8Rng, class: Class, radius: f32, ratio: Range<f32>) -> Obstacle {
        Obstacle::Dome {
            class,
            radius,
            height: radius * rng.gen_range(ratio),
        }
    }

    /// A random obstacle; `angle` orients logs and berms.
    fn draw(rng: &mut ChaCha8Rng, angle: f32) -> Obstacle {
        let u: f32 = rng.gen();
        if u < 0.38 {
            // Log-uniform sizes: many small rocks, a few large ones.
            let radius = 0.15 * 8.0f32.powf(rng.gen::<f32>());
            Obstacle::dome(rng, Class::Rock, radius, 0.5..0.9)
        } else if u < 0.70 {
            let radius = rng.gen_range(0.5..1.4);
            Obstacle::dome(rng, Class::Bush, radius, 0.7..1.1)
        } else if u < 0.85 {
            Obstacle::Log {
                angle,
                length: rng.gen_range(2.0..6.0),
                radius: rng.gen_range(0.15..0.35),
            }
        } else {
            Obstacle::Berm {
                angle,
                length: rng.gen_range(3.0..9.0),
                height: rng.gen_range(0.8..1.6),
                slope_deg: rng.gen_range(38.0..55.0),
            }
        }
    }

    /// A random obstacle to lie on a trail heading along `heading`: a rock, a bush, or a log
    /// across part of the trail, all large enough that a platform must leave the line.
    fn on_trail(rng: &mut ChaCha8Rng, heading: f32) -> Obstacle {
        let u: f32 = rng.gen();
        if u < 0.4 {
            let radius = rng.gen_range(0.45..1.0);
            Obstacle::dome(rng, Class::Rock, radius, 0.6..0.9)
        } else if u < 0.75 {
            let radius = rng.gen_range(0.6..1.2);
            Obstacle::dome(rng, Class::Bush, radius, 0.8..1.1)
        } else {
            Obstacle::Log {
                angle: heading + std::f32::consts::FRAC_PI_2 + rng.gen_range(-0.4..0.4),
                length: rng.gen_range(1.5..3.0),
                radius: rng.gen_range(0.2..0.35),
            }
        }
    }

    /// How far it reaches from its centre towards a line at `skew` radians from its axis,
    /// metres.
    fn reach(&self, skew: f32) -> f32 {
        match *self {
            Obstacle::Dome { radius, .. } => 1.25 * radius,
            Obstacle::Log { length, radius, .. } => 0.5 * length * skew.sin().abs() + radius,
            Obstacle::Berm {
                length,
                height,
                slope_deg,
                ..
            } => 0.5 * length * skew.sin().abs() + berm_half_width(height, slope_deg),
        }
    }

    fn stamp(&self, grid: &VertexGrid, fields: &mut Fields, lumps: &Noise2, x: f32, y: f32) {
        let k = grid.nearest(x, y);
        match *self {
            Obstacle::Dome {
                class,
                radius,
                height,
            } => {
                let base = fields.ground[k] - 0.1 * height;
                grid.disc(x, y, radius * 1.3, |v, d| {
                    let (vx, vy) = grid.pos(v);
                    // Lumpy outline: the radius varies with direction and position.
                    let wobble = 1.0 + 0.25 * lumps.at(vx * 2.0 + x, vy * 2.0 + y);
                    let q = d / (radius * wobble);
                    if q < 1.0 {
                        fields.raise(v, base + height * (1.0 - q * q).sqrt(), class);
                    }
                });
            }
            Obstacle::Log {
                angle,
                length,
                radius,
            } => {
                let (c, s) = (angle.cos(), angle.sin());
                let base = fields.ground[k] - 0.3 * radius;
                grid.disc(x, y, 0.5 * length + radius, |v, _| {
                    let (along, across) = local(grid.pos(v), x, y, c, s);
                    if along.abs() <= 0.5 * length && across.abs() < radius {
                        let top = base + radius + (radius * radius - across * across).sqrt();
                        fields.raise(v, top, Class::Log);
                    }
                });
            }
            Obstacle::Berm {
                angle,
                length,
                height,
                slope_deg,
            } => {
                let (c, s) = (angle.cos(), angle.sin());
                let half = berm_half_width(height, slope_deg);
                let base = fields.ground[k];
                grid.disc(x, y, 0.5 * length + half, |v, _| {
                    let (along, across) = local(grid.pos(v), x, y, c, s);
                    // Distance outside the crest segment: a capsule with rounded ends.
                    let beyond = (along.abs() - 0.5 * length).max(0.0);
                    let d = (beyond * beyond + across * across).sqrt();
                    let h = base + height * smoothstep(0.0, 1.0, 1.0 - d / half);
                    let class = fields.class(v);
                    fields.raise(
                        v,
                        h,
                        if class == Class::Dirt {
                            Class::Grass
                        } else {
                            class
                        },
                    );
                });
            }
        }
    }
}

/// Half the footprint width of a berm: smoothstep's steepest slope is 1.5 x the mean.
fn berm_half_width(height: f32, slope_deg: f32) -> f32 {
    1.5 * height / slope_deg.to_radians().tan()
}

/// (along, across) of `p` in the frame centred at (x, y) with axis (c, s).
fn local(p: (f32, f32), x: f32, y: f32, c: f32, s: f32) -> (f32, f32) {
    let (dx, dy) = (p.0 - x, p.1 - y);
    (dx * c + dy * s, -dx * s + dy * c)
}

/// Obstacles over the open ground, denser in scrub patches; none on trails or in water.
pub fn scatter_open_ground(
    seed: u64,
    grid: &VertexGrid,
    trails: &Trails,
    fields: &mut Fields,
    rng: &mut ChaCha8Rng,
) {
    let (sx, sy) = grid.size();
    let lumps = Noise2::new(seed, LUMPS);
    let scrub = Noise2::new(seed, SCRUB);
    for _ in 0..(sx * sy * 0.05) as usize {
        let (x, y) = (rng.gen_range(0.0..sx), rng.gen_range(0.0..sy));
        let angle = rng.gen_range(0.0..std::f32::consts::PI);
        let obstacle = Obstacle::draw(rng, angle);
        let keep = 0.35 + 0.65 * smoothstep(0.0, 0.3, scrub.fbm(x, y, 35.0, 2, 0.5));
        let k = grid.nearest(x, y);
        if rng.gen::<f32>() > keep || trails.mask[k] > 0.1 || fields.class(k).is_wet() {
            continue;
        }
        obstacle.stamp(grid, fields, &lumps, x, y);
    }
}

/// Obstacles lined along both sides of every trail (one every ~2 m), their near edge 0.8-2.5 m beyond the
/// trail's edge, logs and berms roughly parallel to it: a platform driving the trail passes
/// them within a few metres.
pub fn line_trails(
    seed: u64,
    grid: &VertexGrid,
    trails: &Trails,
    fields: &mut Fields,
    rng: &mut ChaCha8Rng,
) {
    let lumps = Noise2::new(seed, LUMPS ^ 0x7A11);
    for line in &trails.lines {
        for point in line {
            if rng.gen::<f32>() > 0.45 {
                continue;
            }
            let side = if rng.gen::<bool>() { 1.0 } else { -1.0 };
            let skew = rng.gen_range(-0.3..0.3);
            let obstacle = Obstacle::draw(rng, point.heading + skew);
            let offset = point.half_width + rng.gen_range(0.8..2.5) + obstacle.reach(skew);
            let (x, y) = point.beside(side * offset);
            if !grid.contains(x, y) {
                continue;
            }
            let k = grid.nearest(x, y);
            if trails.mask[k] > 0.05 || fields.class(k).is_wet() {
                continue; // another trail, or water
            }
            obstacle.stamp(grid, fields, &lumps, x, y);
        }
    }
}

/// Obstacles on the trails, about one per `spacing` metres of trail (trail points are a metre
/// apart), each off the centre line by at most half the trail's half width: a platform
/// following the trail sees it ahead, near the image centre, and swerves.
pub fn block_trails(
    seed: u64,
    grid: &VertexGrid,
    trails: &Trails,
    fields: &mut Fields,
    spacing: f32,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(hash2(seed, 0xB10C, 0));
    let lumps = Noise2::new(seed, LUMPS ^ 0xB10C);
    for point in trails.lines.iter().flatten() {
        if rng.gen::<f32>() * spacing > 1.0 {
            continue;
        }
        let obstacle = Obstacle::on_trail(&mut rng, point.heading);
        let offset = rng.gen_range(-0.5..0.5) * point.half_width;
        let (x, y) = point.beside(offset);
        if grid.contains(x, y) && !fields.class(grid.nearest(x, y)).is_wet() {
            obstacle.stamp(grid, fields, &lumps, x, y);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::terrain::trails::TrailPoint;

    /// A straight trail 300 m along x on flat grass, 2.4 m wide.
    fn straight_trail(grid: &VertexGrid) -> Trails {
        let line: Vec<TrailPoint> = (5..305)
            .map(|x| TrailPoint {
                x: x as f32,
                y: 10.0,
                heading: 0.0,
                half_width: 1.2,
            })
            .collect();
        Trails {
            mask: vec![0.0; grid.nx * grid.ny],
            lines: vec![line],
        }
    }

    #[test]
    fn obstacles_lie_on_the_trail_about_once_per_spacing() {
        let grid = VertexGrid {
            nx: 3101,
            ny: 201,
            cell: 0.1,
        };
        let n = grid.nx * grid.ny;
        let (mut ground, mut surface) = (vec![0.0f32; n], vec![0.0f32; n]);
        let mut classes = vec![Class::Grass as u8; n];
        let mut fields = Fields {
            ground: &mut ground,
            surface: &mut surface,
            classes: &mut classes,
        };
        let spacing = 18.0;
        block_trails(3, &grid, &straight_trail(&grid), &mut fields, spacing);
        // Metres along the trail whose cross-section (the trail's width) holds an obstacle.
        let mut blocked_metres = vec![false; 310];
        for (k, &class) in classes.iter().enumerate() {
            if class == Class::Grass as u8 {
                continue;
            }
            let (x, y) = grid.pos(k);
            assert!(
                (y - 10.0).abs() < 2.6,
                "an obstacle vertex {:.1} m off the centre line",
                (y - 10.0).abs()
            );
            if (y - 10.0).abs() <= 1.2 {
                blocked_metres[x as usize] = true;
            }
        }
        // Runs of blocked metres are obstacles (two may touch: a lower bound).
        let runs = blocked_metres.windows(2).filter(|w| w[1] && !w[0]).count();
        let expected = 300.0 / spacing;
        assert!(
            (0.5 * expected..1.6 * expected).contains(&(runs as f32)),
            "{runs} obstacles on 300 m of trail, about {expected:.0} expected"
        );
    }
}
