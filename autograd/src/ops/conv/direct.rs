//! A direct f32 convolution for x86-64 CPUs with AVX-512 or AVX2 + FMA, without im2col.
//!
//! Why: for the few-channel layers the column matrix is `kh*kw` times the input, and writing and
//! reading it back costs as much as the GEMM itself. Here each task, a band of output rows,
//! copies the input rows it reads into a zero-padded buffer that stays in L2, split by column
//! phase so that a strided conv reads unit-stride rows (padded column `c` lives in phase
//! `c % stride`, at index `c / stride`). A register block of `co` output channels by up to `xv`
//! vectors of output pixels along a row accumulates every tap `(ci, ki, kj)`: one load per
//! vector, one broadcast weight per channel, `co * xv` FMAs.
//!
//! The setup (padded copy, tap offsets, packed weights, the split into row bands) is shared; only
//! the block differs per instruction set (`Isa`, run-time detection under `FOOTPRINTS_MAX_ISA`):
//! - AVX-512 (32 zmm registers): 8 channels x 3 vectors of 16 pixels, 24 accumulators;
//! - AVX2 (16 ymm registers): 4 channels x 3 vectors of 8 pixels, 12 accumulators + 3 inputs + 1
//!   weight; for convs to 1-2 and 3 channels, 2 x 5 and 3 x 3.
//!
//! f64, grouped convs, other CPUs and, on AVX2, the deep convs (`AVX2_MAX_TAPS`) keep the
//! im2col + GEMM path (the tests compare both blocks with it).

use rayon::prelude::*;

use super::geometry::ConvGeometry;
use super::im2col::gather_strided;
use super::kernels::bands_per_image;
use crate::cpu::isa;
use crate::Float;

/// The instruction set of the register block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    Avx512,
    Avx2,
}

/// A register block: `co` output channels by up to `xv` vectors of `lanes` output pixels.
/// With `no_single`, a row whose blocks would end in a single vector ends in two blocks of
/// `ceil(xv / 2)` and `xv + 1 - ceil(xv / 2)` vectors instead.
#[derive(Clone, Copy, Debug)]
struct Shape {
    co: usize,
    lanes: usize,
    xv: usize,
    no_single: bool,
}

impl Shape {
    /// The register blocks of a row of `vectors` vectors: `(first vector, vectors)`.
    fn row_blocks(self, vectors: usize) -> Vec<(usize, usize)> {
        let mut out: Vec<(usize, usize)> = (0..vectors)
            .step_by(self.xv)
            .map(|v0| (v0, (vectors - v0).min(self.xv)))
            .collect();
        if self.no_single && out.len() >= 2 && out[out.len() - 1].1 == 1 {
            let v0 = out[out.len() - 2].0;
            let half = self.xv.div_ceil(2);
            out.truncate(out.len() - 2);
            out.extend([(v0, half), (v0 + half, self.xv + 1 - half)]);
        }
        out
    }
}

/// 8 x 3 accumulators of the 32 zmm registers (measured best in the first AVX-512 version).
const AVX512: Shape = Shape {
    co: 8,
    lanes: 16,
    xv: 3,
    // A single vector still has 8 accumulators; 2 + 2 measured no faster.
    no_single: false,
};
/// 4 x 3 accumulators, 3 inputs and 1 broadcast weight: the 16 ymm registers. 4 channels divide
/// the model's channel counts (8 to 128), so no block computes unused channels.
const AVX2: Shape = Shape {
    co: 4,
    lanes: 8,
    xv: 3,
    // A single vector would have 4 accumulators, too few to hide the FMA latency, and 5 loads
    // per 4 FMAs: 3 + 1 becomes 2 + 2.
    no_single: true,
};
/// For convs to 1 or 2 channels (the model's heads), where the 4-channel block computes half
/// its FMAs for nothing: 2 x 5 accumulators, 5 inputs and 1 weight.
const AVX2_TWO: Shape = Shape {
    co: 2,
    lanes: 8,
    xv: 5,
    no_single: true,
};
/// For convs to 3 channels (the surface-normal head): 3 x 3 accumulators.
const AVX2_THREE: Shape = Shape {
    co: 3,
    lanes: 8,
    xv: 3,
    no_single: true,
};

