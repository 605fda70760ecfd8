//! Every dataset file format, written and read back through `ftfoot::formats`: what a writer
//! puts on disk is exactly what the reader returns (to the format's precision).

mod data_support;

use data_support::TempDir;
use ftfoot::formats::calib::orfd::{read_orfd_calibration, write_orfd_calib, OrfdCalib};
use ftfoot::formats::calib::rellis::{
    read_rellis_calibration, write_camera_info, write_rellis_transforms,
};
use ftfoot::formats::depth_png::{self, write_depth_png, DepthImage};
use ftfoot::formats::image::{
    image_size, read_gray, read_label_channel0, read_rgb, write_gray16_png, write_gray_png,
    write_jpeg, write_rgb_png, ImageU8,
};
use ftfoot::formats::kitti_scan::{read_point_labels, read_scan, write_scan, LidarPoint};
use ftfoot::formats::poses::{
    read_csv_poses, read_kitti_poses, write_poses, PoseDigits, PoseFormat,
};
use ftfoot::formats::FormatError;
use nalgebra::{Isometry3, Matrix3, Matrix4, Translation3, UnitQuaternion, Vector3};

fn point(x: f32, y: f32, z: f32, intensity: f32) -> LidarPoint {
    LidarPoint { x, y, z, intensity }
}

#[test]
fn kitti_scans_round_trip_with_four_and_five_values() {
    let dir = TempDir::new("formats-scan");
    let points = [point(1.5, -2.25, 0.125, 0.0115), point(0.0, 0.0, 0.0, 0.0)];
    let four = dir.path().join("four.bin");
    let records: Vec<[f32; 4]> = points.iter().map(LidarPoint::record).collect();
    write_scan(&four, &records).unwrap();
    assert_eq!(read_scan(&four, 4).unwrap(), points);
    assert!(read_scan(&four, 4).unwrap()[1].is_empty_return());
    // A fifth value (ORFD's ring) is skipped by the reader.
    let five = dir.path().join("five.bin");
    write_scan(&five, &[[1.5, -2.25, 0.125, 0.0115, 7.0]]).unwrap();
    assert_eq!(read_scan(&five, 5).unwrap(), points[..1]);
    // Read with the wrong record length, 20 bytes are not a whole number of 16-byte points.
    assert!(matches!(
        read_scan(&five, 4),
        Err(FormatError::TruncatedScan {
            bytes: 20,
            point_bytes: 16,
            ..
        })
    ));
}

#[test]
fn point_labels_keep_the_low_sixteen_bits() {
    let dir = TempDir::new("formats-label");
    let path = dir.path().join("000000.label");
    let raw: Vec<u8> = [3u32, 0x0001_0017, 65535]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    std::fs::write(&path, raw).unwrap();
    assert_eq!(read_point_labels(&path).unwrap(), vec![3, 23, 65535]);
}

fn poses() -> Vec<Matrix4<f64>> {
    let rotation = UnitQuaternion::from_euler_angles(0.01, -0.02, 1.3);
    let moved = Isometry3::from_parts(Translation3::new(12.5, -3.75, 0.4), rotation);
    vec![Matrix4::identity(), moved.to_homogeneous()]
}

#[test]
fn pose_files_round_trip_in_both_formats() {
    let dir = TempDir::new("formats-poses");
    let kitti = dir.path().join("poses.txt");
    write_poses(&kitti, &poses(), PoseFormat::Kitti, PoseDigits::RoundTrip).unwrap();
    assert_eq!(read_kitti_poses(&kitti).unwrap(), poses());
    let csv = dir.path().join("pose_17000000.csv");
    write_poses(&csv, &poses(), PoseFormat::Csv, PoseDigits::Decimals(9)).unwrap();
    let back = read_csv_poses(&csv).unwrap();
    assert_eq!(back.len(), 2);
    for (a, b) in back.iter().zip(poses()) {
        assert!((a - b).abs().max() < 1e-8, "{a} vs {b}");
    }
}

#[test]
fn rellis_calibration_files_round_trip() {
    let dir = TempDir::new("formats-rellis-calib");
    let (info, yaml) = (
        dir.path().join("camera_info.txt"),
        dir.path().join("t.yaml"),
    );
    write_camera_info(&info, [2813.643, 2808.326, 969.286, 624.05]).unwrap();
    let rotation = UnitQuaternion::from_euler_angles(-1.5, 0.05, -1.6);
    let camera_pose = Isometry3::from_parts(Translation3::new(0.1, 0.02, -0.15), rotation);
    write_rellis_transforms(&yaml, &camera_pose).unwrap();
    let calib = read_rellis_calibration(&info, &yaml).unwrap();
    let k = Matrix3::new(2813.643, 0.0, 969.286, 0.0, 2808.326, 624.05, 0.0, 0.0, 1.0);
    assert_eq!(calib.intrinsics, k);
    let expect = camera_pose.inverse().to_homogeneous();
    assert!((calib.lidar_to_camera - expect).abs().max() < 1e-7);
}

