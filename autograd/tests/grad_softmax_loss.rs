//! softmax / log_softmax and the losses: gradchecks over proptest shapes and axes, the maths
//! (rows sum to 1, invariance to a constant, finite for huge inputs), values against naive
//! formulas and PyTorch's documented definitions, f32 against f64, and argument errors.

use autograd::{
    gradcheck, BceOptions, CrossEntropyOptions, Error, GradcheckOptions, Reduction, Tape, Tensor,
};
use proptest::prelude::*;

const TOL: f64 = 1e-6;
const REDUCTIONS: [Reduction; 3] = [Reduction::None, Reduction::Sum, Reduction::Mean];

/// Finite-difference step: at the default 1e-6, rounding noise (~1e-16 |L| / eps) reaches the
/// 1e-6 tolerance on entries near gradcheck's floor (1e-3 of the largest), which softmax and the
/// losses produce where terms nearly cancel; 1e-5 balances rounding and truncation error.
const FD: GradcheckOptions = GradcheckOptions {
    eps: 1e-5,
    seed: 0x5eed,
};

fn check(f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>, xs: &[Tensor<f64>]) {
    let report = gradcheck(f, xs, FD).unwrap();
    report.check(TOL).unwrap();
}

fn check1(f: impl Fn(&Tensor<f64>) -> autograd::Result<Tensor<f64>>, x: &Tensor<f64>) {
    check(|xs| f(&xs[0]), std::slice::from_ref(x));
}

/// A shape of rank 1..4 with sizes 1..4 and an axis of it.
fn shape_and_axis() -> impl Strategy<Value = (Vec<usize>, usize)> {
    prop::collection::vec(1usize..4, 1..4).prop_flat_map(|s| {
        let r = s.len();
        (Just(s), 0..r)
    })
}

/// Sizes before, along and after `axis`.
fn split(shape: &[usize], axis: usize) -> (usize, usize, usize) {
    let p = |s: &[usize]| s.iter().product::<usize>();
    (p(&shape[..axis]), shape[axis], p(&shape[axis + 1..]))
}

