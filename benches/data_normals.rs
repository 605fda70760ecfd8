//! Normal estimation speed: the issue asks for 100k points well under a second.

use criterion::{criterion_group, criterion_main, Criterion};
use ftfoot::data::{estimate_normals, Calibration, NormalConfig, PixelDepth};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// 100k measured pixels of a bumpy ground seen from 1.5 m, spread over a 1200x1920 image.
fn ground_pixels(n: usize) -> Vec<PixelDepth> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..n)
        .map(|_| {
            let row = rng.gen_range(650.0..1200.0);
            let col = rng.gen_range(0.0..1920.0);
            let depth = 1.5 * 2800.0 / (row - 624.0) + rng.gen_range(-0.02..0.02);
            PixelDepth { row, col, depth }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let pixels = ground_pixels(100_000);
    let k = Calibration::from_pinhole(2800.0, 2800.0, 960.0, 624.0, Default::default()).intrinsics;
    let mut group = c.benchmark_group("normals_100k");
    group.sample_size(10);
    group.bench_function("mixed_reference", |b| {
        b.iter(|| estimate_normals(&pixels, &k, &NormalConfig::rellis_reference()))
    });
    group.bench_function("metric", |b| {
        b.iter(|| estimate_normals(&pixels, &k, &NormalConfig::metric()))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
