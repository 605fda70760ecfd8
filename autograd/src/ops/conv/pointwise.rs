//! 1x1 convolutions with stride 1 and no padding are one matrix product per image and group,
//! `y_bg (C_out/g x HW) = W_g (C_out/g x C_in/g) x_bg (C_in/g x HW)`: the input already is the
//! column matrix, so these skip im2col and col2im and hand faer the whole product.

use super::geometry::ConvGeometry;
use crate::kernels::parallel::gemm_par;
use crate::Float;

/// Whether `g` is a pointwise conv that these kernels handle (the size check excludes the
/// transposed conv's output padding, which makes the output larger).
pub fn is_pointwise(g: &ConvGeometry) -> bool {
    g.kernel == (1, 1) && g.stride == (1, 1) && g.padding == (0, 0) && g.in_hw == g.out_hw
}

/// `y = conv(x, w) (+ bias)`.
pub fn forward<T: Float>(x: &[T], w: &[T], bias: Option<&[T]>, g: &ConvGeometry) -> Vec<T> {
    let (hw, ci, co) = (g.out_plane(), g.cin_g(), g.cout_g());
    let mut y = vec![T::ZERO; g.y_len()];
    for (b, yb) in y.chunks_mut(g.c_out * hw).enumerate() {
        for grp in 0..g.groups {
            let yg = &mut yb[grp * co * hw..(grp + 1) * co * hw];
            if let Some(bias) = bias {
                for (row, &bv) in yg.chunks_mut(hw).zip(&bias[grp * co..(grp + 1) * co]) {
                    row.fill(bv);
                }
            }
            let xg = &x[(b * g.c_in + grp * ci) * hw..][..ci * hw];
            let wg = &w[grp * co * ci..(grp + 1) * co * ci];
            let par = gemm_par(co * ci * hw);
            T::gemm(yg, wg, false, xg, false, (co, ci, hw), T::ONE, true, par);
        }
    }
    y
}

/// `dx = w^T dy`, per image and group.
pub fn input_grad<T: Float>(dy: &[T], w: &[T], g: &ConvGeometry) -> Vec<T> {
    let (hw, ci, co) = (g.out_plane(), g.cin_g(), g.cout_g());
    let mut dx = vec![T::ZERO; g.x_len()];
    for (b, dxb) in dx.chunks_mut(g.c_in * hw).enumerate() {
        for grp in 0..g.groups {
            let dxg = &mut dxb[grp * ci * hw..(grp + 1) * ci * hw];
            let dyg = &dy[(b * g.c_out + grp * co) * hw..][..co * hw];
            let wg = &w[grp * co * ci..(grp + 1) * co * ci];
            let par = gemm_par(ci * co * hw);
            T::gemm(dxg, wg, true, dyg, false, (ci, co, hw), T::ONE, false, par);
        }
    }
    dx
}

/// `dW = sum over the batch of dy x^T`.
pub fn weight_grad<T: Float>(x: &[T], dy: &[T], g: &ConvGeometry) -> Vec<T> {
    let (hw, ci, co) = (g.out_plane(), g.cin_g(), g.cout_g());
    let mut dw = vec![T::ZERO; g.w_len()];
    for b in 0..g.batch {
        for grp in 0..g.groups {
            let dwg = &mut dw[grp * co * ci..(grp + 1) * co * ci];
            let dyg = &dy[(b * g.c_out + grp * co) * hw..][..co * hw];
            let xg = &x[(b * g.c_in + grp * ci) * hw..][..ci * hw];
            let par = gemm_par(co * hw * ci);
            T::gemm(dwg, dyg, false, xg, true, (co, hw, ci), T::ONE, true, par);
        }
    }
    dw
}
