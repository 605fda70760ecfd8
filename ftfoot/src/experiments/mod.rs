//! Experiments (issue #18): an `experiments/*.toml` file names variants, seeds and testing
//! worlds; [`run_experiment`] generates the worlds it needs, trains and scores every (variant,
//! seed) run, resuming what an earlier invocation left, and writes the tables (mean ± sample
//! sd over seeds), the claims' verdicts and the figures.
//!
//! `<out>/full/` or, with `--quick`, `<out>/quick/` (never mixed) holds `worlds/` (generated
//! once, shared), `runs/<variant>/seed<k>/` (shared by every experiment that names the same
//! variant with the same config; a different config under the same name is refused) and
//! `<experiment>/` (results.md, one CSV per testing world, figures).
//!
//! - `spec`: the file; `worlds`: generating and caching the worlds; `runs`: one run, resumable;
//! - `aggregate`: mean and spread, claims; `tables`: Markdown and CSV; `figures`: PNGs;
//! - `planning`: the planning benchmark of the runs' models (experiment 5).

pub mod aggregate;
pub mod figures;
pub mod planning;
pub mod runs;
pub mod spec;
pub mod tables;
pub mod worlds;

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::error::{chain, Error, Result};
use crate::world::Lighting;
use aggregate::{check_claim, RowSummary};
use runs::{numbers, slug, Progress, RunDir, RunScores};
use spec::{Conditions, ExperimentSpec};
use worlds::WorldRoot;

/// What an invocation did.
#[derive(Clone, Debug, Default)]
pub struct ExperimentReport {
    /// The experiment's output folder (results.md, tables, figures).
    pub dir: PathBuf,
    pub runs: usize,
    /// Runs already finished before this invocation.
    pub skipped: usize,
    pub resumed: usize,
    /// What failed (a run, a world, a figure) and why; the rest went on.
    pub failures: Vec<(String, String)>,
    pub claims: Vec<String>,
    pub seconds: f64,
}

/// Runs the experiment `spec_path` under `out` (see the module's docs).
pub fn run_experiment(spec_path: &Path, quick: bool, out: &Path) -> Result<ExperimentReport> {
    let start = Instant::now();
    let spec = ExperimentSpec::read(spec_path)?;
    let root = out.join(if quick { "quick" } else { "full" });
    let (worlds, runs) = (root.join("worlds"), root.join("runs"));
    let dir = root.join(&spec.name);
    std::fs::create_dir_all(&dir).map_err(Error::io("create", &dir))?;
    let sizes = spec.sizes(quick).clone();
    let mut report = ExperimentReport {
        dir: dir.clone(),
        ..ExperimentReport::default()
    };
    let mut fail = |what: String, e: &Error| {
        eprintln!("FAILED {what}: {}", chain(e));
        report.failures.push((what, chain(e)));
    };
    let training_root = |v: &spec::VariantSpec| {
        WorldRoot::new(
            &worlds,
            &Conditions {
                name: "training".into(),
                lighting: Lighting::Day,
                fog: 0.0,
                platform: v.platform,
                truth: None,
                disagreeing_with: None,
            },
            &sizes,
        )
    };
    // The worlds first; a run whose world failed fails on opening it.
    for v in &spec.variants {
        for split in ["training", "validation"] {
            if let Err(e) = training_root(v).ensure(split, &sizes) {
                fail(format!("world {split} for {}", v.name), &e);
            }
        }
    }
    for t in &spec.tests {
        if let Err(e) = WorldRoot::new(&worlds, t, &sizes).ensure("testing", &sizes) {
            fail(format!("testing world {}", t.name), &e);
        }
    }
    let seeds = spec.seeds(quick).to_vec();
    let n = spec.variants.len() * seeds.len();
    let mut k = 0;
    for v in &spec.variants {
        for &seed in &seeds {
            k += 1;
            let run = RunDir::new(&runs, &v.name, seed);
            let elapsed = start.elapsed().as_secs();
            eprintln!(
                "[{k}/{n}] {} seed {seed} ({}:{:02} elapsed)",
                v.name,
                elapsed / 60,
                elapsed % 60
            );
            let attempt = || -> Result<Progress> {
                let mut cfg = spec.train_config(v, seed, quick)?;
                cfg.data.root = training_root(v).dir;
                let progress = run.train(&cfg)?;
                for t in &spec.tests {
                    run.evaluate(t, &WorldRoot::new(&worlds, t, &sizes).dir)?;
                }
                Ok(progress)
            };
            match attempt() {
                Ok(p) => {
                    run.clear_error();
                    report.skipped += usize::from(p == Progress::Skipped);
                    report.resumed += usize::from(p == Progress::Resumed);
                    eprintln!("[{k}/{n}] {} seed {seed}: {p:?}", v.name);
                }
                Err(e) => {
                    run.record_error(&e);
                    fail(format!("{} seed {seed} ({})", v.name, run.0.display()), &e);
                }
            }
            report.runs += 1;
        }
    }
    let worlds_at = |t: &Conditions| WorldRoot::new(&worlds, t, &sizes).dir;
    let mut results = summarise(&spec, &runs, &seeds, &dir, &worlds_at, &mut fail)?;
    if let Some((test, cfg)) = spec.planning_config(quick)? {
        for (k, &seed) in seeds.iter().enumerate() {
            eprintln!("planning: the models of seed {seed} on {}", test.name);
            let benchmarked = planning::benchmark_seed(
                &spec,
                &cfg,
                &runs,
                seed,
                k == 0,
                &worlds_at(test),
                test.platform,
                &dir,
            );
            if let Err(e) = benchmarked {
                fail(format!("planning, seed {seed}"), &e);
            }
        }
        let rows = planning::read_rows(&dir, &seeds);
        results.markdown.push_str(&format!(
            "### Planning on {} ({} routes, {} paths per route, {} trials per path)\n\n{}\n\
             Per seed: `planning/seed<k>/` (table.md, route figures).\n\n",
            test.name,
            cfg.routes,
            cfg.paths_per_route,
            cfg.trials_per_path,
            planning::markdown(&rows, cfg.routes)
        ));
    }
    report.claims = results.claims;
    report.seconds = start.elapsed().as_secs_f64();
    write_results(&spec, spec_path, quick, &report, &results.markdown, &dir)?;
    Ok(report)
}

