//! A direct f32 convolution for x86-64 CPUs with AVX-512 (detected at run time), without im2col.
//!
//! Why: for the few-channel layers the column matrix is `kh*kw` times the input, and writing and
//! reading it back costs as much as the GEMM itself. Here each image is copied once into a
//! zero-padded buffer, split by column phase so that a strided conv reads unit-stride rows
//! (padded column `c` lives in phase `c % stride`, at index `c / stride`). A register block of
//! 8 output channels by up to 3 vectors of 16 output pixels along a row accumulates every tap
//! `(ci, ki, kj)`: one load per vector, one broadcast weight per channel, 8 x 3 FMAs.
//! f64 and other CPUs keep the im2col + GEMM path (the tests compare the two).

use rayon::prelude::*;

use super::geometry::ConvGeometry;
use super::im2col::gather_strided;
use crate::Float;

/// Output channels per register block.
const CO: usize = 8;
/// f32 lanes of one AVX-512 vector.
const LANES: usize = 16;
/// Vectors along the output row per register block (8 x 3 accumulators of the 32 registers).
const XV: usize = 3;

/// Whether the running CPU has the kernel's instructions.
pub fn available() -> bool {
    crate::cpu::wide::has_avx512()
}

/// Whether the direct kernel handles `g`: one group (it beat im2col + GEMM on every benched
/// shape, 4 to 128 input channels).
fn suits(g: &ConvGeometry) -> bool {
    g.groups == 1 && available()
}

/// `conv_forward` by the direct kernel when `T` is f32 and `g` suits it, else `None`.
pub fn try_forward<T: Float>(
    x: &[T],
    w: &[T],
    bias: Option<&[T]>,
    g: &ConvGeometry,
) -> Option<Vec<T>> {
    let (x, w) = (T::as_f32(x)?, T::as_f32(w)?);
    if !suits(g) {
        return None;
    }
    let bias = bias.map(|b| T::as_f32(b).expect("bias of the f32 input's type"));
    T::from_f32_vec(forward_f32(x, w, bias, g))
}

/// The input of every image, zero-padded and split by column phase:
/// `data[((b * C_in + ci) * phases + phase) * rows + r) * width + j]`.
struct Padded {
    data: Vec<f32>,
    phases: usize,
    rows: usize,
    width: usize,
}

impl Padded {
    fn new(x: &[f32], g: &ConvGeometry, vectors: usize) -> Padded {
        let (h, wi) = g.in_hw;
        let (ph, pw) = g.padding;
        let phases = g.stride.1;
        let rows = h + 2 * ph;
        // Every vector of the last register block may read its 16 lanes from the farthest tap.
        let reach = (g.kernel.1 - 1) * g.dilation.1 / phases;
        let width = (vectors * LANES + reach).max((wi + 2 * pw).div_ceil(phases));
        let plane = phases * rows * width;
        let len = g.batch * g.c_in * plane;
        let mut data: Vec<f32> = Vec::with_capacity(len);
        // Row by row, each row zeroed just before its values are copied in (while it is in L1),
        // rather than zeroing the whole buffer first.
        data.spare_capacity_mut()[..len]
            .par_chunks_mut(plane)
            .zip(x.par_chunks(g.in_plane()))
            .for_each(|(dst, src)| {
                for (r, out) in dst.chunks_exact_mut(width).enumerate() {
                    out.fill(std::mem::MaybeUninit::new(0.0));
                    // SAFETY: just initialised; `MaybeUninit<f32>` has `f32`'s layout.
                    let out: &mut [f32] = unsafe { &mut *(out as *mut _ as *mut [f32]) };
                    let (phase, pr) = (r / rows, r % rows);
                    let Some(ih) = pr.checked_sub(ph).filter(|&ih| ih < h) else {
                        continue;
                    };
                    let row = &src[ih * wi..(ih + 1) * wi];
                    // Input columns `iw` with `(iw + pw) % phases == phase`, in order.
                    let first = (phase + phases - pw % phases) % phases;
                    if first >= wi {
                        continue;
                    }
                    let start = (first + pw) / phases;
                    let out = &mut out[start..start + (wi - first).div_ceil(phases)];
                    match phases {
                        1 => out.copy_from_slice(row),
                        // A constant stride lets the compiler vectorise the gather.
                        2 => gather_strided::<f32, 2>(out, &row[first..]),
                        _ => {
                            let src = row[first..].iter().step_by(phases);
                            out.iter_mut().zip(src).for_each(|(o, &v)| *o = v);
                        }
                    }
                }
            });
        // SAFETY: the rows cover every plane, and each row was zeroed or written whole.
        unsafe { data.set_len(len) };
        Padded {
            data,
            phases,
            rows,
            width,
        }
    }

