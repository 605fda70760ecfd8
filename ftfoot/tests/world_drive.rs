//! The default world: every class occurs, each platform's driven path stays on ground it can
//! cross, and footprints projected from the path (the reference's disc 1 m ahead of and 1 m
//! below the LiDAR, next 150 poses) land on its traversable ground.

use ftfoot::world::driving::drive::route_margin;
use ftfoot::world::terrain::classes::{Class, ALL_CLASSES};
use ftfoot::world::{
    render_frame, CameraConfig, Conditions, Lighting, PlatformKind, PreparedWorld, Rig,
    WorldConfig, ALL_PLATFORMS,
};
use nalgebra::Point3;
use std::sync::OnceLock;

fn default_world() -> &'static PreparedWorld {
    static WORLD: OnceLock<PreparedWorld> = OnceLock::new();
    WORLD.get_or_init(|| PreparedWorld::new(0, &WorldConfig::default()).expect("default world"))
}

#[test]
fn every_class_occurs_in_the_default_world() {
    let world = &default_world().world;
    let fractions = world.class_fractions();
    for class in ALL_CLASSES {
        if matches!(class, Class::Void | Class::Sky) {
            continue;
        }
        // Trees are objects: their trunk cells are marked, canopies are not.
        let min = if class == Class::Tree { 1e-5 } else { 1e-3 };
        assert!(
            fractions[class as usize] > min,
            "class {} covers only {:.5} of the map",
            class.name(),
            fractions[class as usize]
        );
    }
    assert!(
        world.forest.trees.len() > 50,
        "{} trees",
        world.forest.trees.len()
    );
}

#[test]
fn platforms_see_different_ground_truth() {
    let p = default_world();
    let frac = |k| p.trav(k).passable_fraction();
    let (w, a, s) = (
        frac(PlatformKind::Warthog),
        frac(PlatformKind::Atv),
        frac(PlatformKind::Small),
    );
    assert!(s < w && s < a, "small {s} warthog {w} atv {a}");
    assert!(s > 0.2, "small UGV can stand on only {s} of the map");
    // Rubble is passable for the ATV only, mud for the Warthog only.
    let world = &p.world;
    let mut rubble = [0usize; 3];
    let mut mud = [0usize; 3];
    for (k, &c) in world.classes.iter().enumerate() {
        for (i, t) in p.travs.iter().enumerate() {
            if t.passable[k] == 1 {
                rubble[i] += (c == Class::Rubble as u8) as usize;
                mud[i] += (c == Class::Mud as u8) as usize;
            }
        }
    }
    assert!(
        rubble[1] > 0 && rubble[0] == 0 && rubble[2] == 0,
        "rubble {rubble:?}"
    );
    assert!(mud[0] > 0 && mud[1] == 0 && mud[2] == 0, "mud {mud:?}");
}

