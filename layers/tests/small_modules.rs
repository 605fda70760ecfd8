//! Batch norm's two flavours and modes, dropout's seeding, Linear, and Sequential naming.

use autograd::{Tape, Tensor};
use layers::{
    BatchNorm2d, BnConfig, Conv2d, Dropout2d, Forward, Init, Linear, Module, Relu, Sequential,
};

/// x of shape (2, 2, 1, 2): channel 0 holds [1, 2, 3, 6], channel 1 holds [-1, -1, 1, 1].
fn x() -> Tensor<f64> {
    Tensor::from_vec(
        vec![1.0, 2.0, -1.0, -1.0, 3.0, 6.0, 1.0, 1.0],
        &[2, 2, 1, 2],
    )
    .unwrap()
}

#[test]
fn reference_batch_norm_tracks_the_biased_variance_and_never_counts() {
    let bn = BatchNorm2d::<f64>::new(2, BnConfig::reference()).unwrap();
    let tape = Tape::new();
    bn.forward(&tape, &x()).unwrap();
    // Channel 0: mean 3, biased var (4+1+0+9)/4 = 3.5; channel 1: mean 0, var 1.
    let rm = bn.running_mean.value();
    let rv = bn.running_var.value();
    assert!((rm.data()[0] - 0.3).abs() < 1e-12 && rm.data()[1].abs() < 1e-12);
    assert!((rv.data()[0] - (0.9 + 0.35)).abs() < 1e-12);
    assert!((rv.data()[1] - 1.0).abs() < 1e-12);
    assert_eq!(bn.num_batches_tracked.get(), 0);
    // The reference's second forward runs under no_grad in train mode: it updates again.
    {
        let _off = tape.no_grad();
        bn.forward(&tape, &x()).unwrap();
    }
    assert!((bn.running_mean.value().data()[0] - (0.9 * 0.3 + 0.3)).abs() < 1e-12);
}

#[test]
fn torch_batch_norm_tracks_the_unbiased_variance_and_counts() {
    let bn = BatchNorm2d::<f64>::new(2, BnConfig::torch()).unwrap();
    bn.forward(&Tape::new(), &x()).unwrap();
    // Unbiased: 14/3 and 4/3.
    let rv = bn.running_var.value();
    assert!((rv.data()[0] - (0.9 + 0.1 * 14.0 / 3.0)).abs() < 1e-12);
    assert!((rv.data()[1] - (0.9 + 0.1 * 4.0 / 3.0)).abs() < 1e-12);
    assert_eq!(bn.num_batches_tracked.get(), 1);
}

#[test]
fn eval_batch_norm_uses_the_running_statistics_and_changes_nothing() {
    let bn = BatchNorm2d::<f64>::new(2, BnConfig::reference()).unwrap();
    bn.running_mean
        .set(Tensor::from_vec(vec![1.0, -1.0], &[2]).unwrap())
        .unwrap();
    bn.running_var
        .set(Tensor::from_vec(vec![4.0, 0.25], &[2]).unwrap())
        .unwrap();
    bn.eval();
    let y = bn.forward(&Tape::new(), &x()).unwrap();
    let eps = 1e-5f64;
    let want0 = (1.0 - 1.0) / (4.0 + eps).sqrt();
    let want1 = (-1.0 + 1.0) / (0.25 + eps).sqrt();
    let want3 = (-1.0f64 + 1.0) / (0.25 + eps).sqrt();
    assert!((y.data()[0] - want0).abs() < 1e-12);
    assert!((y.data()[2] - want1).abs() < 1e-12 && (y.data()[3] - want3).abs() < 1e-12);
    assert!((y.data()[1] - 1.0 / (4.0 + eps).sqrt()).abs() < 1e-12);
    assert_eq!(bn.running_mean.value().data(), &[1.0, -1.0]);
}

#[test]
fn dropout_drops_whole_channels_reproducibly_and_only_in_training() {
    let x = Tensor::<f64>::ones(&[4, 16, 3, 3]);
    let tape = Tape::new();
    let a = Dropout2d::new(0.5, 11).unwrap();
    let first = Forward::<f64>::forward(&a, &tape, &x).unwrap();
    let second = Forward::<f64>::forward(&a, &tape, &x).unwrap();
    assert_ne!(first.data(), second.data(), "each call draws a new mask");
    for plane in first.data().chunks(9) {
        assert!(plane.iter().all(|&v| v == 0.0) || plane.iter().all(|&v| v == 2.0));
    }
    let b = Dropout2d::new(0.5, 11).unwrap();
    assert_eq!(
        Forward::<f64>::forward(&b, &tape, &x).unwrap().data(),
        first.data()
    );
    Module::<f64>::eval(&b);
    assert_eq!(
        Forward::<f64>::forward(&b, &tape, &x).unwrap().data(),
        x.data()
    );
    assert!(Dropout2d::new(1.0, 0).is_err());
}

#[test]
fn linear_is_x_times_w_transposed_plus_b_with_gradients() {
    let lin = Linear::<f64>::new(3, 2, true, &mut Init::new(0)).unwrap();
    lin.weight
        .set(Tensor::from_vec(vec![1.0, 2.0, 3.0, -1.0, 0.0, 1.0], &[2, 3]).unwrap())
        .unwrap();
    lin.bias
        .as_ref()
        .unwrap()
        .set(Tensor::from_vec(vec![0.5, -0.5], &[2]).unwrap())
        .unwrap();
    let tape = Tape::new();
    let x = tape.leaf(&Tensor::from_vec(vec![1.0, 1.0, 2.0], &[1, 3]).unwrap());
    let y = lin.forward(&tape, &x).unwrap();
    assert_eq!(y.data(), &[9.5, 0.5]);
    let g = tape.backward(&y.sum().unwrap()).unwrap();
    // d sum / dW[o, i] = x[i]; d sum / dx[i] = sum_o W[o, i].
    assert_eq!(
        g.param(lin.weight.id()).unwrap().data(),
        &[1.0, 1.0, 2.0, 1.0, 1.0, 2.0]
    );
    assert_eq!(g.get(&x).unwrap().data(), &[0.0, 2.0, 4.0]);
}

#[test]
fn sequential_names_children_by_index_and_modes_reach_every_child() {
    let mut init = Init::new(0);
    let seq = Sequential::<f32>::new()
        .push(Conv2d::square(1, 2, 3, 1, 1, true, &mut init).unwrap())
        .push(BatchNorm2d::new(2, BnConfig::reference()).unwrap())
        .push(Relu);
    let names: Vec<String> = seq.state_entries().into_iter().map(|(n, _)| n).collect();
    assert_eq!(
        names,
        [
            "0.weight",
            "0.bias",
            "1.weight",
            "1.bias",
            "1.running_mean",
            "1.running_var",
            "1.num_batches_tracked"
        ]
    );
    assert_eq!(seq.num_parameters(), 2 * 9 + 2 + 2 + 2);
    seq.eval();
    let bn_mode = |seq: &Sequential<f32>| {
        let mut modes = Vec::new();
        seq.visit("", &mut |_, e| {
            if let layers::Entry::Mode(m) = e {
                modes.push(m.get());
            }
        });
        modes
    };
    assert_eq!(bn_mode(&seq), vec![false]);
    seq.train();
    assert_eq!(bn_mode(&seq), vec![true]);
}