    /// Offset of each tap `(ci, ki, kj)` (the weight's order) from the image's start, for output
    /// pixel (0, 0).
    fn tap_offsets(&self, g: &ConvGeometry) -> Vec<usize> {
        let (kh, kw) = g.kernel;
        let mut out = Vec::with_capacity(g.col_rows());
        for ci in 0..g.cin_g() {
            for ki in 0..kh {
                for kj in 0..kw {
                    let c = kj * g.dilation.1;
                    let (phase, j) = (c % self.phases, c / self.phases);
                    let row = ki * g.dilation.0;
                    out.push(((ci * self.phases + phase) * self.rows + row) * self.width + j);
                }
            }
        }
        out
    }
}

/// The weights regrouped per block of `CO` output channels, `[block][tap][CO]` (channels beyond
/// `C_out` are zero), so that one tap's weights are adjacent.
fn pack_weights(w: &[f32], g: &ConvGeometry) -> Vec<f32> {
    let taps = g.col_rows();
    let blocks = g.c_out.div_ceil(CO);
    let mut out = vec![0.0; blocks * taps * CO];
    for (co, wc) in w.chunks_exact(taps).enumerate() {
        let (blk, lane) = (co / CO, co % CO);
        for (t, &v) in wc.iter().enumerate() {
            out[(blk * taps + t) * CO + lane] = v;
        }
    }
    out
}

/// The output buffer shared by the row tasks, each writing its own rows.
#[derive(Clone, Copy)]
struct Out(*mut f32);
// SAFETY: the tasks write disjoint rows (see `forward_f32`).
unsafe impl Send for Out {}
unsafe impl Sync for Out {}

impl Out {
    fn base(&self) -> *mut f32 {
        self.0
    }
}

/// `y = conv(x, w) (+ bias)` for one group. Panics if the CPU lacks AVX-512 (a bug in the
/// caller, which checks `available`).
pub fn forward_f32(x: &[f32], w: &[f32], bias: Option<&[f32]>, g: &ConvGeometry) -> Vec<f32> {
    assert!(
        g.groups == 1 && available(),
        "direct conv called without its requirements"
    );
    let (ho, wo) = g.out_hw;
    let vectors = wo.div_ceil(LANES);
    let padded = Padded::new(x, g, vectors);
    let taps = padded.tap_offsets(g);
    let packed = pack_weights(w, g);
    let mut bias_pk = vec![0.0; g.c_out.div_ceil(CO) * CO];
    if let Some(b) = bias {
        bias_pk[..g.c_out].copy_from_slice(b);
    }
    let len = g.y_len();
    let mut y: Vec<f32> = Vec::with_capacity(len);
    let out = Out(y.as_mut_ptr());
    let image_len = g.c_in * padded.phases * padded.rows * padded.width;
    (0..g.batch * ho).into_par_iter().for_each(|task| {
        let (b, oh) = (task / ho, task % ho);
        let xq = &padded.data[b * image_len..(b + 1) * image_len];
        let row_start = oh * g.stride.0 * padded.width;
        for v0 in (0..vectors).step_by(XV) {
            for blk in 0..g.c_out.div_ceil(CO) {
                let rows = Rows {
                    xq,
                    start: row_start + v0 * LANES,
                    taps: &taps,
                    weights: &packed[blk * taps.len() * CO..(blk + 1) * taps.len() * CO],
                    bias: &bias_pk[blk * CO..(blk + 1) * CO],
                };
                let channels = (g.c_out - blk * CO).min(CO);
                let first = ((b * g.c_out + blk * CO) * ho + oh) * wo + v0 * LANES;
                let pixels = wo - v0 * LANES;
                // SAFETY: row `oh` of image `b` belongs to this task alone; the block writes
                // `channels` planes of `y` from `first`, at most `pixels` values each.
                unsafe {
                    let dst = out.base().add(first);
                    match vectors - v0 {
                        1 => rows.block::<1>(dst, g.out_plane(), channels, pixels),
                        2 => rows.block::<2>(dst, g.out_plane(), channels, pixels),
                        _ => rows.block::<XV>(dst, g.out_plane(), channels, pixels),
                    }
                }
            }
        }
    });
    // SAFETY: every (image, channel, row) was written by its row task, every pixel by a block.
    unsafe { y.set_len(len) };
    y
}

/// What one register block reads: the padded image, where its first tap starts, every tap's
/// offset, and its channels' packed weights and bias.
struct Rows<'a> {
    xq: &'a [f32],
    start: usize,
    taps: &'a [usize],
    weights: &'a [f32],
    bias: &'a [f32],
}

