//! The shape ops (reshape, squeeze/unsqueeze, permute/transpose, concat, narrow, pad, flip,
//! shift): values against a naive multi-index reference, gradchecks over proptest shapes (size-1
//! axes, 0-d tensors, repeated inputs), and large tensors through the parallel paths.

use autograd::{gradcheck, GradcheckOptions, Tape, Tensor};
use proptest::prelude::*;

const TOL: f64 = 1e-6;

fn check(f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>, xs: &[Tensor<f64>]) {
    let report = gradcheck(f, xs, GradcheckOptions::default()).unwrap();
    report.check(TOL).unwrap();
}

fn check1(f: impl Fn(&Tensor<f64>) -> autograd::Result<Tensor<f64>>, x: &Tensor<f64>) {
    check(|xs| f(&xs[0]), std::slice::from_ref(x));
}

fn tensor(shape: &[usize], seed: u64) -> Tensor<f64> {
    Tensor::uniform(shape, -1.0, 1.0, seed)
}

/// Every multi-index of `shape` in row-major order.
fn indices(shape: &[usize]) -> Vec<Vec<usize>> {
    let mut all = vec![vec![]];
    for &d in shape {
        all = all
            .into_iter()
            .flat_map(|prefix| {
                (0..d).map(move |i| {
                    let mut p = prefix.clone();
                    p.push(i);
                    p
                })
            })
            .collect();
    }
    all
}

fn at(t: &Tensor<f64>, index: &[usize]) -> f64 {
    let mut flat = 0;
    for (i, d) in index.iter().zip(t.shape()) {
        flat = flat * d + i;
    }
    t.data()[flat]
}

/// A shape of rank `lo..hi` with sizes 1..4 (so size-1 axes are common).
fn shapes(lo: usize, hi: usize) -> impl Strategy<Value = Vec<usize>> {
    prop::collection::vec(1usize..4, lo..hi)
}

