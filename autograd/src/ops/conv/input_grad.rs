//! The input gradient of a conv, `dx = conv^T(dy, w)`, which is also the transposed-conv forward:
//! - at stride 1 it is itself a forward conv, of `dy` with the weights transposed (C_in <-> C_out
//!   per group) and flipped spatially, padded by `d*(k-1) - p`: im2col + a GEMM that writes the
//!   rows of `dx` in place, with the column matrix's long side as the GEMM's depth;
//! - otherwise `W^T dy` fills a column matrix that col2im adds back onto the input rows, in two
//!   phases of row bands (bands of output rows scatter into overlapping input rows).

use rayon::prelude::*;

use super::geometry::{conv_out_len, ConvGeometry};
use super::im2col::col2im;
use super::kernels::{bands_per_image, conv_forward, plane_rows, split_bands};
use super::pointwise;
use crate::Float;

/// `dx = conv^T(dy, w)`: the input gradient of `conv_forward`, also the transposed-conv forward.
pub fn conv_input_grad<T: Float>(dy: &[T], w: &[T], g: &ConvGeometry) -> Vec<T> {
    debug_assert_eq!((dy.len(), w.len()), (g.y_len(), g.w_len()));
    if pointwise::is_pointwise(g) {
        return pointwise::input_grad(dy, w, g);
    }
    if let Some(fg) = flipped_geometry(g) {
        return conv_forward(dy, &flipped_weights(w, g), None, &fg);
    }
    scatter_input_grad(dy, w, g)
}

/// The geometry of the forward conv that equals `g`'s input gradient, if there is one: stride 1,
/// `d*(k-1) >= p` on both axes, and an output of exactly the input's size (a transposed conv's
/// output padding makes it one row or column larger).
fn flipped_geometry(g: &ConvGeometry) -> Option<ConvGeometry> {
    if g.stride != (1, 1) {
        return None;
    }
    let pad = |k: usize, d: usize, p: usize| (d * (k - 1)).checked_sub(p);
    let padding = (
        pad(g.kernel.0, g.dilation.0, g.padding.0)?,
        pad(g.kernel.1, g.dilation.1, g.padding.1)?,
    );
    let fits = conv_out_len(g.out_hw.0, g.kernel.0, 1, padding.0, g.dilation.0) == Some(g.in_hw.0)
        && conv_out_len(g.out_hw.1, g.kernel.1, 1, padding.1, g.dilation.1) == Some(g.in_hw.1);
    fits.then_some(ConvGeometry {
        c_in: g.c_out,
        c_out: g.c_in,
        in_hw: g.out_hw,
        out_hw: g.in_hw,
        padding,
        ..*g
    })
}

/// The weights of `flipped_geometry`: `w'[grp, ci, co, kh-1-ki, kw-1-kj] = w[grp, co, ci, ki, kj]`,
/// in the `(C_in, C_out/g, kh, kw)` layout.
fn flipped_weights<T: Float>(w: &[T], g: &ConvGeometry) -> Vec<T> {
    let taps = g.kernel.0 * g.kernel.1;
    let (cin_g, cout_g) = (g.cin_g(), g.cout_g());
    let mut out = vec![T::ZERO; w.len()];
    for grp in 0..g.groups {
        for co in 0..cout_g {
            for ci in 0..cin_g {
                let src = &w[((grp * cout_g + co) * cin_g + ci) * taps..][..taps];
                let dst = &mut out[((grp * cin_g + ci) * cout_g + co) * taps..][..taps];
                // Flipping both axes reverses the row-major tap order.
                dst.iter_mut()
                    .zip(src.iter().rev())
                    .for_each(|(d, s)| *d = *s);
            }
        }
    }
    out
}

