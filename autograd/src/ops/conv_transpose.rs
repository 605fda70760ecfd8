//! conv_transpose2d in NCHW with PyTorch's weight layout `(C_in, C_out/groups, kh, kw)`.
//!
//! A transposed conv is the adjoint of the conv2d that maps its output back to its input with
//! the same weight, so it runs on the conv kernels with input and output swapped: forward is the
//! conv input gradient, its input gradient is the conv forward (im2col + GEMM), and its weight
//! gradient shares that im2col.

use crate::ops::conv::{
    channel_sums, check_bias, check_hyper, conv_forward, conv_forward_and_weight_grad,
    conv_input_grad, conv_transpose_out_len, conv_weight_grad, ConvGeometry,
};
use crate::tape::{needs_grad, record};
use crate::{Error, Float, Result, Tensor};

/// Hyper-parameters of `conv_transpose2d`, per axis `(height, width)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvTranspose2dParams {
    pub stride: (usize, usize),
    pub padding: (usize, usize),
    pub output_padding: (usize, usize),
    pub dilation: (usize, usize),
    pub groups: usize,
}

impl Default for ConvTranspose2dParams {
    fn default() -> Self {
        ConvTranspose2dParams {
            stride: (1, 1),
            padding: (0, 0),
            output_padding: (0, 0),
            dilation: (1, 1),
            groups: 1,
        }
    }
}

/// The geometry of the conv2d whose adjoint is `conv_transpose2d(x, w, p)`: its input is the
/// transposed conv's output and its output the transposed conv's input.
pub fn conv_transpose2d_geometry(
    x: &[usize],
    w: &[usize],
    p: ConvTranspose2dParams,
) -> Result<ConvGeometry> {
    const OP: &str = "conv_transpose2d";
    let mismatch = || Error::ShapeMismatch {
        op: OP,
        lhs: x.to_vec(),
        rhs: w.to_vec(),
    };
    let (&[b, c_in, h, wd], &[wc_in, cout_g, kh, kw]) = (x, w) else {
        return Err(mismatch());
    };
    check_hyper(OP, p.stride, p.dilation, p.groups)?;
    if !c_in.is_multiple_of(p.groups) {
        return Err(Error::invalid(
            OP,
            format!("groups {} must divide C_in {c_in}", p.groups),
        ));
    }
    if wc_in != c_in || kh == 0 || kw == 0 || cout_g == 0 || h == 0 || wd == 0 {
        return Err(mismatch());
    }
    let (op_h, op_w) = p.output_padding;
    if (op_h >= p.stride.0 && op_h >= p.dilation.0) || (op_w >= p.stride.1 && op_w >= p.dilation.1)
    {
        return Err(Error::invalid(
            OP,
            format!(
                "output_padding {:?} must be smaller than the stride {:?} or the dilation {:?}",
                p.output_padding, p.stride, p.dilation
            ),
        ));
    }
    let empty = || {
        Error::invalid(
            OP,
            format!(
                "input {:?}, kernel {:?}, stride {:?}, padding {:?}, dilation {:?} give an empty output",
                (h, wd),
                (kh, kw),
                p.stride,
                p.padding,
                p.dilation
            ),
        )
    };
    let ho = conv_transpose_out_len(h, kh, p.stride.0, p.padding.0, op_h, p.dilation.0)
        .ok_or_else(empty)?;
    let wo = conv_transpose_out_len(wd, kw, p.stride.1, p.padding.1, op_w, p.dilation.1)
        .ok_or_else(empty)?;
    let g = ConvGeometry {
        batch: b,
        c_in: cout_g * p.groups,
        c_out: c_in,
        groups: p.groups,
        in_hw: (ho, wo),
        out_hw: (h, wd),
        kernel: (kh, kw),
        stride: p.stride,
        padding: p.padding,
        dilation: p.dilation,
    };
    g.check(OP)?;
    Ok(g)
}

/// `y += bias[c]` over every plane of channel `c`.
fn add_channel_bias<T: Float>(y: &mut [T], bias: &[T], plane: usize) {
    for (i, p) in y.chunks_mut(plane).enumerate() {
        let b = bias[i % bias.len()];
        p.iter_mut().for_each(|v| *v += b);
    }
}

impl<T: Float> Tensor<T> {
    /// Transposed 2-D convolution of an NCHW input with `weight (C_in, C_out/groups, kh, kw)`
    /// and an optional `bias (C_out)`, as `torch.nn.functional.conv_transpose2d`.
    pub fn conv_transpose2d(
        &self,
        weight: &Tensor<T>,
        bias: Option<&Tensor<T>>,
        p: ConvTranspose2dParams,
    ) -> Result<Tensor<T>> {
        let g = conv_transpose2d_geometry(self.shape(), weight.shape(), p)?;
        check_bias("conv_transpose2d", bias, g.c_in)?;
        let mut y = conv_input_grad(self.data(), weight.data(), &g);
        if let Some(b) = bias {
            add_channel_bias(&mut y, b.data(), g.in_plane());
        }
        let y = Tensor::from_parts(y, vec![g.batch, g.c_in, g.in_hw.0, g.in_hw.1]);
        let mut inputs = vec![self, weight];
        inputs.extend(bias);
        if !needs_grad(&inputs) {
            return Ok(y);
        }
        let (x, w) = (self.detach(), weight.detach());
        record("conv_transpose2d", y, &inputs, move |gy, needs| {
            // Both gradients read the column matrix of the large `gy`: build it once.
            let (dx, dw) = match (needs[0], needs[1]) {
                (true, true) => {
                    let (dx, dw) = conv_forward_and_weight_grad(&gy, w.data(), x.data(), &g);
                    (Some(dx), Some(dw))
                }
                (dx, dw) => (
                    dx.then(|| conv_forward(&gy, w.data(), None, &g)),
                    dw.then(|| conv_weight_grad(&gy, x.data(), &g)),
                ),
            };
            let mut grads = vec![dx, dw];
            if needs.len() == 3 {
                grads.push(needs[2].then(|| channel_sums(&gy, g.batch, g.c_in, g.in_plane())));
            }
            grads
        })
    }
}
