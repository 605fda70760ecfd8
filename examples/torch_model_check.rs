//! Shows that the PyTorch twin of `benches/compare/ftfoot_torch.py` (the model the speed
//! comparison times) computes what our `FtFoot` computes: its float64 state dict loads into
//! `FtFoot<f64>` under the same names, and then the eval-mode outputs (feat, sn, trav), the four
//! losses of a step under a fixed flip and a fixed crop, and every parameter gradient of the
//! crop step's total loss agree; so do, in train mode with dropout off and torch-style batch
//! norm, the crop step's losses, gradients and the running statistics after it. Prints the max abs / rel error per output and exits non-zero
//! if any relative error exceeds 1e-9.
//!
//! Run:
//!   /tmp/torch-venv/bin/python benches/compare/ftfoot_torch.py --export /tmp/ftfoot-check
//!   cargo run --release --example torch_model_check -- /tmp/ftfoot-check [gfl4 guide4 standard4]

use std::collections::HashMap;
use std::error::Error;
use std::path::Path;
use std::process::ExitCode;

use autograd::{Gradients, Tape, Tensor};
use ftfoot::loss::LossWeights;
use ftfoot::model::{FtFoot, ModelConfig, Variant};
use ftfoot::train::selfsup::Transform;
use ftfoot::train::step::{step_losses, LossTerms, StepInput};
use layers::{checkpoint, CheckpointMeta, Entry, Module};
use safetensors::tensor::{Dtype, SafeTensors};

const TOLERANCE: f64 = 1e-9;

type Fallible<T> = Result<T, Box<dyn Error>>;

/// The float64 tensors of a safetensors file by name, and its metadata.
struct IoFile {
    tensors: HashMap<String, Tensor<f64>>,
    metadata: HashMap<String, String>,
}

impl IoFile {
    fn read(path: &Path) -> Fallible<IoFile> {
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let file =
            SafeTensors::deserialize(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        let (_, header) = SafeTensors::read_metadata(&bytes)?;
        let mut tensors = HashMap::new();
        for (name, view) in file.tensors() {
            if view.dtype() != Dtype::F64 {
                return Err(
                    format!("{}: {name} is {:?}, not F64", path.display(), view.dtype()).into(),
                );
            }
            let data = view
                .data()
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().expect("chunks of 8")))
                .collect();
            tensors.insert(name, Tensor::from_vec(data, view.shape())?);
        }
        let metadata = header.metadata().clone().unwrap_or_default();
        Ok(IoFile { tensors, metadata })
    }

    fn get(&self, name: &str) -> Fallible<&Tensor<f64>> {
        self.tensors
            .get(name)
            .ok_or_else(|| format!("the io file has no tensor {name}").into())
    }

    /// The fixed crop of the export: "corner,rows,cols".
    fn crop(&self) -> Fallible<Transform> {
        let text = self
            .metadata
            .get("crop")
            .ok_or("the io file has no crop metadata")?;
        let v: Vec<usize> = text
            .split(',')
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|e| format!("crop metadata {text:?}: {e}"))?;
        match v[..] {
            [corner, rows, cols] if corner < 4 => Ok(Transform::Crop {
                corner: corner as u8,
                rows,
                cols,
            }),
            _ => Err(format!("crop metadata {text:?} is not corner,rows,cols").into()),
        }
    }
}

/// The checks that failed, for the exit status.
struct Comparison {
    failed: Vec<String>,
}

/// (max abs error, error relative to `scale`), or None when the shapes differ.
fn errors(got: &Tensor<f64>, want: &Tensor<f64>, scale: f64) -> Option<(f64, f64)> {
    (got.shape() == want.shape()).then(|| {
        let abs = got.max_abs_diff(want);
        (abs, abs / scale.max(f64::MIN_POSITIVE))
    })
}

impl Comparison {
    /// Prints one table row; `scale` is what the error is relative to (normally max |want|).
    fn record(&mut self, what: &str, got: &Tensor<f64>, want: &Tensor<f64>, scale: f64) {
        let Some((abs, rel)) = errors(got, want, scale) else {
            println!(
                "{what:<44} shape {:?} vs torch {:?}  FAIL",
                got.shape(),
                want.shape()
            );
            self.failed.push(what.to_string());
            return;
        };
        let ok = rel <= TOLERANCE;
        if !ok {
            self.failed.push(what.to_string());
        }
        println!(
            "{what:<44} max abs {abs:9.2e}  rel {rel:9.2e}  (scale {scale:8.2e})  {}",
            if ok { "ok" } else { "FAIL" }
        );
    }
}