/// `dx = W^T dy` scattered back by col2im: the general path (any stride).
fn scatter_input_grad<T: Float>(dy: &[T], w: &[T], g: &ConvGeometry) -> Vec<T> {
    let mut dx = vec![T::ZERO; g.x_len()];
    let (wi, wo) = (g.in_hw.1, g.out_hw.1);
    let (kk, cin_g, cout_g) = (g.col_rows(), g.cin_g(), g.cout_g());
    // Bands of output rows scatter into overlapping input rows, so bands run in two phases
    // (even, then odd bands); this many rows make bands two apart disjoint.
    let reach = g.dilation.0 * (g.kernel.0 - 1) + 1;
    let min_rows = reach.div_ceil(g.stride.0);
    let rows = g.out_hw.0.div_ceil(bands_per_image(g)).max(min_rows);
    let chunk = g.chunk_rows().min(rows);
    let tasks = g.row_tasks(rows);
    for phase in 0..2 {
        let mine: Vec<(usize, usize, usize)> = tasks
            .iter()
            .copied()
            .filter(|&(_, r0, _)| (r0 / rows) % 2 == phase)
            .collect();
        let in_bands: Vec<(usize, usize, usize)> = mine
            .iter()
            .map(|&(b, r0, r1)| {
                let (lo, hi) = g.input_rows(r0, r1);
                (b, lo, hi)
            })
            .collect();
        let outs = split_bands(&mut dx, g.in_plane(), g.c_in, wi, &in_bands);
        outs.into_par_iter()
            .zip(&mine)
            .zip(&in_bands)
            .for_each_init(
                Vec::new,
                |dcol, ((mut slices, &(b, r0, r1)), &(_, band_lo, _))| {
                    for c0 in (r0..r1).step_by(chunk) {
                        let c1 = (c0 + chunk).min(r1);
                        let n = (c1 - c0) * wo;
                        dcol.resize(kk * n, T::ZERO);
                        for grp in 0..g.groups {
                            let first = (b * g.c_out + grp * cout_g) * g.out_plane() + c0 * wo;
                            let dyg = plane_rows(dy, g.out_plane(), cout_g, (first, n));
                            let wg = faer::MatRef::from_row_major_slice(
                                &w[grp * cout_g * kk..(grp + 1) * cout_g * kk],
                                cout_g,
                                kk,
                            );
                            let dst =
                                faer::MatMut::from_row_major_slice_mut(&mut dcol[..kk * n], kk, n);
                            T::gemm_view(dst, wg.transpose(), dyg, T::ONE, false, faer::Par::Seq);
                            let planes = &mut slices[grp * cin_g..(grp + 1) * cin_g];
                            col2im(dcol, planes, band_lo, g, (c0, c1));
                        }
                    }
                },
            );
    }
    dx
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::conv::{conv2d_geometry, Conv2dParams};
    use proptest::prelude::*;

    /// A random stride-1 geometry (the kind `flipped_geometry` accepts when the padding allows).
    fn geometry() -> impl Strategy<Value = ConvGeometry> {
        (
            (1usize..3, 1usize..3, 1usize..4, 1usize..4),
            (
                1usize..4,
                1usize..4,
                0usize..3,
                0usize..3,
                1usize..3,
                1usize..3,
            ),
            (4usize..12, 4usize..12),
        )
            .prop_filter_map(
                "kernel larger than the padded input",
                |((batch, groups, cin_g, cout_g), (kh, kw, ph, pw, dh, dw), (h, wd))| {
                    let p = Conv2dParams {
                        padding: (ph, pw),
                        dilation: (dh, dw),
                        groups,
                        ..Conv2dParams::default() // stride 1
                    };
                    let (x, w) = (
                        [batch, cin_g * groups, h, wd],
                        [cout_g * groups, cin_g, kh, kw],
                    );
                    conv2d_geometry(&x, &w, p).ok()
                },
            )
    }

    fn values(len: usize, seed: u64) -> Vec<f64> {
        crate::Tensor::<f64>::uniform(&[len], -0.5, 0.5, seed)
            .data()
            .to_vec()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn the_flipped_conv_equals_the_scatter_path(g in geometry(), seed in 0u64..1000) {
            let (dy, w) = (values(g.y_len(), seed), values(g.w_len(), seed + 1));
            let expected = scatter_input_grad(&dy, &w, &g);
            match flipped_geometry(&g) {
                Some(fg) => {
                    let got = conv_forward(&dy, &flipped_weights(&w, &g), None, &fg);
                    let err = got.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                    prop_assert!(err < 1e-12, "max error {} for {:?}", err, g);
                }
                // Only a padding beyond the dilated kernel's reach has no flipped form.
                None => prop_assert!(g.padding.0 > g.dilation.0 * (g.kernel.0 - 1)
                    || g.padding.1 > g.dilation.1 * (g.kernel.1 - 1)),
            }
        }
    }
}
