//! Footprint geometry: a straight drive on flat ground projects to the expected trapezoid,
//! and the occlusion option removes what a wall hides.

use ftfoot::data::preprocess::footprint::{
    footprint_mask_with_depth, HorizontalAxis, Occlusion, PlatformWidth,
};
use ftfoot::data::{footprint_mask, Calibration, DepthImage, FootprintConfig};
use nalgebra::Matrix4;

const H: usize = 80;
const W: usize = 160;
const F: f64 = 100.0;
const CX: f64 = 80.0;
const CY: f64 = 40.0;

/// LiDAR x forward, y left, z up, at the camera's centre.
fn calibration() -> Calibration {
    #[rustfmt::skip]
    let lidar_to_camera = Matrix4::new(
        0.0, -1.0, 0.0, 0.0,
        0.0, 0.0, -1.0, 0.0,
        1.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    Calibration::from_pinhole(F, F, CX, CY, lidar_to_camera)
}

fn straight_drive(n: usize, step: f64) -> Vec<Matrix4<f64>> {
    (0..n)
        .map(|i| {
            let mut p = Matrix4::identity();
            p[(0, 3)] = i as f64 * step;
            p
        })
        .collect()
}

fn cfg() -> FootprintConfig {
    FootprintConfig {
        horizon: 60,
        centre: [2.0, 0.0, -1.0],
        ..FootprintConfig::rellis()
    }
}

#[test]
fn straight_drive_on_flat_ground_is_a_trapezoid() {
    // Disks 0.5 m wide, 1 m below the camera, from 1.75 m to 17 m ahead: ground at depth X
    // is row v = CY + F / X, and the band's half-width there is F * 0.25 / X = 0.25 (v - CY).
    let mask =
        footprint_mask(&straight_drive(60, 0.25), 0, &calibration(), (H, W), &cfg()).unwrap();
    let far_row = CY + F / 17.0;
    let (mut inside, mut inside_set, mut stray) = (0, 0, Vec::new());
    for r in 0..H {
        for c in 0..W {
            let (v, u) = (r as f64 + 0.5, c as f64 + 0.5);
            let half = 0.25 * (v - CY);
            let set = mask.at(r, c) == 1;
            if v > far_row + 2.0 && (u - CX).abs() < half - 1.0 {
                inside += 1;
                inside_set += usize::from(set);
            } else if set && (v < far_row - 1.0 || (u - CX).abs() > half + 1.5) {
                stray.push((r, c));
            }
        }
    }
    assert!(inside > 300, "{inside}");
    assert!(
        inside_set as f64 >= 0.98 * inside as f64,
        "{inside_set} of {inside}"
    );
    assert!(stray.is_empty(), "pixels outside the trapezoid: {stray:?}");
    // The widest row is the bottom one: about 2 * 0.25 * (79.5 - 40) = 20 pixels.
    let bottom = (0..W).filter(|&c| mask.at(H - 1, c) == 1).count();
    assert!((18..=22).contains(&bottom), "{bottom}");
}

#[test]
fn platform_width_widens_the_band() {
    let mut wide = cfg();
    wide.platform = Some(PlatformWidth {
        width: 1.5,
        lateral_axis: HorizontalAxis::Y,
    });
    let mask = footprint_mask(&straight_drive(60, 0.25), 0, &calibration(), (H, W), &wide).unwrap();
    // Half-width 0.75 m: at the bottom row 2 * 0.75 * 39.5 = 59 pixels.
    let bottom = (0..W).filter(|&c| mask.at(H - 1, c) == 1).count();
    assert!((56..=62).contains(&bottom), "{bottom}");
}

#[test]
fn future_poses_are_taken_relative_to_the_current_one() {
    // Frame 10 of the same drive, 2.5 m on: its footprint is that of frame 0 of a drive
    // with 10 fewer poses.
    let poses = straight_drive(60, 0.25);
    let later = footprint_mask(&poses, 10, &calibration(), (H, W), &cfg()).unwrap();
    let fresh =
        footprint_mask(&straight_drive(50, 0.25), 0, &calibration(), (H, W), &cfg()).unwrap();
    assert_eq!(later, fresh);
}

#[test]
fn occlusion_removes_footprint_behind_a_wall() {
    // A wall 6 m ahead covering the image rows above the ground seen at 6 m.
    let wall_row = (CY + F / 6.0) as usize;
    let mut depth = DepthImage::empty(H, W);
    for r in (0..wall_row).step_by(3) {
        for c in (0..W).step_by(3) {
            depth.metres[r * W + c] = 6.0;
        }
    }
    // The ground in front of the wall, measured sparsely.
    for r in (wall_row + 1..H).step_by(3) {
        for c in (0..W).step_by(3) {
            depth.metres[r * W + c] = (F / (r as f64 + 0.5 - CY)) as f32;
        }
    }
    let mut occluded = cfg();
    occluded.occlusion = Some(Occlusion::default());
    let poses = straight_drive(60, 0.25);
    let plain = footprint_mask(&poses, 0, &calibration(), (H, W), &cfg()).unwrap();
    let hidden =
        footprint_mask_with_depth(&poses, 0, &calibration(), (H, W), &occluded, Some(&depth))
            .unwrap();
    let above = |m: &ftfoot::data::Mask| {
        (0..wall_row - 3)
            .flat_map(|r| (0..W).map(move |c| (r, c)))
            .filter(|&(r, c)| m.at(r, c) == 1)
            .count()
    };
    let below = |m: &ftfoot::data::Mask| {
        (wall_row + 3..H)
            .flat_map(|r| (0..W).map(move |c| (r, c)))
            .filter(|&(r, c)| m.at(r, c) == 1)
            .count()
    };
    assert!(above(&plain) > 20, "{}", above(&plain));
    assert_eq!(above(&hidden), 0, "footprint seen through the wall");
    assert_eq!(below(&hidden), below(&plain), "visible ground must stay");
    // Without a depth image the option cannot work.
    assert!(footprint_mask(&poses, 0, &calibration(), (H, W), &occluded).is_err());
}