impl Isa {
    /// The block for convs to `c_out` channels.
    fn shape(self, c_out: usize) -> Shape {
        match (self, c_out) {
            (Isa::Avx512, _) => AVX512,
            (Isa::Avx2, ..=2) => AVX2_TWO,
            (Isa::Avx2, 3) => AVX2_THREE,
            (Isa::Avx2, _) => AVX2,
        }
    }

    /// Whether the CPU has the block's instructions (whatever the cap).
    pub fn on_cpu(self) -> bool {
        match self {
            Isa::Avx512 => isa::cpu_has_avx512(),
            Isa::Avx2 => isa::cpu_has_avx2_fma(),
        }
    }
}

/// Taps (`C_in * kh * kw`) up to which the AVX2 block beats im2col + GEMM, measured on a CPU
/// without AVX-512 (the EPYC of benches/README.md, 2026-12-18, 4 alternating rounds): at 576
/// taps (the 64-channel 3x3 convs) the block's forward takes 0.89-0.92x the time of im2col +
/// GEMM, at 1152 (128 channels) 1.07x. (Measured first under `FOOTPRINTS_MAX_ISA=avx2` on an
/// AVX-512 machine, whose uncapped GEMM moved the crossover down to 288.)
const AVX2_MAX_TAPS: usize = 576;

/// The block `conv_forward` uses for `g` on this CPU under the cap, or `None` for im2col + GEMM.
/// One group only; on AVX-512 every one-group conv (it beat im2col + GEMM on every benched
/// shape, 4 to 128 input channels), on AVX2 the shallow ones (`AVX2_MAX_TAPS`) and those to at
/// most 3 channels, whose GEMM has 1-3 rows and streams the whole column matrix for them (the
/// 128->2 head at 45x80: 0.33 ms against 1.0 on the EPYC).
fn pick(g: &ConvGeometry) -> Option<Isa> {
    if g.groups != 1 {
        None
    } else if isa::has_avx512() {
        Some(Isa::Avx512)
    } else if (g.col_rows() <= AVX2_MAX_TAPS || g.c_out <= 3) && Isa::Avx2.on_cpu() {
        Some(Isa::Avx2)
    } else {
        None
    }
}

/// Output pixels per row from which the direct block beats one GEMM on a 1x1 conv. The GEMM
/// path zeroes the output, writes the bias and then accumulates into it (four passes over an
/// output that, for the guide filter layers' 1x1 convs to 144-576 channels, is 4-9 times the
/// input), the block writes it once. Timed in one inference run at 360x640 on the EPYC (beside
/// another tenant's load): 16->144 at 180x320 took 6.1 ms against 15.1, 32->288 at 90x160 4.0
/// against 8.4, 64->576 at 45x80 3.3 against 4.7, 64->64 at 46x80 0.31 against 0.47; on a 1x1
/// image (the global context) the block fills one lane of 8 and the GEMM is 2-4x faster.
const POINTWISE_MIN_WIDTH: usize = 16;

/// Whether `conv_forward` should try the block before the pointwise GEMM for the 1x1 conv `g`.
pub fn beats_pointwise_gemm(g: &ConvGeometry) -> bool {
    g.out_hw.1 >= POINTWISE_MIN_WIDTH
}

/// `conv_forward` by the direct kernel when `T` is f32 and `pick` finds a block for `g`, else
/// `None`.
pub fn try_forward<T: Float>(
    x: &[T],
    w: &[T],
    bias: Option<&[T]>,
    g: &ConvGeometry,
) -> Option<Vec<T>> {
    let (x, w) = (T::as_f32(x)?, T::as_f32(w)?);
    let isa = pick(g)?;
    let bias = bias.map(|b| T::as_f32(b).expect("bias of the f32 input's type"));
    T::from_f32_vec(forward_f32(x, w, bias, g, isa))
}

