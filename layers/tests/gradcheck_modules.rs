//! Whole-module gradient checks in f64: the tape's gradient of sum(out * r) with respect to
//! every input element and every parameter element, against central finite differences.
//! Modules run in training mode (batch statistics), as in training.

use autograd::{Tape, Tensor};
use layers::{
    BnConfig, Forward, Fusion, GuideFilterLayer, Init, Module, Param, RandomWalk, StandardFusion,
};

type Run<'a> = dyn Fn(&Tape<f64>, &[Tensor<f64>]) -> layers::Result<Tensor<f64>> + 'a;

/// Worst relative error over every input and parameter element; errors are measured against
/// max(|analytic|, |numeric|, 1e-3 * largest numeric gradient of that tensor, 1e-5), the floors
/// keeping finite-difference noise (~1e-10 absolute here) on tiny or exactly-zero gradients
/// (the key projection's bias: softmax ignores a shift shared by a whole row) from counting.
fn worst_error(module: &dyn Module<f64>, inputs: &[Tensor<f64>], run: &Run) -> (f64, String) {
    let tape = Tape::new();
    let leaves: Vec<_> = inputs.iter().map(|x| tape.leaf(x)).collect();
    let out = run(&tape, &leaves).unwrap();
    let r = Tensor::<f64>::uniform(out.shape(), -1.0, 1.0, 99);
    let grads = tape.backward(&out.mul(&r).unwrap().sum().unwrap()).unwrap();

    let loss = |xs: &[Tensor<f64>]| -> f64 {
        let t = Tape::new();
        let _off = t.no_grad();
        let y = run(&t, xs).unwrap();
        y.data().iter().zip(r.data()).map(|(a, b)| a * b).sum()
    };
    let eps = 1e-6;
    let mut worst = (0.0, String::new());
    let mut compare = |what: String, analytic: &[f64], numeric: &[f64]| {
        let scale = numeric.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (i, (a, n)) in analytic.iter().zip(numeric).enumerate() {
            let rel = (a - n).abs() / a.abs().max(n.abs()).max(1e-3 * scale).max(1e-5);
            if rel > worst.0 {
                worst = (rel, format!("{what}[{i}]: analytic {a:e} numeric {n:e}"));
            }
        }
    };
    for (k, x) in inputs.iter().enumerate() {
        let numeric: Vec<f64> = (0..x.numel())
            .map(|j| {
                let at = |d: f64| {
                    let mut xs = inputs.to_vec();
                    let mut v = x.data().to_vec();
                    v[j] += d;
                    xs[k] = Tensor::from_vec(v, x.shape()).unwrap();
                    loss(&xs)
                };
                (at(eps) - at(-eps)) / (2.0 * eps)
            })
            .collect();
        compare(
            format!("input {k}"),
            grads.get(&leaves[k]).unwrap().data(),
            &numeric,
        );
    }
    for (name, p) in module.named_parameters() {
        let value = p.value();
        let numeric: Vec<f64> = (0..value.numel())
            .map(|j| {
                let at = |d: f64| {
                    let mut v = value.data().to_vec();
                    v[j] += d;
                    p.set(Tensor::from_vec(v, value.shape()).unwrap()).unwrap();
                    let l = loss(inputs);
                    p.set(value.clone()).unwrap();
                    l
                };
                (at(eps) - at(-eps)) / (2.0 * eps)
            })
            .collect();
        let analytic = grads
            .param(p.id())
            .unwrap_or_else(|| panic!("no gradient for {name}"));
        compare(name, analytic.data(), &numeric);
    }
    worst
}

/// Random values for every parameter, so that no gradient is trivially zero (gamma of the
/// random walk, biases and BN betas all start at 0).
fn randomise(module: &dyn Module<f64>, seed: u64) {
    for (i, (_, p)) in module.named_parameters().into_iter().enumerate() {
        let v = Tensor::uniform(&p.shape(), -0.8, 0.8, seed + i as u64);
        set(p, v);
    }
}

fn set(p: &Param<f64>, v: Tensor<f64>) {
    p.set(v).unwrap()
}

fn pair(shape: &[usize]) -> Vec<Tensor<f64>> {
    vec![
        Tensor::uniform(shape, -1.0, 1.0, 1),
        Tensor::uniform(shape, -1.0, 1.0, 2),
    ]
}

#[test]
fn guide_filter_layer_gradients_are_exact() {
    let m =
        GuideFilterLayer::<f64>::new(2, true, BnConfig::reference(), &mut Init::new(3)).unwrap();
    randomise(&m, 10);
    let (err, at) = worst_error(&m, &pair(&[2, 2, 3, 4]), &|t, x| {
        Ok(m.fuse(t, &x[0], &x[1])?.output)
    });
    assert!(err < 1e-4, "GFL: {at} (rel {err:e})");
}

#[test]
fn guide_ablation_gradients_are_exact() {
    let m =
        GuideFilterLayer::<f64>::new(2, false, BnConfig::reference(), &mut Init::new(4)).unwrap();
    randomise(&m, 20);
    let (err, at) = worst_error(&m, &pair(&[2, 2, 3, 3]), &|t, x| {
        Ok(m.fuse(t, &x[0], &x[1])?.output)
    });
    assert!(err < 1e-4, "GUIDE: {at} (rel {err:e})");
}

#[test]
fn standard_fusion_gradients_are_exact() {
    let m = StandardFusion::<f64>::new(1, BnConfig::reference(), &mut Init::new(5)).unwrap();
    randomise(&m, 30);
    let (err, at) = worst_error(&m, &pair(&[2, 1, 3, 3]), &|t, x| {
        Ok(m.fuse(t, &x[0], &x[1])?.output)
    });
    assert!(err < 1e-4, "STANDARD: {at} (rel {err:e})");
}

#[test]
fn random_walk_gradients_are_exact_with_and_without_projections() {
    let m = RandomWalk::<f64>::new(8, true, &mut Init::new(6)).unwrap();
    randomise(&m, 40);
    let x = vec![Tensor::uniform(&[2, 8, 2, 3], -1.0, 1.0, 3)];
    let (err, at) = worst_error(&m, &x, &|t, x| m.forward(t, &x[0]));
    assert!(err < 1e-4, "RandomWalk: {at} (rel {err:e})");

    let m = RandomWalk::<f64>::new(3, false, &mut Init::new(7)).unwrap();
    set(&m.gamma, Tensor::from_vec(vec![0.7], &[1]).unwrap());
    assert_eq!(m.num_parameters(), 1);
    let x = vec![Tensor::uniform(&[1, 3, 2, 2], -1.0, 1.0, 4)];
    let (err, at) = worst_error(&m, &x, &|t, x| m.forward(t, &x[0]));
    assert!(err < 1e-4, "projection-free RandomWalk: {at} (rel {err:e})");
}
