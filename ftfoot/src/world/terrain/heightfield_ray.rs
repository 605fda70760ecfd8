//! Exact ray casting against a [`HeightField`], accelerated by a max-height mip.
//!
//! The ray walks 6.4 m blocks, then 0.8 m blocks, then single cells (Amanatides-Woo grid
//! traversal at each level); a block is skipped when the ray stays above the block's highest
//! vertex. Inside a cell the bilinear surface along the ray is a quadratic in t, solved exactly,
//! so a plane or a slope gives the analytic distance.

use crate::world::terrain::heightfield::HeightField;
use nalgebra::Vector3;

/// Cell counts per block of each coarse level, finest first.
const BLOCKS: [usize; 2] = [8, 64];

/// Max height per block, for each coarse level.
#[derive(Clone, Debug)]
pub struct MaxMip {
    levels: Vec<MipLevel>,
    lowest: f32,
    highest: f32,
}

#[derive(Clone, Debug)]
struct MipLevel {
    block: usize,
    nbx: usize,
    nby: usize,
    max: Vec<f32>,
}

impl MaxMip {
    /// Build the pyramid of block maxima for `field`.
    pub fn new(field: &HeightField) -> Self {
        let (cx, cy) = field.cells();
        let levels = BLOCKS
            .iter()
            .map(|&block| {
                let nbx = cx.div_ceil(block);
                let nby = cy.div_ceil(block);
                let mut max = vec![f32::NEG_INFINITY; nbx * nby];
                for j in 0..field.ny {
                    // A vertex on a block border belongs to both neighbouring blocks.
                    let bys = blocks_touching(j, block, nby);
                    for i in 0..field.nx {
                        let h = field.vertex(i, j);
                        for by in bys.clone() {
                            for bx in blocks_touching(i, block, nbx) {
                                let m = &mut max[by * nbx + bx];
                                *m = m.max(h);
                            }
                        }
                    }
                }
                MipLevel {
                    block,
                    nbx,
                    nby,
                    max,
                }
            })
            .collect();
        let (lowest, highest) = field.range();
        MaxMip {
            levels,
            lowest,
            highest,
        }
    }
}

fn blocks_touching(vertex: usize, block: usize, count: usize) -> std::ops::Range<usize> {
    let hi = (vertex / block).min(count - 1);
    let lo = if vertex.is_multiple_of(block) && vertex > 0 {
        vertex / block - 1
    } else {
        hi
    };
    lo..hi + 1
}

/// Where a ray meets a height field.
#[derive(Clone, Copy, Debug)]
pub struct FieldHit {
    /// Ray parameter: the hit is at `origin + t * dir`.
    pub t: f32,
    /// The cell hit.
    pub cell: (usize, usize),
}

/// First intersection of `origin + t * dir`, t in [t_min, t_max], with the bilinear surface.
pub fn intersect(
    field: &HeightField,
    mip: &MaxMip,
    origin: Vector3<f32>,
    dir: Vector3<f32>,
    t_min: f32,
    t_max: f32,
) -> Option<FieldHit> {
    let (sx, sy) = field.size();
    let (mut t0, mut t1) = (t_min, t_max);
    clip_slab(origin.x, dir.x, 0.0, sx, &mut t0, &mut t1);
    clip_slab(origin.y, dir.y, 0.0, sy, &mut t0, &mut t1);
    clip_slab(
        origin.z,
        dir.z,
        mip.lowest - 1.0,
        mip.highest,
        &mut t0,
        &mut t1,
    );
    if t0 >= t1 {
        return None;
    }
    let ray = Ray { origin, dir };
    march(field, mip, &ray, mip.levels.len(), t0, t1)
}

struct Ray {
    origin: Vector3<f32>,
    dir: Vector3<f32>,
}

/// Narrow [t0, t1] to where `o + t d` lies in [lo, hi].
fn clip_slab(o: f32, d: f32, lo: f32, hi: f32, t0: &mut f32, t1: &mut f32) {
    if d.abs() < 1e-12 {
        if o < lo || o > hi {
            *t1 = f32::NEG_INFINITY;
        }
        return;
    }
    let (a, b) = ((lo - o) / d, (hi - o) / d);
    *t0 = t0.max(a.min(b));
    *t1 = t1.min(a.max(b));
}