/// Bytes of padded input a row-band task copies at most: the copy stays in the core's L2 while
/// the band's blocks read it, where a padded copy of the whole image went out to memory and
/// came back (17 of the 200 ms of an inference at 360x640 on the EPYC).
const BAND_BYTES: usize = 192 * 1024;

/// How a task's band of output rows sees the input: zero-padded and split by column phase,
/// `buf[((ci * phases + phase) * rows + r) * width + j]`, where band row `r` is padded input row
/// `oh0 * stride + r` for the band's first output row `oh0`.
struct Layout {
    phases: usize,
    width: usize,
    /// Output rows per band.
    band: usize,
    /// Padded input rows a band of `band` output rows reads.
    rows: usize,
}

impl Layout {
    /// The layout for rows of `vectors` vectors of `lanes` pixels.
    fn new(g: &ConvGeometry, vectors: usize, lanes: usize) -> Layout {
        let phases = g.stride.1;
        // Every vector of the last register block may read all its lanes from the farthest tap.
        let reach = (g.kernel.1 - 1) * g.dilation.1 / phases;
        let width = (vectors * lanes + reach).max((g.in_hw.1 + 2 * g.padding.1).div_ceil(phases));
        let span = |band: usize| (band - 1) * g.stride.0 + (g.kernel.0 - 1) * g.dilation.0 + 1;
        let row_bytes = g.c_in * phases * width * std::mem::size_of::<f32>();
        // Enough bands for every thread to work, then as many rows as fit the budget.
        let spread = g.out_hw.0.div_ceil(bands_per_image(g)).max(1);
        let mut band = 1;
        while band < spread && span(band + 1) * row_bytes <= BAND_BYTES {
            band += 1;
        }
        Layout {
            phases,
            width,
            band,
            rows: span(band),
        }
    }

    /// Offset of each tap `(ci, ki, kj)` (the weight's order) from the band's start, for its
    /// first output row's pixel 0.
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