struct Results {
    markdown: String,
    claims: Vec<String>,
}

/// Tables, claims and figures from whatever runs have scores.
fn summarise(
    spec: &ExperimentSpec,
    runs: &Path,
    seeds: &[u64],
    dir: &Path,
    worlds: &dyn Fn(&Conditions) -> PathBuf,
    fail: &mut dyn FnMut(String, &Error),
) -> Result<Results> {
    let mut md = String::new();
    let mut claims = Vec::new();
    let mut per_test = Vec::new();
    for t in &spec.tests {
        let mut rows = Vec::new();
        let mut csv_rows = Vec::new();
        let mut curves = Vec::new();
        let ground_only = t.ground_only();
        for v in &spec.variants {
            let all: Vec<(u64, RunScores)> = seeds
                .iter()
                .filter_map(|&s| Some((s, RunDir::new(runs, &v.name, s).scores(&t.name)?)))
                .collect();
            let scored: Vec<(u64, [f64; 5])> = all
                .iter()
                .filter_map(|(s, r)| Some((*s, numbers(&r.model_on(ground_only)?))))
                .collect();
            let values: Vec<[f64; 5]> = scored.iter().map(|(_, v)| *v).collect();
            let spreads: Vec<f64> = all.iter().filter_map(|(_, r)| r.prediction_std).collect();
            rows.push(RowSummary::new(&v.name, &values).with_prediction_std(&spreads));
            csv_rows.push((v.name.clone(), scored));
            let sweep = RunDir::new(runs, &v.name, seeds[0])
                .eval_dir(&t.name)
                .join("sweep.csv");
            if let Ok(points) = figures::read_sweep(&sweep) {
                curves.push((format!("{} (seed {})", v.name, seeds[0]), points));
            }
        }
        // The baselines depend on the testing world alone: taken from the first scored run.
        let first = spec.variants.iter().find_map(|v| {
            seeds
                .iter()
                .find_map(|&s| RunDir::new(runs, &v.name, s).scores(&t.name))
        });
        let mut markers = Vec::new();
        for b in &spec.baselines {
            let found = first
                .as_ref()
                .and_then(|f| f.baseline_on(*b, ground_only))
                .map(|s| numbers(&s));
            let values: Vec<[f64; 5]> = found.into_iter().collect();
            if let Some(v) = values.first() {
                markers.push((b.name().to_string(), (v[2], v[1])));
            }
            rows.push(RowSummary::new(b.name(), &values));
            csv_rows.push((
                b.name().to_string(),
                values.iter().map(|v| (0, *v)).collect(),
            ));
        }
        let frames = first.as_ref().map_or(0, |f| f.frames);
        let region = match t.disagreeing_with {
            Some(other) => format!(
                ", scored only where the {} and {} ground truths differ",
                t.truth().name(),
                other.name()
            ),
            None => String::new(),
        };
        md.push_str(&format!(
            "### Testing world: {} ({frames} frames, threshold 0.5{region})\n\n{}\n",
            t.name,
            tables::markdown(&rows, seeds.len())
        ));
        for claim in spec.claims.iter().filter(|c| !aggregate::across_tests(c)) {
            claims.push(match spec.tests.len() {
                1 => check_claim(&rows, claim, spec.claim_metric),
                _ => format!(
                    "[{}] {}",
                    t.name,
                    check_claim(&rows, claim, spec.claim_metric)
                ),
            });
        }
        let csv = dir.join(format!("table_{}.csv", slug(&t.name)));
        std::fs::write(&csv, tables::csv(&csv_rows)).map_err(Error::io("write", &csv))?;
        let pr = dir.join(format!("pr_{}.png", slug(&t.name)));
        if let Err(e) = figures::pr_figure(&curves, &markers, &pr) {
            fail(format!("figure {}", pr.display()), &e);
        }
        let grid = dir.join(format!("frames_{}.png", slug(&t.name)));
        let best = RunDir::new(runs, &spec.variants[0].name, seeds[0])
            .train_dir()
            .join("model_best.safetensors");
        let drawn = match best.exists() {
            true => frames_grid(&best, &worlds(t), &grid),
            false => Ok(()), // the run's failure is reported already
        };
        if let Err(e) = drawn {
            fail(format!("figure {}", grid.display()), &e);
        }
        per_test.push((t.name.clone(), rows));
    }
    if spec.tests.len() > 1 {
        md.push_str(&format!(
            "### {} per testing world\n\n{}\n",
            spec.claim_metric.name(),
            tables::across_tests(&per_test, spec.claim_metric)
        ));
    }
    let across = aggregate::rows_across(&per_test);
    for claim in spec.claims.iter().filter(|c| aggregate::across_tests(c)) {
        claims.push(check_claim(&across, claim, spec.claim_metric));
    }
    for v in &spec.variants {
        let log = RunDir::new(runs, &v.name, seeds[0])
            .train_dir()
            .join("log.jsonl");
        let path = dir.join(format!("training_{}.png", slug(&v.name)));
        if !log.exists() {
            continue; // the run's failure is reported already
        }
        let drawn = figures::read_epochs(&log).and_then(|epochs| {
            let title = format!("{}, seed {}: training", v.name, seeds[0]);
            figures::training_figure(&title, &epochs, "IoU", &path)
        });
        if let Err(e) = drawn {
            fail(format!("figure {}", path.display()), &e);
        }
    }
    Ok(Results {
        markdown: md,
        claims,
    })
}

