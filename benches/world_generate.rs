//! Speed of the procedural world's sensors: one 640x360 camera frame and one 64x1024 LiDAR
//! revolution on the default 200 m world (the budget is 500 frames of both in 3 minutes on
//! 2 cores, i.e. 360 ms per frame pair and core).

use criterion::{criterion_group, criterion_main, Criterion};
use ftfoot::world::{GenerateConfig, PlatformKind, PreparedWorld};

fn sensors(c: &mut Criterion) {
    let cfg = GenerateConfig::default();
    let prepared = PreparedWorld::new(cfg.seed, &cfg.world).expect("world");
    let drive = prepared
        .drive(PlatformKind::Warthog, &cfg.rig, 200, cfg.seed)
        .expect("route");
    let mut group = c.benchmark_group("world");
    group.sample_size(10);
    group.bench_function("camera_and_lidar_640x360", |b| {
        let mut frame = 0;
        b.iter(|| {
            frame = (frame + 37) % 200;
            prepared.sense(&cfg, &drive, frame)
        })
    });
    group.finish();
}

criterion_group!(benches, sensors);
criterion_main!(benches);
