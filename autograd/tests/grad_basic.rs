//! Gradchecks (f64, finite differences) of the elementwise, broadcast, reduction and matmul ops
//! over proptest-generated shapes and values.

use autograd::{gradcheck, GradcheckOptions, Tensor};
use proptest::prelude::*;

const TOL: f64 = 1e-6;

fn check(f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>, xs: &[Tensor<f64>]) {
    let report = gradcheck(f, xs, GradcheckOptions::default()).unwrap();
    report.check(TOL).unwrap();
}

fn check1(f: impl Fn(&Tensor<f64>) -> autograd::Result<Tensor<f64>>, x: &Tensor<f64>) {
    check(|xs| f(&xs[0]), std::slice::from_ref(x));
}

/// A shape of rank 0..=4 with small sizes, and one broadcast-compatible with it.
fn broadcast_pair() -> impl Strategy<Value = (Vec<usize>, Vec<usize>)> {
    prop::collection::vec((1usize..4, any::<bool>(), any::<bool>()), 0..4).prop_flat_map(|dims| {
        let a: Vec<usize> = dims
            .iter()
            .map(|(d, one, _)| if *one { 1 } else { *d })
            .collect();
        let b: Vec<usize> = dims
            .iter()
            .map(|(d, _, one)| if *one { 1 } else { *d })
            .collect();
        (0..=b.len()).prop_map(move |drop| (a.clone(), b[drop..].to_vec()))
    })
}

