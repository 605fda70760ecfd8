//! The loaders read what the procedural world writes, and footprints computed by the loader
//! from the world's poses land where the world's ground truth says the platform can drive.

use std::path::PathBuf;

use ftfoot::data::{
    DataConfig, FootprintHeights, FrameSource, OrfdConfig, OrfdDataset, RellisConfig,
    RellisDataset, Source,
};
use ftfoot::world::{generate, GenerateConfig, Layout};

fn small(layout: Layout, frames: usize) -> GenerateConfig {
    GenerateConfig::small(layout, frames, 3, 80.0)
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ftfoot-loaders-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn orfd_loader_reads_the_world_and_footprints_land_on_traversable_ground() {
    let out = temp_dir("orfd");
    generate(&small(Layout::Orfd, 40), &out, &|_| {}).unwrap();
    let mut cfg = OrfdConfig::reference("training");
    cfg.sample.height = 90;
    cfg.sample.width = 160;
    let ds = OrfdDataset::open(&out, cfg).unwrap();
    assert_eq!(ds.len(), 40);
    assert!(
        ds.report().problems.is_empty(),
        "{:?}",
        ds.report().problems
    );
    let s = ds.load_sample(0, false, 0).unwrap();
    assert_eq!(s.rgbd.len(), 4 * 90 * 160);
    assert!(
        s.rgbd[3 * 90 * 160..].iter().any(|d| *d > 0.0),
        "depth channel is empty"
    );
    assert!(
        s.normal_valid.iter().any(|v| *v > 0),
        "no normal ground truth"
    );
    assert!(s.freespace.is_some());

    // The ground region leaves the sky out.
    let (_, ground) = ds.ground_truth(0).unwrap().unwrap();
    assert!(ground.count() > 0 && ground.count() < ground.data.len());

    // Footprints land on traversable ground: the reference's flat plane mostly, the template
    // below each future pose (for hilly ground) nearly always, and never less often.
    let on_traversable = |ds: &OrfdDataset| {
        let (mut foot, mut on_ground) = (0usize, 0usize);
        for i in 0..ds.len() {
            let (Some(f), Some(truth)) = (ds.footprint(i).unwrap(), ds.freespace(i).unwrap())
            else {
                continue;
            };
            for (a, b) in f.data.iter().zip(&truth.data) {
                if *a > 0 {
                    foot += 1;
                    on_ground += (*b > 0) as usize;
                }
            }
        }
        assert!(foot > 500, "only {foot} footprint pixels");
        on_ground as f64 / foot as f64
    };
    let flat = on_traversable(&ds);
    let data = DataConfig {
        root: out.clone(),
        height: 90,
        width: 160,
        footprint_heights: FootprintHeights::Poses,
        ..DataConfig::default()
    };
    let Source::Orfd(below_poses) = Source::open(&data, "training", false).unwrap() else {
        panic!("an ORFD source");
    };
    let poses = on_traversable(&below_poses);
    assert!(
        flat >= 0.6 && poses >= 0.95 && poses >= flat,
        "traversable footprint pixels: {:.1}% flat, {:.1}% below the poses",
        100.0 * flat,
        100.0 * poses
    );
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn rellis_loader_reads_the_world() {
    let out = temp_dir("rellis");
    generate(&small(Layout::Rellis, 40), &out, &|_| {}).unwrap();
    let mut cfg = RellisConfig::reference();
    cfg.sample.height = 90;
    cfg.sample.width = 160;
    cfg.sample.crop_bottom = false;
    let ds = RellisDataset::open(&out, cfg).unwrap();
    assert_eq!(ds.len(), 40);
    assert!(
        ds.report().problems.is_empty(),
        "{:?}",
        ds.report().problems
    );
    let s = ds.load_sample(0, true, 0).unwrap();
    assert!(s.flipped);
    assert_eq!(s.normals.len(), 3 * 90 * 160);
    assert!(s
        .footprint
        .as_ref()
        .is_some_and(|f| f.iter().any(|v| *v > 0)));
    std::fs::remove_dir_all(&out).unwrap();
}