/// Checks that the backward of a linear op is its adjoint: `<op(x), r> = <x, op^T(r)>` with
/// `op^T(r)` the tape gradient of `sum(op(x) * r)`. Used on tensors above the parallel threshold.
fn assert_adjoint(op: impl Fn(&Tensor<f64>) -> autograd::Result<Tensor<f64>>, x: &Tensor<f64>) {
    let tape = Tape::new();
    let lx = tape.leaf(x);
    let y = op(&lx).unwrap();
    let r = tensor(y.shape(), 99);
    let loss = y.mul(&r).unwrap().sum().unwrap();
    let g = tape.backward(&loss).unwrap();
    let g = g.get(&lx).unwrap();
    let lhs: f64 = g.data().iter().zip(x.data()).map(|(a, b)| a * b).sum();
    let rhs = loss.item().unwrap();
    assert!(
        (lhs - rhs).abs() < 1e-9 * (1.0 + rhs.abs()),
        "{lhs} vs {rhs}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn reshape_squeeze_unsqueeze(shape in shapes(0, 4), seed in 0u64..1000) {
        let x = tensor(&shape, seed);
        let n = x.numel();
        let y = x.reshape(&[n]).unwrap();
        prop_assert_eq!(y.data(), x.data());
        check1(|x| x.reshape(&[x.numel()]), &x);
        check1(|x| x.unsqueeze(0)?.unsqueeze(-1)?.squeeze(0), &x);
        // Repeated use of one input through two views.
        check1(|x| x.reshape(&[1, x.numel()])?.mul(&x.reshape(&[x.numel(), 1])?), &x);
    }

    #[test]
    fn permute_moves_every_element(perm in shapes(1, 5).prop_flat_map(|s| {
        let r = s.len();
        (Just(s), Just((0..r).collect::<Vec<usize>>()).prop_shuffle())
    }), seed in 0u64..1000) {
        let (shape, perm) = perm;
        let x = tensor(&shape, seed);
        let axes: Vec<isize> = perm.iter().map(|&p| p as isize).collect();
        let y = x.permute(&axes).unwrap();
        for idx in indices(y.shape()) {
            let mut src = vec![0; shape.len()];
            for (i, &p) in perm.iter().enumerate() {
                src[p] = idx[i];
            }
            prop_assert_eq!(at(&y, &idx), at(&x, &src));
        }
        check1(|x| x.permute(&axes), &x);
        let last = shape.len() as isize - 1;
        check1(|x| x.transpose(0, last)?.mul(&x.transpose(0, last)?), &x);
    }

    #[test]
    fn concat_joins_in_order(shape in shapes(1, 4), axis_pick in 0usize..4, sizes in prop::collection::vec(1usize..4, 1..4), seed in 0u64..1000) {
        let axis = axis_pick % shape.len();
        let parts: Vec<Tensor<f64>> = sizes.iter().enumerate().map(|(i, &n)| {
            let mut s = shape.clone();
            s[axis] = n;
            tensor(&s, seed + i as u64)
        }).collect();
        let refs: Vec<&Tensor<f64>> = parts.iter().collect();
        let y = Tensor::concat(&refs, axis as isize).unwrap();
        let mut start = 0;
        for p in &parts {
            for idx in indices(p.shape()) {
                let mut j = idx.clone();
                j[axis] += start;
                prop_assert_eq!(at(&y, &j), at(p, &idx));
            }
            start += p.shape()[axis];
        }
        check(|xs| {
            let refs: Vec<&Tensor<f64>> = xs.iter().collect();
            Tensor::concat(&refs, axis as isize)
        }, &parts);
        // The same input twice.
        check1(|x| Tensor::concat(&[x, &x.mul_scalar(2.0)?, x], axis as isize), &parts[0]);
    }

    #[test]
    fn narrow_and_pad_are_adjoint_windows(shape in shapes(1, 5), axis_pick in 0usize..5, a in 0usize..4, b in 0usize..4, value in -2.0f64..2.0, seed in 0u64..1000) {
        let axis = axis_pick % shape.len();
        let x = tensor(&shape, seed);
        let n = shape[axis];
        let (start, len) = (a % n, 1 + b % (n - a % n));
        let y = x.narrow(axis as isize, start, len).unwrap();
        for idx in indices(y.shape()) {
            let mut j = idx.clone();
            j[axis] += start;
            prop_assert_eq!(at(&y, &idx), at(&x, &j));
        }
        check1(|x| x.narrow(axis as isize, start, len), &x);
        let pads: Vec<(usize, usize)> = (0..shape.len()).map(|i| ((a + i) % 3, (b + 2 * i) % 3)).collect();
        let p = x.pad_constant(&pads, value).unwrap();
        for idx in indices(p.shape()) {
            let inside: Option<Vec<usize>> = idx.iter().zip(&pads).zip(&shape)
                .map(|((&i, &(before, _)), &d)| i.checked_sub(before).filter(|&k| k < d))
                .collect();
            let want = inside.map_or(value, |j| at(&x, &j));
            prop_assert_eq!(at(&p, &idx), want);
        }
        check1(|x| x.pad_constant(&pads, value), &x);
    }

    #[test]
    fn flip_and_shift(shape in shapes(1, 5), axis_pick in 0usize..5, offset in -4isize..5, seed in 0u64..1000) {
        let axis = axis_pick % shape.len();
        let x = tensor(&shape, seed);
        let n = shape[axis];
        let f = x.flip(axis as isize).unwrap();
        let s = x.shift(axis as isize, offset).unwrap();
        for idx in indices(&shape) {
            let mut j = idx.clone();
            j[axis] = n - 1 - idx[axis];
            prop_assert_eq!(at(&f, &idx), at(&x, &j));
            let from = idx[axis] as isize - offset;
            let want = if (0..n as isize).contains(&from) {
                j[axis] = from as usize;
                at(&x, &j)
            } else {
                0.0
            };
            prop_assert_eq!(at(&s, &idx), want);
        }
        let back = f.flip(axis as isize).unwrap();
        prop_assert_eq!(back.data(), x.data());
        check1(|x| x.flip(axis as isize), &x);
        check1(|x| x.shift(axis as isize, offset)?.mul(x), &x);
    }
}