/// Values away from 0 so that kinks (relu, abs, clamp) and poles (div, log) are not straddled.
fn tensor(shape: &[usize], seed: u64) -> Tensor<f64> {
    let n = shape.iter().product();
    let v: Vec<f64> = Tensor::<f64>::uniform(&[n], 0.2, 1.5, seed)
        .data()
        .iter()
        .enumerate()
        .map(|(i, v)| if i % 3 == 1 { -v } else { *v })
        .collect();
    Tensor::from_vec(v, shape).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn binary_ops_with_broadcasting((sa, sb) in broadcast_pair(), seed in 0u64..1000) {
        let a = tensor(&sa, seed);
        let b = tensor(&sb, seed + 1);
        check(|x| x[0].add(&x[1]), &[a.clone(), b.clone()]);
        check(|x| x[0].sub(&x[1]), &[a.clone(), b.clone()]);
        check(|x| x[0].mul(&x[1]), &[a.clone(), b.clone()]);
        check(|x| x[1].div(&x[0]), &[a.clone(), b.clone()]);
        // Repeated use of one input.
        check(|x| x[0].mul(&x[0])?.div(&x[1]), &[a, b]);
    }

    #[test]
    fn unary_ops(shape in prop::collection::vec(1usize..5, 0..4), seed in 0u64..1000) {
        let x = tensor(&shape, seed);
        let pos = x.abs().unwrap();
        check1(|x| x.neg(), &x);
        check1(|x| x.exp(), &x);
        check1(|x| x.log(), &pos);
        check1(|x| x.sqrt(), &pos);
        check1(|x| x.powf(2.5), &pos);
        check1(|x| x.abs(), &x);
        check1(|x| x.relu(), &x);
        check1(|x| x.sigmoid(), &x);
        check1(|x| x.tanh(), &x);
        check1(|x| x.clamp(-0.5, 0.6), &x);
        check1(|x| x.add_scalar(2.0)?.mul_scalar(-3.0)?.rsub_scalar(1.0), &x);
        check1(|x| x.rdiv_scalar(2.0), &x);
    }

    #[test]
    fn reductions(shape in prop::collection::vec(1usize..5, 1..4), seed in 0u64..1000, keep in any::<bool>()) {
        let x = tensor(&shape, seed);
        let last = shape.len() as isize - 1;
        check1(|x| x.sum(), &x);
        check1(|x| x.mean(), &x);
        check1(|x| x.sum_axes(&[-1], keep), &x);
        if last > 0 {
            check1(|x| x.mean_axes(&[0, last], keep), &x);
        }
        check1(|x| x.max_axis(0, keep), &x);
    }

    #[test]
    fn matmul_2d_and_batched(b in 1usize..4, m in 1usize..5, k in 1usize..5, n in 1usize..5, seed in 0u64..1000) {
        let a2 = tensor(&[m, k], seed);
        let b2 = tensor(&[k, n], seed + 1);
        let a3 = tensor(&[b, m, k], seed + 2);
        let b3 = tensor(&[b, k, n], seed + 3);
        check(|x| x[0].matmul(&x[1]), &[a2.clone(), b2.clone()]);
        check(|x| x[0].matmul(&x[1]), &[a3.clone(), b3.clone()]);
        check(|x| x[0].matmul(&x[1]), &[a3, b2]);
        check(|x| x[0].matmul(&x[1]), &[a2, b3]);
    }

    #[test]
    fn matmul_equals_the_triple_loop(b in 1usize..3, m in 1usize..40, k in 1usize..40, n in 1usize..40, seed in 0u64..1000) {
        let a = tensor(&[b, m, k], seed);
        let c = tensor(&[k, n], seed + 1);
        let out = a.matmul(&c).unwrap();
        for bi in 0..b {
            for i in 0..m {
                for j in 0..n {
                    let want: f64 = (0..k).map(|p| a.data()[bi * m * k + i * k + p] * c.data()[p * n + j]).sum();
                    prop_assert!((out.data()[bi * m * n + i * n + j] - want).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn broadcast_ops_equal_their_expanded_form((sa, sb) in broadcast_pair(), seed in 0u64..1000) {
        let a = tensor(&sa, seed);
        let b = tensor(&sb, seed + 1);
        let out = a.mul(&b).unwrap();
        let ea = a.broadcast_to(out.shape()).unwrap();
        let eb = b.broadcast_to(out.shape()).unwrap();
        let expanded: Vec<f64> = ea.data().iter().zip(eb.data()).map(|(x, y)| x * y).collect();
        prop_assert_eq!(out.data(), &expanded[..]);
    }

    #[test]
    fn f32_agrees_with_f64((sa, sb) in broadcast_pair(), seed in 0u64..1000) {
        let a = tensor(&sa, seed);
        let b = tensor(&sb, seed + 1);
        let y64 = a.mul(&b).unwrap().exp().unwrap().div(&b).unwrap();
        let (a32, b32) = (a.to_f32(), b.to_f32());
        let y32 = a32.mul(&b32).unwrap().exp().unwrap().div(&b32).unwrap();
        prop_assert!(y32.to_f64().allclose(&y64, 1e-5, 1e-6));
    }
}

#[test]
fn large_tensors_take_the_parallel_paths_and_stay_exact() {
    // Above the parallel threshold: broadcast kernel, reduction with partial sums, and backward.
    let a = tensor(&[64, 33, 40], 1);
    let b = tensor(&[33, 1], 2);
    let tape = autograd::Tape::new();
    let (la, lb) = (tape.leaf(&a), tape.leaf(&b));
    let y = la.mul(&lb).unwrap().sum().unwrap();
    let g = tape.backward(&y).unwrap();
    let gb = g.get(&lb).unwrap();
    for c in 0..33 {
        let want: f64 = (0..64)
            .flat_map(|i| (0..40).map(move |w| (i, w)))
            .map(|(i, w)| a.data()[i * 33 * 40 + c * 40 + w])
            .sum();
        assert!((gb.data()[c] - want).abs() < 1e-9);
    }
    assert_eq!(g.get(&la).unwrap().shape(), &[64, 33, 40]);
}

#[test]
fn the_checker_catches_a_wrong_gradient() {
    // Detaching one factor makes the tape gradient x instead of 2x: the check must fail.
    let x = tensor(&[4], 3);
    let report = gradcheck(
        |x| x[0].mul(&x[0].detach()),
        &[x],
        GradcheckOptions::default(),
    )
    .unwrap();
    assert!(report.check(TOL).is_err());
    assert!(report.max_rel_error() > 0.4);
}