    /// Copies into `buf` the padded rows that output rows `[oh0, oh0 + count)` of `image` read.
    /// Rows and phases that no tap reads (a 1x1 conv with stride 2 reads a quarter) are
    /// skipped: whatever `buf` held there stays, unread.
    fn fill(&self, buf: &mut Vec<f32>, image: &[f32], g: &ConvGeometry, oh0: usize, count: usize) {
        let (h, wi) = g.in_hw;
        let (ph, pw) = g.padding;
        let (s0, d0, phases) = (g.stride.0, g.dilation.0, self.phases);
        buf.resize(g.c_in * phases * self.rows * self.width, 0.0);
        let row_read = |r: usize| {
            (0..g.kernel.0).any(|ki| {
                r.checked_sub(ki * d0)
                    .is_some_and(|m| m % s0 == 0 && m / s0 < count)
            })
        };
        let phase_read = |p: usize| (0..g.kernel.1).any(|kj| kj * g.dilation.1 % phases == p);
        for (plane, dst) in buf.chunks_exact_mut(self.rows * self.width).enumerate() {
            let (ci, phase) = (plane / phases, plane % phases);
            if !phase_read(phase) {
                continue;
            }
            // Input columns `iw` with `(iw + pw) % phases == phase`, in order.
            let first = (phase + phases - pw % phases) % phases;
            let src = &image[ci * h * wi..(ci + 1) * h * wi];
            for (r, out) in dst.chunks_exact_mut(self.width).enumerate() {
                if !row_read(r) {
                    continue;
                }
                out.fill(0.0);
                let Some(ih) = (oh0 * s0 + r).checked_sub(ph).filter(|&ih| ih < h) else {
                    continue;
                };
                if first >= wi {
                    continue;
                }
                let row = &src[ih * wi..(ih + 1) * wi];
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
        }
    }
}

/// The weights regrouped per block of `co` output channels, `[block][tap][co]` (channels beyond
/// `C_out` are zero), so that one tap's weights are adjacent.
fn pack_weights(w: &[f32], g: &ConvGeometry, co: usize) -> Vec<f32> {
    let taps = g.col_rows();
    let blocks = g.c_out.div_ceil(co);
    let mut out = vec![0.0; blocks * taps * co];
    for (c, wc) in w.chunks_exact(taps).enumerate() {
        let (blk, lane) = (c / co, c % co);
        for (t, &v) in wc.iter().enumerate() {
            out[(blk * taps + t) * co + lane] = v;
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

/// `y = conv(x, w) (+ bias)` for one group, with the register block of `isa`. Panics if the CPU
/// lacks `isa` (a bug in the caller, which checks `pick` or `Isa::on_cpu`).
pub fn forward_f32(
    x: &[f32],
    w: &[f32],
    bias: Option<&[f32]>,
    g: &ConvGeometry,
    isa: Isa,
) -> Vec<f32> {
    assert!(
        g.groups == 1 && isa.on_cpu(),
        "direct conv called without its requirements"
    );
    let shape = isa.shape(g.c_out);
    let (co, lanes) = (shape.co, shape.lanes);
    let (ho, wo) = g.out_hw;
    let vectors = wo.div_ceil(lanes);
    let row_blocks = shape.row_blocks(vectors);
    let layout = Layout::new(g, vectors, lanes);
    let taps = layout.tap_offsets(g);
    let packed = pack_weights(w, g, co);
    let blocks = g.c_out.div_ceil(co);
    let mut bias_pk = vec![0.0; blocks * co];
    if let Some(b) = bias {
        bias_pk[..g.c_out].copy_from_slice(b);
    }
    let len = g.y_len();
    let mut y: Vec<f32> = Vec::with_capacity(len);
    let out = Out(y.as_mut_ptr());
    let bands = ho.div_ceil(layout.band);
    let image_len = g.c_in * g.in_plane();
    (0..g.batch * bands)
        .into_par_iter()
        .for_each_init(Vec::new, |buf, task| {
            let (b, oh0) = (task / bands, task % bands * layout.band);
            let count = layout.band.min(ho - oh0);
            layout.fill(buf, &x[b * image_len..(b + 1) * image_len], g, oh0, count);
            for oh in oh0..oh0 + count {
                let row_start = (oh - oh0) * g.stride.0 * layout.width;
                for &(v0, v) in &row_blocks {
                    for blk in 0..blocks {
                        let rows = Rows {
                            xq: buf,
                            start: row_start + v0 * lanes,
                            taps: &taps,
                            weights: &packed[blk * taps.len() * co..(blk + 1) * taps.len() * co],
                            bias: &bias_pk[blk * co..(blk + 1) * co],
                        };
                        let store = Store {
                            channels: (g.c_out - blk * co).min(co),
                            plane: g.out_plane(),
                            pixels: wo - v0 * lanes,
                        };
                        let first = ((b * g.c_out + blk * co) * ho + oh) * wo + v0 * lanes;
                        rows.check(v * lanes, co);
                        // SAFETY: row `oh` of image `b` belongs to this task alone; the block
                        // writes `channels` planes of `y` from `first`, at most `pixels` values
                        // each; the CPU has `isa` (asserted above) and `rows` was checked for
                        // `v` vectors.
                        unsafe { rows.block(isa, v, out.base().add(first), store) };
                    }
                }
            }
        });
    // SAFETY: every (image, channel, row) was written by its row task, every pixel by a block.
    unsafe { y.set_len(len) };
    y
}

/// What one register block reads: the band's padded input, where its first tap starts, every
/// tap's offset, and its channels' packed weights and bias.
struct Rows<'a> {
    xq: &'a [f32],
    start: usize,
    taps: &'a [usize],
    weights: &'a [f32],
    bias: &'a [f32],
}

/// Where a block stores: its first `channels` planes (`plane` apart), at most `pixels` each.
#[derive(Clone, Copy)]
struct Store {
    channels: usize,
    plane: usize,
    pixels: usize,
}

impl Rows<'_> {
    /// Panics unless a block of `co` channels may read `pixels` values from every tap (a bug).
    fn check(&self, pixels: usize, co: usize) {
        let needed = self.start + self.taps.last().copied().unwrap_or(0) + pixels;
        assert!(needed <= self.xq.len(), "padded input too small: a bug");
        assert_eq!(self.weights.len(), self.taps.len() * co);
        assert_eq!(self.bias.len(), co);
    }

    /// Runs the block of `isa` for `self.bias.len()` channels over `v` vectors (at most its
    /// `xv`).
    ///
    /// # Safety
    /// The CPU must have `isa`; `check` must have passed for `v` vectors of `isa`'s block;
    /// `dst` must be valid for the writes `store` describes.
    #[cfg(target_arch = "x86_64")]
    unsafe fn block(&self, isa: Isa, v: usize, dst: *mut f32, store: Store) {
        // SAFETY: forwarded from the caller.
        unsafe {
            match (isa, v) {
                (Isa::Avx512, 1) => self.avx512::<1>(dst, store),
                (Isa::Avx512, 2) => self.avx512::<2>(dst, store),
                (Isa::Avx512, _) => self.avx512::<{ AVX512.xv }>(dst, store),
                (Isa::Avx2, v) => match (self.bias.len(), v) {
                    (2, 1) => self.avx2::<2, 1>(dst, store),
                    (2, 2) => self.avx2::<2, 2>(dst, store),
                    (2, 3) => self.avx2::<2, 3>(dst, store),
                    (2, 4) => self.avx2::<2, 4>(dst, store),
                    (2, _) => self.avx2::<2, { AVX2_TWO.xv }>(dst, store),
                    (3, 1) => self.avx2::<3, 1>(dst, store),
                    (3, 2) => self.avx2::<3, 2>(dst, store),
                    (3, _) => self.avx2::<3, { AVX2_THREE.xv }>(dst, store),
                    (_, 1) => self.avx2::<4, 1>(dst, store),
                    (_, 2) => self.avx2::<4, 2>(dst, store),
                    (_, _) => self.avx2::<4, { AVX2.xv }>(dst, store),
                },
            }
        }
    }

    #[cfg(not(target_arch = "x86_64"))]
    unsafe fn block(&self, _: Isa, _: usize, _: *mut f32, _: Store) {
        unreachable!("no `Isa` is on the CPU off x86-64")
    }

    /// The AVX-512 block: `V` vectors of 16 pixels for 8 channels.
    ///
    /// # Safety
    /// As `block`, with AVX-512F.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn avx512<const V: usize>(&self, dst: *mut f32, store: Store) {
        use std::arch::x86_64::*;
        const { assert!(AVX512.lanes == 16) };
        let mut acc = [[_mm512_setzero_ps(); V]; AVX512.co];
        for (a, &b) in acc.iter_mut().zip(self.bias) {
            *a = [_mm512_set1_ps(b); V];
        }
        let base = self.xq.as_ptr().add(self.start);
        for (&off, wt) in self.taps.iter().zip(self.weights.chunks_exact(AVX512.co)) {
            let p = base.add(off);
            let mut xs = [_mm512_setzero_ps(); V];
            for (v, xv) in xs.iter_mut().enumerate() {
                *xv = _mm512_loadu_ps(p.add(v * 16));
            }
            for (a, &wv) in acc.iter_mut().zip(wt) {
                let wv = _mm512_set1_ps(wv);
                for (a, &xv) in a.iter_mut().zip(&xs) {
                    *a = _mm512_fmadd_ps(xv, wv, *a);
                }
            }
        }
        for (c, a) in acc.iter().enumerate().take(store.channels) {
            for (v, &av) in a.iter().enumerate() {
                let p = dst.add(c * store.plane + v * 16);
                let left = store.pixels.saturating_sub(v * 16);
                if left >= 16 {
                    _mm512_storeu_ps(p, av);
                } else if left > 0 {
                    _mm512_mask_storeu_ps(p, ((1u32 << left) - 1) as u16, av);
                }
            }
        }
    }

    /// The AVX2 block: `V` vectors of 8 pixels for `CO` channels.
    ///
    /// # Safety
    /// As `block`, with AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn avx2<const CO: usize, const V: usize>(&self, dst: *mut f32, store: Store) {
        use std::arch::x86_64::*;
        const { assert!(AVX2.lanes == 8) };
        let mut acc = [[_mm256_setzero_ps(); V]; CO];
        for (a, &b) in acc.iter_mut().zip(self.bias) {
            *a = [_mm256_set1_ps(b); V];
        }
        let base = self.xq.as_ptr().add(self.start);
        for (&off, wt) in self.taps.iter().zip(self.weights.chunks_exact(CO)) {
            let p = base.add(off);
            let mut xs = [_mm256_setzero_ps(); V];
            for (v, xv) in xs.iter_mut().enumerate() {
                *xv = _mm256_loadu_ps(p.add(v * 8));
            }
            for (a, &wv) in acc.iter_mut().zip(wt) {
                let wv = _mm256_set1_ps(wv);
                for (a, &xv) in a.iter_mut().zip(&xs) {
                    *a = _mm256_fmadd_ps(xv, wv, *a);
                }
            }
        }
        for (c, a) in acc.iter().enumerate().take(store.channels) {
            for (v, &av) in a.iter().enumerate() {
                let p = dst.add(c * store.plane + v * 8);
                let left = store.pixels.saturating_sub(v * 8);
                if left >= 8 {
                    _mm256_storeu_ps(p, av);
                } else if left > 0 {
                    // Lanes below `left` have their sign bit set: only those are stored.
                    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
                    let mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(left as i32), lane);
                    _mm256_maskstore_ps(p, mask, av);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::conv::kernels::forward_im2col;
    use crate::ops::conv::{conv2d_geometry, Conv2dParams};
    use proptest::prelude::*;

    /// One-group geometries with every stride, dilation and padding the kernel must handle,
    /// channel counts that are not multiples of its blocks and rows that end mid-vector.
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
                    conv(
                        batch,
                        c_in,
                        c_out,
                        (kh, kw),
                        (h, wd),
                        (sh, sw),
                        (ph, pw),
                        (dh, dw),
                    )
                },
            )
    }

