//! Times the convolution family on the shapes of `common/conv_shapes.rs` and prints one JSON
//! line per case (medians in ms); `benches/compare/compare_conv.py` runs this binary and the
//! same ops in PyTorch in alternating rounds and writes the table of benches/README.md.
//! Run: `cargo bench --bench conv_compare` (optionally a case-name filter as an argument).

#[path = "common/conv_shapes.rs"]
mod conv_shapes;

/// As in the training binaries and the other benches: freed large blocks are reused, so an
/// op's output costs no fresh page faults. PyTorch gets the same from glibc, which reuses
/// freed heap blocks under its 32 MiB mmap threshold.
#[global_allocator]
static ALLOC: autograd::RecyclingAlloc = autograd::RecyclingAlloc::new(1 << 30);

use std::time::{Duration, Instant};

use conv_shapes::{cases, Op};

/// Median and minimum milliseconds of `f`: 3 warm-up calls, then at least 10 timed calls and
/// at most 200, up to about one second of total time. (The minimum helps A/B runs on a busy
/// machine; the comparison table uses the median.)
fn median_ms(mut f: impl FnMut()) -> (f64, f64) {
    for _ in 0..3 {
        f();
    }
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 10 || (times.len() < 200 && start.elapsed() < Duration::from_secs(1)) {
        let t = Instant::now();
        f();
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], times[0])
}

fn main() {
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with("--"));
    // The 2 threads, with this thread one of them: PyTorch's calling thread also works
    // in its parallel regions, while a call from outside a rayon pool hands every parallel
    // section to sleeping workers and waits (two wake-ups per section, costly on a busy machine).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("a 2-thread rayon pool");
    pool.install(|| run(filter));
}

fn run(filter: Option<String>) {
    for case in cases() {
        if filter
            .as_ref()
            .is_some_and(|f| !case.name.contains(f.as_str()))
        {
            continue;
        }
        let inputs = case.inputs();
        let (fwd, fwd_min) = median_ms(|| {
            std::hint::black_box(case.forward(&inputs.x, &inputs.w, &inputs.beta));
        });
        let (fwd_bwd, fwd_bwd_min) = median_ms(|| case.forward_backward(&inputs));
        let (kind, stride, padding, output_padding) = match case.op {
            Op::Conv(p) => ("conv", p.stride.0, p.padding.0, 0),
            Op::ConvT(p) => ("convt", p.stride.0, p.padding.0, p.output_padding.0),
            Op::BatchNorm => ("bn", 0, 0, 0),
        };
        println!(
            "{{\"name\": \"{}\", \"group\": \"{}\", \"op\": \"{kind}\", \"x\": {:?}, \"w\": {:?}, \"stride\": {stride}, \"padding\": {padding}, \"output_padding\": {output_padding}, \"flops\": {}, \"fwd_ms\": {fwd:.4}, \"fwd_bwd_ms\": {fwd_bwd:.4}, \"fwd_min_ms\": {fwd_min:.4}, \"fwd_bwd_min_ms\": {fwd_bwd_min:.4}}}",
            case.name, case.group, case.x, case.w, case.flops()
        );
    }
}
