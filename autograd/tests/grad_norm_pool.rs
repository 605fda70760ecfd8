//! batch_norm2d, pooling, resizing and dropout2d: f64 gradchecks over proptest-generated
//! shapes, and value checks against their definitions.

use autograd::{
    gradcheck, update_running_stats, BatchNormMode, BatchStats, Error, GradcheckOptions, Tensor,
};
use proptest::prelude::*;

fn check(f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>, xs: &[Tensor<f64>]) {
    check_tol(f, xs, 1e-6);
}

fn check_tol(
    f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>,
    xs: &[Tensor<f64>],
    tol: f64,
) {
    gradcheck(f, xs, GradcheckOptions::default())
        .unwrap()
        .check(tol)
        .unwrap();
}

/// Batch norm's input gradients can be tiny (train mode: they nearly cancel; eval mode: a
/// small gamma), close to the finite-difference rounding of ~1e-9 absolute.
const BN_TOL: f64 = 1e-4;

fn t(shape: &[usize], seed: u64) -> Tensor<f64> {
    Tensor::uniform(shape, -1.0, 1.0, seed)
}

/// Distinct values (a shuffled ramp) so that max pooling has no ties to straddle.
fn distinct(shape: &[usize], seed: u64) -> Tensor<f64> {
    let n: usize = shape.iter().product();
    let keys = Tensor::<f64>::uniform(&[n], 0.0, 1.0, seed);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| keys.data()[a].total_cmp(&keys.data()[b]));
    let mut v = vec![0.0; n];
    for (rank, &i) in order.iter().enumerate() {
        v[i] = 2.0 * rank as f64 / n as f64 - 1.0;
    }
    Tensor::from_vec(v, shape).unwrap()
}

fn nchw() -> impl Strategy<Value = Vec<usize>> {
    (1usize..=3, 1usize..=3, 1usize..=6, 1usize..=6).prop_map(|(b, c, h, w)| vec![b, c, h, w])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn batch_norm_gradients_in_train_and_eval(shape in nchw(), seed in 0u64..1000, affine in any::<bool>()) {
        prop_assume!(shape[0] * shape[2] * shape[3] > 1);
        let c = shape[1];
        let (x, g, b) = (t(&shape, seed), t(&[c], seed + 1), t(&[c], seed + 2));
        let train = BatchNormMode::Train { eps: 1e-5 };
        if affine {
            check_tol(|v| Ok(v[0].batch_norm2d(Some(&v[1]), Some(&v[2]), train)?.0), &[x.clone(), g.clone(), b.clone()], BN_TOL);
        } else {
            check_tol(|v| Ok(v[0].batch_norm2d(None, None, train)?.0), std::slice::from_ref(&x), BN_TOL);
        }
        let (rm, rv) = (vec![0.3; c], vec![1.7; c]);
        let eval = BatchNormMode::Eval { running_mean: &rm, running_var: &rv, eps: 1e-5 };
        check_tol(|v| Ok(v[0].batch_norm2d(Some(&v[1]), Some(&v[2]), eval)?.0), &[x, g, b], BN_TOL);
    }

    #[test]
    fn pooling_gradients(shape in nchw(), seed in 0u64..1000, k in 1usize..=3, s in 1usize..=3, pad in 0usize..=1) {
        prop_assume!(2 * pad <= k && shape[2] + 2 * pad >= k && shape[3] + 2 * pad >= k);
        let x = distinct(&shape, seed);
        check(|v| v[0].max_pool2d((k, k), (s, s), (pad, pad)), std::slice::from_ref(&x));
        check(|v| v[0].avg_pool2d((k, k), (s, s), (pad, pad)), std::slice::from_ref(&x));
        check(|v| v[0].global_avg_pool2d(), &[x]);
    }

    #[test]
    fn resize_gradients(shape in nchw(), seed in 0u64..1000, ho in 1usize..=9, wo in 1usize..=9, corners in any::<bool>()) {
        let x = t(&shape, seed);
        check(|v| v[0].resize_bilinear((ho, wo), corners), std::slice::from_ref(&x));
        check(|v| v[0].resize_nearest((ho, wo)), &[x]);
    }

    #[test]
    fn bilinear_resize_of_a_constant_is_that_constant(shape in nchw(), ho in 1usize..=12, wo in 1usize..=12, corners in any::<bool>(), value in -3.0f64..3.0) {
        let y = Tensor::full(&shape, value).resize_bilinear((ho, wo), corners).unwrap();
        prop_assert_eq!(y.shape(), &[shape[0], shape[1], ho, wo]);
        prop_assert!(y.data().iter().all(|v| (v - value).abs() < 1e-12));
    }

    #[test]
    fn dropout2d_gradients_and_whole_channels(shape in nchw(), seed in 0u64..1000, p in 0.1f64..0.9) {
        let x = t(&shape, seed);
        check(|v| v[0].dropout2d(p, seed, true), std::slice::from_ref(&x));
        let y = x.dropout2d(p, seed, true).unwrap();
        let plane = shape[2] * shape[3];
        for (yp, xp) in y.data().chunks(plane).zip(x.data().chunks(plane)) {
            let dropped = yp.iter().all(|v| *v == 0.0);
            let kept = yp.iter().zip(xp).all(|(y, x)| (y - x / (1.0 - p)).abs() < 1e-12);
            prop_assert!(dropped || kept, "a channel is neither dropped nor scaled");
        }
    }
}

