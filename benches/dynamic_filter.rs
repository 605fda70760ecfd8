//! Dynamic filters in f32 on the global rayon pool (2 threads here):
//! - local_conv2d (per-channel 3x3 filters per pixel) at the guide filter layer's shapes in the
//!   model (C = 16/32/64 at 180x320, 90x160, 45x80, 23x40), forward and forward+backward;
//! - the peer shape of docs/method.md §8: C = 64, 64x64, k = 3, Cout = 64, local_conv2d followed
//!   by a per-pixel channel mix (Kc of 64 MiB), gradients for X, Ks and Kc; PyTorch's best
//!   there is 25 ms forward and 70 ms forward+backward (benches/compare/dynamic_ops.py).
//!
//! Before the timings, the peak heap bytes of one forward+backward are printed (counting
//! allocator), in all and beyond the input gradients themselves.
//!
//! Run: `cargo bench --bench dynamic_filter`.

use std::time::Duration;

use autograd::{Tape, Tensor};
use criterion::{criterion_group, BenchmarkId, Criterion};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::peak_mib;

/// Peak heap MiB of `step` on top of what was live before, and the MiB of the input gradients
/// (the part no implementation can avoid).
fn report(name: &str, inputs: &[&Tensor<f32>], step: impl FnOnce()) {
    let peak = peak_mib(step);
    let grads = inputs.iter().map(|t| t.numel() * 4).sum::<usize>() as f64 / (1 << 20) as f64;
    println!(
        "peak-memory {name} fwd+bwd: {peak:.1} MiB ({:.1} MiB beyond the gradients)",
        peak - grads
    );
}

fn memory_report() {
    for (c, h, w) in MODEL_SHAPES {
        let (x, k) = inputs(c, h, w);
        let r = Tensor::<f32>::normal(&[1, c, h, w], 0.0, 1.0, 3);
        report(&format!("local_conv2d C{c}_{h}x{w}"), &[&x, &k], || {
            local_conv_step(&x, &k, &r);
        });
    }
    let (x, ks, kc, r) = peer_inputs();
    report("dyn filter C64_64x64_k3_Cout64", &[&x, &ks, &kc], || {
        peer_step(&x, &ks, &kc, &r);
    });
}

/// One forward+backward of `local_conv2d(x, k)` with the output gradient `r`, gradients for
/// x and k: the work of PyTorch's `y.backward(r)`.
fn local_conv_step(x: &Tensor<f32>, k: &Tensor<f32>, r: &Tensor<f32>) {
    let tape = Tape::new();
    let (xl, kl) = (tape.leaf(x), tape.leaf(k));
    let y = xl.local_conv2d(&kl, 3, 1).unwrap();
    tape.backward_with(&y, r).unwrap();
}

/// local_conv2d's (C, H, W) at the four guide filter layers for a 360x640 input.
const MODEL_SHAPES: [(usize, usize, usize); 4] =
    [(16, 180, 320), (32, 90, 160), (64, 45, 80), (64, 23, 40)];

fn inputs(c: usize, h: usize, w: usize) -> (Tensor<f32>, Tensor<f32>) {
    (
        Tensor::normal(&[1, c, h, w], 0.0, 1.0, 1),
        Tensor::normal(&[1, 9 * c, h, w], 0.0, 0.3, 2),
    )
}

fn local_conv(cr: &mut Criterion) {
    let mut g = cr.benchmark_group("local_conv2d");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (c, h, w) in MODEL_SHAPES {
        let (x, k) = inputs(c, h, w);
        let id = format!("C{c}_{h}x{w}");
        g.bench_function(BenchmarkId::new("fwd", &id), |b| {
            b.iter(|| x.local_conv2d(&k, 3, 1).unwrap())
        });
        let r = Tensor::<f32>::normal(&[1, c, h, w], 0.0, 1.0, 3);
        g.bench_function(BenchmarkId::new("fwd+bwd", &id), |b| {
            b.iter(|| local_conv_step(&x, &k, &r))
        });
    }
    g.finish();
}

/// The peer "dynamic filter": Y = channel_mix(local_conv2d(X, Ks), Kc) with per-pixel Kc.
fn peer_inputs() -> (Tensor<f32>, Tensor<f32>, Tensor<f32>, Tensor<f32>) {
    let (c, co, h, w) = (64, 64, 64, 64);
    (
        Tensor::normal(&[1, c, h, w], 0.0, 1.0, 1),
        Tensor::normal(&[1, 9 * c, h, w], 0.0, 1.0, 2),
        Tensor::normal(&[1, co * c, h, w], 0.0, 1.0, 3),
        Tensor::normal(&[1, co, h, w], 0.0, 1.0, 4),
    )
}

fn peer_step(x: &Tensor<f32>, ks: &Tensor<f32>, kc: &Tensor<f32>, r: &Tensor<f32>) {
    let tape = Tape::new();
    let (xl, ksl, kcl) = (tape.leaf(x), tape.leaf(ks), tape.leaf(kc));
    let y = xl
        .local_conv2d(&ksl, 3, 1)
        .unwrap()
        .channel_mix(&kcl)
        .unwrap();
    tape.backward_with(&y, r).unwrap();
}

fn peer_dynamic_filter(cr: &mut Criterion) {
    let (x, ks, kc, r) = peer_inputs();
    let mut g = cr.benchmark_group("dynamic_filter_peer");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    g.bench_function("C64_64x64_k3_Cout64/fwd", |b| {
        b.iter(|| x.local_conv2d(&ks, 3, 1).unwrap().channel_mix(&kc).unwrap())
    });
    g.bench_function("C64_64x64_k3_Cout64/fwd+bwd", |b| {
        b.iter(|| peer_step(&x, &ks, &kc, &r))
    });
    g.finish();
}

criterion_group!(benches, local_conv, peer_dynamic_filter);

fn main() {
    memory_report();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
