//! The shape of one convolution, always seen in the conv2d direction: `x (B, C_in, H_in, W_in)`
//! is convolved with `w (C_out, C_in/groups, kh, kw)` into `y (B, C_out, H_out, W_out)`.
//! A transposed convolution is the adjoint of such a conv, so it reuses the same geometry with
//! its input and output swapped.

use crate::{Error, Result};

/// Elements of one im2col chunk (`C_in/groups * kh * kw` rows by some output pixels): about
/// 512 KiB of f32, so a chunk and the weights stay in the 2 MiB L2 while the GEMM runs.
const COL_BUDGET: usize = 1 << 17;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvGeometry {
    pub batch: usize,
    pub c_in: usize,
    pub c_out: usize,
    pub groups: usize,
    pub in_hw: (usize, usize),
    pub out_hw: (usize, usize),
    pub kernel: (usize, usize),
    pub stride: (usize, usize),
    pub padding: (usize, usize),
    pub dilation: (usize, usize),
}

/// PyTorch's conv output size along one axis, or `None` when the dilated kernel does not fit
/// in the padded input.
pub fn conv_out_len(len: usize, k: usize, s: usize, p: usize, d: usize) -> Option<usize> {
    let span = d * (k - 1) + 1;
    (len + 2 * p >= span).then(|| (len + 2 * p - span) / s + 1)
}

/// PyTorch's transposed-conv output size along one axis, `None` when it would be empty.
pub fn conv_transpose_out_len(
    len: usize,
    k: usize,
    s: usize,
    p: usize,
    op: usize,
    d: usize,
) -> Option<usize> {
    let full = (len - 1) * s + d * (k - 1) + op + 1;
    (full > 2 * p).then(|| full - 2 * p)
}

impl ConvGeometry {
    pub fn cin_g(&self) -> usize {
        self.c_in / self.groups
    }

    pub fn cout_g(&self) -> usize {
        self.c_out / self.groups
    }

    /// Rows of the im2col matrix of one group: `C_in/groups * kh * kw`.
    pub fn col_rows(&self) -> usize {
        self.cin_g() * self.kernel.0 * self.kernel.1
    }

    pub fn in_plane(&self) -> usize {
        self.in_hw.0 * self.in_hw.1
    }

    pub fn out_plane(&self) -> usize {
        self.out_hw.0 * self.out_hw.1
    }

    pub fn x_len(&self) -> usize {
        self.batch * self.c_in * self.in_plane()
    }

    pub fn y_len(&self) -> usize {
        self.batch * self.c_out * self.out_plane()
    }

    pub fn w_len(&self) -> usize {
        self.c_out * self.col_rows()
    }

    /// Multiply-adds of the forward pass (each counts as 2 FLOP).
    pub fn flops(&self) -> f64 {
        2.0 * (self.y_len() * self.col_rows()) as f64
    }

    /// Output rows per im2col chunk, so that a chunk stays within `COL_BUDGET` elements.
    pub fn chunk_rows(&self) -> usize {
        let per_row = (self.col_rows() * self.out_hw.1).max(1);
        (COL_BUDGET / per_row).clamp(1, self.out_hw.0.max(1))
    }

    /// Output rows `[r0, r1)` of image `b`, cut into chunks of `rows` rows.
    pub fn row_tasks(&self, rows: usize) -> Vec<(usize, usize, usize)> {
        let ho = self.out_hw.0;
        (0..self.batch)
            .flat_map(|b| {
                (0..ho)
                    .step_by(rows)
                    .map(move |r0| (b, r0, (r0 + rows).min(ho)))
            })
            .collect()
    }

    /// Input rows `[lo, hi)` touched by the output rows `[r0, r1)` (clipped to the image).
    pub fn input_rows(&self, r0: usize, r1: usize) -> (usize, usize) {
        let (s, p, d, k) = (
            self.stride.0,
            self.padding.0,
            self.dilation.0,
            self.kernel.0,
        );
        let lo = (r0 * s).saturating_sub(p);
        let hi = ((r1 - 1) * s + d * (k - 1) + 1).saturating_sub(p);
        (
            lo.min(self.in_hw.0),
            hi.min(self.in_hw.0).max(lo.min(self.in_hw.0)),
        )
    }

    /// Rejects zero strides, dilations or kernels and channel counts the groups do not divide
    /// (a bug in the caller's validation, reported rather than computed on).
    pub fn check(&self, op: &'static str) -> Result<()> {
        let fits = self.stride.0 > 0
            && self.stride.1 > 0
            && self.dilation.0 > 0
            && self.dilation.1 > 0
            && self.kernel.0 > 0
            && self.kernel.1 > 0
            && self.groups > 0
            && self.c_in.is_multiple_of(self.groups)
            && self.c_out.is_multiple_of(self.groups);
        if fits {
            Ok(())
        } else {
            Err(Error::invalid(
                op,
                format!("invalid configuration {self:?}"),
            ))
        }
    }
}