/// Four testing frames of `root`: RGB, footprint, the model's prediction, ground truth.
fn frames_grid(checkpoint: &Path, root: &Path, path: &Path) -> Result<()> {
    let (model, cfg) = crate::train::checkpointing::load_trained(checkpoint)?;
    let mut data = cfg.data.clone();
    data.root = root.to_path_buf();
    let split = crate::data::Source::open(&data, "testing", false)?;
    crate::eval::figure::frames_figure(&model, &split, 4, cfg.frame_statistics, path)?;
    Ok(())
}

/// `<dir>/results.md`: the command, the tables, the claims, the figures, the runs' times.
fn write_results(
    spec: &ExperimentSpec,
    spec_path: &Path,
    quick: bool,
    report: &ExperimentReport,
    tables: &str,
    dir: &Path,
) -> Result<()> {
    let mut s = format!("# Experiment: {}\n\n{}\n\n", spec.name, spec.description);
    if quick {
        s.push_str(
            "**Smoke run (`--quick`): tiny worlds and a few steps per run. It shows that the \
             experiment runs and writes its outputs; its numbers say nothing about the claims.**\n\n",
        );
    }
    s.push_str(&format!(
        "Command: `ftfoot experiment {}{}`; this invocation took {:.0} s ({} runs, {} already \
         finished, {} resumed).\n\n{tables}",
        spec_path.display(),
        if quick { " --quick" } else { "" },
        report.seconds,
        report.runs,
        report.skipped,
        report.resumed
    ));
    if !report.claims.is_empty() {
        s.push_str("## Claims\n\n");
        for c in &report.claims {
            s.push_str(&format!("- {c}\n"));
        }
        s.push('\n');
    }
    s.push_str("## Figures\n\n");
    for t in &spec.tests {
        let n = slug(&t.name);
        s.push_str(&format!(
            "![PR, {0}](pr_{n}.png)\n\n![frames, {0}](frames_{n}.png)\n\n",
            t.name
        ));
    }
    for v in &spec.variants {
        s.push_str(&format!(
            "![training, {0}](training_{1}.png)\n\n",
            v.name,
            slug(&v.name)
        ));
    }
    if !report.failures.is_empty() {
        s.push_str("## Failures\n\n");
        for (what, why) in &report.failures {
            s.push_str(&format!("- {what}: {}\n", why.replace('\n', " ")));
        }
    }
    let path = dir.join("results.md");
    std::fs::write(&path, s).map_err(Error::io("write", &path))
}
