//! Neighbourhood filters over row-major grids: box mean (summed-area table) and separable
//! window max / min. Used to smooth terrain and to measure slope, step and relief under a
//! platform's footprint.

use rayon::prelude::*;

/// Mean over the (2r+1)² window around each cell, the window clipped at the border.
pub fn box_mean(data: &[f32], nx: usize, ny: usize, r: usize) -> Vec<f32> {
    let w = nx + 1;
    // Summed-area table in f64 so long sums keep their precision.
    let mut sat = vec![0.0f64; w * (ny + 1)];
    for j in 0..ny {
        let mut row = 0.0f64;
        for i in 0..nx {
            row += data[j * nx + i] as f64;
            sat[(j + 1) * w + i + 1] = sat[j * w + i + 1] + row;
        }
    }
    let mut out = vec![0.0f32; nx * ny];
    out.par_chunks_mut(nx).enumerate().for_each(|(j, line)| {
        let (j0, j1) = (j.saturating_sub(r), (j + r + 1).min(ny));
        for (i, v) in line.iter_mut().enumerate() {
            let (i0, i1) = (i.saturating_sub(r), (i + r + 1).min(nx));
            let s = sat[j1 * w + i1] - sat[j0 * w + i1] - sat[j1 * w + i0] + sat[j0 * w + i0];
            *v = (s / ((j1 - j0) * (i1 - i0)) as f64) as f32;
        }
    });
    out
}

/// Max over the (2r+1)² window around each cell.
pub fn window_max(data: &[f32], nx: usize, ny: usize, r: usize) -> Vec<f32> {
    window_reduce(data, nx, ny, r, f32::max)
}

/// Min over the (2r+1)² window around each cell.
pub fn window_min(data: &[f32], nx: usize, ny: usize, r: usize) -> Vec<f32> {
    window_reduce(data, nx, ny, r, f32::min)
}

fn window_reduce(
    data: &[f32],
    nx: usize,
    ny: usize,
    r: usize,
    op: fn(f32, f32) -> f32,
) -> Vec<f32> {
    // Rows first, then columns: a square window is separable for max and min.
    let mut rows = vec![0.0f32; nx * ny];
    rows.par_chunks_mut(nx).enumerate().for_each(|(j, line)| {
        let src = &data[j * nx..(j + 1) * nx];
        for (i, v) in line.iter_mut().enumerate() {
            let (i0, i1) = (i.saturating_sub(r), (i + r + 1).min(nx));
            *v = src[i0..i1].iter().copied().reduce(op).unwrap_or(src[i]);
        }
    });
    let mut out = vec![0.0f32; nx * ny];
    out.par_chunks_mut(nx).enumerate().for_each(|(j, line)| {
        let (j0, j1) = (j.saturating_sub(r), (j + r + 1).min(ny));
        for (i, v) in line.iter_mut().enumerate() {
            *v = (j0..j1)
                .map(|jj| rows[jj * nx + i])
                .reduce(op)
                .unwrap_or(0.0);
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filters_match_direct_window_computation() {
        let (nx, ny, r) = (13, 9, 2);
        let data: Vec<f32> = (0..nx * ny)
            .map(|k| ((k * 7919) % 101) as f32 * 0.1)
            .collect();
        let mean = box_mean(&data, nx, ny, r);
        let max = window_max(&data, nx, ny, r);
        let min = window_min(&data, nx, ny, r);
        for j in 0..ny {
            for i in 0..nx {
                let mut vals = Vec::new();
                for jj in j.saturating_sub(r)..(j + r + 1).min(ny) {
                    for ii in i.saturating_sub(r)..(i + r + 1).min(nx) {
                        vals.push(data[jj * nx + ii]);
                    }
                }
                let m = vals.iter().sum::<f32>() / vals.len() as f32;
                let k = j * nx + i;
                assert!((mean[k] - m).abs() < 1e-4);
                assert_eq!(max[k], vals.iter().copied().fold(f32::MIN, f32::max));
                assert_eq!(min[k], vals.iter().copied().fold(f32::MAX, f32::min));
            }
        }
    }
}
