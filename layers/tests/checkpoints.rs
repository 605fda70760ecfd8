//! safetensors checkpoints: save -> load gives identical outputs (f32 and f64), optimizer
//! state and epoch/step survive, the caller's typed metadata round-trips (and reads from
//! headers of plain strings), every mismatch is reported, and nothing is changed then.

use autograd::{Float, Tape, Tensor};
use layers::checkpoint::{self, CheckpointMeta};
use layers::optim::{Optimizer, Rule};
use layers::{BasicBlock, BnConfig, Entry, Error, Forward, Fusion, GuideFilterLayer, Init, Module};
use serde::{Deserialize, Serialize};

/// Metadata of a caller that keeps more than the epoch and step.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct Notes {
    epoch: u64,
    step: u64,
    note: String,
    best: Option<f64>,
    nested: Vec<u32>,
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("layers-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn gfl_outputs<T: Float>(
    m: &GuideFilterLayer<T>,
    x: &Tensor<T>,
    g: &Tensor<T>,
) -> (Tensor<T>, Tensor<T>) {
    m.eval();
    let eval = m.fuse(&Tape::new(), x, g).unwrap().output;
    m.train();
    let train = m.fuse(&Tape::new(), x, g).unwrap().output;
    (eval, train)
}

fn round_trip<T: Float>(file: &str) {
    let bn = BnConfig::reference();
    let a = GuideFilterLayer::<T>::new(4, true, bn, &mut Init::new(1)).unwrap();
    let (x, g) = (
        Tensor::<T>::uniform(&[1, 4, 5, 6], -1.0, 1.0, 1),
        Tensor::<T>::uniform(&[1, 4, 5, 6], -1.0, 1.0, 2),
    );
    // A training forward moves the running statistics away from their initial values.
    a.fuse(&Tape::new(), &x, &g).unwrap();
    let path = tmp(file);
    let meta = Notes {
        epoch: 3,
        step: 1234,
        note: "hello".into(),
        best: Some(0.25),
        nested: vec![1, 2],
    };
    checkpoint::save(&path, &a, None, &meta).unwrap();
    let b = GuideFilterLayer::<T>::new(4, true, bn, &mut Init::new(2)).unwrap();
    assert_ne!(
        a.conv3.conv.weight.value().data(),
        b.conv3.conv.weight.value().data()
    );
    assert_eq!(checkpoint::read_meta::<Notes>(&path).unwrap(), meta);
    let loaded: Notes = checkpoint::load(&path, &b, None).unwrap();
    assert_eq!(loaded, meta);
    // Readers that want less read less.
    let short: CheckpointMeta = checkpoint::read_meta(&path).unwrap();
    assert_eq!((short.epoch, short.step), (3, 1234));
    // Eval first (it reads the loaded running statistics), then train.
    let (ea, ta) = gfl_outputs(&a, &x, &g);
    let (eb, tb) = gfl_outputs(&b, &x, &g);
    assert!(ea.data().iter().any(|&v| v != T::ZERO));
    assert_eq!(ea.data(), eb.data());
    assert_eq!(ta.data(), tb.data());
}

#[test]
fn save_then_load_gives_identical_outputs_f32_and_f64() {
    round_trip::<f32>("gfl32.safetensors");
    round_trip::<f64>("gfl64.safetensors");
}

#[test]
fn an_f64_checkpoint_loads_into_an_f32_module() {
    let bn = BnConfig::reference();
    let a = BasicBlock::<f64>::new(2, 3, 2, true, bn, &mut Init::new(1)).unwrap();
    let path = tmp("cross.safetensors");
    checkpoint::save(&path, &a, None, &CheckpointMeta::default()).unwrap();
    let b = BasicBlock::<f32>::new(2, 3, 2, true, bn, &mut Init::new(2)).unwrap();
    let _: CheckpointMeta = checkpoint::load(&path, &b, None).unwrap();
    let wa = a.conv1.weight.value();
    let wb = b.conv1.weight.value().to_f64();
    assert!(wb.allclose(&wa, 1e-6, 1e-7));
}

