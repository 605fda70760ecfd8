//! Memory-bound kernels on 16 MiB f32 tensors (4 Mi elements, far above L2), on 2 threads:
//! binary ops (same shape and broadcast), unary ops, reductions, softmax and the copy ops.
//!
//! Throughput counts the bytes each op must move at least (inputs read once + output written
//! once), so criterion's GiB/s compares directly with the machine's ~25 GB/s copy speed.
//! The ops run untracked, through the public `Tensor` methods, output allocation included.

use autograd::Tensor;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

/// As in the training binaries: freed large blocks are reused, so an op's output costs no
/// page faults (without it, a fresh 1 MiB output costs about 0.45 ms of faults here).
#[global_allocator]
static ALLOC: autograd::RecyclingAlloc = autograd::RecyclingAlloc::new(1 << 30);

const ROWS: usize = 4096;
const COLS: usize = 1024;
const N: usize = ROWS * COLS;
const MIB16: u64 = (N * 4) as u64;

fn two_threads() {
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build_global();
}

type Op = fn(&Tensor<f32>, &Tensor<f32>, &Tensor<f32>) -> Tensor<f32>;

/// (name, bytes moved in units of 16 MiB, op)
fn cases() -> [(&'static str, u64, Op); 16] {
    [
        ("add", 3, |a, b, _| a.add(b).unwrap()),
        ("mul_broadcast_row", 2, |a, _, r| a.mul(r).unwrap()),
        ("exp", 2, |a, _, _| a.exp().unwrap()),
        ("relu", 2, |a, _, _| a.relu().unwrap()),
        ("sigmoid", 2, |a, _, _| a.sigmoid().unwrap()),
        ("log", 2, |_, b, _| b.log().unwrap()),
        ("tanh", 2, |a, _, _| a.tanh().unwrap()),
        ("powf", 2, |_, b, _| b.powf(1.5).unwrap()),
        ("sum_all", 1, |a, _, _| a.sum().unwrap()),
        ("sum_last_axis", 1, |a, _, _| {
            a.sum_axes(&[-1], false).unwrap()
        }),
        ("sum_first_axis", 1, |a, _, _| {
            a.sum_axes(&[0], false).unwrap()
        }),
        ("max_last_axis", 1, |a, _, _| a.max_axis(-1, false).unwrap()),
        ("softmax_last_axis", 2, |a, _, _| a.softmax(-1).unwrap()),
        ("transpose", 2, |a, _, _| a.transpose(0, 1).unwrap()),
        ("narrow_cols", 1, |a, _, _| {
            a.narrow(1, 0, COLS / 2).unwrap()
        }),
        ("pad", 2, |a, _, _| {
            a.pad_constant(&[(1, 1), (1, 1)], 0.0).unwrap()
        }),
    ]
}

fn operands() -> (Tensor<f32>, Tensor<f32>, Tensor<f32>) {
    (
        Tensor::<f32>::uniform(&[ROWS, COLS], -1.0, 1.0, 1),
        Tensor::<f32>::uniform(&[ROWS, COLS], 0.5, 1.5, 2),
        Tensor::<f32>::uniform(&[1, COLS], 0.5, 1.5, 3),
    )
}

fn elementwise(c: &mut Criterion) {
    two_threads();
    let (a, b, row) = operands();
    let mut group = c.benchmark_group("elementwise_f32_16MiB");
    group.sample_size(20);
    group.warm_up_time(std::time::Duration::from_millis(300));
    group.measurement_time(std::time::Duration::from_secs(2));
    for (name, units, op) in cases() {
        group.throughput(Throughput::Bytes(units * MIB16));
        group.bench_function(name, |bench| bench.iter(|| op(&a, &b, &row)));
    }
    group.finish();
}

/// Each op against a parallel copy of 16 MiB (32 MiB moved: the machine's streaming speed, on
/// the same threads), in alternation A B A B ..., so that the shared machine's noise falls on
/// both alike: `cargo bench --bench elementwise -- interleaved` prints one line per op
/// (`-- interleaved=log,tanh` for some).
fn interleaved(_: &mut Criterion) {
    // `interleaved` runs every case, `interleaved=log,tanh` the ones named.
    let Some(arg) = std::env::args().find(|a| a.starts_with("interleaved")) else {
        return;
    };
    let only: Vec<&str> = arg
        .strip_prefix("interleaved=")
        .map(|names| names.split(',').collect())
        .unwrap_or_default();
    two_threads();
    let (a, b, row) = operands();
    let mut dst = vec![0.0f32; N];
    let mut copy = || {
        use rayon::prelude::*;
        dst.par_chunks_mut(1 << 16)
            .zip(a.data().par_chunks(1 << 16))
            .for_each(|(d, s)| d.copy_from_slice(s));
    };
    let time = |f: &mut dyn FnMut()| {
        let t = std::time::Instant::now();
        f();
        t.elapsed().as_secs_f64()
    };
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    for (name, units, op) in cases() {
        if !only.is_empty() && !only.contains(&name) {
            continue;
        }
        let (mut ours, mut reference) = (Vec::new(), Vec::new());
        for r in 0..103 {
            let x = time(&mut || {
                std::hint::black_box(op(&a, &b, &row));
            });
            let y = time(&mut copy);
            if r >= 3 {
                ours.push(x);
                reference.push(y);
            }
        }
        let (t, tc) = (median(&mut ours), median(&mut reference));
        let gbs = |bytes: f64, s: f64| bytes / s / 1e9;
        println!(
            "interleaved {name}: {:.3} ms, {:.1} GB/s; copy {:.1} GB/s; {:.2} of copy speed",
            t * 1e3,
            gbs((units * MIB16) as f64, t),
            gbs((2 * MIB16) as f64, tc),
            gbs((units * MIB16) as f64, t) / gbs((2 * MIB16) as f64, tc)
        );
    }
}

criterion_group!(benches, interleaved, elementwise);
criterion_main!(benches);