/// Naive per-element cross-entropy `logsumexp(x) - x[target]` (with the max subtracted).
fn naive_ce(x: &[f64], (outer, c, inner): (usize, usize, usize), targets: &[usize]) -> Vec<f64> {
    (0..outer * inner)
        .map(|j| {
            let (o, i) = (j / inner, j % inner);
            let row: Vec<f64> = (0..c).map(|k| x[(o * c + k) * inner + i]).collect();
            let m = row.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let lse = m + row.iter().map(|v| (v - m).exp()).sum::<f64>().ln();
            lse - row[targets[j]]
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn softmax_gradients((shape, axis) in shape_and_axis(), seed in 0u64..1000) {
        let x = Tensor::<f64>::uniform(&shape, -3.0, 3.0, seed);
        let a = axis as isize;
        check1(|x| x.softmax(a), &x);
        check1(|x| x.log_softmax(a - shape.len() as isize), &x);
        // Repeated input: the softmax and its own input multiplied.
        check1(|x| x.softmax(a)?.mul(x), &x);
    }

    #[test]
    fn softmax_rows_sum_to_one_and_ignore_a_constant((shape, axis) in shape_and_axis(), seed in 0u64..1000, c in -50.0f64..50.0) {
        let x = Tensor::<f64>::uniform(&shape, -5.0, 5.0, seed);
        let s = x.softmax(axis as isize).unwrap();
        let sums = s.sum_axes(&[axis as isize], false).unwrap();
        prop_assert!(sums.data().iter().all(|v| (v - 1.0).abs() < 1e-12));
        prop_assert!(s.data().iter().all(|&v| v > 0.0));
        let shifted = x.add_scalar(c).unwrap().softmax(axis as isize).unwrap();
        prop_assert!(shifted.allclose(&s, 1e-10, 1e-14));
        let log = x.log_softmax(axis as isize).unwrap();
        prop_assert!(log.allclose(&s.log().unwrap(), 1e-12, 1e-12));
    }

    #[test]
    fn softmax_of_huge_inputs_stays_finite((shape, axis) in shape_and_axis(), seed in 0u64..1000, scale in prop::sample::select(vec![1e3, 1e5, 1e30])) {
        let x = Tensor::<f32>::uniform(&shape, -1.0, 1.0, seed).mul_scalar(scale).unwrap();
        let s = x.softmax(axis as isize).unwrap();
        let l = x.log_softmax(axis as isize).unwrap();
        prop_assert!(s.data().iter().all(|v| v.is_finite() && *v >= 0.0));
        prop_assert!(l.data().iter().all(|v| v.is_finite() && *v <= 0.0));
        let sums = s.sum_axes(&[axis as isize], false).unwrap();
        prop_assert!(sums.data().iter().all(|v| (v - 1.0).abs() < 1e-5));
    }

    #[test]
    fn softmax_f32_agrees_with_f64((shape, axis) in shape_and_axis(), seed in 0u64..1000) {
        let x = Tensor::<f64>::uniform(&shape, -10.0, 10.0, seed);
        let a = axis as isize;
        let s32 = x.to_f32().softmax(a).unwrap().to_f64();
        prop_assert!(s32.allclose(&x.softmax(a).unwrap(), 1e-5, 1e-7));
        let l32 = x.to_f32().log_softmax(a).unwrap().to_f64();
        prop_assert!(l32.allclose(&x.log_softmax(a).unwrap(), 1e-5, 1e-5));
    }

    #[test]
    fn cross_entropy_values_and_gradients(
        (shape, axis) in shape_and_axis(),
        seed in 0u64..1000,
        use_weights in any::<bool>(),
        use_ignore in any::<bool>(),
    ) {
        let x = Tensor::<f64>::uniform(&shape, -3.0, 3.0, seed);
        let view @ (outer, c, inner) = split(&shape, axis);
        let mut target_shape = shape.clone();
        target_shape.remove(axis);
        let count = outer * inner;
        let targets: Vec<usize> = (0..count).map(|j| (j * 7 + seed as usize) % c).collect();
        // Weights with a size-1 leading axis, so they broadcast.
        let weights = use_weights.then(|| {
            let mut ws = target_shape.clone();
            if let Some(first) = ws.first_mut() { *first = 1; }
            Tensor::<f64>::uniform(&ws, 0.5, 2.0, seed + 1)
        });
        let ignore: Option<Vec<bool>> = use_ignore.then(|| (0..count).map(|j| (j + seed as usize) % 3 == 1).collect());
        let expanded_w = weights.as_ref().map(|w| w.broadcast_to(&target_shape).unwrap());
        let naive = naive_ce(x.data(), view, &targets);
        let (mut total, mut denom, mut per) = (0.0, 0.0, vec![0.0; count]);
        for j in 0..count {
            if ignore.as_ref().is_some_and(|m| m[j]) { continue; }
            let w = expanded_w.as_ref().map_or(1.0, |w| w.data()[j]);
            per[j] = w * naive[j];
            total += per[j];
            denom += w;
        }
        for reduction in REDUCTIONS {
            let opts = CrossEntropyOptions {
                class_axis: axis as isize,
                weights: weights.as_ref(),
                ignore: ignore.as_deref(),
                reduction,
            };
            let y = x.cross_entropy(&targets, &opts).unwrap();
            match reduction {
                Reduction::None => {
                    prop_assert_eq!(y.shape(), &target_shape[..]);
                    prop_assert!(y.allclose(&Tensor::from_vec(per.clone(), &target_shape).unwrap(), 1e-12, 1e-12));
                }
                Reduction::Sum => prop_assert!((y.item().unwrap() - total).abs() < 1e-10),
                Reduction::Mean => {
                    let want = if denom == 0.0 { 0.0 } else { total / denom };
                    prop_assert!((y.item().unwrap() - want).abs() < 1e-10);
                }
            }
            check1(|x| x.cross_entropy(&targets, &opts), &x);
        }
    }

    #[test]
    fn bce_values_and_gradients(shape in prop::collection::vec(1usize..4, 0..4), seed in 0u64..1000, use_w in any::<bool>(), use_pos in any::<bool>()) {
        let x = Tensor::<f64>::uniform(&shape, -4.0, 4.0, seed);
        let y = Tensor::<f64>::uniform(&shape, 0.05, 0.95, seed + 1);
        let weight = use_w.then(|| Tensor::<f64>::uniform(&shape, 0.5, 2.0, seed + 2));
        // pos_weight broadcasts along the last axis, one per class as in PyTorch's docs.
        let pos_weight = use_pos.then(|| Tensor::<f64>::uniform(&shape[shape.len().saturating_sub(1)..], 0.5, 3.0, seed + 3));
        let pw = pos_weight.as_ref().map(|p| p.broadcast_to(&shape).unwrap());
        let naive: Vec<f64> = (0..x.numel()).map(|j| {
            let (xv, yv) = (x.data()[j], y.data()[j]);
            let s = 1.0 / (1.0 + (-xv).exp());
            let w = weight.as_ref().map_or(1.0, |w| w.data()[j]);
            let p = pw.as_ref().map_or(1.0, |p| p.data()[j]);
            -w * (p * yv * s.ln() + (1.0 - yv) * (1.0 - s).ln())
        }).collect();
        for reduction in REDUCTIONS {
            let opts = BceOptions { weight: weight.as_ref(), pos_weight: pos_weight.as_ref(), reduction };
            let out = x.bce_with_logits(&y, &opts).unwrap();
            let want = match reduction {
                Reduction::None => naive.clone(),
                Reduction::Sum => vec![naive.iter().sum()],
                Reduction::Mean => vec![naive.iter().sum::<f64>() / naive.len() as f64],
            };
            prop_assert!(out.data().iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-12 * (1.0 + b.abs())));
            check(|v| v[0].bce_with_logits(&v[1], &opts), &[x.clone(), y.clone()]);
        }
    }

    #[test]
    fn mse_values_and_gradients(shape in prop::collection::vec(1usize..4, 0..4), seed in 0u64..1000) {
        let p = Tensor::<f64>::uniform(&shape, -2.0, 2.0, seed);
        let t = Tensor::<f64>::uniform(&shape, -2.0, 2.0, seed + 1);
        let sq: Vec<f64> = p.data().iter().zip(t.data()).map(|(a, b)| (a - b) * (a - b)).collect();
        let mean = sq.iter().sum::<f64>() / sq.len() as f64;
        prop_assert!((p.mse(&t).unwrap().item().unwrap() - mean).abs() < 1e-12);
        for reduction in REDUCTIONS {
            check(|v| v[0].mse_with(&v[1], reduction), &[p.clone(), t.clone()]);
        }
        // The same tensor on both sides: zero loss and zero gradient.
        check1(|x| x.mse(&x.mul_scalar(1.0)?), &p);
    }
}

#[test]
fn cross_entropy_matches_pytorch_definitions() {
    // F.cross_entropy([[1, 2, 3]], [0]) = log(e + e^2 + e^3) - 1.
    let x = Tensor::<f64>::from_vec(vec![1.0, 2.0, 3.0], &[1, 3]).unwrap();
    let want = (1f64.exp() + 2f64.exp() + 3f64.exp()).ln() - 1.0;
    let y = x
        .cross_entropy(&[0], &CrossEntropyOptions::default())
        .unwrap();
    assert!((y.item().unwrap() - want).abs() < 1e-14);
    // Class weights via per-element weights: sum(w[t] * l) / sum(w[t]) as weight= in PyTorch.
    let x = Tensor::<f64>::from_vec(vec![0.5, -1.0, 2.0, 0.0], &[2, 2]).unwrap();
    let class_w = [0.2, 3.0];
    let t = [1, 0];
    let w = Tensor::from_vec(t.iter().map(|&k| class_w[k]).collect(), &[2]).unwrap();
    let opts = CrossEntropyOptions {
        weights: Some(&w),
        ..Default::default()
    };
    let l = naive_ce(x.data(), (2, 2, 1), &t);
    let want = (3.0 * l[0] + 0.2 * l[1]) / 3.2;
    assert!((x.cross_entropy(&t, &opts).unwrap().item().unwrap() - want).abs() < 1e-14);
}

#[test]
fn cross_entropy_ignores_masked_elements_and_their_indices() {
    let x = Tensor::<f64>::uniform(&[2, 3, 2], -1.0, 1.0, 4);
    let targets = [0, 255, 2, 1]; // 255 is ignored, so it is not an error
    let ignore = [false, true, false, false];
    let opts = CrossEntropyOptions {
        ignore: Some(&ignore),
        ..Default::default()
    };
    let tape = Tape::new();
    let lx = tape.leaf(&x);
    let loss = lx.cross_entropy(&targets, &opts).unwrap();
    let g = tape.backward(&loss).unwrap();
    let g = g.get(&lx).unwrap();
    // Element 1 is (n=0, w=1): its column of the gradient is zero.
    for k in 0..3 {
        assert_eq!(g.data()[k * 2 + 1], 0.0);
    }
    let all = [true; 4];
    let opts = CrossEntropyOptions {
        ignore: Some(&all),
        ..Default::default()
    };
    assert_eq!(
        x.cross_entropy(&targets, &opts).unwrap().item().unwrap(),
        0.0
    );
}

#[test]
fn losses_of_huge_logits_stay_finite_and_exact() {
    let x = Tensor::<f32>::from_vec(vec![1e4, -1e4, 80.0, -80.0], &[2, 2]).unwrap();
    let none = CrossEntropyOptions {
        reduction: Reduction::None,
        ..Default::default()
    };
    // -log_softmax at the smaller logit: the gap between the two logits.
    assert_eq!(
        x.cross_entropy(&[1, 1], &none).unwrap().data(),
        &[2e4, 160.0]
    );
    // BCE is softplus(x) for y = 0 and softplus(-x) for y = 1.
    let y = Tensor::<f32>::from_vec(vec![0.0, 1.0, 1.0, 0.0], &[2, 2]).unwrap();
    let opts = BceOptions {
        reduction: Reduction::None,
        ..Default::default()
    };
    let bce = x.bce_with_logits(&y, &opts).unwrap();
    let tail = (-80f32).exp();
    assert_eq!(&bce.data()[..2], &[1e4, 1e4]);
    assert!(bce.data()[2..]
        .iter()
        .all(|v| (v - tail).abs() <= 1e-6 * tail));
}

#[test]
fn loss_f32_agrees_with_f64() {
    let x = Tensor::<f64>::uniform(&[4, 5, 3], -6.0, 6.0, 1);
    let t: Vec<usize> = (0..12).map(|j| j % 5).collect();
    let ce64 = x
        .cross_entropy(&t, &CrossEntropyOptions::default())
        .unwrap()
        .item()
        .unwrap();
    let ce32 = x
        .to_f32()
        .cross_entropy(&t, &CrossEntropyOptions::default())
        .unwrap()
        .item()
        .unwrap();
    assert!((ce32 as f64 - ce64).abs() < 1e-5 * ce64.abs());
    let y = Tensor::<f64>::uniform(&[4, 5, 3], 0.0, 1.0, 2);
    let b64 = x
        .bce_with_logits(&y, &BceOptions::default())
        .unwrap()
        .item()
        .unwrap();
    let b32 = x
        .to_f32()
        .bce_with_logits(&y.to_f32(), &BceOptions::default())
        .unwrap()
        .item()
        .unwrap();
    assert!((b32 as f64 - b64).abs() < 1e-5 * b64.abs());
}

#[test]
fn bad_loss_arguments_are_errors() {
    let x = Tensor::<f64>::zeros(&[2, 3, 4]);
    let opts = CrossEntropyOptions::default();
    assert!(matches!(
        x.cross_entropy(&[0; 7], &opts),
        Err(Error::ElementCount { .. })
    ));
    let msg = x
        .cross_entropy(&[0, 0, 0, 3, 0, 0, 0, 0], &opts)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("target 3 at element 3"), "{msg}");
    assert!(x
        .cross_entropy(
            &[0; 8],
            &CrossEntropyOptions {
                class_axis: 3,
                ..opts
            }
        )
        .is_err());
    let bad_w = Tensor::<f64>::ones(&[3]);
    assert!(matches!(
        x.cross_entropy(
            &[0; 8],
            &CrossEntropyOptions {
                weights: Some(&bad_w),
                ..opts
            }
        ),
        Err(Error::ShapeMismatch { .. })
    ));
    let tape = Tape::new();
    let tracked = tape.leaf(&Tensor::<f64>::ones(&[2, 4]));
    let e = x.cross_entropy(
        &[0; 8],
        &CrossEntropyOptions {
            weights: Some(&tracked),
            ..opts
        },
    );
    assert!(matches!(e, Err(Error::InvalidArgument { .. })));
    let short_mask = [false; 3];
    assert!(x
        .cross_entropy(
            &[0; 8],
            &CrossEntropyOptions {
                ignore: Some(&short_mask),
                ..opts
            }
        )
        .is_err());
    let y = Tensor::<f64>::zeros(&[2, 3]);
    assert!(matches!(
        x.mse(&y),
        Err(Error::ShapeMismatch { op: "mse", .. })
    ));
    assert!(matches!(
        x.bce_with_logits(&y, &BceOptions::default()),
        Err(Error::ShapeMismatch { .. })
    ));
}
