//! `ftfoot experiment` end to end at the quick setting, on a test-only spec written into a
//! temporary folder: the worlds, every run, the tables and figures, the resume, the sharing
//! of a run between two experiments, and the refusal of bad files. The shipped
//! `experiments/*.toml` are checked to parse.

use std::path::{Path, PathBuf};

use ftfoot::experiments::run_experiment;
use ftfoot::experiments::spec::ExperimentSpec;

struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("ftfoot-exp-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

const QUICK: &str = r#"
[quick]
seeds = [0]
epochs = 2
max_steps_per_epoch = 2
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_quick_experiment_writes_its_tables_and_figures_and_a_second_run_resumes() {
    let s = scratch("grid");
    let freespace = write(
        &s.0,
        "freespace.toml",
        &format!(
            r#"
name = "freespace"
seeds = [0, 1, 2]
baselines = ["geometry", "row_oracle"]
claims = [["GFL4", ">=", "geometry"], ["GFL4", "/", "GFL4 (ground truth)"]]
[[variant]]
name = "GFL4"
[[variant]]
name = "GFL4 (ground truth)"
train = {{ data = {{ supervision = "ground_truth" }} }}
{QUICK}"#
        ),
    );
    let out = s.0.join("out");
    let first = run_experiment(&freespace, true, &out).unwrap();
    assert!(first.failures.is_empty(), "{:?}", first.failures);
    assert_eq!((first.runs, first.skipped, first.resumed), (2, 0, 0));
    let dir = out.join("quick").join("freespace");
    assert_eq!(first.dir, dir);
    let csv = std::fs::read_to_string(dir.join("table_day.csv")).unwrap();
    let rows: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        rows,
        [
            "\"GFL4\"",
            "\"GFL4 (ground truth)\"",
            "\"geometry\"",
            "\"row-only oracle\""
        ]
    );
    let md = std::fs::read_to_string(dir.join("results.md")).unwrap();
    for needle in [
        "Smoke run",
        "| GFL4 |",
        "| geometry |",
        "GFL4 >= geometry",
        "reaches",
    ] {
        assert!(md.contains(needle), "{needle:?} missing from\n{md}");
    }
    for figure in ["pr_day.png", "frames_day.png", "training_gfl4.png"] {
        let image = image::open(dir.join(figure)).unwrap();
        assert!(image.width() > 100, "{figure}");
    }
    assert_eq!(first.claims.len(), 2);

    // A second invocation finds every run finished and retrains nothing.
    let best = out.join("quick/runs/gfl4/seed0/train/model_best.safetensors");
    let written = std::fs::metadata(&best).unwrap().modified().unwrap();
    let again = run_experiment(&freespace, true, &out).unwrap();
    assert_eq!((again.runs, again.skipped, again.resumed), (2, 2, 0));
    assert_eq!(
        std::fs::metadata(&best).unwrap().modified().unwrap(),
        written
    );

    // A training that stopped part-way (no finished.json, its scores not yet written) is
    // continued from its last checkpoint and scored.
    let run = out.join("quick/runs/gfl4-ground-truth/seed0");
    std::fs::remove_file(run.join("train/finished.json")).unwrap();
    std::fs::remove_dir_all(run.join("eval")).unwrap();
    let resumed = run_experiment(&freespace, true, &out).unwrap();
    assert_eq!((resumed.skipped, resumed.resumed), (1, 1));
    assert!(run.join("eval/day/scores.json").exists());
    let log = std::fs::read_to_string(run.join("train/log.jsonl")).unwrap();
    assert!(log.contains("\"kind\":\"resume\""));

    // Another experiment naming the same variant with the same config shares its runs; one
    // that changes the config under that name is refused for that run, and the others go on.
    let ablations = write(
        &s.0,
        "ablations.toml",
        &format!(
            r#"
name = "ablations"
seeds = [0]
[[variant]]
name = "GFL4"
[[variant]]
name = "GFL4 without the random walk"
train = {{ model = {{ random_walk = false }} }}
[[variant]]
name = "GFL4 (ground truth)"
train = {{ loss = {{ ss = 0.0 }} }}
{QUICK}"#
        ),
    );
    let shared = run_experiment(&ablations, true, &out).unwrap();
    assert_eq!((shared.runs, shared.skipped), (3, 1));
    assert_eq!(shared.failures.len(), 1, "{:?}", shared.failures);
    assert!(
        shared.failures[0].1.contains("another config"),
        "{:?}",
        shared.failures
    );
    let walk_off = out.join("quick/runs/gfl4-without-the-random-walk/seed0/eval/day/scores.json");
    assert!(walk_off.exists());
    assert!(out
        .join("quick/runs/gfl4-ground-truth/seed0/error.txt")
        .exists());

    // Experiment 5: the shared GFL4 run's model planned on beside the baselines, once.
    let planning = write(
        &s.0,
        "planning.toml",
        &format!(
            r#"
name = "planning"
seeds = [0]
[[variant]]
name = "GFL4"
[planning]
benchmark = {{ routes = 1 }}
{QUICK}"#
        ),
    );
    let planned = run_experiment(&planning, true, &out).unwrap();
    assert!(planned.failures.is_empty(), "{:?}", planned.failures);
    assert_eq!((planned.runs, planned.skipped), (1, 1));
    let dir = out.join("quick/planning");
    let md = std::fs::read_to_string(dir.join("results.md")).unwrap();
    for needle in [
        "### Planning on day (1 routes, 2 paths per route, 5 trials per path)",
        "| GFL4 (1) |",
        "| geometry (1) |",
        "| footprint (1) |",
        "| ground truth (1) |",
    ] {
        assert!(md.contains(needle), "{needle:?} missing from\n{md}");
    }
    let rows = dir.join("planning/seed0/rows.json");
    assert!(dir.join("planning/seed0/route_1.png").exists());
    let written = std::fs::metadata(&rows).unwrap().modified().unwrap();
    run_experiment(&planning, true, &out).unwrap();
    assert_eq!(
        std::fs::metadata(&rows).unwrap().modified().unwrap(),
        written
    );
}