    #[allow(clippy::too_many_arguments)]
    fn conv(
        batch: usize,
        c_in: usize,
        c_out: usize,
        (kh, kw): (usize, usize),
        (h, wd): (usize, usize),
        stride: (usize, usize),
        padding: (usize, usize),
        dilation: (usize, usize),
    ) -> Option<ConvGeometry> {
        let p = Conv2dParams {
            stride,
            padding,
            dilation,
            ..Conv2dParams::default() // one group
        };
        conv2d_geometry(&[batch, c_in, h, wd], &[c_out, c_in, kh, kw], p).ok()
    }

    fn values(len: usize, seed: u64) -> Vec<f32> {
        crate::Tensor::<f32>::uniform(&[len], -0.5, 0.5, seed)
            .data()
            .to_vec()
    }

    /// The largest difference between the block of `isa` and im2col + GEMM in f64 on the same
    /// (f32) values, or `None` if the CPU lacks `isa`.
    fn max_error(isa: Isa, g: &ConvGeometry, seed: u64, with_bias: bool) -> Option<f64> {
        if !isa.on_cpu() {
            return None;
        }
        let (x, w, b) = (
            values(g.x_len(), seed),
            values(g.w_len(), seed + 1),
            values(g.c_out, seed + 2),
        );
        let got = forward_f32(&x, &w, with_bias.then_some(&b[..]), g, isa);
        let wide = |v: &[f32]| v.iter().map(|&v| f64::from(v)).collect::<Vec<f64>>();
        let (xd, wd, bd) = (wide(&x), wide(&w), wide(&b));
        let expected = forward_im2col(&xd, &wd, with_bias.then_some(&bd[..]), g);
        assert_eq!(got.len(), expected.len(), "{g:?}");
        let err = got
            .iter()
            .zip(&expected)
            .map(|(a, b)| (f64::from(*a) - b).abs());
        Some(err.fold(0.0, f64::max))
    }