#[test]
fn optimizer_state_and_counters_survive_so_training_resumes_exactly() {
    let bn = BnConfig::torch();
    let x = Tensor::<f64>::uniform(&[2, 2, 4, 4], -1.0, 1.0, 5);
    let step = |m: &BasicBlock<f64>, opt: &mut Optimizer<f64>| {
        let tape = Tape::new();
        let loss = m
            .forward(&tape, &x)
            .unwrap()
            .powf(2.0)
            .unwrap()
            .mean()
            .unwrap();
        let grads = tape.backward(&loss).unwrap();
        opt.step(m, &grads).unwrap();
    };
    let a = BasicBlock::<f64>::new(2, 3, 1, true, bn, &mut Init::new(1)).unwrap();
    let mut opt_a = Optimizer::no_decay_for_1d(Rule::adamw(), &a, 1e-2, 0.05).unwrap();
    for _ in 0..3 {
        step(&a, &mut opt_a);
    }
    opt_a.set_lr_with(|lr| lr * 0.5);
    let path = tmp("resume.safetensors");
    let meta = CheckpointMeta { epoch: 1, step: 3 };
    checkpoint::save(&path, &a, Some(&opt_a), &meta).unwrap();

    let b = BasicBlock::<f64>::new(2, 3, 1, true, bn, &mut Init::new(9)).unwrap();
    let mut opt_b = Optimizer::no_decay_for_1d(Rule::adamw(), &b, 1e-2, 0.05).unwrap();
    let loaded: CheckpointMeta = checkpoint::load(&path, &b, Some(&mut opt_b)).unwrap();
    assert_eq!(loaded, meta);
    assert_eq!(opt_b.groups(), opt_a.groups());
    assert_eq!(b.bn1.num_batches_tracked.get(), 3);
    step(&a, &mut opt_a);
    step(&b, &mut opt_b);
    for ((n, pa), (_, pb)) in a.named_parameters().into_iter().zip(b.named_parameters()) {
        assert_eq!(
            pa.value().data(),
            pb.value().data(),
            "{n} after the resumed step"
        );
    }
}

#[test]
fn every_mismatch_is_reported_and_nothing_changes() {
    let bn = BnConfig::reference();
    let a = BasicBlock::<f32>::new(2, 3, 2, true, bn, &mut Init::new(1)).unwrap();
    let path = tmp("mismatch.safetensors");
    checkpoint::save(&path, &a, None, &CheckpointMeta::default()).unwrap();
    // 4 output channels instead of 3: every conv and BN entry has the wrong shape; stride 1
    // with 2 -> 4 channels keeps the projection, so no name is missing.
    let b = BasicBlock::<f32>::new(2, 4, 1, true, bn, &mut Init::new(2)).unwrap();
    let before = b.conv1.weight.value();
    let Err(Error::CheckpointMismatch { problems, .. }) =
        checkpoint::load::<_, CheckpointMeta>(&path, &b, None)
    else {
        panic!("a mismatched checkpoint loaded");
    };
    let shaped = b
        .state_entries()
        .iter()
        .filter(|(_, e)| !matches!(e, Entry::Counter(_)))
        .count();
    assert_eq!(problems.len(), shaped, "{problems:#?}");
    assert!(problems.iter().all(|p| p.starts_with("shape mismatch")));
    assert_eq!(b.conv1.weight.value().data(), before.data());

    // Same channels but no projection: its 6 entries are unexpected.
    let c = BasicBlock::<f32>::new(3, 3, 1, true, bn, &mut Init::new(2)).unwrap();
    let Err(Error::CheckpointMismatch { problems, .. }) =
        checkpoint::load::<_, CheckpointMeta>(&path, &c, None)
    else {
        panic!("a mismatched checkpoint loaded");
    };
    let unexpected: Vec<_> = problems
        .iter()
        .filter(|p| p.starts_with("unexpected"))
        .collect();
    assert_eq!(unexpected.len(), 6, "{problems:#?}");
    assert!(unexpected.iter().all(|p| p.contains("downsample")));

    // Asking for optimizer state that the file does not have is reported too.
    let mut opt = Optimizer::single_group(Rule::adam(), &a, 1e-3, 0.0).unwrap();
    assert!(matches!(
        checkpoint::load::<_, CheckpointMeta>(&path, &a, Some(&mut opt)),
        Err(Error::CheckpointMismatch { .. })
    ));
}

