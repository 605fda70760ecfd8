//! One FtFoot training step and one inference, timed as the training loop runs them: float32,
//! batch 1, both forwards of the self-supervision (the second without a tape), the four losses,
//! backward and AdamW with the reference's two parameter groups; inference is an eval-mode
//! forward without a tape. Prints one JSON line of medians (ms);
//! `benches/compare/compare_model.py` runs this binary and the PyTorch model of
//! `benches/compare/ftfoot_torch.py` in alternating rounds.
//!
//! Run: `cargo bench --bench model_step -- [--size 360x640] [--variant gfl4] [--seconds 10]
//! [--only train|infer] [--no-recycle] [--outside-pool]`.
//!
//! The step runs inside a rayon pool (`install`), so the calling thread is one of its workers,
//! as in the `ftfoot` binary; `--outside-pool` calls from outside it, for comparison.

use std::time::{Duration, Instant};

use autograd::Tape;
use ftfoot::model::{FtFoot, ModelConfig, Variant};
use ftfoot::train::selfsup::Transform;
use ftfoot::train::step::{step_losses, StepInput};
use layers::optim::{Optimizer, Rule};
use layers::Module;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[global_allocator]
static ALLOC: autograd::RecyclingAlloc = autograd::RecyclingAlloc::new(4 << 30);

struct Args {
    height: usize,
    width: usize,
    variant: Variant,
    seconds: f64,
    /// Time only the training step ("train") or only inference ("infer"): for profiling.
    only: Option<String>,
    outside_pool: bool,
}

fn parse_args() -> Args {
    let mut args = Args {
        height: 360,
        width: 640,
        variant: Variant::Gfl4,
        seconds: 10.0,
        only: None,
        outside_pool: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--size" => {
                let v = it.next().expect("--size HxW");
                let (h, w) = v.split_once('x').expect("--size HxW");
                args.height = h.parse().expect("height");
                args.width = w.parse().expect("width");
            }
            "--variant" => {
                args.variant = match it.next().expect("--variant").to_lowercase().as_str() {
                    "gfl4" => Variant::Gfl4,
                    "guide4" => Variant::Guide4,
                    "standard4" => Variant::Standard4,
                    other => panic!("unknown variant {other}"),
                }
            }
            "--only" => args.only = it.next(),
            "--no-recycle" => ALLOC.set_limit(0),
            "--outside-pool" => args.outside_pool = true,
            "--seconds" => args.seconds = it.next().expect("--seconds").parse().expect("secs"),
            _ => {} // cargo bench passes --bench
        }
    }
    args
}

/// Median milliseconds of `f`: 2 warm-up calls, then at least 5 timed calls, up to `seconds`.
fn median_ms(seconds: f64, mut f: impl FnMut()) -> (f64, f64, usize) {
    for _ in 0..2 {
        f();
    }
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 5 || start.elapsed() < Duration::from_secs_f64(seconds) {
        let t = Instant::now();
        f();
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], times[0], times.len())
}

fn main() {
    let args = parse_args();
    if args.outside_pool {
        return run(args);
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .expect("thread pool");
    pool.install(|| run(args));
}

fn run(args: Args) {
    let (h, w) = (args.height, args.width);
    let config = ModelConfig {
        variant: args.variant,
        ..ModelConfig::default()
    };
    let model = FtFoot::<f32>::new(config).expect("model");
    let rgbd = autograd::Tensor::<f32>::uniform(&[1, 4, h, w], 0.0, 1.0, 1);
    let normals = autograd::Tensor::<f32>::uniform(&[1, 3, h, w], -1.0, 1.0, 2);
    // The footprint: a band in the lower middle of the image, as a driven path projects.
    let footprint: Vec<f32> = (0..h * w)
        .map(|i| {
            let (y, x) = (i / w, i % w);
            f32::from(y > h / 2 && x > w * 2 / 5 && x < w * 3 / 5)
        })
        .collect();
    let footprint = autograd::Tensor::from_vec(footprint, &[1, h, w]).expect("footprint");
    let mut optimizer =
        Optimizer::no_decay_for_1d(Rule::adamw(), &model, 1e-3, 1e-2).expect("optimizer");
    let weights = ftfoot::loss::LossWeights::ORFD;
    let tape = Tape::<f32>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(7);

    let skip = |part: &str| args.only.as_deref().is_some_and(|o| o != part);
    model.train();
    let (step_ms, step_min, steps) = if skip("train") {
        (f64::NAN, f64::NAN, 0)
    } else {
        median_ms(args.seconds, || {
            let transform = Transform::draw(&mut rng, h, w);
            tape.clear();
            let input = StepInput {
                rgbd: &rgbd,
                normals: &normals,
                footprint: &footprint,
                entropy_weight: None,
                ce_negative: weights.ce_negative,
            };
            let (terms, _) = step_losses(&model, &tape, &input, transform).expect("forward");
            let total = terms.total(&weights).expect("loss");
            let grads = tape.backward(&total).expect("backward");
            optimizer.step(&model, &grads).expect("optimizer step");
        })
    };
    tape.clear();

    model.eval();
    let (infer_ms, infer_min, infers) = if skip("infer") {
        (f64::NAN, f64::NAN, 0)
    } else {
        median_ms(args.seconds / 2.0, || {
            let _no_grad = tape.no_grad();
            std::hint::black_box(model.forward(&tape, &rgbd).expect("forward"));
        })
    };
    println!(
        "{{\"variant\": \"{:?}\", \"height\": {h}, \"width\": {w}, \"params\": {}, \"threads\": {}, \"train_step_ms\": {step_ms:.2}, \"train_step_min_ms\": {step_min:.2}, \"steps\": {steps}, \"infer_ms\": {infer_ms:.2}, \"infer_min_ms\": {infer_min:.2}, \"infers\": {infers}}}",
        args.variant,
        model.num_parameters(),
        rayon::current_num_threads()
    );
}
