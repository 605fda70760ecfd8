//! Criterion benches of conv2d, conv_transpose2d and batch_norm2d, forward and forward+backward,
//! at the FtFoot model's shapes (360x640, batch 1) and the peer shapes of docs/method.md §8.
//! `benches/conv_compare.rs` times the same cases side by side with PyTorch.

#[path = "common/conv_shapes.rs"]
mod conv_shapes;

/// As in the training binaries and the other benches: freed large blocks are reused, so an
/// op's output costs no fresh page faults. PyTorch gets the same from glibc, which reuses
/// freed heap blocks under its 32 MiB mmap threshold.
#[global_allocator]
static ALLOC: autograd::RecyclingAlloc = autograd::RecyclingAlloc::new(1 << 30);

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

fn bench_conv_family(c: &mut Criterion) {
    for case in conv_shapes::cases() {
        let inputs = case.inputs();
        let mut group = c.benchmark_group(format!("{} [{}]", case.name, case.group));
        group.sample_size(10);
        if case.flops() > 0.0 {
            group.throughput(Throughput::Elements(case.flops() as u64));
        }
        group.bench_function("fwd", |b| {
            b.iter(|| case.forward(&inputs.x, &inputs.w, &inputs.beta))
        });
        group.bench_function("fwd+bwd", |b| b.iter(|| case.forward_backward(&inputs)));
        group.finish();
    }
}

criterion_group!(benches, bench_conv_family);
criterion_main!(benches);
