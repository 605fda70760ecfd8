//! The bare terrain: fractal hills whose steepness varies from flat to steep, ridges and
//! narrow gullies, plus fine roughness.

use crate::world::terrain::noise::{smoothstep, Noise2};
use rayon::prelude::*;

/// Noise streams of the terrain (independent of the class streams).
const HILLS: u64 = 1;
const STEEPNESS: u64 = 2;
const RIDGES: u64 = 3;
const GULLIES: u64 = 4;
const ROUGHNESS: u64 = 5;

/// Terrain height at (x, y), metres, for world seed `seed`.
pub fn terrain_height(seed: u64, x: f32, y: f32) -> f32 {
    let hills = Noise2::new(seed, HILLS).fbm(x, y, 90.0, 5, 0.45);
    // Low-frequency mask: some regions nearly flat, others hilly and steep.
    let steep = smoothstep(
        -0.35,
        0.55,
        Noise2::new(seed, STEEPNESS).fbm(x, y, 160.0, 2, 0.5),
    );
    let amplitude = 1.0 + 7.0 * steep;
    let ridges = Noise2::new(seed, RIDGES).ridged(x, y, 55.0, 3);
    // Gullies: channels where a noise field crosses zero, 1.8 m deep with steep walls.
    let g = Noise2::new(seed, GULLIES).fbm(x, y, 75.0, 3, 0.5).abs();
    let gully = 1.0 - smoothstep(0.0, 0.09, g);
    let rough = Noise2::new(seed, ROUGHNESS).fbm(x, y, 2.0, 3, 0.5);
    amplitude * hills + 2.5 * steep * ridges - 1.8 * gully + 0.03 * rough
}

/// Terrain heights at every vertex of an `nx` × `ny` grid of spacing `cell`.
pub fn terrain_grid(seed: u64, nx: usize, ny: usize, cell: f32) -> Vec<f32> {
    let mut heights = vec![0.0f32; nx * ny];
    heights.par_chunks_mut(nx).enumerate().for_each(|(j, row)| {
        let y = j as f32 * cell;
        for (i, h) in row.iter_mut().enumerate() {
            *h = terrain_height(seed, i as f32 * cell, y);
        }
    });
    heights
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terrain_has_flat_and_steep_parts() {
        let (n, cell) = (400, 0.5);
        let h = terrain_grid(11, n, n, cell);
        let mut flat = 0;
        let mut steep = 0;
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let gx = (h[j * n + i + 1] - h[j * n + i]) / cell;
                let gy = (h[(j + 1) * n + i] - h[j * n + i]) / cell;
                let slope = (gx * gx + gy * gy).sqrt().atan().to_degrees();
                flat += (slope < 5.0) as usize;
                steep += (slope > 25.0) as usize;
            }
        }
        let total = ((n - 1) * (n - 1)) as f32;
        assert!(
            flat as f32 / total > 0.15,
            "flat fraction {}",
            flat as f32 / total
        );
        assert!(
            steep as f32 / total > 0.01,
            "steep fraction {}",
            steep as f32 / total
        );
    }
}
