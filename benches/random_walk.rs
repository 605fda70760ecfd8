//! The softmax-affinity random walk in f32 on the global rayon pool (2 threads here):
//! - the model's footprint supervision module: d = 8, c = 64, N = 46 x 80;
//! - the peer shapes of docs/method.md §8: the paper's form F' = alpha V softmax(F^T F)^T + F with
//!   Q = K = V = F, C = 64, n = 32x32 and 64x64, gradients for F and alpha, F ~ N(0,1) C^-1/4;
//! - the denormal hazard: the same op with unscaled N(0,1) features (logits of std 8, a nearly
//!   one-hot softmax) must run as fast as with scaled ones.
//!
//! Before the timings, the peak heap bytes of one forward+backward are printed (counting
//! allocator), next to what PyTorch needs (benches/compare/dynamic_ops.py).
//!
//! Run: `cargo bench --bench random_walk`.

use std::time::Duration;

use autograd::{random_walk, RandomWalkMode, Tape, Tensor};
use criterion::{criterion_group, Criterion};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::peak_mib;

const MODES: [(&str, RandomWalkMode); 2] = [
    ("full", RandomWalkMode::Full),
    ("blocked256", RandomWalkMode::Blocked { rows: 256 }),
];

/// Features F (1, C, n) with the given standard deviation.
fn features(c: usize, n: usize, std: f64) -> Tensor<f32> {
    Tensor::normal(&[1, c, n], 0.0, std, 1)
}

/// One forward+backward of the paper's form with the residual: grads for F and alpha.
fn paper_step(f: &Tensor<f32>, alpha: &Tensor<f32>, r: &Tensor<f32>, mode: RandomWalkMode) {
    let tape = Tape::new();
    let (fl, al) = (tape.leaf(f), tape.leaf(alpha));
    let o = random_walk(&fl, &fl, &fl, mode).unwrap();
    let out = o.mul(&al).unwrap().add(&fl).unwrap();
    let g = tape.backward_with(&out, r).unwrap();
    assert!(g.get(&fl).is_some() && g.get(&al).is_some());
}

/// One forward+backward of the module's form (separate Q, K, V).
fn module_step(qkv: &[Tensor<f32>; 3], r: &Tensor<f32>, mode: RandomWalkMode) {
    let tape = Tape::new();
    let [q, k, v] = qkv.clone().map(|t| tape.leaf(&t));
    let out = random_walk(&q, &k, &v, mode).unwrap();
    tape.backward_with(&out, r).unwrap();
}

fn module_inputs() -> [Tensor<f32>; 3] {
    let n = 46 * 80;
    [
        Tensor::normal(&[1, 8, n], 0.0, 0.6, 1),
        Tensor::normal(&[1, 8, n], 0.0, 0.6, 2),
        Tensor::normal(&[1, 64, n], 0.0, 1.0, 3),
    ]
}

/// Peak heap of one forward+backward per configuration, printed once before the timings.
fn memory_report() {
    // The first GEMM allocates faer's process-wide packing buffer: keep it out of the figures.
    paper_step(
        &features(8, 64, 1.0),
        &Tensor::full(&[1], 0.5),
        &features(8, 64, 1.0),
        RandomWalkMode::Full,
    );
    for n in [1024, 4096, 16384] {
        let f = features(64, n, 64f64.powf(-0.25));
        let r = features(64, n, 1.0);
        let alpha = Tensor::full(&[1], 0.5);
        for (name, mode) in MODES {
            if n == 16384 && mode == RandomWalkMode::Full {
                continue; // 1 GiB of softmax: the blocked mode is the one for this size
            }
            let mib = peak_mib(|| paper_step(&f, &alpha, &r, mode));
            println!("peak-memory random_walk paper C64 n{n} {name} fwd+bwd: {mib:.1} MiB");
        }
    }
    let qkv = module_inputs();
    let r = features(64, 46 * 80, 1.0);
    for (name, mode) in MODES {
        let mib = peak_mib(|| module_step(&qkv, &r, mode));
        println!("peak-memory random_walk module d8 c64 n3680 {name} fwd+bwd: {mib:.1} MiB");
    }
}

fn config(c: &mut Criterion) -> criterion::BenchmarkGroup<'_, criterion::measurement::WallTime> {
    let mut g = c.benchmark_group("random_walk");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    g
}

fn module_shape(c: &mut Criterion) {
    let qkv = module_inputs();
    let r = features(64, 46 * 80, 1.0);
    let mut g = config(c);
    for (name, mode) in MODES {
        g.bench_function(format!("module_d8_c64_n3680/{name}/fwd"), |b| {
            b.iter(|| random_walk(&qkv[0], &qkv[1], &qkv[2], mode).unwrap())
        });
        g.bench_function(format!("module_d8_c64_n3680/{name}/fwd+bwd"), |b| {
            b.iter(|| module_step(&qkv, &r, mode))
        });
    }
    g.finish();
}

fn peer_shapes(c: &mut Criterion) {
    let mut g = config(c);
    let alpha = Tensor::full(&[1], 0.5);
    for n in [1024, 4096] {
        let f = features(64, n, 64f64.powf(-0.25));
        let r = features(64, n, 1.0);
        for (name, mode) in MODES {
            g.bench_function(format!("paper_C64_n{n}/{name}/fwd"), |b| {
                b.iter(|| random_walk(&f, &f, &f, mode).unwrap())
            });
            g.bench_function(format!("paper_C64_n{n}/{name}/fwd+bwd"), |b| {
                b.iter(|| paper_step(&f, &alpha, &r, mode))
            });
        }
    }
    g.finish();
}

/// Scaled (logits std ~1) against unscaled (std ~8, diagonal ~64) features at n = 4096: the
/// second writes float32 denormals without FTZ/DAZ.
fn logit_scale(c: &mut Criterion) {
    let mut g = config(c);
    let alpha = Tensor::full(&[1], 0.5);
    let n = 4096;
    let r = features(64, n, 1.0);
    for (name, std) in [("scaled", 64f64.powf(-0.25)), ("unscaled", 1.0)] {
        let f = features(64, n, std);
        g.bench_function(format!("logits_{name}_C64_n4096/full/fwd+bwd"), |b| {
            b.iter(|| paper_step(&f, &alpha, &r, RandomWalkMode::Full))
        });
    }
    g.finish();
}

criterion_group!(benches, module_shape, peer_shapes, logit_scale);

fn main() {
    memory_report();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