#[test]
fn a_testing_world_is_scored_against_another_platforms_truth_on_the_same_frames() {
    let s = scratch("truth");
    let spec = write(
        &s.0,
        "platforms.toml",
        &format!(
            r#"
name = "platforms"
seeds = [0]
baselines = ["row_oracle"]
claims = [["GFL4 @ own truth", ">=", "GFL4 @ ATV truth"]]
[[variant]]
name = "GFL4"
[[test]]
name = "own truth"
[[test]]
name = "ATV truth"
truth = "atv"
[[test]]
name = "where they differ"
disagreeing_with = "small"
{QUICK}"#
        ),
    );
    let out = s.0.join("out");
    let report = run_experiment(&spec, true, &out).unwrap();
    assert!(report.failures.is_empty(), "{:?}", report.failures);
    let worlds = out.join("quick/worlds");
    let root = |suffix: &str| {
        std::fs::read_dir(&worlds)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                name.starts_with("warthog-") && name.ends_with(suffix)
            })
            .unwrap_or_else(|| panic!("no world ending {suffix:?} in {}", worlds.display()))
    };
    let base = root("-small-lidar");
    let truth_dir = base.join("world/testing/traversability");
    let gt = |world: &Path, stem: &str| {
        let path = world.join(format!(
            "Final_Dataset/testing/gt_image/{stem}_fillcolor.png"
        ));
        image::open(path).unwrap().to_luma8().into_raw()
    };
    let own = |platform: &str, stem: &str| {
        let path = truth_dir.join(platform).join(format!("{stem}.png"));
        image::open(path).unwrap().to_luma8().into_raw()
    };
    let stems: Vec<String> = std::fs::read_dir(base.join("Final_Dataset/testing/image_data"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            p.file_stem().unwrap().to_string_lossy().into_owned()
        })
        .collect();
    assert!(!stems.is_empty());
    let (atv, differ) = (
        root("-atv-truth"),
        root("-warthog-truth-where-small-differs"),
    );
    let (mut disagreeing, mut atv_differs) = (0, false);
    for stem in &stems {
        atv_differs |= own("atv", stem) != own("warthog", stem);
        // The same frames: the images are the base world's, the truth is the ATV's.
        let image = |w: &Path| {
            std::fs::read(w.join(format!("Final_Dataset/testing/image_data/{stem}.png"))).unwrap()
        };
        assert_eq!(image(&atv), image(&base));
        assert_eq!(gt(&atv, stem), own("atv", stem));
        assert_eq!(gt(&base, stem), own("warthog", stem));
        // Where the Warthog and the small UGV agree, the pixel is left out (128).
        let (w, small) = (own("warthog", stem), own("small", stem));
        for ((g, a), b) in gt(&differ, stem).iter().zip(&w).zip(&small) {
            match a == b {
                true => assert_eq!(*g, 128),
                false => {
                    assert_eq!(g, a);
                    disagreeing += 1;
                }
            }
        }
    }
    assert!(
        disagreeing > 0,
        "the platforms never disagree on these frames"
    );
    assert!(
        atv_differs,
        "the ATV's truth is the Warthog's: the relabelling is not seen"
    );
    let md = std::fs::read_to_string(out.join("quick/platforms/results.md")).unwrap();
    for needle in [
        "### Testing world: ATV truth",
        "scored only where the warthog and small ground truths differ",
        "| prediction sd |",
        "### IoU per testing world",
    ] {
        assert!(md.contains(needle), "{needle:?} missing from\n{md}");
    }
    assert_eq!(report.claims.len(), 1, "{:?}", report.claims);
    let claim = &report.claims[0];
    assert!(
        claim.starts_with("GFL4 @ own truth >= GFL4 @ ATV truth: ") && !claim.contains("missing"),
        "{claim}"
    );
}

