//! The fused dynamic-filter and random-walk ops equal their compositions from basic tape ops
//! (shift-style unfold + multiply + sum; matmul + softmax + matmul), values and gradients, to
//! 1e-12 in f64; and local_conv2d with one filter everywhere equals a depthwise conv2d.

use autograd::{random_walk, Conv2dParams, RandomWalkMode, Result, Tape, Tensor};
use proptest::prelude::*;

const TOL: f64 = 1e-12;

/// A function of several tensors, as compared here.
type Op<'a> = dyn Fn(&[Tensor<f64>]) -> Result<Tensor<f64>> + 'a;

/// Output and input gradients of `f` for the loss `sum(f(xs) * r)` with a fixed random `r`.
fn value_and_grads(f: &Op<'_>, xs: &[Tensor<f64>]) -> (Tensor<f64>, Vec<Tensor<f64>>) {
    let tape = Tape::new();
    let leaves: Vec<_> = xs.iter().map(|x| tape.leaf(x)).collect();
    let y = f(&leaves).unwrap();
    let r = Tensor::uniform(y.shape(), -1.0, 1.0, 99);
    let loss = y.mul(&r).unwrap().sum().unwrap();
    let grads = tape.backward(&loss).unwrap();
    let g = leaves
        .iter()
        .map(|l| {
            grads
                .get(l)
                .cloned()
                .unwrap_or_else(|| Tensor::zeros(l.shape()))
        })
        .collect();
    (y.detach(), g)
}

/// Asserts that two functions agree in value and in every input gradient, relative to scale.
fn assert_same(fused: &Op<'_>, composed: &Op<'_>, xs: &[Tensor<f64>]) {
    let (y1, g1) = value_and_grads(fused, xs);
    let (y2, g2) = value_and_grads(composed, xs);
    let close = |a: &Tensor<f64>, b: &Tensor<f64>, what: &str| {
        let scale = b.data().iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let err = a.max_abs_diff(b);
        assert!(
            err <= TOL * scale,
            "{what}: max diff {err:e} (scale {scale:e})"
        );
    };
    close(&y1, &y2, "value");
    for (i, (a, b)) in g1.iter().zip(&g2).enumerate() {
        close(a, b, &format!("gradient of input {i}"));
    }
}

/// `X[.., y + dy, x + dx]` with zeros outside: one tap of an unfold, built from two shifts.
fn neighbour(x: &Tensor<f64>, dy: isize, dx: isize) -> Result<Tensor<f64>> {
    x.shift(2, -dy)?.shift(3, -dx)
}

/// local_conv2d as a sum over taps of shifted X times the tap's filter plane.
fn local_conv_composed(
    x: &Tensor<f64>,
    k: &Tensor<f64>,
    kernel: usize,
    dil: usize,
) -> Result<Tensor<f64>> {
    let (b, c, h, w) = (x.shape()[0], x.shape()[1], x.shape()[2], x.shape()[3]);
    let taps = kernel * kernel;
    let shared = k.shape()[1] == taps && c != 1;
    let per_tap = if shared {
        k.clone()
    } else {
        k.reshape(&[b, c, taps, h, w])?
    };
    let r = (kernel / 2) as isize;
    let mut y: Option<Tensor<f64>> = None;
    for t in 0..taps {
        let dy = ((t / kernel) as isize - r) * dil as isize;
        let dx = ((t % kernel) as isize - r) * dil as isize;
        let filt = if shared {
            per_tap.narrow(1, t, 1)?
        } else {
            per_tap.narrow(2, t, 1)?.reshape(&[b, c, h, w])?
        };
        let term = neighbour(x, dy, dx)?.mul(&filt)?;
        y = Some(match y {
            Some(acc) => acc.add(&term)?,
            None => term,
        });
    }
    Ok(y.expect("at least one tap"))
}

/// channel_mix as matmul (per image) or broadcast multiply + sum over the input axis.
fn channel_mix_composed(x: &Tensor<f64>, m: &Tensor<f64>) -> Result<Tensor<f64>> {
    let (b, c, h, w) = (x.shape()[0], x.shape()[1], x.shape()[2], x.shape()[3]);
    if m.rank() == 3 {
        let co = m.shape()[1];
        return m
            .matmul(&x.reshape(&[b, c, h * w])?)?
            .reshape(&[b, co, h, w]);
    }
    let co = m.shape()[1] / c;
    let prod = m
        .reshape(&[b, co, c, h * w])?
        .mul(&x.reshape(&[b, 1, c, h * w])?)?;
    prod.sum_axes(&[2], false)?.reshape(&[b, co, h, w])
}