    /// Asserts that the block of `isa` (with a bias) matches im2col + GEMM on `g`; whether it
    /// ran (the CPU has `isa`).
    fn matches_im2col(isa: Isa, g: &ConvGeometry, seed: u64) -> bool {
        let err = max_error(isa, g, seed, true);
        if let Some(err) = err {
            assert!(err < 1e-4, "{isa:?}: max error {err} for {g:?}");
        }
        err.is_some()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        // Each block is called directly, so a run capped to AVX2 still tests the AVX-512 one
        // (where the CPU has it; on a CPU without, there is nothing to run).
        #[test]
        fn the_avx512_block_equals_im2col_gemm(g in geometry(), seed in 0u64..1000, with_bias: bool) {
            if let Some(err) = max_error(Isa::Avx512, &g, seed, with_bias) {
                prop_assert!(err < 1e-4, "max error {} for {:?}", err, g);
            }
        }

        #[test]
        fn the_avx2_block_equals_im2col_gemm(g in geometry(), seed in 0u64..1000, with_bias: bool) {
            if let Some(err) = max_error(Isa::Avx2, &g, seed, with_bias) {
                prop_assert!(err < 1e-4, "max error {} for {:?}", err, g);
            }
        }
    }

    /// Every tail of both blocks, chosen rather than drawn: output widths on both sides of
    /// 8, 16, 24 and 48 pixels, channel counts that fill 1 to 3 blocks partly, with strides
    /// 1 and 2, padding and dilation.
    #[test]
    fn both_blocks_handle_ragged_tails_strides_padding_and_dilation() {
        let mut checked = 0;
        for isa in [Isa::Avx512, Isa::Avx2] {
            for c_out in [1, 3, 5, 9, 13] {
                for wd in [1, 7, 8, 9, 15, 17, 23, 25, 47, 49] {
                    // (stride, padding, dilation): same size, strided, dilated, unpadded.
                    for (s, p, d) in [(1, 1, 1), (2, 1, 1), (1, 2, 2), (2, 0, 1)] {
                        let Some(g) = conv(2, 3, c_out, (3, 3), (5, wd), (s, s), (p, p), (d, d))
                        else {
                            continue;
                        };
                        checked +=
                            usize::from(matches_im2col(isa, &g, c_out as u64 * 100 + wd as u64));
                    }
                }
            }
        }
        // The AVX2 block runs on any x86-64-v3 CPU: the loop must have tested it.
        if Isa::Avx2.on_cpu() {
            assert!(checked >= 150, "only {checked} cases ran");
        }
    }

