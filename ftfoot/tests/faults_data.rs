//! Fault injection on the data side: tiny procedural worlds in both layouts, corrupted one way
//! at a time (pose files, scans, calibration, depth, images), opened through `Source::open`.
//! Without `skip_bad_frames` every fault is an error naming the file (and line, or both
//! counts); with it a bad frame is left out and named, while a fault of a whole sequence
//! stays an error.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ftfoot::data::{
    DataConfig, DataError, DatasetLayout, EpochLoader, FrameSource, LoaderConfig, RellisConfig,
    RellisDataset, Source,
};
use ftfoot::error::chain;
use ftfoot::formats::kitti_scan::{read_scan, write_scan};
use ftfoot::world::{generate, GenerateConfig, Layout};

const FRAMES: usize = 6;

/// A world generated once per test, copied afresh for every corruption (a copy, so that no
/// cache written while opening one case is seen by another).
struct World {
    base: PathBuf,
    layout: Layout,
}

impl World {
    fn new(name: &str, layout: Layout) -> World {
        let base =
            std::env::temp_dir().join(format!("ftfoot-faults-data-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let mut cfg = GenerateConfig::small(layout, FRAMES, 7, 60.0);
        // Frames 0.5 s apart: only poses a few metres ahead leave footprints in the image.
        cfg.frame_every = 5;
        generate(&cfg, &base.join("clean"), &|_| {}).unwrap();
        World { base, layout }
    }

    /// A fresh copy of the clean world for one case.
    fn copy(&self, case: &str) -> PathBuf {
        let root = self.base.join(case).join("world");
        copy_dir(&self.base.join("clean"), &root);
        root
    }

    fn data(&self, root: &Path, skip_bad_frames: bool) -> DataConfig {
        // RELLIS crops to the sample's aspect after resizing: 40 of the 45 rows at width 80.
        let (layout, split, height) = match self.layout {
            Layout::Orfd => (DatasetLayout::Orfd, "training", 48),
            Layout::Rellis => (DatasetLayout::Rellis, "00000", 40),
        };
        DataConfig {
            layout,
            root: root.to_path_buf(),
            train_split: split.into(),
            height,
            width: 80,
            skip_bad_frames,
            ..DataConfig::default()
        }
    }

    fn open(&self, root: &Path, skip_bad_frames: bool) -> Result<Source, DataError> {
        let cfg = self.data(root, skip_bad_frames);
        Source::open(&cfg, &cfg.train_split, true)
    }

    /// Opening fails (with or without skipping) and the error chain holds every needle.
    fn fails(&self, root: &Path, skip_bad_frames: bool, needles: &[&str]) -> String {
        let err = match self.open(root, skip_bad_frames) {
            Ok(source) => panic!(
                "{}: opened with {} frames, expected an error naming {needles:?}",
                root.display(),
                source.len()
            ),
            Err(e) => chain(&e),
        };
        for needle in needles {
            assert!(err.contains(needle), "{needle:?} not in: {err}");
        }
        err
    }

    /// With skipping, the dataset opens with one frame fewer than `clean` and names `frame`
    /// and the needles (the file) in its one skipped entry.
    fn skips_one(&self, root: &Path, clean: usize, frame: &str, needles: &[&str]) {
        let source = self
            .open(root, true)
            .unwrap_or_else(|e| panic!("{}", chain(&e)));
        let skipped = source.skipped_at_open();
        assert_eq!(skipped.len(), 1, "{skipped:?}");
        assert_eq!(skipped[0].name, frame);
        for needle in needles {
            assert!(skipped[0].error.contains(needle), "{needle:?}: {skipped:?}");
        }
        assert_eq!(source.len(), clean - 1);
        assert!((0..source.len()).all(|i| source.frame_name(i) != frame));
    }
}

impl Drop for World {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.base);
    }
}

/// One corruption of a copied world root.
type Corrupt<'a> = Box<dyn Fn(&Path) + 'a>;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// The one file in `dir` whose name starts with `prefix`.
fn file_starting(dir: &Path, prefix: &str) -> PathBuf {
    let found: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with(prefix))
        .collect();
    assert_eq!(found.len(), 1, "{prefix} in {}: {found:?}", dir.display());
    found.into_iter().next().unwrap()
}