impl Rows<'_> {
    /// Computes `V` vectors of output pixels for `CO` channels and stores the first `channels`
    /// planes (`plane` apart) of at most `pixels` values from `dst`.
    ///
    /// # Safety
    /// The CPU must have AVX-512F; `dst` must be valid for those writes.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn block<const V: usize>(
        &self,
        dst: *mut f32,
        plane: usize,
        channels: usize,
        pixels: usize,
    ) {
        use std::arch::x86_64::*;
        let mut acc = [[_mm512_setzero_ps(); V]; CO];
        for (co, a) in acc.iter_mut().enumerate() {
            *a = [_mm512_set1_ps(self.bias[co]); V];
        }
        let needed = self.start + self.taps.last().copied().unwrap_or(0) + V * LANES;
        assert!(needed <= self.xq.len(), "padded input too small: a bug");
        assert_eq!(self.weights.len(), self.taps.len() * CO);
        let base = self.xq.as_ptr().add(self.start);
        for (&off, wt) in self.taps.iter().zip(self.weights.chunks_exact(CO)) {
            let p = base.add(off);
            let mut xs = [_mm512_setzero_ps(); V];
            for (v, xv) in xs.iter_mut().enumerate() {
                *xv = _mm512_loadu_ps(p.add(v * LANES));
            }
            for (a, &wv) in acc.iter_mut().zip(wt) {
                let wv = _mm512_set1_ps(wv);
                for (a, &xv) in a.iter_mut().zip(&xs) {
                    *a = _mm512_fmadd_ps(xv, wv, *a);
                }
            }
        }
        for (co, a) in acc.iter().enumerate().take(channels) {
            for (v, &av) in a.iter().enumerate() {
                let p = dst.add(co * plane + v * LANES);
                let left = pixels.saturating_sub(v * LANES);
                if left >= LANES {
                    _mm512_storeu_ps(p, av);
                } else if left > 0 {
                    _mm512_mask_storeu_ps(p, ((1u32 << left) - 1) as u16, av);
                }
            }
        }
    }

    #[cfg(not(target_arch = "x86_64"))]
    unsafe fn block<const V: usize>(&self, _: *mut f32, _: usize, _: usize, _: usize) {
        unreachable!("`available` is false off x86-64")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::conv::{conv2d_geometry, conv_forward, Conv2dParams};
    use proptest::prelude::*;

    /// One-group geometries with every stride, dilation and padding the kernel must handle,
    /// channel counts that are not multiples of its block and rows that end mid-vector.
    fn geometry() -> impl Strategy<Value = ConvGeometry> {
        (
            (1usize..3, 1usize..12, 1usize..20),
            (1usize..6, 1usize..6, 0usize..3, 0usize..3),
            (1usize..3, 1usize..3, 1usize..4, 1usize..4),
            (3usize..14, 3usize..70),
        )
            .prop_filter_map(
                "kernel larger than the padded input",
                |((batch, c_in, c_out), (kh, kw, ph, pw), (dh, dw, sh, sw), (h, wd))| {
                    let p = Conv2dParams {
                        stride: (sh, sw),
                        padding: (ph, pw),
                        dilation: (dh, dw),
                        ..Conv2dParams::default() // one group
                    };
                    conv2d_geometry(&[batch, c_in, h, wd], &[c_out, c_in, kh, kw], p).ok()
                },
            )
    }

    fn values(len: usize, seed: u64) -> Vec<f32> {
        crate::Tensor::<f32>::uniform(&[len], -0.5, 0.5, seed)
            .data()
            .to_vec()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn the_direct_kernel_equals_the_f64_gemm_path(g in geometry(), seed in 0u64..1000, with_bias: bool) {
            if !available() {
                // No AVX-512 on this CPU: the kernel never runs, conv_forward uses im2col + GEMM.
                return Ok(());
            }
            let (x, w, b) = (values(g.x_len(), seed), values(g.w_len(), seed + 1), values(g.c_out, seed + 2));
            let bias = with_bias.then_some(&b[..]);
            let got = forward_f32(&x, &w, bias, &g);
            let wide = |v: &[f32]| v.iter().map(|&v| f64::from(v)).collect::<Vec<f64>>();
            let (xd, wd, bd) = (wide(&x), wide(&w), wide(&b));
            let expected = conv_forward(&xd, &wd, with_bias.then_some(&bd[..]), &g);
            prop_assert_eq!(got.len(), expected.len());
            let err = got.iter().zip(&expected).map(|(a, b)| (f64::from(*a) - b).abs()).fold(0.0, f64::max);
            prop_assert!(err < 1e-4, "max error {} for {:?}", err, g);
        }
    }
}