    /// Images tall and wide enough for bands of several rows, and a last band shorter than the
    /// others: each band copies its own padded rows, skipping those no tap reads (the 1x1
    /// stride-2 case reads every other row and one phase of two).
    #[test]
    fn bands_of_many_rows_copy_the_rows_they_read() {
        let mut checked = 0;
        for isa in [Isa::Avx512, Isa::Avx2] {
            // (kernel, stride, padding, dilation)
            for (k, s, p, d) in [
                (3, 1, 1, 1),
                (3, 2, 1, 1),
                (1, 2, 0, 1),
                (3, 1, 2, 2),
                (1, 1, 0, 1),
            ] {
                for h in [61, 97] {
                    let g = conv(2, 5, 6, (k, k), (h, 83), (s, s), (p, p), (d, d)).unwrap();
                    let layout = Layout::new(&g, g.out_hw.1.div_ceil(8), 8);
                    assert!(layout.band > 1, "{g:?}: bands of {} rows", layout.band);
                    checked += usize::from(matches_im2col(isa, &g, h as u64 + k as u64 * 7));
                }
            }
        }
        if Isa::Avx2.on_cpu() {
            assert!(checked >= 10, "only {checked} cases ran");
        }
    }

    /// The few-channel blocks over many taps (the heads on 128 channels), with ragged rows.
    #[test]
    fn few_channel_blocks_handle_deep_inputs() {
        for c_out in [1, 2, 3] {
            let g = conv(1, 130, c_out, (3, 3), (11, 45), (1, 1), (1, 1), (1, 1)).unwrap();
            matches_im2col(Isa::Avx2, &g, c_out as u64);
        }
    }

