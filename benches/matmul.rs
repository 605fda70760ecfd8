//! f32 matmul through the tape against faer alone, on 2 threads.
//!
//! Each size is timed three ways: faer's `matmul` into a preallocated output (the ceiling),
//! `Tensor::matmul` on tracked leaves (forward, recording a node), and forward + backward
//! through the tape (three GEMMs). Throughput is reported as elements/s where one "element"
//! is one FLOP (2 m n k per GEMM), so criterion's "Gelem/s" reads as GFLOP/s.

use autograd::{Tape, Tensor};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

/// As in the training binaries: freed large blocks are reused, so an op's output costs no
/// page faults (without it, a fresh 1 MiB output costs about 0.45 ms of faults here).
#[global_allocator]
static ALLOC: autograd::RecyclingAlloc = autograd::RecyclingAlloc::new(1 << 30);

const SIZES: [usize; 3] = [512, 1024, 2048];

fn two_threads() {
    // The target is stated for 2 threads; ignore the error if a pool already exists.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build_global();
}

fn matmul(c: &mut Criterion) {
    two_threads();
    let mut group = c.benchmark_group("matmul_f32");
    group.sample_size(10);
    group.warm_up_time(std::time::Duration::from_millis(500));
    group.measurement_time(std::time::Duration::from_secs(3));
    for n in SIZES {
        let a = Tensor::<f32>::uniform(&[n, n], -1.0, 1.0, 1);
        let b = Tensor::<f32>::uniform(&[n, n], -1.0, 1.0, 2);
        group.throughput(Throughput::Elements(2 * (n * n * n) as u64));

        let mut out = vec![0.0f32; n * n];
        group.bench_with_input(BenchmarkId::new("faer_alone", n), &n, |bench, &n| {
            bench.iter(|| {
                let lhs = faer::MatRef::from_row_major_slice(a.data(), n, n);
                let rhs = faer::MatRef::from_row_major_slice(b.data(), n, n);
                let dst = faer::MatMut::from_row_major_slice_mut(&mut out, n, n);
                faer::linalg::matmul::matmul(
                    dst,
                    faer::Accum::Replace,
                    lhs,
                    rhs,
                    1.0f32,
                    faer::Par::rayon(0),
                );
            })
        });

        group.bench_with_input(BenchmarkId::new("tape_forward", n), &n, |bench, _| {
            bench.iter(|| {
                let tape = Tape::new();
                let (la, lb) = (tape.leaf(&a), tape.leaf(&b));
                la.matmul(&lb).unwrap()
            })
        });

        group.throughput(Throughput::Elements(6 * (n * n * n) as u64));
        let seed = Tensor::<f32>::uniform(&[n, n], -1.0, 1.0, 3);
        group.bench_with_input(
            BenchmarkId::new("tape_forward_backward", n),
            &n,
            |bench, _| {
                bench.iter(|| {
                    let tape = Tape::new();
                    let (la, lb) = (tape.leaf(&a), tape.leaf(&b));
                    // sum(C * R) makes dL/dC = R, a dense cotangent like the perf anchors' `g`.
                    let loss = la.matmul(&lb).unwrap().mul(&seed).unwrap().sum().unwrap();
                    tape.backward(&loss).unwrap()
                })
            },
        );
    }
    group.finish();
}

/// faer alone and the tape forward timed in alternation (A, B, A, B, ...), so that the noise of
/// a shared machine falls on both alike; prints the medians and their ratio per size.
fn interleaved(_: &mut Criterion) {
    two_threads();
    for n in SIZES {
        let a = Tensor::<f32>::uniform(&[n, n], -1.0, 1.0, 1);
        let b = Tensor::<f32>::uniform(&[n, n], -1.0, 1.0, 2);
        let mut out = vec![0.0f32; n * n];
        let mut faer_alone = || {
            let lhs = faer::MatRef::from_row_major_slice(a.data(), n, n);
            let rhs = faer::MatRef::from_row_major_slice(b.data(), n, n);
            let dst = faer::MatMut::from_row_major_slice_mut(&mut out, n, n);
            let par = faer::Par::rayon(0);
            faer::linalg::matmul::matmul(dst, faer::Accum::Replace, lhs, rhs, 1.0f32, par);
        };
        let mut tape_forward = || {
            let tape = Tape::new();
            let (la, lb) = (tape.leaf(&a), tape.leaf(&b));
            std::hint::black_box(la.matmul(&lb).unwrap());
        };
        let time = |f: &mut dyn FnMut()| {
            let t = std::time::Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        };
        let (mut fa, mut tf) = (Vec::new(), Vec::new());
        let rounds = (2_000_000_000 / (n * n * n)).clamp(10, 200);
        for r in 0..rounds + 3 {
            let (x, y) = (time(&mut faer_alone), time(&mut tape_forward));
            if r >= 3 {
                fa.push(x);
                tf.push(y);
            }
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (fa, tf) = (median(&mut fa), median(&mut tf));
        let gflops = |ms: f64| 2.0 * (n * n * n) as f64 / ms / 1e6;
        println!(
            "interleaved matmul {n}: faer alone {fa:.3} ms ({:.0} GFLOP/s), tape forward {tf:.3} ms ({:.0} GFLOP/s), tape reaches {:.2} of faer",
            gflops(fa),
            gflops(tf),
            fa / tf
        );
    }
}

criterion_group!(benches, interleaved, matmul);
criterion_main!(benches);
