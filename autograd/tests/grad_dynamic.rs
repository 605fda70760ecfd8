//! Gradchecks (f64, finite differences) of the dynamic-filter ops (local_conv2d, channel_mix)
//! and the random walk over proptest-generated shapes.

use autograd::{gradcheck, random_walk, GradcheckOptions, RandomWalkMode, Tensor};
use proptest::prelude::*;

const TOL: f64 = 1e-6;
/// The random walk with large logits has a sharp softmax: the finite differences themselves are
/// off by ~1e-6 relative (the exact-gradient comparison in equivalence.rs is the tight check).
const SOFTMAX_TOL: f64 = 1e-5;

fn check_with(
    f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>,
    xs: &[Tensor<f64>],
    eps: f64,
    tol: f64,
) {
    let opts = GradcheckOptions {
        eps,
        ..GradcheckOptions::default()
    };
    gradcheck(f, xs, opts).unwrap().check(tol).unwrap();
}

/// For ops linear in each input (local_conv2d, channel_mix) a central difference is exact for
/// any step, so a large step keeps rounding noise (~1e-16 |L| / eps) far below the tolerance.
fn check(f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>, xs: &[Tensor<f64>]) {
    check_with(f, xs, 1e-3, TOL);
}

fn check_walk(f: impl Fn(&[Tensor<f64>]) -> autograd::Result<Tensor<f64>>, xs: &[Tensor<f64>]) {
    check_with(f, xs, 1e-6, SOFTMAX_TOL);
}

fn normal(shape: &[usize], std: f64, seed: u64) -> Tensor<f64> {
    Tensor::normal(shape, 0.0, std, seed)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn local_conv2d_per_channel_and_shared(
        b in 1usize..3, c in 1usize..4, h in 1usize..7, w in 1usize..7,
        kernel in prop::sample::select(vec![1usize, 3, 5]), dilation in 1usize..3,
        shared in any::<bool>(), seed in 0u64..1000,
    ) {
        let taps = kernel * kernel;
        let kc = if shared { taps } else { c * taps };
        let x = normal(&[b, c, h, w], 1.0, seed);
        let k = normal(&[b, kc, h, w], 1.0, seed + 1);
        check(|t| t[0].local_conv2d(&t[1], kernel, dilation), &[x, k]);
    }

    #[test]
    fn channel_mix_per_image_and_per_pixel(
        b in 1usize..3, ci in 1usize..4, co in 1usize..4, h in 1usize..5, w in 1usize..5,
        seed in 0u64..1000,
    ) {
        let x = normal(&[b, ci, h, w], 1.0, seed);
        let per_image = normal(&[b, co, ci], 1.0, seed + 1);
        check(|t| t[0].channel_mix(&t[1]), &[x.clone(), per_image]);
        let per_pixel = normal(&[b, co * ci, h, w], 1.0, seed + 2);
        check(|t| t[0].channel_mix(&t[1]), &[x, per_pixel]);
    }

    #[test]
    fn random_walk_both_modes(
        b in 1usize..3, d in 1usize..4, c in 1usize..4, n in 1usize..24,
        rows in 1usize..8, scale in prop::sample::select(vec![0.5, 3.0]), seed in 0u64..1000,
    ) {
        let q = normal(&[b, d, n], scale, seed);
        let k = normal(&[b, d, n], scale, seed + 1);
        let v = normal(&[b, c, n], 1.0, seed + 2);
        let xs = [q, k, v];
        check_walk(|t| random_walk(&t[0], &t[1], &t[2], RandomWalkMode::Full), &xs);
        check_walk(|t| random_walk(&t[0], &t[1], &t[2], RandomWalkMode::Blocked { rows }), &xs);
    }
}

/// The paper's form Q = K = V = F: one input used three times.
#[test]
fn random_walk_with_one_feature_map_for_all_three_roles() {
    let f = normal(&[1, 3, 10], 1.0, 7);
    check_walk(
        |t| random_walk(&t[0], &t[0], &t[0], RandomWalkMode::Full),
        std::slice::from_ref(&f),
    );
    check_walk(
        |t| random_walk(&t[0], &t[0], &t[0], RandomWalkMode::Blocked { rows: 3 }),
        std::slice::from_ref(&f),
    );
}

/// Large-magnitude logits (differences of tens to hundreds): the softmax is nearly one-hot but
/// the gradient stays exact, and N of a few hundred exercises the parallel paths.
#[test]
fn random_walk_with_large_logits_and_a_few_hundred_nodes() {
    let (b, d, c, n) = (1, 2, 2, 300);
    let q = normal(&[b, d, n], 6.0, 11);
    let k = normal(&[b, d, n], 6.0, 12);
    let v = normal(&[b, c, n], 1.0, 13);
    // One varied input at a time keeps the number of finite differences down.
    let (k2, v2) = (k.clone(), v.clone());
    check_walk(
        move |t| random_walk(&t[0], &k2, &v2, RandomWalkMode::Blocked { rows: 64 }),
        std::slice::from_ref(&q),
    );
    let (q2, v3) = (q.clone(), v.clone());
    check_walk(
        move |t| random_walk(&q2, &t[0], &v3, RandomWalkMode::Full),
        std::slice::from_ref(&k),
    );
}

/// Filters in f32 agree with the f64 ones to float precision.
#[test]
fn f32_matches_f64() {
    let x = normal(&[2, 3, 9, 11], 1.0, 1);
    let k = normal(&[2, 27, 9, 11], 1.0, 2);
    let y64 = x.local_conv2d(&k, 3, 2).unwrap();
    let y32 = x.to_f32().local_conv2d(&k.to_f32(), 3, 2).unwrap();
    assert!(y32.to_f64().max_abs_diff(&y64) < 1e-5);
    let q = normal(&[1, 4, 200], 1.0, 3);
    let v = normal(&[1, 5, 200], 1.0, 4);
    let o64 = random_walk(&q, &q, &v, RandomWalkMode::Full).unwrap();
    let o32 = random_walk(
        &q.to_f32(),
        &q.to_f32(),
        &v.to_f32(),
        RandomWalkMode::Blocked { rows: 37 },
    )
    .unwrap();
    assert!(o32.to_f64().max_abs_diff(&o64) < 1e-5);
}
