//! The `ftfoot` command line: `generate` (procedural world data), `contact-sheet` (a PNG of a
//! few generated frames for people to look at), `train`, `eval`, `predict`, `experiment`, and planning: `costmap`, `plan`, `benchmark-planning`.

use clap::{Args, Parser, Subcommand, ValueEnum};
use ftfoot::world::{
    contact_sheet::contact_sheet, generate, CameraConfig, GenerateConfig, Layout, Lighting,
    PlatformKind,
};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;

/// Training allocates the same large tensors every step: keep freed blocks (up to 4 GiB) for
/// reuse instead of paying the OS's page faults for them again each step.
#[global_allocator]
static ALLOC: autograd::RecyclingAlloc = autograd::RecyclingAlloc::new(4 << 30);

#[derive(Parser)]
#[command(
    name = "ftfoot",
    version,
    about = "Follow the Footprints: data, training, evaluation and planning"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate a procedural off-road sequence in the RELLIS-3D or ORFD layout.
    Generate(GenerateArgs),
    /// Render the documentation contact sheet (RGB, depth, traversability of two platforms).
    ContactSheet(ContactSheetArgs),
    /// Train FtFoot (GFL4 by default) from footprints on a dataset.
    Train(ftfoot::cli::TrainArgs),
    /// Score a trained model on a split with freespace ground truth, with baselines.
    Eval(ftfoot::cli::EvalArgs),
    /// Write traversability maps and overlays for a split, and time the forward pass.
    Predict(ftfoot::cli::PredictArgs),
    /// Accumulate one method's traversability over a world split into a global cost map.
    Costmap(ftfoot::cli::planning::CostmapArgs),
    /// Plan one path on a cost map (accumulated or the world's truth).
    Plan(ftfoot::cli::plan::PlanArgs),
    /// The planning table: maps of every method per route, plans, simulated trials.
    BenchmarkPlanning(ftfoot::cli::benchmark::BenchmarkArgs),
    /// An experiment of experiments/ (worlds, every variant and seed trained and scored,
    /// tables, claims, figures); resumable.
    Experiment(ftfoot::cli::experiment::ExperimentArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum PlatformArg {
    Warthog,
    Atv,
    Small,
}

#[derive(Clone, Copy, ValueEnum)]
enum LayoutArg {
    Rellis,
    Orfd,
}

#[derive(Clone, Copy, ValueEnum)]
enum LightingArg {
    Day,
    Dusk,
    Dark,
}

#[derive(Clone, Copy, ValueEnum)]
enum CameraArg {
    /// ORFD field of view, 640x360 by default.
    Orfd,
    /// RELLIS-3D Basler geometry, 1920x1200 by default.
    Rellis,
}

#[derive(Args)]
struct GenerateArgs {
    /// World seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Platform that drives the route.
    #[arg(long, value_enum, default_value = "warthog")]
    platform: PlatformArg,
    /// Number of frames.
    #[arg(long, default_value_t = 500)]
    frames: usize,
    /// Keep every k-th pose of the 10 Hz drive as a frame (k times the route per frame).
    #[arg(long, default_value_t = 1)]
    frame_every: usize,
    /// Output layout.
    #[arg(long, value_enum, default_value = "rellis")]
    layout: LayoutArg,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Camera geometry preset.
    #[arg(long, value_enum, default_value = "orfd")]
    camera: CameraArg,
    /// Image width (keeps the preset's field of view).
    #[arg(long)]
    width: Option<u32>,
    /// Image height (keeps the preset's field of view).
    #[arg(long)]
    height: Option<u32>,
    /// Lighting.
    #[arg(long, value_enum, default_value = "day")]
    lighting: LightingArg,
    /// Fog extinction per metre (0 clear, 0.05 thick).
    #[arg(long, default_value_t = 0.0)]
    fog: f32,
    /// World side length, metres.
    #[arg(long, default_value_t = 200.0)]
    size: f32,
    /// ORFD split folder to write (training, validation or testing).
    #[arg(long, default_value = "training")]
    split: String,
    /// Which drive of the ORFD split this is: a split may hold drives on several maps, one
    /// call (and seed) each, numbered from 0; their frames' time stamps never meet.
    #[arg(long, default_value_t = 0)]
    drive: usize,
}

#[derive(Args)]
struct ContactSheetArgs {
    /// World seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output PNG.
    #[arg(long, default_value = "docs/world_contact_sheet.png")]
    out: PathBuf,
}

fn generate_config(a: &GenerateArgs) -> GenerateConfig {
    let layout = match a.layout {
        LayoutArg::Rellis => Layout::Rellis,
        LayoutArg::Orfd => Layout::Orfd,
    };
    let base = GenerateConfig::for_layout(layout);
    let mut cfg = GenerateConfig {
        seed: a.seed,
        frames: a.frames,
        frame_every: a.frame_every,
        fog: a.fog,
        platform: match a.platform {
            PlatformArg::Warthog => PlatformKind::Warthog,
            PlatformArg::Atv => PlatformKind::Atv,
            PlatformArg::Small => PlatformKind::Small,
        },
        lighting: match a.lighting {
            LightingArg::Day => Lighting::Day,
            LightingArg::Dusk => Lighting::Dusk,
            LightingArg::Dark => Lighting::Dark,
        },
        ..base
    };
    cfg.world.size_m = a.size;
    cfg.split = a.split.clone();
    cfg.drive = a.drive;
    let preset = match a.camera {
        CameraArg::Orfd => CameraConfig::orfd_like(640, 360),
        CameraArg::Rellis => CameraConfig::rellis(),
    };
    let (w, h) = (
        a.width.unwrap_or(preset.width),
        a.height.unwrap_or(preset.height),
    );
    cfg.with_camera(preset, w, h)
}

fn run_generate(a: &GenerateArgs) -> ftfoot::Result<()> {
    let cfg = generate_config(a);
    eprintln!("{}", serde_json::to_string_pretty(&cfg)?);
    let bar = ProgressBar::new(cfg.frames as u64);
    bar.set_style(ProgressStyle::with_template(
        "{elapsed_precise} [{bar:40}] {pos}/{len} frames ({eta} left)",
    )?);
    let summary = generate(&cfg, &a.out, &|done| bar.set_position(done as u64))?;
    bar.finish();
    eprintln!(
        "wrote {} frames, {:.1} m driven, into {}",
        summary.frames,
        summary.path_length_m,
        a.out.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // The work runs on a worker of the pool, not beside it: called from outside, every
    // parallel section is handed to sleeping workers while the caller blocks (two wake-ups per
    // section, 5-30% of a conv's time here).
    let pool = match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool,
        Err(e) => {
            eprintln!("error: cannot start the worker threads: {e}");
            return ExitCode::FAILURE;
        }
    };
    pool.install(|| run(&cli))
}

fn run(cli: &Cli) -> ExitCode {
    let result = match &cli.command {
        Command::Generate(a) => run_generate(a),
        Command::Costmap(a) => ftfoot::cli::planning::run_costmap(a),
        Command::Plan(a) => ftfoot::cli::plan::run_plan(a),
        Command::BenchmarkPlanning(a) => ftfoot::cli::benchmark::run_benchmark(a),
        Command::ContactSheet(a) => contact_sheet(a.seed, &a.out).map_err(ftfoot::Error::from),
        Command::Train(a) => ftfoot::cli::run_train(a),
        Command::Eval(a) => ftfoot::cli::run_eval(a),
        Command::Predict(a) => ftfoot::cli::run_predict(a),
        Command::Experiment(a) => ftfoot::cli::experiment::run_experiment_command(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}", ftfoot::error::chain(&e));
            ExitCode::FAILURE
        }
    }
}