#[test]
fn batch_norm_normalises_and_reports_both_variances() {
    let x = Tensor::<f64>::normal(&[2, 3, 4, 5], 2.0, 3.0, 9);
    let (y, stats) = x
        .batch_norm2d(None, None, BatchNormMode::Train { eps: 0.0 })
        .unwrap();
    let stats = stats.unwrap();
    let n = 2.0 * 20.0;
    for c in 0..3 {
        let vals: Vec<f64> = (0..2)
            .flat_map(|b| x.data()[(b * 3 + c) * 20..(b * 3 + c + 1) * 20].to_vec())
            .collect();
        let mean = vals.iter().sum::<f64>() / n;
        let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        assert!((stats.mean[c] - mean).abs() < 1e-12);
        assert!((stats.var_biased[c] - var).abs() < 1e-10);
        assert!((stats.var_unbiased[c] - var * n / (n - 1.0)).abs() < 1e-10);
        let out: Vec<f64> = (0..2)
            .flat_map(|b| y.data()[(b * 3 + c) * 20..(b * 3 + c + 1) * 20].to_vec())
            .collect();
        let om = out.iter().sum::<f64>() / n;
        let ov = out.iter().map(|v| (v - om).powi(2)).sum::<f64>() / n;
        assert!(
            om.abs() < 1e-12 && (ov - 1.0).abs() < 1e-10,
            "channel {c}: mean {om}, var {ov}"
        );
    }
    assert!(matches!(
        Tensor::<f64>::zeros(&[1, 2, 1, 1]).batch_norm2d(
            None,
            None,
            BatchNormMode::Train { eps: 1e-5 }
        ),
        Err(Error::InvalidShape {
            op: "batch_norm2d",
            ..
        })
    ));
    let short = BatchNormMode::Eval {
        running_mean: &[0.0],
        running_var: &[1.0],
        eps: 1e-5,
    };
    assert!(matches!(
        x.batch_norm2d(None, None, short),
        Err(Error::ShapeMismatch {
            op: "batch_norm2d",
            ..
        })
    ));
}

#[test]
fn running_stats_use_the_chosen_variance() {
    let stats = BatchStats {
        mean: vec![1.0, 2.0],
        var_biased: vec![4.0, 8.0],
        var_unbiased: vec![5.0, 10.0],
    };
    let (mut m, mut v) = (vec![0.0f64, 0.0], vec![1.0, 1.0]);
    update_running_stats(&mut m, &mut v, &stats, 0.1, false);
    assert!((m[1] - 0.2).abs() < 1e-15 && (v[0] - (0.9 + 0.4)).abs() < 1e-15);
    let mut v2 = vec![1.0, 1.0];
    update_running_stats(&mut m, &mut v2, &stats, 0.1, true);
    assert!((v2[1] - (0.9 + 1.0)).abs() < 1e-15);
}

