//! `ftfoot experiment <experiments/X.toml> [--quick] [--out DIR]`: one experiment of issue
//! #18, resumable (`crate::experiments`).

use std::path::PathBuf;

use clap::Args;

use crate::error::{Error, Result};
use crate::experiments::run_experiment;

#[derive(Args)]
pub struct ExperimentArgs {
    /// The experiment file (see experiments/).
    pub spec: PathBuf,
    /// The smoke setting: tiny worlds, a few steps per run, the file's `[quick]` seeds;
    /// written under <out>/quick, apart from full runs (<out>/full).
    #[arg(long)]
    pub quick: bool,
    /// Where worlds, runs and results go.
    #[arg(long, default_value = "runs/experiments")]
    pub out: PathBuf,
}

pub fn run_experiment_command(a: &ExperimentArgs) -> Result<()> {
    super::writable_folder(&a.out)?;
    let report = run_experiment(&a.spec, a.quick, &a.out)?;
    println!(
        "{} runs ({} already finished, {} resumed) in {:.0} s; results in {}",
        report.runs,
        report.skipped,
        report.resumed,
        report.seconds,
        report.dir.join("results.md").display()
    );
    for claim in &report.claims {
        println!("- {claim}");
    }
    if report.failures.is_empty() {
        return Ok(());
    }
    for (what, why) in &report.failures {
        println!("failed: {what}: {why}");
    }
    Err(Error::Config(format!(
        "{} of the experiment's steps failed (each recorded in its run's error.txt); the \
         others finished",
        report.failures.len()
    )))
}