    /// A 1x1 conv over rows wide enough goes to the block, and gives what the GEMM gives.
    #[test]
    fn wide_pointwise_convs_take_the_block() {
        let g = conv(2, 16, 37, (1, 1), (7, 45), (1, 1), (0, 0), (1, 1)).unwrap();
        assert!(beats_pointwise_gemm(&g));
        let narrow = conv(1, 16, 37, (1, 1), (1, 1), (1, 1), (0, 0), (1, 1)).unwrap();
        assert!(!beats_pointwise_gemm(&narrow));
        let (x, w, b) = (values(g.x_len(), 1), values(g.w_len(), 2), values(37, 3));
        let got = crate::ops::conv::conv_forward(&x, &w, Some(&b), &g);
        let gemm = crate::ops::conv::pointwise::forward(&x, &w, Some(&b), &g);
        let err = got
            .iter()
            .zip(&gemm)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(err < 1e-4, "max difference {err}");
    }

    #[test]
    fn row_blocks_cover_the_row_once() {
        for shape in [AVX512, AVX2, AVX2_TWO, AVX2_THREE] {
            for vectors in 1..40 {
                let blocks = shape.row_blocks(vectors);
                let mut next = 0;
                for &(v0, v) in &blocks {
                    assert_eq!(v0, next, "{shape:?} {vectors}: {blocks:?}");
                    assert!(
                        (1..=shape.xv).contains(&v),
                        "{shape:?} {vectors}: {blocks:?}"
                    );
                    next += v;
                }
                assert_eq!(next, vectors, "{shape:?}: {blocks:?}");
                let single = blocks.len() > 1 && blocks.last().unwrap().1 == 1;
                assert!(
                    !(shape.no_single && single),
                    "{shape:?} {vectors}: {blocks:?}"
                );
            }
        }
        assert_eq!(AVX2.row_blocks(10), [(0, 3), (3, 3), (6, 2), (8, 2)]);
        assert_eq!(AVX512.row_blocks(4), [(0, 3), (3, 1)]);
    }

    #[test]
    fn conv_forward_picks_the_block_the_cap_allows() {
        let shallow = conv(1, 4, 8, (5, 5), (9, 20), (1, 1), (2, 2), (1, 1)).unwrap();
        let deep = conv(1, 128, 8, (3, 3), (9, 20), (1, 1), (1, 1), (1, 1)).unwrap();
        assert!(shallow.col_rows() <= AVX2_MAX_TAPS && deep.col_rows() > AVX2_MAX_TAPS);
        let grouped = ConvGeometry {
            groups: 2,
            ..shallow
        };
        assert_eq!(pick(&grouped), None);
        for g in [shallow, deep] {
            let picked = pick(&g);
            assert_eq!(picked == Some(Isa::Avx512), isa::has_avx512(), "{g:?}");
            if isa::cap() == isa::IsaCap::Avx2 {
                assert_ne!(picked, Some(Isa::Avx512));
            }
        }
        if !isa::has_avx512() && Isa::Avx2.on_cpu() {
            assert_eq!(pick(&shallow), Some(Isa::Avx2));
            assert_eq!(pick(&deep), None);
            let deep_head = ConvGeometry { c_out: 2, ..deep };
            assert_eq!(pick(&deep_head), Some(Isa::Avx2));
        }
    }
}
