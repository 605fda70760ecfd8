//! How much a generated ORFD split rewards a fixed horizon mask: the share of below-horizon
//! ground truth that is non-traversable, the IoU of the row-only oracle fitted on the split
//! itself, the share of frames that look up a crest (more than half sky), the share of footprint
//! pixels on traversable ground, and the classes seen.
//!
//! Run: `cargo run --release --example world_stats -- <orfd root> <split>`
//!
//! "Below the horizon" is every pixel whose ray points below the vehicle's ground plane (the
//! horizon line of the LiDAR frame's x-y plane, from each frame's calibration), minus the
//! pixels the ground truth marks 128 (sky, or a ray that leaves the map).

use std::collections::BTreeMap;
use std::path::PathBuf;

use ftfoot::data::{Calibration, Mask, OrfdConfig, OrfdDataset};
use ftfoot::eval::row_prior::RowPrior;
use ftfoot::formats::freespace::UNREACHABLE;
use ftfoot::formats::image::read_gray;
use ftfoot::world::writers::extras::ExtrasWriter;
use ftfoot::world::Class;

/// Per pixel, whether its ray points below the LiDAR frame's x-y plane.
fn below_horizon(calib: &Calibration, height: usize, width: usize) -> Vec<bool> {
    // The LiDAR frame's up axis in camera coordinates: the third column of the rotation.
    let up = [0, 1, 2].map(|r| calib.lidar_to_camera[(r, 2)]);
    let k = calib.intrinsics;
    let (fx, fy, cx, cy) = (k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)]);
    (0..height * width)
        .map(|p| {
            let (row, col) = ((p / width) as f64 + 0.5, (p % width) as f64 + 0.5);
            (col - cx) / fx * up[0] + (row - cy) / fy * up[1] + up[2] < 0.0
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 {
        return Err("usage: world_stats <orfd root> <split>".into());
    }
    let root = PathBuf::from(&args[1]);
    let mut cfg = OrfdConfig::reference(&args[2]);
    // FOOTPRINT=exact keeps the future poses' own heights, =occluded adds the LiDAR-depth
    // occlusion test, =both does both (the reference: neither).
    let variant = std::env::var("FOOTPRINT").unwrap_or_default();
    if let Some(f) = cfg.footprint.as_mut() {
        if matches!(variant.as_str(), "exact" | "both") {
            f.flatten_z = None;
            f.centre[2] = -1.25;
        }
        if matches!(variant.as_str(), "occluded" | "both") {
            f.occlusion = Some(Default::default());
        }
    }
    cfg.use_cache = variant.is_empty();
    let ds = OrfdDataset::open(&root, cfg)?;

    let mut truths: Vec<Mask> = Vec::new();
    let (mut share_sum, mut share_frames) = (0.0, 0usize);
    let (mut foot, mut foot_ok) = (0usize, 0usize);
    // Frames that look up a crest: more than half of the ground truth is sky or void.
    let (mut sky_sum, mut crest_frames) = (0.0, 0usize);
    let mut classes: BTreeMap<u8, usize> = BTreeMap::new();
    let mut wrong_foot: BTreeMap<u8, usize> = BTreeMap::new();
    for (i, frame) in ds.frames().iter().enumerate() {
        let (Some(truth), Some(gt_path)) = (ds.freespace(i)?, &frame.ground_truth) else {
            continue;
        };
        let raw = read_gray(gt_path)?;
        let sky =
            raw.data.iter().filter(|&&v| v == UNREACHABLE).count() as f64 / raw.data.len() as f64;
        sky_sum += sky;
        crest_frames += usize::from(sky > 0.5);
        let below = below_horizon(&ds.calibration(i)?, truth.height, truth.width);
        let class_file = ExtrasWriter::class_image(&root, &args[2], &frame.timestamp);
        let class_image = Some(class_file)
            .filter(|p| p.is_file())
            .map(|p| read_gray(&p))
            .transpose()?;
        let (mut ground, mut blocked) = (0usize, 0usize);
        for (p, (&is_below, &value)) in below.iter().zip(&raw.data).enumerate() {
            if !is_below || value == UNREACHABLE {
                continue;
            }
            ground += 1;
            blocked += usize::from(truth.data[p] == 0);
            if let Some(c) = &class_image {
                *classes.entry(c.data[p]).or_default() += 1;
            }
        }
        if ground > 0 {
            share_sum += blocked as f64 / ground as f64;
            share_frames += 1;
        }
        if let Some(f) = ds.footprint(i)? {
            for (p, (a, b)) in f.data.iter().zip(&truth.data).enumerate() {
                foot += usize::from(*a > 0);
                foot_ok += usize::from(*a > 0 && *b > 0);
                if let (true, 0, Some(c)) = (*a > 0, *b, &class_image) {
                    *wrong_foot.entry(c.data[p]).or_default() += 1;
                }
            }
        }
        truths.push(truth);
    }
    let masks = || truths.iter().map(|m| (m.height, m.width, &m.data[..]));
    let prior = RowPrior::fit(masks())?;
    let oracle = prior.score(masks())?.scores();

    println!("split {} of {}", args[2], root.display());
    println!("frames {}", truths.len());
    println!(
        "below-horizon non-traversable share (mean over frames) {:.3}",
        share_sum / share_frames.max(1) as f64
    );
    println!(
        "row-only oracle IoU {:.3} (precision {:.3}, recall {:.3})",
        oracle.iou, oracle.precision, oracle.recall
    );
    println!(
        "frames more than half sky {:.3} (mean sky share {:.3})",
        crest_frames as f64 / truths.len().max(1) as f64,
        sky_sum / truths.len().max(1) as f64
    );
    println!(
        "footprint pixels on traversable ground {:.3} of {foot}",
        foot_ok as f64 / foot.max(1) as f64
    );
    let total: usize = classes.values().sum();
    if total > 0 {
        println!("below-horizon class shares:");
        for (id, n) in &classes {
            let name = Class::from_id(*id).map_or("unknown", |c| c.name());
            println!("  {name:>8} {:.3}", *n as f64 / total as f64);
        }
    }
    let wrong: usize = wrong_foot.values().sum();
    if wrong > 0 {
        println!("classes under footprint pixels on non-traversable ground:");
        for (id, n) in &wrong_foot {
            let name = Class::from_id(*id).map_or("unknown", |c| c.name());
            println!("  {name:>8} {:.3}", *n as f64 / wrong as f64);
        }
    }
    Ok(())
}