#[test]
fn bad_files_are_errors_not_panics() {
    let bn = BnConfig::reference();
    let m = BasicBlock::<f32>::new(2, 2, 1, true, bn, &mut Init::new(1)).unwrap();
    let path = tmp("garbage.safetensors");
    std::fs::write(&path, b"\x10\x00\x00\x00\x00\x00\x00\x00{not json at all}").unwrap();
    assert!(matches!(
        checkpoint::load::<_, CheckpointMeta>(&path, &m, None),
        Err(Error::File { .. })
    ));
    std::fs::write(&path, b"").unwrap();
    assert!(matches!(
        checkpoint::load::<_, CheckpointMeta>(&path, &m, None),
        Err(Error::File { .. })
    ));
    assert!(matches!(
        checkpoint::load::<_, CheckpointMeta>(&tmp("does-not-exist.safetensors"), &m, None),
        Err(Error::File { .. })
    ));
}

#[test]
fn saving_is_atomic_no_temporary_file_is_left() {
    let bn = BnConfig::reference();
    let m = BasicBlock::<f32>::new(2, 2, 1, true, bn, &mut Init::new(1)).unwrap();
    let dir = std::env::temp_dir().join(format!("layers-atomic-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("m.safetensors");
    checkpoint::save(&path, &m, None, &CheckpointMeta::default()).unwrap();
    checkpoint::save(&path, &m, None, &CheckpointMeta::default()).unwrap();
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("m.safetensors")]);
    // Into a folder that does not exist: an error naming the path.
    let bad = dir.join("no/such/folder/m.safetensors");
    assert!(matches!(
        checkpoint::save(&bad, &m, None, &CheckpointMeta::default()),
        Err(Error::File { .. })
    ));
}

#[test]
fn metadata_of_plain_strings_reads_into_the_typed_struct() {
    // Headers as earlier versions (and other tools) wrote them: every value a string, numbers
    // and objects as their text, other strings as they are.
    let header: std::collections::HashMap<String, String> = [
        ("format", "pt"),
        ("epoch", "3"),
        ("step", "7"),
        ("note", "hello"),
        ("best", "0.5"),
        ("nested", "[4,5]"),
        ("unknown", "ignored"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    let bytes = safetensors::serialize(
        Vec::<(&str, safetensors::tensor::TensorView)>::new(),
        Some(header),
    )
    .unwrap();
    let path = tmp("plain-strings.safetensors");
    std::fs::write(&path, bytes).unwrap();
    let meta: Notes = checkpoint::read_meta(&path).unwrap();
    assert_eq!(
        meta,
        Notes {
            epoch: 3,
            step: 7,
            note: "hello".into(),
            best: Some(0.5),
            nested: vec![4, 5],
        }
    );
    // A field of the wrong kind is a metadata error.
    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct Strict {
        note: u64,
    }
    assert!(matches!(
        checkpoint::read_meta::<Strict>(&path),
        Err(Error::Metadata { .. })
    ));
}

#[test]
fn the_format_keys_are_not_the_callers() {
    #[derive(Serialize)]
    struct Clash {
        format: u32,
    }
    let bn = BnConfig::reference();
    let m = BasicBlock::<f32>::new(2, 2, 1, true, bn, &mut Init::new(1)).unwrap();
    let path = tmp("clash.safetensors");
    assert!(checkpoint::save(&path, &m, None, &Clash { format: 1 }).is_err());
    assert!(!path.exists());
}