/// Walk level `level` (0 = single cells) between t0 and t1.
fn march(
    field: &HeightField,
    mip: &MaxMip,
    ray: &Ray,
    level: usize,
    t0: f32,
    t1: f32,
) -> Option<FieldHit> {
    let (cx, cy) = field.cells();
    let (size, nbx, nby) = match level {
        0 => (field.cell, cx, cy),
        l => {
            let m = &mip.levels[l - 1];
            (m.block as f32 * field.cell, m.nbx, m.nby)
        }
    };
    walk_grid(ray, size, nbx, nby, t0, t1, |bx, by, ta, tb| {
        if level == 0 {
            return cell_hit(field, ray, bx, by, ta, tb);
        }
        let m = &mip.levels[level - 1];
        let z_low = (ray.origin.z + ray.dir.z * ta).min(ray.origin.z + ray.dir.z * tb);
        if z_low > m.max[by * m.nbx + bx] {
            return None;
        }
        march(field, mip, ray, level - 1, ta, tb)
    })
}

/// Amanatides-Woo traversal of a 2-D grid of square cells of side `size`; calls `visit` with
/// each cell and the ray interval inside it, in order, until it returns a hit.
fn walk_grid(
    ray: &Ray,
    size: f32,
    nbx: usize,
    nby: usize,
    t0: f32,
    t1: f32,
    mut visit: impl FnMut(usize, usize, f32, f32) -> Option<FieldHit>,
) -> Option<FieldHit> {
    let start = ray.origin + ray.dir * t0;
    let mut bx = ((start.x / size).floor().max(0.0) as usize).min(nbx - 1) as i64;
    let mut by = ((start.y / size).floor().max(0.0) as usize).min(nby - 1) as i64;
    let axis = |o: f32, d: f32, b: i64| -> (i64, f32, f32) {
        if d > 0.0 {
            (1, ((b + 1) as f32 * size - o) / d, size / d)
        } else if d < 0.0 {
            (-1, (b as f32 * size - o) / d, -size / d)
        } else {
            (0, f32::INFINITY, f32::INFINITY)
        }
    };
    let (step_x, mut next_x, delta_x) = axis(ray.origin.x, ray.dir.x, bx);
    let (step_y, mut next_y, delta_y) = axis(ray.origin.y, ray.dir.y, by);
    let mut t = t0;
    loop {
        let exit = next_x.min(next_y).min(t1);
        if exit >= t {
            if let Some(hit) = visit(bx as usize, by as usize, t, exit) {
                return Some(hit);
            }
        }
        if exit >= t1 {
            return None;
        }
        if next_x <= next_y {
            bx += step_x;
            next_x += delta_x;
        } else {
            by += step_y;
            next_y += delta_y;
        }
        if bx < 0 || by < 0 || bx >= nbx as i64 || by >= nby as i64 {
            return None;
        }
        t = t.max(exit);
    }
}

/// Exact first hit with the bilinear patch of cell (i, j) for t in [ta, tb].
fn cell_hit(
    field: &HeightField,
    ray: &Ray,
    i: usize,
    j: usize,
    ta: f32,
    tb: f32,
) -> Option<FieldHit> {
    let (h00, h10, h01, h11) = field.corners(i, j);
    let (b, c, d) = (h10 - h00, h01 - h00, h00 - h10 - h01 + h11);
    // Parametrise from the entry point so the cell coordinates stay near [0, 1].
    let p = ray.origin + ray.dir * ta;
    let u0 = p.x / field.cell - i as f32;
    let v0 = p.y / field.cell - j as f32;
    let (du, dv) = (ray.dir.x / field.cell, ray.dir.y / field.cell);
    // f(s) = ray height - surface height, a quadratic c0 + c1 s + c2 s².
    let c0 = p.z - (h00 + b * u0 + c * v0 + d * u0 * v0);
    let c1 = ray.dir.z - (b * du + c * dv + d * (u0 * dv + du * v0));
    let c2 = -d * du * dv;
    let len = tb - ta;
    if c0 <= 0.0 {
        return Some(FieldHit {
            t: ta,
            cell: (i, j),
        });
    }
    let s = smallest_root(c0, c1, c2, len)?;
    Some(FieldHit {
        t: ta + s,
        cell: (i, j),
    })
}

