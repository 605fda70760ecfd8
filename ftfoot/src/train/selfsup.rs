//! The self-supervised consistency transforms of the reference (section 3, L_ss): a second
//! forward on a flipped or corner-cropped copy of the input, whose `feat` is the target for
//! the matching part of the first forward's `feat`.

use autograd::{Float, Result, Tensor};
use rand::Rng;

use crate::model::MIN_SIDE;

/// Which copy of the input the second forward sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Transform {
    /// Mirrored along the width.
    Flip,
    /// Cut by (rows, cols) at one corner: 0 top-left, 1 top-right, 2 bottom-left, 3 bottom-right.
    Crop {
        corner: u8,
        rows: usize,
        cols: usize,
    },
}

/// The rows and columns the crop cuts: 20 and 40 at 360 x 640, scaled with the input size.
pub fn crop_size(height: usize, width: usize) -> (usize, usize) {
    let scaled =
        |side: usize, cut: f64, at: f64| ((side as f64 * cut / at).round() as usize).max(1);
    (scaled(height, 20.0, 360.0), scaled(width, 40.0, 640.0))
}

/// The smallest input (height, width) whose cropped copy the model still takes.
pub fn min_input_size() -> (usize, usize) {
    let smallest = |cut: &dyn Fn(usize) -> usize| {
        (MIN_SIDE..)
            .find(|&s| s >= MIN_SIDE + cut(s))
            .unwrap_or(usize::MAX)
    };
    (
        smallest(&|s| crop_size(s, s).0),
        smallest(&|s| crop_size(s, s).1),
    )
}

impl Transform {
    /// Draws as the reference does: flip or crop with equal odds, the corner by quartile. The
    /// crop is 20 rows and 40 columns at 360 x 640, scaled with the input size.
    pub fn draw(rng: &mut impl Rng, height: usize, width: usize) -> Transform {
        let kind: u8 = rng.gen_range(1..=2);
        let crop_type: f64 = rng.gen();
        if kind == 1 {
            return Transform::Flip;
        }
        let (rows, cols) = crop_size(height, width);
        Transform::Crop {
            corner: (crop_type * 4.0).floor().min(3.0) as u8,
            rows,
            cols,
        }
    }

    /// The transformed input (B, C, H, W).
    pub fn apply_to_input<T: Float>(&self, x: &Tensor<T>) -> Result<Tensor<T>> {
        match *self {
            Transform::Flip => x.flip(3),
            Transform::Crop { corner, rows, cols } => {
                let (h, w) = (x.shape()[2], x.shape()[3]);
                let (r0, c0) = corner_origin(corner, rows, cols);
                x.narrow(2, r0, h - rows)?.narrow(3, c0, w - cols)
            }
        }
    }

    /// (prediction, target): the first forward's `feat` cut to match, and the second
    /// forward's `feat` brought back to the original orientation.
    pub fn align<T: Float>(
        &self,
        feat: &Tensor<T>,
        feat_ss: &Tensor<T>,
    ) -> Result<(Tensor<T>, Tensor<T>)> {
        match *self {
            Transform::Flip => Ok((feat.clone(), feat_ss.flip(3)?)),
            Transform::Crop { corner, .. } => {
                let (h, w) = (feat.shape()[2], feat.shape()[3]);
                let (hs, ws) = (feat_ss.shape()[2], feat_ss.shape()[3]);
                let r0 = if corner >= 2 { h - hs } else { 0 };
                let c0 = if corner % 2 == 1 { w - ws } else { 0 };
                Ok((feat.narrow(2, r0, hs)?.narrow(3, c0, ws)?, feat_ss.clone()))
            }
        }
    }
}

/// Top-left corner of the kept window: cropping at the top-left keeps the top-left part.
fn corner_origin(corner: u8, rows: usize, cols: usize) -> (usize, usize) {
    let r0 = if corner >= 2 { rows } else { 0 };
    let c0 = if corner % 2 == 1 { cols } else { 0 };
    (r0, c0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn crops_keep_the_named_corner() {
        let x = Tensor::<f64>::arange(0.0, 24.0, 1.0)
            .unwrap()
            .reshape(&[1, 1, 4, 6])
            .unwrap();
        let t = Transform::Crop {
            corner: 3,
            rows: 1,
            cols: 2,
        };
        let y = t.apply_to_input(&x).unwrap();
        assert_eq!(y.shape(), &[1, 1, 3, 4]);
        assert_eq!(y.data()[0], 8.0); // row 1, col 2
        let (p, _) = t.align(&x, &y).unwrap();
        assert_eq!(p.data(), y.data());
    }

    #[test]
    fn flip_is_undone_by_align() {
        let x = Tensor::<f64>::uniform(&[1, 2, 3, 5], -1.0, 1.0, 1);
        let t = Transform::Flip;
        let (p, target) = t.align(&x, &t.apply_to_input(&x).unwrap()).unwrap();
        assert_eq!(p.data(), target.data());
    }

    #[test]
    fn both_kinds_and_all_corners_are_drawn() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let draws: Vec<Transform> = (0..200)
            .map(|_| Transform::draw(&mut rng, 360, 640))
            .collect();
        assert!(draws.contains(&Transform::Flip));
        for c in 0..4 {
            assert!(draws.contains(&Transform::Crop {
                corner: c,
                rows: 20,
                cols: 40
            }));
        }
    }
}
