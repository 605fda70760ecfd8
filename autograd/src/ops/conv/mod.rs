//! conv2d in NCHW with PyTorch's weight layout `(C_out, C_in/groups, kh, kw)`: stride,
//! padding, dilation and groups (depthwise included), gradients for input, weight and bias.

mod direct;
pub mod geometry;
pub mod im2col;
pub mod input_grad;
pub mod kernels;
pub mod pointwise;

pub use geometry::{conv_out_len, conv_transpose_out_len, ConvGeometry};
pub use input_grad::conv_input_grad;
pub use kernels::{channel_sums, conv_forward, conv_forward_and_weight_grad, conv_weight_grad};

use crate::tape::{needs_grad, record};
use crate::{Error, Float, Result, Tensor};

/// Hyper-parameters of `conv2d`, per axis `(height, width)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Conv2dParams {
    pub stride: (usize, usize),
    pub padding: (usize, usize),
    pub dilation: (usize, usize),
    pub groups: usize,
}

impl Default for Conv2dParams {
    fn default() -> Self {
        Conv2dParams {
            stride: (1, 1),
            padding: (0, 0),
            dilation: (1, 1),
            groups: 1,
        }
    }
}

/// The `(B, C, H, W)` of a rank-4 tensor, or an error naming the op.
pub(crate) fn nchw<T: Float>(op: &'static str, t: &Tensor<T>) -> Result<[usize; 4]> {
    <[usize; 4]>::try_from(t.shape()).map_err(|_| Error::RankMismatch {
        op,
        expected: 4,
        shape: t.shape().to_vec(),
    })
}

/// Checks the parts of a conv configuration shared by conv2d and conv_transpose2d.
pub(crate) fn check_hyper(
    op: &'static str,
    stride: (usize, usize),
    dilation: (usize, usize),
    groups: usize,
) -> Result<()> {
    if stride.0 == 0 || stride.1 == 0 || dilation.0 == 0 || dilation.1 == 0 || groups == 0 {
        return Err(Error::invalid(
            op,
            format!(
                "stride {stride:?}, dilation {dilation:?} and groups {groups} must be positive"
            ),
        ));
    }
    Ok(())
}

/// Checks that the bias, if any, has one value per output channel.
pub(crate) fn check_bias<T: Float>(
    op: &'static str,
    bias: Option<&Tensor<T>>,
    c_out: usize,
) -> Result<()> {
    match bias {
        Some(b) if b.shape() != [c_out] => Err(Error::ShapeMismatch {
            op,
            lhs: b.shape().to_vec(),
            rhs: vec![c_out],
        }),
        _ => Ok(()),
    }
}

/// The geometry of `conv2d(x, w, p)`, with every impossible configuration a typed error.
pub fn conv2d_geometry(x: &[usize], w: &[usize], p: Conv2dParams) -> Result<ConvGeometry> {
    const OP: &str = "conv2d";
    let mismatch = || Error::ShapeMismatch {
        op: OP,
        lhs: x.to_vec(),
        rhs: w.to_vec(),
    };
    let (&[b, c_in, h, wd], &[c_out, cin_g, kh, kw]) = (x, w) else {
        return Err(mismatch());
    };
    check_hyper(OP, p.stride, p.dilation, p.groups)?;
    if !c_in.is_multiple_of(p.groups) || !c_out.is_multiple_of(p.groups) {
        return Err(Error::invalid(
            OP,
            format!(
                "groups {} must divide C_in {c_in} and C_out {c_out}",
                p.groups
            ),
        ));
    }
    if cin_g * p.groups != c_in || kh == 0 || kw == 0 {
        return Err(mismatch());
    }
    let too_big = || {
        Error::invalid(
            OP,
            format!(
                "kernel {:?} with dilation {:?} is larger than the input {:?} padded by {:?}",
                (kh, kw),
                p.dilation,
                (h, wd),
                p.padding
            ),
        )
    };
    let ho = conv_out_len(h, kh, p.stride.0, p.padding.0, p.dilation.0).ok_or_else(too_big)?;
    let wo = conv_out_len(wd, kw, p.stride.1, p.padding.1, p.dilation.1).ok_or_else(too_big)?;
    let g = ConvGeometry {
        batch: b,
        c_in,
        c_out,
        groups: p.groups,
        in_hw: (h, wd),
        out_hw: (ho, wo),
        kernel: (kh, kw),
        stride: p.stride,
        padding: p.padding,
        dilation: p.dilation,
    };
    g.check(OP)?;
    Ok(g)
}

impl<T: Float> Tensor<T> {
    /// 2-D convolution of an NCHW input with `weight (C_out, C_in/groups, kh, kw)` and an
    /// optional `bias (C_out)`, as `torch.nn.functional.conv2d`.
    pub fn conv2d(
        &self,
        weight: &Tensor<T>,
        bias: Option<&Tensor<T>>,
        p: Conv2dParams,
    ) -> Result<Tensor<T>> {
        let g = conv2d_geometry(self.shape(), weight.shape(), p)?;
        check_bias("conv2d", bias, g.c_out)?;
        let y = conv_forward(self.data(), weight.data(), bias.map(|b| b.data()), &g);
        let y = Tensor::from_parts(y, vec![g.batch, g.c_out, g.out_hw.0, g.out_hw.1]);
        let mut inputs = vec![self, weight];
        inputs.extend(bias);
        if !needs_grad(&inputs) {
            return Ok(y);
        }
        let (x, w) = (self.detach(), weight.detach());
        record("conv2d", y, &inputs, move |gy, needs| {
            let dx = needs[0].then(|| conv_input_grad(&gy, w.data(), &g));
            let dw = needs[1].then(|| conv_weight_grad(x.data(), &gy, &g));
            let mut grads = vec![dx, dw];
            if needs.len() == 3 {
                grads.push(needs[2].then(|| channel_sums(&gy, g.batch, g.c_out, g.out_plane())));
            }
            grads
        })
    }
}