#[test]
fn driven_paths_stay_on_crossable_ground_and_footprints_land_on_it() {
    let p = default_world();
    let rig = Rig::default();
    for kind in ALL_PLATFORMS {
        let trav = p.trav(kind);
        let drive = p.drive(kind, &rig, 600, 3).expect("a route");
        assert_eq!(drive.poses.len(), 600);
        // Every pose, and points between consecutive poses, on passable cells with margin.
        let clearance = trav.clearance();
        for w in drive.path.windows(2) {
            for f in [0.0, 0.5] {
                let (x, y) = (
                    w[0][0] + f * (w[1][0] - w[0][0]),
                    w[0][1] + f * (w[1][1] - w[0][1]),
                );
                assert!(
                    trav.passable_at(x, y),
                    "{} enters a blocked cell at ({x}, {y})",
                    kind.name()
                );
                let k = trav.index(x, y).unwrap();
                assert!(clearance[k] >= route_margin(&trav.platform) - 0.15);
            }
        }
        let step = drive
            .path
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]));
        let expected = trav.platform.speed * 0.1;
        assert!(
            step.clone().all(|s| s <= expected * 1.01),
            "speed above cruise"
        );
        assert!(
            step.sum::<f32>() > 0.9 * expected * 599.0,
            "the platform stood still"
        );

        // The reference's footprint disc, in future LiDAR frames, checked in the world.
        let (mut total, mut good) = (0usize, 0usize);
        for i in (0..450).step_by(15) {
            for j in i..i + 150 {
                for r in 0..=10 {
                    for a in (0..360).step_by(30) {
                        let (ang, rad) = ((a as f32).to_radians(), 0.025 * r as f32);
                        let local = Point3::new(1.0 + rad * ang.cos(), rad * ang.sin(), -1.0);
                        let w = drive.poses[j] * local;
                        total += 1;
                        good += trav.passable_at(w.x, w.y) as usize;
                    }
                }
            }
        }
        let frac = good as f32 / total as f32;
        assert!(
            frac >= 0.95,
            "{}: only {:.1}% of footprint points on passable ground",
            kind.name(),
            100.0 * frac
        );
        // The same discs projected into the camera (no occlusion test, like the reference)
        // land on pixels the platform's traversability image marks as traversable.
        let cam = CameraConfig::orfd_like(320, 180);
        let small_rig = Rig {
            camera: cam.clone(),
            ..rig.clone()
        };
        let (mut seen, mut on_ground) = (0usize, 0usize);
        for i in (0..450).step_by(90) {
            let cam_pose = drive.poses[i] * small_rig.camera_in_lidar();
            let cond = Conditions::preset(Lighting::Day, 0.0);
            let render = render_frame(&p.world, &cam_pose, &cam, &cond);
            let image = render.traversability(trav);
            for j in i..i + 150 {
                for r in 0..=10 {
                    for a in (0..360).step_by(30) {
                        let (ang, rad) = ((a as f32).to_radians(), 0.025 * r as f32);
                        let local = Point3::new(1.0 + rad * ang.cos(), rad * ang.sin(), -1.0);
                        let c = cam_pose.inverse() * (drive.poses[j] * local);
                        if let Some(hit) = cam.pinhole().project(&c) {
                            seen += 1;
                            let pixel = hit.row * cam.width as usize + hit.col;
                            on_ground += (image[pixel] == 255) as usize;
                        }
                    }
                }
            }
        }
        let frac = on_ground as f32 / seen.max(1) as f32;
        assert!(
            seen > 1000,
            "{}: only {seen} footprint pixels in view",
            kind.name()
        );
        // Obstacles line the trails a few metres from the route and lie on them, so a disc
        // without an occlusion test often lands on one that hides the path behind it: 1% of
        // the Warthog's pixels, 14% of the small UGV's and 32% of the ATV's, whose 150 poses
        // reach 30 m ahead (2026-12-17; 5% and 13% before the obstacles on the trails). The
        // cells under the discs are checked above; this bounds what the missing occlusion
        // test costs.
        assert!(
            frac >= 0.6,
            "{}: only {:.1}% of footprint pixels traversable",
            kind.name(),
            100.0 * frac
        );
        eprintln!(
            "{}: footprints {:.1}% on passable cells, {:.1}% of {seen} pixels",
            kind.name(),
            100.0 * good as f32 / total as f32,
            100.0 * frac
        );

        // One metre below the LiDAR is the ground (within the terrain's local relief).
        let ground_gap: f32 = drive
            .poses
            .iter()
            .map(|pose| {
                let under = *pose * Point3::new(0.0, 0.0, -rig.lidar_height);
                (under.z - p.world.ground.height(under.x, under.y)).abs()
            })
            .sum::<f32>()
            / drive.poses.len() as f32;
        assert!(
            ground_gap < 0.1,
            "{}: LiDAR floats {ground_gap} m off the ground",
            kind.name()
        );
    }
}

/// Blocked share of the Warthog's vertices in the ring `inner..outer` metres around vertex `k`.
fn blocked_share_around(p: &PreparedWorld, k: usize, inner: f32, outer: f32) -> f32 {
    let world = &p.world;
    let trav = p.trav(PlatformKind::Warthog);
    let (nx, cell) = (world.ground.nx, world.ground.cell);
    let (ci, cj) = ((k % nx) as i64, (k / nx) as i64);
    let r = (outer / cell).ceil() as i64;
    let (mut ring, mut blocked) = (0usize, 0usize);
    for dj in -r..=r {
        for di in -r..=r {
            let d = ((di * di + dj * dj) as f32).sqrt() * cell;
            let (i, j) = (ci + di, cj + dj);
            let inside = i >= 0 && j >= 0 && i < nx as i64 && j < world.ground.ny as i64;
            if inside && (inner..outer).contains(&d) {
                ring += 1;
                blocked += (trav.passable[j as usize * nx + i as usize] == 0) as usize;
            }
        }
    }
    blocked as f32 / ring.max(1) as f32
}

#[test]
fn obstacles_line_the_trails_within_a_few_metres() {
    let p = default_world();
    let classes = &p.world.classes;
    // Every 997th dirt vertex, and as many grass vertices: what is blocked 2-5 m around them.
    let sample = |class: Class| -> Vec<usize> {
        (0..classes.len())
            .filter(|&k| classes[k] == class as u8)
            .step_by(997)
            .take(300)
            .collect()
    };
    let mean = |ks: &[usize]| {
        ks.iter()
            .map(|&k| blocked_share_around(p, k, 2.0, 5.0))
            .sum::<f32>()
            / ks.len() as f32
    };
    let (trail, open) = (mean(&sample(Class::Dirt)), mean(&sample(Class::Grass)));
    assert!(
        trail > 0.15 && trail > open,
        "blocked within 2-5 m: {trail:.3} beside trails, {open:.3} on open grass"
    );
}

#[test]
fn steep_grassy_berms_block_by_geometry_alone() {
    // Grass the Warthog could cross by class but cannot stand on for its slope.
    let p = default_world();
    let trav = p.trav(PlatformKind::Warthog);
    let limit = trav.platform.max_slope_deg;
    let steep_grass = p
        .world
        .classes
        .iter()
        .zip(&trav.slope_deg)
        .zip(&trav.passable)
        .filter(|((&c, &s), &ok)| c == Class::Grass as u8 && s > limit + 5.0 && ok == 0)
        .count();
    let share = steep_grass as f32 / p.world.classes.len() as f32;
    assert!(
        share > 2e-3,
        "steep blocked grass covers {share:.5} of the map"
    );
}