fn name(path: &Path) -> String {
    path.file_name().unwrap().to_string_lossy().into_owned()
}

fn edit_lines(path: &Path, edit: impl FnOnce(&mut Vec<String>)) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    edit(&mut lines);
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

#[test]
fn rellis_pose_and_calibration_faults_are_errors_even_when_skipping() {
    let world = World::new("rellis-seq", Layout::Rellis);
    let clean = world.open(&world.copy("clean-open"), false).unwrap();
    assert_eq!(clean.len(), FRAMES);
    assert!(clean.skipped_at_open().is_empty());

    let counts = |poses: usize, scans: usize| [format!("{poses} poses"), format!("{scans} scans")];
    let cases: Vec<(&str, Corrupt, Vec<String>)> = vec![
        (
            "deleted-poses",
            Box::new(|r: &Path| std::fs::remove_file(r.join("00000/poses.txt")).unwrap()),
            vec!["00000/poses.txt".into(), "no pose file".into()],
        ),
        (
            "short-poses",
            Box::new(|r: &Path| edit_lines(&r.join("00000/poses.txt"), |l| drop(l.pop()))),
            [
                vec!["poses.txt".to_string()],
                counts(FRAMES - 1, FRAMES).to_vec(),
            ]
            .concat(),
        ),
        (
            "extra-poses",
            Box::new(|r: &Path| edit_lines(&r.join("00000/poses.txt"), |l| l.push(l[0].clone()))),
            [
                vec!["poses.txt".to_string()],
                counts(FRAMES + 1, FRAMES).to_vec(),
            ]
            .concat(),
        ),
        (
            "garbled-poses",
            Box::new(|r: &Path| {
                edit_lines(&r.join("00000/poses.txt"), |l| l[2] = "1 0 0 x".into())
            }),
            vec!["poses.txt:3:".into()],
        ),
        (
            "singular-pose",
            Box::new(|r: &Path| {
                edit_lines(&r.join("00000/poses.txt"), |l| {
                    l[3] = "1 0 0 0 0 1 0 0 0 0 0 0".into()
                })
            }),
            vec!["poses.txt:4:".into(), "singular".into()],
        ),
        (
            "deleted-scan",
            Box::new(|r: &Path| {
                std::fs::remove_file(r.join("00000/os1_cloud_node_kitti_bin/000002.bin")).unwrap()
            }),
            [
                vec!["poses.txt".to_string(), "000002.bin is missing".into()],
                counts(FRAMES, FRAMES - 1).to_vec(),
            ]
            .concat(),
        ),
        (
            "deleted-calibration",
            Box::new(|r: &Path| std::fs::remove_file(r.join("00000/camera_info.txt")).unwrap()),
            vec!["00000/camera_info.txt".into()],
        ),
        (
            "zero-fx-calibration",
            Box::new(|r: &Path| {
                edit_lines(&r.join("00000/camera_info.txt"), |l| {
                    let rest: Vec<&str> = l[0].split_whitespace().skip(1).collect();
                    l[0] = format!("0 {}", rest.join(" "));
                })
            }),
            vec!["camera_info.txt:1:".into(), "fx = 0".into()],
        ),
        (
            "missing-key-transforms",
            Box::new(|r: &Path| {
                edit_lines(&r.join("00000/transforms.yaml"), |l| {
                    l.retain(|line| !line.trim_start().starts_with("w:"))
                })
            }),
            vec!["transforms.yaml".into(), "q.w".into()],
        ),
    ];
    for (case, corrupt, needles) in &cases {
        let root = world.copy(case);
        corrupt(&root);
        let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        let strict = world.fails(&root, false, &needles);
        let skipping = world.fails(&root, true, &needles);
        assert_eq!(
            strict, skipping,
            "{case}: a sequence fault is never skipped"
        );
    }
}

