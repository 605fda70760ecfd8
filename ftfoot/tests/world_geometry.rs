//! Geometry of the world's sensors: ray-cast depth against analytic planes, and LiDAR points
//! projected into the camera agreeing with the rendered depth.

use ftfoot::world::terrain::classes::Class;
use ftfoot::world::{
    render_frame, CameraConfig, Conditions, HeightField, LidarConfig, Lighting, PlatformKind,
    PreparedWorld, Rig, World, WorldConfig,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

fn plane_world(f: impl Fn(f32, f32) -> f32) -> World {
    let (n, cell) = (601, 0.1);
    let field = HeightField::from_fn(n, n, cell, f);
    let config = WorldConfig {
        size_m: 60.0,
        cell_m: cell,
    };
    let classes = vec![Class::Grass as u8; n * n];
    World::from_parts(1, config, field.clone(), field, classes, Vec::new())
}

/// LiDAR pose at (x, y, z) facing +x (east), level.
fn level_pose(x: f32, y: f32, z: f32) -> Isometry3<f32> {
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::identity())
}

/// Check every pixel's depth against the analytic intersection with z = a·x + b·y + c.
fn assert_depth_matches_plane(a: f32, b: f32, c: f32) {
    let world = plane_world(|x, y| a * x + b * y + c);
    let rig = Rig {
        lidar_height: 1.0,
        camera: CameraConfig::orfd_like(160, 90),
    };
    let lidar = level_pose(20.0, 30.0, a * 20.0 + b * 30.0 + c + 1.0);
    let cam_pose = lidar * rig.camera_in_lidar();
    let render = render_frame(
        &world,
        &cam_pose,
        &rig.camera,
        &Conditions::preset(Lighting::Day, 0.0),
    );
    let o = cam_pose.translation.vector;
    let mut checked = 0;
    for row in 0..90 {
        for col in 0..160 {
            let d = cam_pose.rotation * rig.camera.pixel_ray(col, row);
            // o + t d on the plane: o.z + t d.z = a (o.x + t d.x) + b (o.y + t d.y) + c.
            let t = (a * o.x + b * o.y + c - o.z) / (d.z - a * d.x - b * d.y);
            let p = o + d * t;
            let on_map = t > 0.0 && (0.0..60.0).contains(&p.x) && (0.0..60.0).contains(&p.y);
            let got = render.depth[(row * 160 + col) as usize];
            if on_map && t < 150.0 {
                assert!(
                    (got - t).abs() < 1e-3 * t.max(1.0),
                    "pixel ({col}, {row}): depth {got}, plane says {t}"
                );
                let n = render.normal[(row * 160 + col) as usize];
                let up = cam_pose.rotation.inverse() * Vector3::new(-a, -b, 1.0).normalize();
                assert!((Vector3::from(n) - up).norm() < 1e-4);
                checked += 1;
            } else if t <= 0.0 {
                assert_eq!(got, 0.0, "pixel ({col}, {row}) above the horizon has depth");
            }
        }
    }
    assert!(checked > 4000, "only {checked} pixels saw the plane");
}

#[test]
fn depth_equals_analytic_distance_on_a_flat_plane() {
    assert_depth_matches_plane(0.0, 0.0, 2.0);
}

#[test]
fn depth_equals_analytic_distance_on_a_slope() {
    // Rising 15 degrees ahead of the camera and tilted sideways.
    assert_depth_matches_plane(15f32.to_radians().tan(), 0.1, 0.5);
}

#[test]
fn lidar_points_land_on_pixels_whose_depth_agrees() {
    // A pose the Warthog drives through: obstacles line its route, none stands on it.
    let prepared = PreparedWorld::new(
        5,
        &WorldConfig {
            size_m: 80.0,
            cell_m: 0.1,
        },
    )
    .unwrap();
    let world = &prepared.world;
    let rig = Rig::default();
    let lidar_pose = prepared
        .drive(PlatformKind::Warthog, &rig, 40, 5)
        .unwrap()
        .poses[20];
    let cam_pose = lidar_pose * rig.camera_in_lidar();
    let render = render_frame(
        world,
        &cam_pose,
        &rig.camera,
        &Conditions::preset(Lighting::Day, 0.0),
    );
    let lidar = LidarConfig {
        range_noise: 0.0,
        reed_pass: 0.0,
        ..LidarConfig::default()
    };
    let cloud = lidar.scan(world, &lidar_pose, 9);
    assert_eq!(cloud.len(), 64 * 1024);
    let to_cam = rig.lidar_to_camera();
    let (mut projected, mut agree) = (0, 0);
    for p in cloud.iter().filter(|p| !p.is_empty_return()) {
        let c = to_cam * Point3::new(p.x, p.y, p.z);
        if let Some(hit) = rig.camera.pinhole().project(&c) {
            projected += 1;
            let z = hit.depth;
            let d = render.depth[hit.row * rig.camera.width as usize + hit.col];
            // The pixel's centre ray sees a nearby surface point: allow a small relative gap
            // for depth edges and slopes within one pixel.
            if (d - z).abs() < 0.02 * z + 0.05 {
                agree += 1;
            }
        }
    }
    assert!(projected > 1000, "only {projected} points in view");
    let frac = agree as f32 / projected as f32;
    assert!(
        frac > 0.95,
        "only {:.1}% of projected points agree with the depth",
        100.0 * frac
    );
}