fn max_abs(t: &Tensor<f64>) -> f64 {
    t.data().iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Loads the exported state into a fresh model of `variant` (built with `config`).
fn load_model(dir: &Path, name: &str, config: ModelConfig) -> Fallible<FtFoot<f64>> {
    let model = FtFoot::<f64>::new(config)?;
    let state = dir.join(format!("{name}.state.safetensors"));
    let _: CheckpointMeta = checkpoint::load(&state, &model, None)?;
    Ok(model)
}

fn check_variant(dir: &Path, variant: Variant, cmp: &mut Comparison) -> Fallible<()> {
    let name = format!("{variant:?}").to_uppercase();
    let io = IoFile::read(&dir.join(format!("{name}.io.safetensors")))?;
    let input = StepInput {
        rgbd: io.get("input.rgbd")?,
        normals: io.get("input.normals")?,
        footprint: io.get("input.footprint")?,
        entropy_weight: None,
        ce_negative: ftfoot::loss::NEGATIVE_RATIO,
    };
    let config = ModelConfig {
        variant,
        ..ModelConfig::default()
    };
    let model = load_model(dir, &name, config)?;
    println!(
        "{name}: {} parameters, input {:?}",
        model.num_parameters(),
        input.rgbd.shape()
    );

    model.eval();
    let tape = Tape::<f64>::new();
    let out = {
        let _no_grad = tape.no_grad();
        model.forward(&tape, input.rgbd)?
    };
    for (key, got) in [("feat", &out.feat), ("sn", &out.sn), ("trav", &out.trav)] {
        let want = io.get(&format!("output.{key}"))?;
        let what = format!("{name} eval output {key}");
        cmp.record(&what, got, want, max_abs(want));
    }
    for (tag, transform) in [("flip", Transform::Flip), ("crop", io.crop()?)] {
        tape.clear();
        let (terms, _) = step_losses(&model, &tape, &input, transform)?;
        compare_losses(
            cmp,
            &format!("{name} eval {tag}"),
            &io,
            &format!("loss.{tag}"),
            &terms,
        )?;
        if tag == "crop" {
            let grads = tape.backward(&terms.total(&LossWeights::ORFD)?)?;
            let what = format!("{name} eval crop grads");
            compare_grads(cmp, &what, &io, "grad", &model, &grads)?;
        }
    }

    // The step as timed, in train mode: batch statistics, running statistics updated by both
    // forwards (torch.nn.BatchNorm2d's unbiased rule, as the twin uses), dropout off.
    let model = load_model(
        dir,
        &name,
        ModelConfig {
            dropout: 0.0,
            torch_batch_norm: true,
            ..config
        },
    )?;
    model.train();
    tape.clear();
    let (terms, _) = step_losses(&model, &tape, &input, io.crop()?)?;
    compare_losses(
        cmp,
        &format!("{name} train crop"),
        &io,
        "train.loss",
        &terms,
    )?;
    let grads = tape.backward(&terms.total(&LossWeights::ORFD)?)?;
    let what = format!("{name} train crop grads");
    compare_grads(cmp, &what, &io, "train.grad", &model, &grads)?;
    compare_buffers(cmp, &format!("{name} train crop"), &io, &model)
}

fn compare_losses(
    cmp: &mut Comparison,
    what: &str,
    io: &IoFile,
    prefix: &str,
    terms: &LossTerms<f64>,
) -> Fallible<()> {
    for (key, got) in [
        ("ss", &terms.ss),
        ("se", &terms.se),
        ("ce", &terms.ce),
        ("sn", &terms.sn),
    ] {
        let want = io.get(&format!("{prefix}.{key}"))?;
        cmp.record(
            &format!("{what} L_{key}"),
            &got.reshape(&[1])?,
            want,
            max_abs(want),
        );
    }
    Ok(())
}

/// Every parameter gradient, each relative to its own size but to at least 1e-6 of the
/// largest: random_walk.key_conv.bias has a gradient that is exactly zero in theory (it shifts
/// a whole softmax row), so both sides hold only roundoff there. One summary row, plus a row
/// for each failure.
fn compare_grads(
    cmp: &mut Comparison,
    what: &str,
    io: &IoFile,
    prefix: &str,
    model: &FtFoot<f64>,
    grads: &Gradients<f64>,
) -> Fallible<()> {
    let params = model.named_parameters();
    let wants = params
        .iter()
        .map(|(n, _)| io.get(&format!("{prefix}.{n}")))
        .collect::<Fallible<Vec<_>>>()?;
    let largest = wants.iter().map(|w| max_abs(w)).fold(0.0, f64::max);
    let mut worst = (0.0, String::new());
    let failures_before = cmp.failed.len();
    for ((pname, p), want) in params.iter().zip(wants) {
        let got = grads
            .param(p.id())
            .ok_or_else(|| format!("{what}: no gradient for {pname}"))?;
        let scale = max_abs(want).max(1e-6 * largest);
        match errors(got, want, scale) {
            Some((_, rel)) if rel <= TOLERANCE => {
                if rel >= worst.0 {
                    worst = (rel, pname.clone());
                }
            }
            _ => cmp.record(&format!("{what} {pname}"), got, want, scale),
        }
    }
    let ok = cmp.failed.len() == failures_before;
    let label = format!("{what} ({} tensors)", params.len());
    let verdict = if ok { "ok" } else { "FAIL" };
    println!(
        "{label:<44} worst rel {:9.2e} ({})  {verdict}",
        worst.0, worst.1
    );
    Ok(())
}

/// The running statistics and batch counters after the train step; one summary row.
fn compare_buffers(
    cmp: &mut Comparison,
    what: &str,
    io: &IoFile,
    model: &FtFoot<f64>,
) -> Fallible<()> {
    let mut worst = (0.0, String::new());
    let mut count = 0;
    let failures_before = cmp.failed.len();
    for (bname, entry) in model.state_entries() {
        let got = match entry {
            Entry::Buffer(b) => b.value(),
            Entry::Counter(c) => Tensor::scalar(c.get() as f64),
            Entry::Param(_) | Entry::Mode(_) => continue,
        };
        let want = io.get(&format!("train.after.{bname}"))?;
        let scale = max_abs(want).max(1.0);
        match errors(&got, want, scale) {
            Some((_, rel)) if rel <= TOLERANCE => {
                if rel >= worst.0 {
                    worst = (rel, bname.clone());
                }
            }
            _ => cmp.record(&format!("{what} {bname}"), &got, want, scale),
        }
        count += 1;
    }
    let ok = cmp.failed.len() == failures_before;
    let label = format!("{what} buffers after ({count})");
    let verdict = if ok { "ok" } else { "FAIL" };
    println!(
        "{label:<44} worst rel {:9.2e} ({})  {verdict}",
        worst.0, worst.1
    );
    Ok(())
}

fn parse_variant(s: &str) -> Fallible<Variant> {
    match s.to_lowercase().as_str() {
        "gfl4" => Ok(Variant::Gfl4),
        "guide4" => Ok(Variant::Guide4),
        "standard4" => Ok(Variant::Standard4),
        other => Err(format!("unknown variant {other:?} (gfl4, guide4, standard4)").into()),
    }
}

fn run() -> Fallible<Vec<String>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = Path::new(
        args.first()
            .ok_or("usage: torch_model_check DIR [VARIANT ...]")?,
    );
    let variants = if args.len() > 1 {
        args[1..]
            .iter()
            .map(|s| parse_variant(s))
            .collect::<Fallible<Vec<_>>>()?
    } else {
        vec![Variant::Gfl4]
    };
    let mut cmp = Comparison { failed: Vec::new() };
    for v in variants {
        check_variant(dir, v, &mut cmp)?;
    }
    Ok(cmp.failed)
}

fn main() -> ExitCode {
    match run() {
        Ok(failed) if failed.is_empty() => {
            println!("all relative errors <= {TOLERANCE:e}");
            ExitCode::SUCCESS
        }
        Ok(failed) => {
            println!(
                "{} checks above {TOLERANCE:e}: {}",
                failed.len(),
                failed.join(", ")
            );
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