#[test]
fn orfd_calibration_file_round_trips_exactly() {
    let dir = TempDir::new("formats-orfd-calib");
    let path = dir.path().join("1700000000000.txt");
    let rotation = UnitQuaternion::from_euler_angles(-1.45, 0.02, 0.03);
    let calib = OrfdCalib {
        cam_k: Matrix3::new(1487.75, 0.0, 625.01, 0.0, 1471.06, 376.48, 0.0, 0.0, 1.0),
        cam_rt: Isometry3::from_parts(Translation3::new(0.002, 0.14, 0.083), rotation)
            .to_homogeneous(),
        lidar_r: *UnitQuaternion::from_euler_angles(0.0, 0.0, 3.06)
            .to_rotation_matrix()
            .matrix(),
        lidar_t: Vector3::new(0.0, 0.1, -0.2),
    };
    write_orfd_calib(&path, &calib).unwrap();
    assert_eq!(read_orfd_calibration(&path).unwrap(), calib.calibration());
}

#[test]
fn depth_pngs_round_trip_to_the_encoding_step() {
    let dir = TempDir::new("formats-depth");
    let path = dir.path().join("d.png");
    let mut depth = DepthImage::empty(3, 4);
    depth.metres[5] = 12.5;
    depth.metres[6] = 3.0 + 1.0 / 512.0 + 1e-4; // rounds up to the next 1/256 m
    depth.metres[11] = 300.0; // saturates
    depth.write_png(&path).unwrap();
    let back = DepthImage::read_png(&path).unwrap();
    assert_eq!(back, depth.clone().quantized());
    assert_eq!(back.at(1, 1), 12.5);
    assert_eq!(back.at(1, 2), 3.0 + 1.0 / 256.0);
    assert_eq!(back.at(2, 3), 65535.0 / 256.0);
    // The slice writer the world uses encodes the same way.
    let again = dir.path().join("e.png");
    write_depth_png(&again, &depth.metres, 4, 3).unwrap();
    assert_eq!(DepthImage::read_png(&again).unwrap(), back);
    assert_eq!(depth_png::encode(-1.0), 0);
    assert_eq!(depth_png::decode(depth_png::encode(0.5)), 0.5);
    // An 8-bit PNG is not a depth image.
    write_gray_png(&again, &[0; 12], 4, 3).unwrap();
    assert!(matches!(
        DepthImage::read_png(&again),
        Err(FormatError::ImageFormat { .. })
    ));
}

#[test]
fn images_round_trip_as_png_and_approximately_as_jpeg() {
    let dir = TempDir::new("formats-image");
    let (w, h) = (7usize, 5usize);
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 256) as u8).collect();
    let png = dir.path().join("rgb.png");
    write_rgb_png(&png, &rgb, w as u32, h as u32).unwrap();
    assert_eq!(read_rgb(&png).unwrap(), ImageU8::new(w, h, 3, rgb.clone()));
    assert_eq!(image_size(&png).unwrap(), (h, w));
    assert_eq!(
        read_label_channel0(&png).unwrap(),
        ImageU8::new(w, h, 3, rgb.clone()).channel(0)
    );

    let gray = ImageU8::new(w, h, 1, (0..w * h).map(|i| (i * 11) as u8).collect());
    let gray_png = dir.path().join("gray.png");
    gray.write_png(&gray_png).unwrap();
    assert_eq!(read_gray(&gray_png).unwrap(), gray);

    let wide = dir.path().join("wide.png");
    let values: Vec<u16> = (0..w * h).map(|i| (i * 1871) as u16).collect();
    write_gray16_png(&wide, &values, w as u32, h as u32).unwrap();
    let back = DepthImage::read_png(&wide).unwrap();
    let raw: Vec<u16> = back.metres.iter().map(|&m| depth_png::encode(m)).collect();
    assert_eq!(raw, values);

    // JPEG is lossy: a flat colour survives within a few levels.
    let flat = [120u8, 60, 200].repeat(16 * 16);
    let jpg = dir.path().join("flat.jpg");
    write_jpeg(&jpg, &flat, 16, 16).unwrap();
    let back = read_rgb(&jpg).unwrap();
    assert_eq!((back.width, back.height), (16, 16));
    let worst = back
        .data
        .iter()
        .zip(&flat)
        .map(|(a, b)| a.abs_diff(*b))
        .max();
    assert!(worst.unwrap() <= 4, "{worst:?}");
}