#[test]
fn zero_dimensional_tensors_reshape_and_pad() {
    let s = Tensor::<f64>::scalar(3.0);
    check1(|x| x.reshape(&[1, 1]), &s);
    check1(|x| x.unsqueeze(0)?.pad_constant(&[(1, 2)], 0.5), &s);
    check1(|x| x.permute(&[]), &s);
    assert_eq!(s.pad_constant(&[], 1.0).unwrap().data(), &[3.0]);
    assert!(s.flip(0).is_err() && s.narrow(0, 0, 1).is_err());
}

#[test]
fn large_tensors_take_the_parallel_paths() {
    // 64 * 33 * 40 = 84480 elements, above the parallel threshold.
    let x = tensor(&[64, 33, 40], 5);
    let y = x.permute(&[2, 0, 1]).unwrap();
    for idx in [[0, 0, 0], [39, 63, 32], [17, 5, 30]] {
        assert_eq!(at(&y, &idx), at(&x, &[idx[1], idx[2], idx[0]]));
    }
    assert_adjoint(|x| x.permute(&[2, 0, 1]), &x);
    assert_adjoint(|x| x.transpose(0, 1), &x);
    assert_adjoint(|x| x.narrow(1, 3, 20), &x);
    assert_adjoint(|x| x.pad_constant(&[(1, 0), (2, 3), (0, 4)], 0.0), &x);
    assert_adjoint(|x| x.flip(2), &x);
    assert_adjoint(|x| x.flip(0), &x);
    assert_adjoint(|x| x.shift(1, -5), &x);
    assert_adjoint(|x| Tensor::concat(&[x, &x.narrow(0, 0, 10)?], 0), &x);
    assert_adjoint(|x| Tensor::concat(&[x, x], 2), &x);
    let p = x.pad_constant(&[(0, 0), (1, 1), (0, 0)], 7.0).unwrap();
    assert_eq!(at(&p, &[10, 0, 3]), 7.0);
    assert_eq!(at(&p, &[10, 34, 39]), 7.0);
    assert_eq!(at(&p, &[10, 5, 39]), at(&x, &[10, 4, 39]));
}

#[test]
fn f32_agrees_with_f64() {
    let x = tensor(&[3, 4, 5], 2);
    let f = |x: &Tensor<f64>| {
        x.permute(&[1, 2, 0])?
            .flip(1)?
            .shift(0, 1)?
            .pad_constant(&[(1, 0), (0, 0), (2, 1)], 0.25)
    };
    let g = |x: &Tensor<f32>| {
        x.permute(&[1, 2, 0])?
            .flip(1)?
            .shift(0, 1)?
            .pad_constant(&[(1, 0), (0, 0), (2, 1)], 0.25)
    };
    let (a, b) = (f(&x).unwrap(), g(&x.to_f32()).unwrap());
    assert!(b.to_f64().allclose(&a, 1e-6, 1e-7));
}

#[test]
fn transposes_over_many_tiles_and_bands_match_the_index_formula() {
    // 300 x 270 planes: two 256-wide tiles each way, ragged at both edges (and inside the
    // 8 x 8 blocks of the f32 path), in several parallel bands.
    let x = tensor(&[2, 300, 270], 8);
    let t = x.transpose(1, 2).unwrap();
    let p = x.permute(&[2, 1, 0]).unwrap();
    assert_eq!(
        (t.shape(), p.shape()),
        (&[2, 270, 300][..], &[270, 300, 2][..])
    );
    for b in 0..2 {
        for i in 0..300 {
            for j in 0..270 {
                let v = at(&x, &[b, i, j]);
                assert_eq!(at(&t, &[b, j, i]), v, "transpose at {:?}", (b, i, j));
                assert_eq!(at(&p, &[j, i, b]), v, "permute at {:?}", (b, i, j));
            }
        }
    }
    assert_adjoint(|x| x.transpose(1, 2), &x);
    // f32 takes the 8 x 8 register-block path: the same values, edges included.
    let (t32, p32) = (
        x.to_f32().transpose(1, 2).unwrap(),
        x.to_f32().permute(&[2, 1, 0]).unwrap(),
    );
    assert_eq!(t32.to_f64().data(), t.to_f32().to_f64().data());
    assert_eq!(p32.to_f64().data(), p.to_f32().to_f64().data());
}