#[test]
fn rellis_bad_frames_are_errors_or_named_skips() {
    let world = World::new("rellis-frames", Layout::Rellis);
    let scan = |root: &Path| root.join("00000/os1_cloud_node_kitti_bin/000002.bin");
    let image = |root: &Path| file_starting(&root.join("00000/pylon_camera_node"), "frame000002");

    // Caught at open: an empty scan, an empty image.
    let root = world.copy("empty-scan");
    std::fs::write(scan(&root), b"").unwrap();
    world.fails(&root, false, &["000002.bin", "empty file"]);
    world.skips_one(&root, FRAMES, "00000_000002", &["000002.bin", "empty file"]);

    let root = world.copy("empty-image");
    let jpg = image(&root);
    std::fs::write(&jpg, b"").unwrap();
    world.fails(&root, false, &[&name(&jpg), "empty file"]);
    world.skips_one(&root, FRAMES, "00000_000002", &[&name(&jpg)]);

    // Caught when the scan is read (at load or prepare): points at NaN or 1e38.
    for (case, value) in [("nan-scan", f32::NAN), ("huge-scan", 1e38)] {
        let root = world.copy(case);
        let path = scan(&root);
        let mut records: Vec<[f32; 4]> = read_scan(&path, 4)
            .unwrap()
            .iter()
            .map(|p| p.record())
            .collect();
        records[10][1] = value;
        write_scan(&path, &records).unwrap();

        let strict = world.open(&root, false).unwrap();
        let err = strict.load_sample(2, false, 0).unwrap_err();
        let text = chain(&err);
        assert!(
            text.contains("000002.bin") && text.contains("point 11 of"),
            "{text}"
        );
        if let Err(e) = strict.load_sample(1, false, 0) {
            panic!("{}", chain(&e));
        }

        let skipping = Arc::new(world.open(&root, true).unwrap());
        let cfg = LoaderConfig {
            shuffle: false,
            skip_bad_frames: true,
            ..LoaderConfig::default()
        };
        let mut loader = EpochLoader::new(skipping, &cfg, 0);
        let loaded: Vec<String> = loader.by_ref().map(|s| s.unwrap().name).collect();
        assert_eq!(loaded.len(), FRAMES - 1, "{loaded:?}");
        assert!(!loaded.contains(&"00000_000002".to_string()));
        let skipped = loader.skipped();
        assert_eq!(skipped.len(), 1);
        assert_eq!(skipped[0].name, "00000_000002");
        assert!(skipped[0].error.contains("000002.bin"), "{skipped:?}");
    }

    // Without footprints (no poses needed) a deleted scan leaves an image without its scan:
    // a bad frame naming the scan.
    let root = world.copy("image-without-scan");
    std::fs::remove_file(scan(&root)).unwrap();
    let mut cfg = RellisConfig::reference();
    cfg.footprint = None;
    let err = RellisDataset::open(&root, cfg.clone()).err().unwrap();
    assert!(chain(&err).contains("000002.bin"), "{}", chain(&err));
    cfg.skip_bad_frames = true;
    let ds = RellisDataset::open(&root, cfg).unwrap();
    assert_eq!(ds.len(), FRAMES - 1);
    assert_eq!(ds.skipped_at_open().len(), 1);
    assert_eq!(ds.skipped_at_open()[0].name, "00000_000002");
    assert!(ds.skipped_at_open()[0].error.contains("000002.bin"));

    // A scan without its image is normal for RELLIS: one frame fewer, reported, no error.
    let root = world.copy("scan-without-image");
    std::fs::remove_file(image(&root)).unwrap();
    let source = world.open(&root, false).unwrap();
    assert_eq!(source.len(), FRAMES - 1);
    assert!(source.skipped_at_open().is_empty());
    let Source::Rellis(ds) = source else {
        panic!("a RELLIS source")
    };
    assert!(!ds.report().is_clean(), "{}", ds.report());
}

