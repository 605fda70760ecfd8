//! Spatial resizing of NCHW planes with PyTorch's source-index rules
//! (`torch.nn.functional.interpolate`): `nearest`, and `bilinear` with `align_corners` true
//! or false. Both are separable, so each axis gets a table of source taps.

use rayon::prelude::*;

use crate::ops::conv::nchw;
use crate::tape::record;
use crate::{Error, Float, Result, Tensor};

/// Up to two source indices and weights per output index along one axis.
#[derive(Clone, Copy, Debug)]
struct Tap {
    i0: usize,
    i1: usize,
    w0: f64,
    w1: f64,
}

/// PyTorch's `nearest` source index (`nearest_idx`, computed in f32 as it does).
fn nearest_taps(input: usize, output: usize) -> Vec<Tap> {
    (0..output)
        .map(|o| {
            let i = if output == input {
                o
            } else if output == 2 * input {
                o / 2
            } else {
                let scale = input as f32 / output as f32;
                ((o as f32 * scale).floor() as usize).min(input - 1)
            };
            Tap {
                i0: i,
                i1: i,
                w0: 1.0,
                w1: 0.0,
            }
        })
        .collect()
}

/// PyTorch's linear source taps (`area_pixel_compute_source_index`).
fn linear_taps(input: usize, output: usize, align_corners: bool) -> Vec<Tap> {
    let scale = if align_corners {
        if output > 1 {
            (input - 1) as f64 / (output - 1) as f64
        } else {
            0.0
        }
    } else {
        input as f64 / output as f64
    };
    (0..output)
        .map(|o| {
            let src = if align_corners {
                scale * o as f64
            } else {
                (scale * (o as f64 + 0.5) - 0.5).max(0.0)
            };
            let i0 = (src.floor() as usize).min(input - 1);
            let i1 = (i0 + 1).min(input - 1);
            let w1 = (src - i0 as f64).clamp(0.0, 1.0);
            Tap {
                i0,
                i1,
                w0: 1.0 - w1,
                w1,
            }
        })
        .collect()
}

/// One plane resized through the row and column tap tables.
fn resize_plane<T: Float>(y: &mut [T], x: &[T], wi: usize, rows: &[Tap], cols: &[Tap]) {
    for (yr, r) in y.chunks_exact_mut(cols.len()).zip(rows) {
        let (a, b) = (
            &x[r.i0 * wi..(r.i0 + 1) * wi],
            &x[r.i1 * wi..(r.i1 + 1) * wi],
        );
        let (ra, rb) = (T::from_f64(r.w0), T::from_f64(r.w1));
        for (o, c) in yr.iter_mut().zip(cols) {
            let (ca, cb) = (T::from_f64(c.w0), T::from_f64(c.w1));
            *o = ra * (ca * a[c.i0] + cb * a[c.i1]) + rb * (ca * b[c.i0] + cb * b[c.i1]);
        }
    }
}

/// The adjoint of `resize_plane`: every output gradient scattered back onto its four taps.
fn resize_plane_backward<T: Float>(dx: &mut [T], dy: &[T], wi: usize, rows: &[Tap], cols: &[Tap]) {
    for (gr, r) in dy.chunks_exact(cols.len()).zip(rows) {
        let (ra, rb) = (T::from_f64(r.w0), T::from_f64(r.w1));
        for (g, c) in gr.iter().zip(cols) {
            let (ca, cb) = (T::from_f64(c.w0), T::from_f64(c.w1));
            dx[r.i0 * wi + c.i0] += *g * ra * ca;
            dx[r.i0 * wi + c.i1] += *g * ra * cb;
            dx[r.i1 * wi + c.i0] += *g * rb * ca;
            dx[r.i1 * wi + c.i1] += *g * rb * cb;
        }
    }
}

impl<T: Float> Tensor<T> {
    fn resize_with(
        &self,
        op: &'static str,
        (ho, wo): (usize, usize),
        taps: impl Fn(usize, usize) -> Vec<Tap>,
    ) -> Result<Tensor<T>> {
        let [b, c, hi, wi] = nchw(op, self)?;
        if hi == 0 || wi == 0 {
            return Err(Error::InvalidShape {
                op,
                expected: "non-empty planes",
                shape: self.shape().to_vec(),
            });
        }
        if ho == 0 || wo == 0 {
            return Err(Error::invalid(
                op,
                format!("cannot resize to the empty size {:?}", (ho, wo)),
            ));
        }
        let (rows, cols) = (taps(hi, ho), taps(wi, wo));
        let mut y = vec![T::ZERO; b * c * ho * wo];
        y.par_chunks_mut(ho * wo)
            .zip(self.data().par_chunks(hi * wi))
            .for_each(|(y, x)| resize_plane(y, x, wi, &rows, &cols));
        let y = Tensor::from_parts(y, vec![b, c, ho, wo]);
        record(op, y, &[self], move |dy, _| {
            let mut dx = vec![T::ZERO; b * c * hi * wi];
            dx.par_chunks_mut(hi * wi)
                .zip(dy.par_chunks(ho * wo))
                .for_each(|(dx, dy)| resize_plane_backward(dx, dy, wi, &rows, &cols));
            vec![Some(dx)]
        })
    }

    /// Nearest-neighbour resize to `(h, w)`, as `interpolate(mode="nearest")`.
    pub fn resize_nearest(&self, size: (usize, usize)) -> Result<Tensor<T>> {
        self.resize_with("resize_nearest", size, nearest_taps)
    }

    /// Bilinear resize to `(h, w)`, as `interpolate(mode="bilinear", align_corners=...)`.
    pub fn resize_bilinear(&self, size: (usize, usize), align_corners: bool) -> Result<Tensor<T>> {
        self.resize_with("resize_bilinear", size, |i, o| {
            linear_taps(i, o, align_corners)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taps_follow_pytorch_index_rules() {
        // align_corners=false, 2 -> 4: sources -0.25 (clamped to 0), 0.25, 0.75, 1.25; the last
        // one's second tap is clamped onto the last pixel.
        let t = linear_taps(2, 4, false);
        let got: Vec<(usize, usize, f64)> = t.iter().map(|t| (t.i0, t.i1, t.w1)).collect();
        assert_eq!(
            got,
            vec![(0, 1, 0.0), (0, 1, 0.25), (0, 1, 0.75), (1, 1, 0.25)]
        );
        // align_corners=true, 3 -> 5: sources 0, 0.5, 1, 1.5, 2.
        let t = linear_taps(3, 5, true);
        let got: Vec<(usize, f64)> = t.iter().map(|t| (t.i0, t.w1)).collect();
        assert_eq!(got, vec![(0, 0.0), (0, 0.5), (1, 0.0), (1, 0.5), (2, 0.0)]);
        // nearest 3 -> 5: floor(o * 0.6) = 0, 0, 1, 1, 2.
        let t: Vec<usize> = nearest_taps(3, 5).iter().map(|t| t.i0).collect();
        assert_eq!(t, vec![0, 0, 1, 1, 2]);
    }
}