/// The random walk as `V softmax(Q^T K)^T`.
fn random_walk_composed(q: &Tensor<f64>, k: &Tensor<f64>, v: &Tensor<f64>) -> Result<Tensor<f64>> {
    let a = q.transpose(1, 2)?.matmul(k)?.softmax(-1)?;
    v.matmul(&a.transpose(1, 2)?)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    #[test]
    fn local_conv2d_equals_shifts_times_filters(
        b in 1usize..3, c in 1usize..4, h in 1usize..9, w in 1usize..9,
        kernel in prop::sample::select(vec![1usize, 3, 5]), dil in 1usize..3,
        shared in any::<bool>(), seed in 0u64..1000,
    ) {
        let taps = kernel * kernel;
        let x = Tensor::normal(&[b, c, h, w], 0.0, 1.0, seed);
        let k = Tensor::normal(&[b, if shared { taps } else { c * taps }, h, w], 0.0, 1.0, seed + 1);
        assert_same(
            &|t| t[0].local_conv2d(&t[1], kernel, dil),
            &|t| local_conv_composed(&t[0], &t[1], kernel, dil),
            &[x, k],
        );
    }

    #[test]
    fn channel_mix_equals_matmul_or_broadcast_sum(
        b in 1usize..3, ci in 1usize..5, co in 1usize..5, h in 1usize..6, w in 1usize..6,
        per_pixel in any::<bool>(), seed in 0u64..1000,
    ) {
        let x = Tensor::normal(&[b, ci, h, w], 0.0, 1.0, seed);
        let m = if per_pixel {
            Tensor::normal(&[b, co * ci, h, w], 0.0, 1.0, seed + 1)
        } else {
            Tensor::normal(&[b, co, ci], 0.0, 1.0, seed + 1)
        };
        assert_same(&|t| t[0].channel_mix(&t[1]), &|t| channel_mix_composed(&t[0], &t[1]), &[x, m]);
    }

    #[test]
    fn random_walk_equals_matmul_softmax_matmul(
        b in 1usize..3, d in 1usize..9, c in 1usize..5, n in 1usize..300,
        rows in 1usize..128, scale in prop::sample::select(vec![0.3, 2.0, 6.0]), seed in 0u64..1000,
    ) {
        // Scale 6 with d = 8 gives logits of several hundred: a nearly one-hot softmax.
        let q = Tensor::normal(&[b, d, n], 0.0, scale, seed);
        let k = Tensor::normal(&[b, d, n], 0.0, scale, seed + 1);
        let v = Tensor::normal(&[b, c, n], 0.0, 1.0, seed + 2);
        let xs = [q, k, v];
        let composed = |t: &[Tensor<f64>]| random_walk_composed(&t[0], &t[1], &t[2]);
        assert_same(&|t| random_walk(&t[0], &t[1], &t[2], RandomWalkMode::Full), &composed, &xs);
        assert_same(&|t| random_walk(&t[0], &t[1], &t[2], RandomWalkMode::Blocked { rows }), &composed, &xs);
    }
}

/// The paper's form A = softmax(F^T F), V = F, at the module's real sizes (d = 8, c = 64) but a
/// small image.
#[test]
fn random_walk_paper_form_at_module_channel_counts() {
    let q = Tensor::normal(&[2, 8, 120], 0.0, 1.0, 1);
    let v = Tensor::normal(&[2, 64, 120], 0.0, 1.0, 2);
    let composed = |t: &[Tensor<f64>]| random_walk_composed(&t[0], &t[0], &t[1]);
    assert_same(
        &|t| random_walk(&t[0], &t[0], &t[1], RandomWalkMode::Blocked { rows: 32 }),
        &composed,
        &[q, v],
    );
}

/// With the same k x k filter at every pixel (per channel), local_conv2d is a depthwise conv2d
/// with "same" padding; the filter gradient is the sum of the per-pixel filter gradients.
#[test]
fn constant_filters_make_a_depthwise_conv2d() {
    for (kernel, dil, h, w) in [(3, 1, 7, 6), (5, 2, 9, 8), (1, 1, 4, 5), (3, 2, 5, 5)] {
        let (b, c) = (2, 3);
        let taps = kernel * kernel;
        let x = Tensor::normal(&[b, c, h, w], 0.0, 1.0, kernel as u64);
        let wt = Tensor::normal(&[c, 1, kernel, kernel], 0.0, 1.0, 7 + dil as u64);
        let pad = dil * (kernel / 2);
        let params = Conv2dParams {
            padding: (pad, pad),
            dilation: (dil, dil),
            groups: c,
            ..Conv2dParams::default()
        };
        assert_same(
            &|t| {
                let k = t[1]
                    .reshape(&[1, c * taps, 1, 1])?
                    .broadcast_to(&[b, c * taps, h, w])?;
                t[0].local_conv2d(&k, kernel, dil)
            },
            &|t| t[0].conv2d(&t[1], None, params),
            &[x, wt],
        );
    }
}
