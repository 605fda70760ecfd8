//! Fault injection against the `ftfoot` binary, for everything around a run: configs, the
//! output folder, checkpoints (corrupted, forged, of another model), resumes, the NaN guard,
//! sizes the machine cannot hold, `eval` arguments and a one-thread pool. Each case checks
//! the exit status, that the message names the file or key at fault, and what is on disk
//! afterwards: nothing silently wrong, nothing lost. (The dataset faults are in
//! `faults_data.rs`.)

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use ftfoot::world::{generate, GenerateConfig, Layout};

/// A tiny ORFD world with training and validation splits, generated once per test.
fn world(name: &str) -> PathBuf {
    let base =
        std::env::temp_dir().join(format!("ftfoot-faults-run-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let root = base.join("world");
    for (split, seed, frames) in [("training", 5, 8), ("validation", 6, 3)] {
        let mut cfg = GenerateConfig::small(Layout::Orfd, frames, seed, 60.0);
        cfg.split = split.into();
        cfg.frame_every = 3; // far enough apart that the next poses show as footprints
        generate(&cfg, &root, &|_| {}).unwrap();
    }
    base
}

fn ftfoot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ftfoot"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Exits with an error (not 0, and not an abort) whose message contains every `needle`.
fn fails_with(out: &Output, needles: &[&str]) {
    let text = stderr(out);
    assert_eq!(out.status.code(), Some(1), "exit {:?}: {text}", out.status);
    for needle in needles {
        assert!(text.contains(needle), "{needle:?} not in: {text}");
    }
}

fn succeeds(out: &Output) {
    assert!(out.status.success(), "{}", stderr(out));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `ftfoot train` at 48 x 80 for `epochs` epochs of 2 steps, plus `extra` arguments.
fn train_command(base: &Path, out: &Path, epochs: usize, extra: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ftfoot"));
    cmd.arg("train")
        .arg("--data")
        .arg(base.join("world"))
        .arg("--out")
        .arg(out)
        .args([
            "--height",
            "48",
            "--width",
            "80",
            "--max-steps-per-epoch",
            "2",
        ])
        .args(["--epochs", &epochs.to_string()])
        .args(extra);
    cmd
}

fn train(base: &Path, out: &Path, epochs: usize, extra: &[&str]) -> Output {
    train_command(base, out, epochs, extra).output().unwrap()
}

/// The first file of `dir` (the one a fault is injected into).
fn first_file(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
}

fn write(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
}

fn log_records(out: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(out.join("log.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A safetensors file taken apart: its JSON header and the bytes after it.
struct Safetensors {
    header: serde_json::Map<String, serde_json::Value>,
    data: Vec<u8>,
}

impl Safetensors {
    fn read(path: &Path) -> Safetensors {
        let bytes = std::fs::read(path).unwrap();
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        Safetensors {
            header: serde_json::from_slice(&bytes[8..8 + n]).unwrap(),
            data: bytes[8 + n..].to_vec(),
        }
    }

    fn write(&self, path: &Path) {
        let mut header = serde_json::to_string(&self.header).unwrap();
        while !header.len().is_multiple_of(8) {
            header.push(' ');
        }
        let mut bytes = (header.len() as u64).to_le_bytes().to_vec();
        bytes.extend_from_slice(header.as_bytes());
        bytes.extend_from_slice(&self.data);
        std::fs::write(path, bytes).unwrap();
    }

    /// Overwrites element `index` of the f32 tensor `name`.
    fn set_f32(&mut self, name: &str, index: usize, value: f32) {
        let start = self.header[name]["data_offsets"][0].as_u64().unwrap() as usize + 4 * index;
        self.data[start..start + 4].copy_from_slice(&value.to_le_bytes());
    }

    fn set_meta(&mut self, key: &str, text: &str) {
        self.header["__metadata__"][key] = serde_json::Value::String(text.into());
    }

    fn meta(&self, key: &str) -> serde_json::Value {
        serde_json::from_str(self.header["__metadata__"][key].as_str().unwrap()).unwrap()
    }
}

#[test]
fn configs_with_typos_or_impossible_values_are_refused_by_key() {
    let base = world("config");
    let out = base.join("run");
    let config = base.join("c.toml");
    let cases: [(&str, &[&str]); 10] = [
        (
            "[data]\nskip_bad_frame = true\n",
            &[
                "c.toml",
                "skip_bad_frame",
                "did you mean `skip_bad_frames`?",
            ],
        ),
        ("epoch = 3\n", &["c.toml", "did you mean `epochs`?"]),
        ("[loss]\nce = -1.0\n", &["loss.ce", "-1"]),
        (
            "[loss]\nce_negative = -0.1\n",
            &["loss.ce_negative", "-0.1"],
        ),
        ("[optim]\ngamma = -0.5\n", &["optim.gamma", "-0.5"]),
        (
            "time_budget_minutes = nan\n",
            &["time_budget_minutes", "NaN"],
        ),
        ("[optim]\nlr = 0.0\n", &["optim.lr"]),
        ("[model]\ndropout = 1.5\n", &["model.dropout"]),
        (
            "[data]\nfootprint_width_m = 0.0\n",
            &["data.footprint_width_m", "0"],
        ),
        (
            "[optim]\nclip_grad_norm = -1.0\n",
            &["optim.clip_grad_norm", "-1"],
        ),
    ];
    for (text, needles) in cases {
        write(&config, text);
        let result = train(&base, &out, 1, &["--config", s(&config)]);
        fails_with(&result, needles);
        assert!(!out.exists(), "a refused config wrote {}", out.display());
    }
    // A [loss] section may set one term: the others keep their defaults.
    write(&config, "[loss]\nce = 5.0\n");
    let printed = ftfoot(&["train", "--config", s(&config), "--print-config"]);
    succeeds(&printed);
    let text = String::from_utf8_lossy(&printed.stdout);
    assert!(
        text.contains("ce = 5.0") && text.contains("ss = 1.0"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn sizes_too_small_for_the_model_or_too_large_for_the_machine_are_refused_up_front() {
    let base = world("sizes");
    let out = base.join("run");
    let data = base.join("world");
    let too_small = ftfoot(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(&out),
        "--height",
        "34",
        "--width",
        "80",
    ]);
    fails_with(&too_small, &["34 x 80", "at least 35 x 35"]);
    let start = Instant::now();
    let huge = ftfoot(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(&out),
        "--height",
        "100000",
        "--width",
        "100000",
    ]);
    fails_with(
        &huge,
        &["too large", "100000 x 100000", "GiB", "this machine's"],
    );
    let config = base.join("wide.toml");
    write(&config, "[model]\nbase_channels = 4096\n");
    let wide = train(&base, &out, 1, &["--config", s(&config)]);
    fails_with(&wide, &["too large", "base_channels 4096"]);
    assert!(
        start.elapsed() < Duration::from_secs(30),
        "refused only after allocating"
    );
    assert!(!out.exists());

    // A forged checkpoint config is bounded the same way before the model is built.
    succeeds(&train(&base, &out, 1, &[]));
    let best = out.join("model_best.safetensors");
    let mut file = Safetensors::read(&best);
    let mut config = file.meta("config");
    config["data"]["height"] = 100_000.into();
    config["data"]["width"] = 100_000.into();
    file.set_meta("config", &config.to_string());
    let forged = base.join("forged.safetensors");
    file.write(&forged);
    let eval = ftfoot(&[
        "eval",
        "--checkpoint",
        s(&forged),
        "--out",
        s(&base.join("e")),
    ]);
    fails_with(&eval, &["forged.safetensors", "too large"]);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_folder_holding_a_run_is_only_resumed_or_replaced_on_request() {
    let base = world("folder");
    let out = base.join("run");
    succeeds(&train(&base, &out, 2, &[]));
    let before = std::fs::read(out.join("log.jsonl")).unwrap();
    let again = train(&base, &out, 1, &[]);
    fails_with(
        &again,
        &[s(&out), "already holds a run", "--resume", "--force"],
    );
    assert_eq!(std::fs::read(out.join("log.jsonl")).unwrap(), before);
    assert!(out.join("epoch_2.safetensors").exists());

    // --force replaces it: the old run's epoch files go with it.
    succeeds(&train(&base, &out, 1, &["--force"]));
    assert!(!out.join("epoch_2.safetensors").exists());
    let epochs = log_records(&out)
        .iter()
        .filter(|r| r["kind"] == "epoch")
        .count();
    assert_eq!(epochs, 1);

    // --resume without last.safetensors is an error, not a fresh start.
    let empty = base.join("empty");
    let resume = train(&base, &empty, 1, &["--resume"]);
    fails_with(&resume, &["nothing to resume", "last.safetensors"]);
    assert!(!empty.join("config.toml").exists());
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn resumes_check_the_model_first_apply_the_config_and_log_each_step_once() {
    let base = world("resume");
    let out = base.join("run");
    succeeds(&train(&base, &out, 2, &[]));
    let config_before = std::fs::read(out.join("config.toml")).unwrap();

    // Another variant: named, and nothing rewritten.
    let wrong = train(&base, &out, 3, &["--resume", "--variant", "STANDARD4"]);
    fails_with(
        &wrong,
        &[
            "last.safetensors",
            "holds a GFL4 model, the config asks for STANDARD4",
        ],
    );
    let message = stderr(&wrong);
    let error = &message[message.find("error:").unwrap()..];
    assert!(error.lines().count() < 5, "{error}");
    assert_eq!(
        std::fs::read(out.join("config.toml")).unwrap(),
        config_before
    );

    // A kill in epoch 2: the log holds its steps, `last` is still epoch 1's; an interrupted
    // save left a temporary file.
    std::fs::copy(
        out.join("epoch_1.safetensors"),
        out.join("last.safetensors"),
    )
    .unwrap();
    let leftover = out.join(".last.safetensors.tmp4242");
    write(&leftover, "half a file");
    let config = base.join("lr.toml");
    write(&config, "[optim]\nlr = 0.0005\n");
    let resumed = train(&base, &out, 2, &["--resume", "--config", s(&config)]);
    succeeds(&resumed);
    assert!(
        !leftover.exists(),
        "the interrupted save's file is still there"
    );
    assert!(
        stderr(&resumed).contains("the config's lr 0.0005"),
        "{}",
        stderr(&resumed)
    );
    let records = log_records(&out);
    let mut steps: Vec<(u64, u64)> = records
        .iter()
        .filter(|r| r["kind"] == "step")
        .map(|r| (r["epoch"].as_u64().unwrap(), r["step"].as_u64().unwrap()))
        .collect();
    assert_eq!(steps.len(), 4, "{steps:?}");
    steps.dedup();
    assert_eq!(steps, [(0, 1), (0, 2), (1, 3), (1, 4)]);
    let resume_record = records.iter().find(|r| r["kind"] == "resume").unwrap();
    assert_eq!(resume_record["lr"], 0.0005);
    // The optimizer ran with the config's rate (as the log says), not the checkpoint's.
    let optimizer = Safetensors::read(&out.join("last.safetensors")).meta("optimizer");
    for group in optimizer["groups"].as_array().unwrap() {
        assert_eq!(group["initial_lr"], 0.0005, "{group}");
    }

    // Counters that are not numbers are an error, not 0.
    let mut file = Safetensors::read(&out.join("last.safetensors"));
    file.set_meta("epoch", "two");
    file.write(&out.join("last.safetensors"));
    let garbled = train(&base, &out, 3, &["--resume"]);
    fails_with(&garbled, &["last.safetensors", "metadata"]);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn non_finite_weights_are_never_saved_nor_loaded() {
    let base = world("nan");
    let out = base.join("run");
    // A rate this large turns the weights infinite in the first step, with a finite loss.
    let config = base.join("lr.toml");
    write(&config, "[optim]\nlr = 1e39\n");
    let blown = train(&base, &out, 1, &["--config", s(&config)]);
    fails_with(
        &blown,
        &[
            "after the optimizer step",
            "epoch 0, step 0",
            "none (no epoch finished)",
        ],
    );
    for f in [
        "last.safetensors",
        "epoch_1.safetensors",
        "model_best.safetensors",
    ] {
        assert!(!out.join(f).exists(), "{f} was written");
    }

    // A NaN in a checkpoint's classifier: eval names the tensor and the file.
    let good = base.join("good");
    succeeds(&train(&base, &good, 1, &[]));
    let mut file = Safetensors::read(&good.join("model_best.safetensors"));
    let name = file
        .header
        .keys()
        .rfind(|k| k.ends_with(".weight"))
        .unwrap()
        .clone();
    file.set_f32(&name, 0, f32::NAN);
    let poisoned = base.join("poisoned.safetensors");
    file.write(&poisoned);
    let eval = ftfoot(&[
        "eval",
        "--checkpoint",
        s(&poisoned),
        "--out",
        s(&base.join("e")),
    ]);
    fails_with(&eval, &["poisoned.safetensors", &name, "NaN"]);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn eval_checks_its_arguments_and_its_output_folder_before_scoring() {
    let base = world("eval");
    let out = base.join("run");
    succeeds(&train(&base, &out, 1, &[]));
    let best = out.join("model_best.safetensors");
    let nan = ftfoot(&[
        "eval",
        "--checkpoint",
        s(&best),
        "--threshold",
        "NaN",
        "--out",
        s(&base.join("e")),
    ]);
    fails_with(&nan, &["--threshold", "NaN"]);
    let blocker = base.join("a-file");
    write(&blocker, "");
    let start = Instant::now();
    let unwritable = ftfoot(&[
        "eval",
        "--checkpoint",
        s(&best),
        "--out",
        s(&blocker.join("scores")),
    ]);
    fails_with(&unwritable, &[s(&blocker)]);
    assert!(
        start.elapsed() < Duration::from_secs(20),
        "the output was checked after scoring"
    );

    // A good run scores the ground per band of LiDAR range too.
    let scored = base.join("scored");
    succeeds(&ftfoot(&[
        "eval",
        "--checkpoint",
        s(&best),
        "--out",
        s(&scored),
    ]));
    let scores: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(scored.join("scores.json")).unwrap())
            .unwrap();
    let bands = scores["model_by_range"].as_array().unwrap();
    assert_eq!(bands.len(), 6, "{bands:?}");
    // The pixels a record's confusion matrix counts.
    let pixels = |record: &serde_json::Value| {
        let c = &record["confusion"];
        ["true_pos", "false_pos", "true_neg", "false_neg"]
            .iter()
            .map(|k| c[*k].as_u64().unwrap())
            .sum::<u64>()
    };
    let ranged: u64 = bands.iter().map(pixels).sum();
    assert!(ranged > 0, "no pixel with a return was scored");
    let all = pixels(&scores);
    assert!(
        ranged < all,
        "only pixels with a LiDAR return: {ranged} of {all}"
    );

    // A split whose frames have no ground truth scores nothing: an error, not IoU 0.
    let bare = base.join("bare");
    let gt = base.join("world/Final_Dataset/validation/gt_image");
    std::fs::rename(&gt, &bare).unwrap();
    let empty = ftfoot(&[
        "eval",
        "--checkpoint",
        s(&best),
        "--out",
        s(&base.join("e")),
    ]);
    fails_with(&empty, &["no frame with freespace ground truth"]);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_bad_validation_frame_loses_no_epoch_and_is_skipped_on_request() {
    let base = world("validation");
    let out = base.join("run");
    // A depth image cut after its header: its size reads, so it is found only when the
    // frame loads, after the epoch has trained.
    let depth_dir = base.join("world/Final_Dataset/validation/sparse_depth");
    let victim = first_file(&depth_dir);
    let bytes = std::fs::read(&victim).unwrap();
    std::fs::write(&victim, &bytes[..100]).unwrap();
    let failed = train(&base, &out, 1, &[]);
    fails_with(&failed, &[victim.file_name().unwrap().to_str().unwrap()]);
    assert!(
        out.join("epoch_1.safetensors").exists(),
        "the trained epoch was lost"
    );
    assert!(out.join("last.safetensors").exists());

    let skipping = base.join("skipping");
    let result = train(&base, &skipping, 1, &["--skip-bad-frames"]);
    succeeds(&result);
    let stem = victim.file_stem().unwrap().to_str().unwrap();
    assert!(
        stderr(&result).contains("skipped 1 bad frames"),
        "{}",
        stderr(&result)
    );
    let report = std::fs::read_to_string(skipping.join("skipped_frames.txt")).unwrap();
    assert!(
        report.starts_with("validation\t") && report.contains(stem),
        "{report}"
    );
    assert_eq!(report.lines().count(), 1);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_bad_training_frame_found_while_opening_is_named_and_skipped_on_request() {
    let base = world("opening");
    let images = base.join("world/Final_Dataset/training/image_data");
    let victim = first_file(&images);
    write(&victim, "");
    let out = base.join("run");
    fails_with(&train(&base, &out, 1, &[]), &[s(&victim), "empty file"]);
    assert!(
        !out.exists(),
        "a run that could not start wrote {}",
        out.display()
    );
    let result = train(&base, &out, 1, &["--skip-bad-frames"]);
    succeeds(&result);
    let stem = victim.file_stem().unwrap().to_str().unwrap();
    assert!(
        stderr(&result).contains(&format!("training/{stem}")),
        "{}",
        stderr(&result)
    );
    let report = std::fs::read_to_string(out.join("skipped_frames.txt")).unwrap();
    assert_eq!(report.lines().count(), 1, "{report}");
    assert!(report.starts_with(&format!("training\t{stem}\t")) && report.contains(s(&victim)));
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn one_worker_thread_trains_without_hanging() {
    let base = world("one-thread");
    let out = base.join("run");
    let mut child = train_command(&base, &out, 1, &[])
        .env("RAYON_NUM_THREADS", "1")
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > Duration::from_secs(300) {
            let _ = child.kill();
            panic!("RAYON_NUM_THREADS=1 train still running after 300 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(status.success());
    assert!(out.join("model_best.safetensors").exists());
    let _ = std::fs::remove_dir_all(&base);
}