/// Smallest root of c0 + c1 s + c2 s² in [0, len], given c0 > 0.
fn smallest_root(c0: f32, c1: f32, c2: f32, len: f32) -> Option<f32> {
    let slack = 1e-6 * (1.0 + len);
    let inside = |s: f32| (-slack..=len + slack).contains(&s);
    if c2.abs() < 1e-9 * (c1.abs() + c0.abs()).max(1e-12) {
        if c1 >= 0.0 {
            return None;
        }
        let s = -c0 / c1;
        return inside(s).then_some(s.clamp(0.0, len));
    }
    let disc = c1 * c1 - 4.0 * c2 * c0;
    if disc < 0.0 {
        return None;
    }
    let q = -0.5 * (c1 + c1.signum() * disc.sqrt());
    let (r1, r2) = (q / c2, if q != 0.0 { c0 / q } else { f32::INFINITY });
    let (lo, hi) = (r1.min(r2), r1.max(r2));
    [lo, hi]
        .into_iter()
        .find(|&s| inside(s))
        .map(|s| s.clamp(0.0, len))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force(field: &HeightField, o: Vector3<f32>, d: Vector3<f32>, t_max: f32) -> f32 {
        // Fine stepping plus bisection: slow but obviously right.
        let step = 0.002;
        let above = |t: f32| {
            let p = o + d * t;
            p.z - field.height(p.x, p.y)
        };
        let mut t = 0.0;
        while t < t_max {
            if above(t + step) <= 0.0 {
                let (mut lo, mut hi) = (t, t + step);
                for _ in 0..40 {
                    let mid = 0.5 * (lo + hi);
                    if above(mid) > 0.0 {
                        lo = mid
                    } else {
                        hi = mid
                    }
                }
                return hi;
            }
            t += step;
        }
        f32::INFINITY
    }

    #[test]
    fn hierarchical_march_agrees_with_brute_force_on_rough_terrain() {
        let field = HeightField::from_fn(401, 401, 0.1, |x, y| {
            0.8 * (x * 0.9).sin() * (y * 0.6).cos() + 0.05 * (x * 13.0).sin()
        });
        let mip = MaxMip::new(&field);
        let mut tested = 0;
        for k in 0..40 {
            let a = k as f32 * 0.157;
            let o = Vector3::new(20.0, 20.0, 2.5);
            let d = Vector3::new(a.cos(), a.sin(), -0.14 - 0.02 * (k % 5) as f32);
            let expect = brute_force(&field, o, d, 19.0);
            let got = intersect(&field, &mip, o, d, 0.0, 19.0).map_or(f32::INFINITY, |h| h.t);
            if expect.is_finite() {
                tested += 1;
                assert!((got - expect).abs() < 5e-3, "ray {k}: {got} vs {expect}");
            } else {
                assert!(got.is_infinite(), "ray {k}: spurious hit at {got}");
            }
        }
        assert!(tested > 25, "{tested} rays hit");
    }

    #[test]
    fn upward_ray_misses_and_ray_outside_misses() {
        let field = HeightField::from_fn(101, 101, 0.1, |_, _| 0.0);
        let mip = MaxMip::new(&field);
        let o = Vector3::new(5.0, 5.0, 1.0);
        assert!(intersect(&field, &mip, o, Vector3::new(1.0, 0.0, 0.1), 0.0, 100.0).is_none());
        let outside = Vector3::new(-5.0, 5.0, 1.0);
        let away = Vector3::new(-1.0, 0.0, -0.1);
        assert!(intersect(&field, &mip, outside, away, 0.0, 100.0).is_none());
    }
}