#[test]
fn orfd_bad_frames_are_errors_or_named_skips() {
    let world = World::new("orfd", Layout::Orfd);
    let clean = world.open(&world.copy("clean-open"), false).unwrap();
    // Training keeps frames with a footprint; the last frames may have none.
    let kept = clean.len();
    assert!(kept >= 2 && clean.skipped_at_open().is_empty(), "{kept}");
    let ts = clean.frame_name(1);
    let split = |root: &Path| root.join("Final_Dataset/training");
    let calib = |root: &Path| split(root).join(format!("calib/{ts}.txt"));
    let image = format!("image_data/{ts}.png");
    let depth = format!("sparse_depth/{ts}.png");
    let calib_file = format!("calib/{ts}.txt");

    let cases: Vec<(&str, Corrupt, Vec<String>)> = vec![
        (
            "deleted-depth",
            Box::new(|r: &Path| std::fs::remove_file(split(r).join(&depth)).unwrap()),
            vec![depth.clone()],
        ),
        (
            "deleted-calibration",
            Box::new(|r: &Path| std::fs::remove_file(calib(r)).unwrap()),
            vec![calib_file.clone()],
        ),
        (
            "zero-fx-calibration",
            Box::new(|r: &Path| {
                edit_lines(&calib(r), |l| {
                    let values: Vec<&str> = l[0].split_whitespace().skip(2).collect();
                    l[0] = format!("cam_K: 0 {}", values.join(" "));
                })
            }),
            vec![format!("{calib_file}:1:"), "fx = 0".into()],
        ),
        (
            "negative-fy-calibration",
            Box::new(|r: &Path| {
                edit_lines(&calib(r), |l| {
                    let mut values: Vec<String> =
                        l[0].split_whitespace().skip(1).map(String::from).collect();
                    values[4] = "-5".into();
                    l[0] = format!("cam_K: {}", values.join(" "));
                })
            }),
            vec![format!("{calib_file}:1:"), "fy = -5".into()],
        ),
        (
            "nan-calibration",
            Box::new(|r: &Path| {
                edit_lines(&calib(r), |l| {
                    let values: Vec<&str> = l[1].split_whitespace().skip(2).collect();
                    l[1] = format!("cam_RT: NaN {}", values.join(" "));
                })
            }),
            vec![format!("{calib_file}:2:"), "NaN".into()],
        ),
        (
            "calibration-without-cam_RT",
            Box::new(|r: &Path| edit_lines(&calib(r), |l| drop(l.remove(1)))),
            vec![calib_file.clone(), "missing `cam_RT`".into()],
        ),
        (
            "empty-image",
            Box::new(|r: &Path| std::fs::write(split(r).join(&image), b"").unwrap()),
            vec![image.clone(), "empty file".into()],
        ),
        (
            "deleted-image",
            Box::new(|r: &Path| std::fs::remove_file(split(r).join(&image)).unwrap()),
            vec![image.clone()],
        ),
    ];
    for (case, corrupt, needles) in &cases {
        let root = world.copy(case);
        corrupt(&root);
        let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        world.fails(&root, false, &needles);
        world.skips_one(&root, kept, &ts, &needles);
    }

    // Pose files: a wrong count is an error naming both counts, also when skipping; a
    // missing one is an error for training.
    let pose_dir = |root: &Path| root.join("ORFD-custom/training/pose");
    let root = world.copy("short-poses");
    let pose = file_starting(&pose_dir(&root), "pose_");
    edit_lines(&pose, |l| drop(l.pop()));
    let needles = [
        name(&pose),
        format!("{} poses", FRAMES - 1),
        format!("{FRAMES} images"),
    ];
    let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
    world.fails(&root, false, &needles);
    world.fails(&root, true, &needles);

    let root = world.copy("deleted-poses");
    let pose = file_starting(&pose_dir(&root), "pose_");
    std::fs::remove_file(&pose).unwrap();
    world.fails(&root, true, &[&name(&pose), "no pose file"]);

    // Ground truth is optional: a frame without it is served and nothing is skipped.
    let root = world.copy("no-ground-truth");
    std::fs::remove_file(split(&root).join(format!("gt_image/{ts}_fillcolor.png"))).unwrap();
    let source = world.open(&root, false).unwrap();
    assert_eq!(source.len(), kept);
    assert!(source.skipped_at_open().is_empty());
}
