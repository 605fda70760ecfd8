//! A regular height field with bilinear height and the exact normal of that bilinear surface.
//!
//! Vertex (i, j) sits at world (i·cell, j·cell); cell (i, j) is the square between vertices
//! (i, j) and (i+1, j+1). Heights are stored row-major by j (north) then i (east).

/// Heights on a regular grid, metres.
#[derive(Clone, Debug)]
pub struct HeightField {
    /// Vertices along x (east).
    pub nx: usize,
    /// Vertices along y (north).
    pub ny: usize,
    /// Vertex spacing, metres.
    pub cell: f32,
    /// `nx * ny` heights, index `j * nx + i`.
    pub heights: Vec<f32>,
}

impl HeightField {
    /// A field whose vertex heights are `f(x, y)` at the vertex positions.
    pub fn from_fn(nx: usize, ny: usize, cell: f32, f: impl Fn(f32, f32) -> f32) -> Self {
        let mut heights = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                heights.push(f(i as f32 * cell, j as f32 * cell));
            }
        }
        HeightField {
            nx,
            ny,
            cell,
            heights,
        }
    }

    /// Extent along x and y, metres.
    pub fn size(&self) -> (f32, f32) {
        (
            (self.nx - 1) as f32 * self.cell,
            (self.ny - 1) as f32 * self.cell,
        )
    }

    /// Number of cells along x and y.
    pub fn cells(&self) -> (usize, usize) {
        (self.nx - 1, self.ny - 1)
    }

    /// Height of vertex (i, j).
    pub fn vertex(&self, i: usize, j: usize) -> f32 {
        self.heights[j * self.nx + i]
    }

    /// Whether (x, y) lies on the field.
    pub fn contains(&self, x: f32, y: f32) -> bool {
        let (sx, sy) = self.size();
        (0.0..=sx).contains(&x) && (0.0..=sy).contains(&y)
    }

    /// The cell holding (x, y) (clamped to the field) and the position inside it in [0, 1]².
    pub fn locate(&self, x: f32, y: f32) -> (usize, usize, f32, f32) {
        let (cx, cy) = self.cells();
        let gx = (x / self.cell).clamp(0.0, cx as f32);
        let gy = (y / self.cell).clamp(0.0, cy as f32);
        let i = (gx.floor() as usize).min(cx - 1);
        let j = (gy.floor() as usize).min(cy - 1);
        (i, j, gx - i as f32, gy - j as f32)
    }

    /// The four corner heights of cell (i, j): (h00, h10, h01, h11).
    pub fn corners(&self, i: usize, j: usize) -> (f32, f32, f32, f32) {
        let k = j * self.nx + i;
        (
            self.heights[k],
            self.heights[k + 1],
            self.heights[k + self.nx],
            self.heights[k + self.nx + 1],
        )
    }

    /// Bilinear height at (x, y), clamped to the field's border.
    pub fn height(&self, x: f32, y: f32) -> f32 {
        let (i, j, u, v) = self.locate(x, y);
        let (h00, h10, h01, h11) = self.corners(i, j);
        let a = h00 + (h10 - h00) * u;
        let b = h01 + (h11 - h01) * u;
        a + (b - a) * v
    }

    /// Gradient (dh/dx, dh/dy) of the bilinear surface at (x, y).
    pub fn gradient(&self, x: f32, y: f32) -> (f32, f32) {
        let (i, j, u, v) = self.locate(x, y);
        let (h00, h10, h01, h11) = self.corners(i, j);
        let dhdu = (h10 - h00) * (1.0 - v) + (h11 - h01) * v;
        let dhdv = (h01 - h00) * (1.0 - u) + (h11 - h10) * u;
        (dhdu / self.cell, dhdv / self.cell)
    }

    /// Exact upward unit normal of the bilinear surface at (x, y).
    pub fn normal(&self, x: f32, y: f32) -> [f32; 3] {
        let (gx, gy) = self.gradient(x, y);
        let len = (gx * gx + gy * gy + 1.0).sqrt();
        [-gx / len, -gy / len, 1.0 / len]
    }

    /// Lowest and highest vertex heights.
    pub fn range(&self) -> (f32, f32) {
        self.heights
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &h| {
                (lo.min(h), hi.max(h))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_reproduces_a_plane_and_its_normal() {
        let f = HeightField::from_fn(30, 20, 0.1, |x, y| 0.3 * x - 0.2 * y + 1.0);
        for &(x, y) in &[(0.05, 0.05), (1.234, 0.987), (2.9, 1.9)] {
            let h = f.height(x, y);
            assert!((h - (0.3 * x - 0.2 * y + 1.0)).abs() < 1e-5);
            let n = f.normal(x, y);
            let len = (0.09f32 + 0.04 + 1.0).sqrt();
            assert!((n[0] + 0.3 / len).abs() < 1e-5);
            assert!((n[1] - 0.2 / len).abs() < 1e-5);
            assert!((n[2] - 1.0 / len).abs() < 1e-5);
        }
    }

    #[test]
    fn normal_matches_finite_differences_on_a_curved_field() {
        let f = HeightField::from_fn(40, 40, 0.1, |x, y| (x * 1.3).sin() * (y * 0.7).cos());
        // Inside a cell the bilinear surface is smooth, so central differences converge.
        let (x, y, e) = (1.234, 2.345, 1e-3);
        let dx = (f.height(x + e, y) - f.height(x - e, y)) / (2.0 * e);
        let dy = (f.height(x, y + e) - f.height(x, y - e)) / (2.0 * e);
        let (gx, gy) = f.gradient(x, y);
        assert!((gx - dx).abs() < 2e-3, "{gx} vs {dx}");
        assert!((gy - dy).abs() < 2e-3, "{gy} vs {dy}");
    }
}
