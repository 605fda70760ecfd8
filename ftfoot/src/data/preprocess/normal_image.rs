//! The dense normal target the model is trained on: per-pixel normals splatted from the
//! sparse estimates, −1 where there is none (reference `sn_image_from_npy`, `resize_sn_image`).

use super::normals::NormalPoint;

/// A (3, H, W) normal image, channel-major, −1 where invalid, plus a (H, W) validity mask.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalImage {
    pub height: usize,
    pub width: usize,
    pub data: Vec<f32>,
    pub valid: Vec<u8>,
}

impl NormalImage {
    pub fn invalid(height: usize, width: usize) -> Self {
        NormalImage {
            height,
            width,
            data: vec![-1.0; 3 * height * width],
            valid: vec![0; height * width],
        }
    }

    /// The normal at a pixel, `None` where invalid.
    pub fn at(&self, row: usize, col: usize) -> Option<[f32; 3]> {
        let i = row * self.width + col;
        let plane = self.height * self.width;
        (self.valid[i] != 0).then(|| [self.data[i], self.data[plane + i], self.data[2 * plane + i]])
    }

    fn set(&mut self, i: usize, normal: [f32; 3]) {
        let plane = self.height * self.width;
        for (c, v) in normal.into_iter().enumerate() {
            self.data[c * plane + i] = v;
        }
        self.valid[i] = 1;
    }

    /// Paints a square of side 2*half+1 around each point with its normal, later points over
    /// earlier ones. As in the reference the last row and column are never painted (its
    /// clipping bound is H-1 / W-1, exclusive).
    pub fn splat(points: &[NormalPoint], height: usize, width: usize, half: usize) -> Self {
        let mut image = NormalImage::invalid(height, width);
        for p in points {
            let (row, col) = (p.row as usize, p.col as usize);
            let r0 = row.saturating_sub(half);
            let r1 = (row + half + 1).min(height.saturating_sub(1));
            let c0 = col.saturating_sub(half);
            let c1 = (col + half + 1).min(width.saturating_sub(1));
            for r in r0..r1 {
                for c in c0..c1 {
                    image.set(r * width + c, p.normal);
                }
            }
        }
        image
    }

    /// The reference's "block" resize: source row h fills output rows
    /// [floor(h*H'/H), floor((h+1)*H'/H)) (columns alike), copying valid pixels only, in
    /// raster order. Downscaling by 3 thus takes source row 3k+2 for output row k.
    pub fn block_resize(&self, height: usize, width: usize) -> Self {
        let mut out = NormalImage::invalid(height, width);
        for h in 0..self.height {
            let (o0, o1) = (h * height / self.height, (h + 1) * height / self.height);
            for w in 0..self.width {
                let Some(normal) = self.at(h, w) else {
                    continue;
                };
                let (p0, p1) = (w * width / self.width, (w + 1) * width / self.width);
                for oh in o0..o1 {
                    for ow in p0..p1 {
                        out.set(oh * width + ow, normal);
                    }
                }
            }
        }
        out
    }

    /// Keeps the bottom `rows` rows (the RELLIS crop).
    pub fn crop_bottom(&self, rows: usize) -> Self {
        assert!(
            rows <= self.height,
            "crop of {rows} rows from {}",
            self.height
        );
        let skip = self.height - rows;
        let plane = self.height * self.width;
        let data = (0..3)
            .flat_map(|c| &self.data[c * plane + skip * self.width..(c + 1) * plane])
            .copied()
            .collect();
        NormalImage {
            height: rows,
            width: self.width,
            data,
            valid: self.valid[skip * self.width..].to_vec(),
        }
    }

    /// Mirrors left-right; `negate_col` also flips the sign of the horizontal (n_col)
    /// component, which a mirror does to a real normal (the reference does not).
    pub fn flip_horizontal(&mut self, negate_col: bool) {
        let (h, w) = (self.height, self.width);
        for plane in self.data.chunks_mut(h * w) {
            for row in plane.chunks_mut(w) {
                row.reverse();
            }
        }
        for row in self.valid.chunks_mut(w) {
            row.reverse();
        }
        if negate_col {
            for (v, &valid) in self.data[h * w..2 * h * w].iter_mut().zip(&self.valid) {
                if valid != 0 {
                    *v = -*v;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(row: u32, col: u32, normal: [f32; 3]) -> NormalPoint {
        NormalPoint { row, col, normal }
    }

    #[test]
    fn splat_paints_a_square_and_skips_the_last_row_and_column() {
        let image = NormalImage::splat(&[point(2, 2, [0.0, 0.6, -0.8])], 5, 5, 2);
        // Rows/cols 0..=3 painted (4 is the excluded last index).
        for r in 0..5 {
            for c in 0..5 {
                assert_eq!(image.at(r, c).is_some(), r < 4 && c < 4, "({r},{c})");
            }
        }
        assert_eq!(image.at(0, 0), Some([0.0, 0.6, -0.8]));
    }

    #[test]
    fn block_resize_by_three_takes_rows_3k_plus_2() {
        let mut src = NormalImage::invalid(6, 6);
        src.set(2 * 6 + 2, [1.0, 0.0, 0.0]);
        src.set(6 + 1, [0.0, 1.0, 0.0]); // row 1 maps to no output row when shrinking by 3
        let out = src.block_resize(2, 2);
        assert_eq!(out.at(0, 0), Some([1.0, 0.0, 0.0]));
        assert_eq!(out.valid.iter().filter(|&&v| v != 0).count(), 1);
    }

    #[test]
    fn flip_mirrors_and_optionally_negates_the_column_component() {
        let mut image = NormalImage::invalid(1, 3);
        image.set(0, [0.1, 0.5, -0.8]);
        let mut reference = image.clone();
        reference.flip_horizontal(false);
        assert_eq!(reference.at(0, 2), Some([0.1, 0.5, -0.8]));
        assert_eq!(reference.at(0, 0), None);
        image.flip_horizontal(true);
        assert_eq!(image.at(0, 2), Some([0.1, -0.5, -0.8]));
        // Invalid pixels stay exactly -1 in every channel.
        assert_eq!(image.data[3], -1.0);
    }

    #[test]
    fn crop_keeps_the_bottom_rows_of_every_channel() {
        let mut image = NormalImage::invalid(3, 1);
        image.set(2, [0.3, 0.4, 0.5]);
        let cropped = image.crop_bottom(1);
        assert_eq!(cropped.at(0, 0), Some([0.3, 0.4, 0.5]));
        assert_eq!(cropped.data.len(), 3);
    }
}
