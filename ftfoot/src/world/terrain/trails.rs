//! Winding dirt trails: a soft mask on the vertex grid and the centre line they were drawn
//! from (trailside obstacles are placed along it).

use crate::world::terrain::noise::smoothstep;
use crate::world::terrain::vertex_grid::VertexGrid;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One sample of a trail's centre line, a metre from the previous one.
#[derive(Clone, Copy, Debug)]
pub struct TrailPoint {
    /// Position, metres.
    pub x: f32,
    /// Position, metres.
    pub y: f32,
    /// Direction of the trail, radians.
    pub heading: f32,
    /// Half the trail's width here, metres.
    pub half_width: f32,
}

impl TrailPoint {
    /// The point `offset` metres to the left of the centre line (negative: to the right).
    pub fn beside(&self, offset: f32) -> (f32, f32) {
        (
            self.x - self.heading.sin() * offset,
            self.y + self.heading.cos() * offset,
        )
    }
}

/// The trails: 1 on a trail, 0 off it, and every trail's centre line.
pub struct Trails {
    /// Soft mask per vertex.
    pub mask: Vec<f32>,
    /// Centre lines, one per trail.
    pub lines: Vec<Vec<TrailPoint>>,
}

/// Draw the trails: each starts inside the map and wanders with a slowly varying heading; its
/// width varies along it (1.2-3.6 m), so the view from a trail changes from frame to frame.
pub fn draw_trails(grid: &VertexGrid, rng: &mut ChaCha8Rng) -> Trails {
    let mut mask = vec![0.0f32; grid.nx * grid.ny];
    let (sx, sy) = grid.size();
    let count = 3 + (sx * sy / 8000.0) as usize;
    let mut lines = Vec::with_capacity(count);
    for _ in 0..count {
        let (mut x, mut y) = (rng.gen_range(0.1..0.9) * sx, rng.gen_range(0.1..0.9) * sy);
        let mut heading: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
        let mut turn = 0.0f32;
        let (base, swing, phase) = (
            rng.gen_range(1.0..1.4),
            rng.gen_range(0.2..0.4),
            rng.gen_range(0.0..std::f32::consts::TAU),
        );
        let mut line = Vec::new();
        for step in 0..(1.5 * sx.max(sy)) as usize {
            turn = 0.9 * turn + rng.gen_range(-0.03..0.03);
            heading += turn;
            x += heading.cos();
            y += heading.sin();
            if !grid.contains(x, y) {
                break;
            }
            let half_width = base + swing * (step as f32 / 17.0 + phase).sin();
            grid.disc(x, y, half_width + 0.5, |k, d| {
                let m = 1.0 - smoothstep(half_width - 0.3, half_width + 0.5, d);
                mask[k] = mask[k].max(m);
            });
            line.push(TrailPoint {
                x,
                y,
                heading,
                half_width,
            });
        }
        lines.push(line);
    }
    Trails { mask, lines }
}