#[test]
fn max_pool_picks_window_maxima_and_rejects_bad_windows() {
    let x = Tensor::<f32>::from_vec((0..16).map(|v| v as f32).collect(), &[1, 1, 4, 4]).unwrap();
    let y = x.max_pool2d((2, 2), (2, 2), (0, 0)).unwrap();
    assert_eq!(y.data(), &[5.0, 7.0, 13.0, 15.0]);
    // Padding reads as -inf, so a padded corner window holds the corner value itself.
    let y = x.max_pool2d((3, 3), (2, 2), (1, 1)).unwrap();
    assert_eq!(y.shape(), &[1, 1, 2, 2]);
    assert_eq!(y.data(), &[5.0, 7.0, 13.0, 15.0]);
    let a = x.avg_pool2d((3, 3), (2, 2), (1, 1)).unwrap();
    assert!((a.data()[0] - (0.0 + 1.0 + 4.0 + 5.0) / 9.0).abs() < 1e-6);
    assert!(x.max_pool2d((2, 2), (2, 2), (2, 2)).is_err());
    assert!(x.max_pool2d((5, 5), (1, 1), (0, 0)).is_err());
    assert!(x.avg_pool2d((2, 2), (0, 2), (0, 0)).is_err());
    let g = x.global_avg_pool2d().unwrap();
    assert_eq!(g.shape(), &[1, 1, 1, 1]);
    assert!((g.data()[0] - 7.5).abs() < 1e-6);
    assert!(matches!(
        Tensor::<f32>::zeros(&[4, 4]).global_avg_pool2d(),
        Err(Error::RankMismatch { expected: 4, .. })
    ));
    assert!(matches!(
        Tensor::<f32>::zeros(&[1, 1, 0, 4]).global_avg_pool2d(),
        Err(Error::InvalidShape { .. })
    ));
}

#[test]
fn dropout2d_is_seeded_and_the_identity_in_eval() {
    let x = Tensor::<f32>::ones(&[4, 16, 2, 2]);
    let a = x.dropout2d(0.5, 3, true).unwrap();
    assert_eq!(a.data(), x.dropout2d(0.5, 3, true).unwrap().data());
    assert_ne!(a.data(), x.dropout2d(0.5, 4, true).unwrap().data());
    let dropped = a.data().chunks(4).filter(|p| p[0] == 0.0).count();
    assert!(
        (16..=48).contains(&dropped),
        "{dropped} of 64 channels dropped at p = 0.5"
    );
    assert_eq!(x.dropout2d(0.5, 3, false).unwrap().data(), x.data());
    assert!(x
        .dropout2d(1.0, 3, true)
        .unwrap()
        .data()
        .iter()
        .all(|v| *v == 0.0));
    assert!(x.dropout2d(1.5, 3, true).is_err());
}

#[test]
fn nearest_resize_repeats_pixels() {
    let x = Tensor::<f64>::from_vec(vec![1.0, 2.0, 3.0, 4.0], &[1, 1, 2, 2]).unwrap();
    let y = x.resize_nearest((4, 4)).unwrap();
    assert_eq!(&y.data()[..8], &[1.0, 1.0, 2.0, 2.0, 1.0, 1.0, 2.0, 2.0]);
    let down = y.resize_nearest((2, 2)).unwrap();
    assert_eq!(down.data(), x.data());
    assert!(matches!(
        x.resize_bilinear((0, 3), false),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        Tensor::<f64>::zeros(&[1, 1, 0, 2]).resize_nearest((2, 2)),
        Err(Error::InvalidShape { .. })
    ));
}