#[test]
fn bad_experiment_files_are_refused_naming_the_file() {
    let s = scratch("bad");
    let typo = write(
        &s.0,
        "typo.toml",
        "name = \"x\"\nseeds = [0]\n[train]\nepoch = 3\n[[variant]]\nname = \"GFL4\"\n",
    );
    let e = ExperimentSpec::read(&typo).unwrap_err().to_string();
    assert!(
        e.contains("typo.toml") && e.contains("did you mean `epochs`"),
        "{e}"
    );
    let claim = write(
        &s.0,
        "claim.toml",
        "name = \"x\"\nseeds = [0]\nclaims = [[\"GFL4\", \">=\", \"GUIDE4\"]]\n[[variant]]\nname = \"GFL4\"\n",
    );
    let e = ExperimentSpec::read(&claim).unwrap_err().to_string();
    assert!(e.contains("\"GUIDE4\", which is not a row"), "{e}");
    let across = write(
        &s.0,
        "across.toml",
        "name = \"x\"\nseeds = [0]\nclaims = [[\"GFL4 @ day\", \">=\", \"GFL4 @ fog\"]]\n[[variant]]\nname = \"GFL4\"\n",
    );
    let e = ExperimentSpec::read(&across).unwrap_err().to_string();
    assert!(e.contains("\"GFL4 @ fog\", which is not a row"), "{e}");
    let key = write(
        &s.0,
        "key.toml",
        "name = \"x\"\nseed = [0]\n[[variant]]\nname = \"a\"\n",
    );
    let e = ftfoot::error::chain(&ExperimentSpec::read(&key).unwrap_err());
    assert!(
        e.contains("key.toml") && e.contains("did you mean `seeds`"),
        "{e}"
    );
    let planning = write(
        &s.0,
        "planning.toml",
        "name = \"x\"\nseeds = [0]\n[[variant]]\nname = \"a\"\n[planning]\ntest = \"fog\"\n",
    );
    let e = ftfoot::error::chain(&ExperimentSpec::read(&planning).unwrap_err());
    assert!(
        e.contains("planning.toml") && e.contains("\"fog\" is not a [[test]]"),
        "{e}"
    );
}

#[test]
fn the_shipped_experiment_files_parse() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
    let mut n = 0;
    for entry in std::fs::read_dir(&root).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            ExperimentSpec::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 3, "{n} experiment files");
}
