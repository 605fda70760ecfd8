//! The square vertex grid every terrain layer lives on: positions and disc iteration.

/// An nx × ny grid of vertices `cell` metres apart (index `j * nx + i`).
pub struct VertexGrid {
    /// Vertices along x.
    pub nx: usize,
    /// Vertices along y.
    pub ny: usize,
    /// Spacing, metres.
    pub cell: f32,
}

impl VertexGrid {
    /// Position (x, y) of vertex `k`, metres.
    pub fn pos(&self, k: usize) -> (f32, f32) {
        (
            (k % self.nx) as f32 * self.cell,
            (k / self.nx) as f32 * self.cell,
        )
    }

    /// Extent of the grid, metres.
    pub fn size(&self) -> (f32, f32) {
        (
            (self.nx - 1) as f32 * self.cell,
            (self.ny - 1) as f32 * self.cell,
        )
    }

    /// Whether (x, y) lies on the grid.
    pub fn contains(&self, x: f32, y: f32) -> bool {
        let (sx, sy) = self.size();
        (0.0..=sx).contains(&x) && (0.0..=sy).contains(&y)
    }

    /// Index of the vertex nearest (x, y), clamped to the grid.
    pub fn nearest(&self, x: f32, y: f32) -> usize {
        let i = ((x / self.cell).round().max(0.0) as usize).min(self.nx - 1);
        let j = ((y / self.cell).round().max(0.0) as usize).min(self.ny - 1);
        j * self.nx + i
    }

    /// Calls `f(k, distance)` for every vertex within `radius` metres of (x, y).
    pub fn disc(&self, x: f32, y: f32, radius: f32, mut f: impl FnMut(usize, f32)) {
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
