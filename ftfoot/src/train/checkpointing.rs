//! The checkpoints of a run: what their header holds besides the tensors ([`RunState`]), the
//! files each epoch writes, resuming from `last`, and loading a trained model for evaluation.

use std::path::{Path, PathBuf};

use layers::checkpoint;
use layers::optim::{Optimizer, ParamGroup};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::{memory, FtFoot, ModelConfig};
use crate::train::config::TrainConfig;

/// Where a run stood when a checkpoint was written: the header metadata of every checkpoint
/// `ftfoot train` writes, one key per field. A resume needs every counter: one that is
/// missing or not a number is an error, not 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// Epochs finished.
    pub epoch: u64,
    /// Optimizer steps taken.
    pub step: u64,
    /// Calls of the head's dropout so far: its masks derive from the count.
    pub dropout_calls: u64,
    /// Wall time spent training up to this checkpoint, over every resumed part of the run
    /// (0 in checkpoints written before it was recorded).
    #[serde(default)]
    pub seconds: f64,
    /// The best selection metric of the epochs validated when the file was written (an
    /// epoch's own file is written before its validation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_metric: Option<f64>,
    /// The run's config (model and data settings for evaluation).
    #[serde(default)]
    pub config: TrainConfig,
}

/// The files of a run in its output folder.
pub struct Checkpoints {
    dir: PathBuf,
}

impl Checkpoints {
    pub fn new(dir: &Path) -> Checkpoints {
        Checkpoints {
            dir: dir.to_path_buf(),
        }
    }

    /// `last.safetensors`: the one a resume continues from.
    pub fn last(&self) -> PathBuf {
        self.dir.join("last.safetensors")
    }

    /// The files a previous run left in the folder (checkpoints, log, config, skip report).
    pub fn existing_run(&self) -> Result<Vec<PathBuf>> {
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return Ok(Vec::new()); // no folder, no run
        };
        let mut found = Vec::new();
        for entry in entries {
            let path = entry.map_err(Error::io("list", &self.dir))?.path();
            let name = path
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into());
            let of_a_run = RUN_FILES.contains(&name.as_str())
                || (name.starts_with("epoch_") && name.ends_with(".safetensors"));
            if of_a_run {
                found.push(path);
            }
        }
        found.sort();
        Ok(found)
    }

    /// Checks, before anything is written, that the folder may be trained into: a folder
    /// holding a run is only continued (`resume`) or replaced (`force`, which removes the old
    /// run's files), and a resume needs `last.safetensors`. Also clears what interrupted
    /// saves left behind.
    pub fn prepare(&self, resume: bool, force: bool) -> Result<()> {
        let existing = self.existing_run()?;
        if resume {
            if !self.last().exists() {
                return Err(Error::Config(format!(
                    "--resume: nothing to resume, {} does not exist (train without --resume to \
                     start a new run)",
                    self.last().display()
                )));
            }
        } else if !existing.is_empty() {
            if !force {
                return Err(Error::Config(format!(
                    "{} already holds a run ({} files, e.g. {}): pass --resume to continue it or \
                     --force to replace it",
                    self.dir.display(),
                    existing.len(),
                    existing[0].display()
                )));
            }
            for path in &existing {
                std::fs::remove_file(path).map_err(Error::io("remove", path))?;
            }
        }
        for path in checkpoint::remove_interrupted_saves(&self.dir)? {
            eprintln!("removed {}, left by an interrupted save", path.display());
        }
        Ok(())
    }

    /// `epoch_<n>` and `last`, with the optimizer: written before the epoch is validated, so
    /// that a failing validation loses no training.
    pub fn save_epoch(
        &self,
        model: &FtFoot<f32>,
        optimizer: &Optimizer<f32>,
        state: &RunState,
    ) -> Result<()> {
        let epoch_file = self.dir.join(format!("epoch_{}.safetensors", state.epoch));
        checkpoint::save(&epoch_file, model, Some(optimizer), state)?;
        self.save_last(model, optimizer, state)
    }

    /// `last` again, once validation has updated the best metric a resume continues with.
    pub fn save_last(
        &self,
        model: &FtFoot<f32>,
        optimizer: &Optimizer<f32>,
        state: &RunState,
    ) -> Result<()> {
        Ok(checkpoint::save(
            &self.last(),
            model,
            Some(optimizer),
            state,
        )?)
    }

    /// `model_best` (model only).
    pub fn save_best(&self, model: &FtFoot<f32>, state: &RunState) -> Result<()> {
        let best = self.dir.join("model_best.safetensors");
        Ok(checkpoint::save(&best, model, None, state)?)
    }
}

/// Files a run writes besides its epoch checkpoints.
const RUN_FILES: [&str; 5] = [
    "last.safetensors",
    "model_best.safetensors",
    "log.jsonl",
    "config.toml",
    SKIPPED_FRAMES_FILE,
];

/// The report of frames a run skipped (`skip_bad_frames`), one per line.
pub const SKIPPED_FRAMES_FILE: &str = "skipped_frames.txt";

/// Loads `path` into `model` and `optimizer` and restores the dropout's call counter. A
/// checkpoint of another model than `cfg`'s is refused by name before anything is loaded.
/// The config's learning rate and weight decay apply, not the checkpoint's: the returned
/// note says so when they differed.
pub fn resume(
    path: &Path,
    cfg: &TrainConfig,
    model: &FtFoot<f32>,
    optimizer: &mut Optimizer<f32>,
) -> Result<(RunState, Option<String>)> {
    let saved: RunState = checkpoint::read_meta(path)?;
    if let Some(difference) = model_difference(&saved.config.model, &cfg.model) {
        return Err(Error::Config(format!(
            "--resume: {} holds {difference}",
            path.display()
        )));
    }
    let configured = optimizer.groups().to_vec();
    let state: RunState = checkpoint::load(path, model, Some(optimizer))?;
    model.dropout().set_calls(state.dropout_calls);
    let differs = optimizer
        .groups()
        .iter()
        .zip(&configured)
        .any(|(saved, asked)| {
            saved.initial_lr != asked.initial_lr || saved.weight_decay != asked.weight_decay
        });
    let note = differs.then(|| {
        let show = |g: &[ParamGroup]| {
            g.iter()
                .map(|g| format!("lr {} weight decay {}", g.initial_lr, g.weight_decay))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "the config's {} replace the checkpoint's {}",
            show(&configured),
            show(optimizer.groups())
        )
    });
    optimizer.set_groups_lr(&configured)?;
    Ok((state, note))
}

/// What makes a saved model another than the asked one, in words, or `None`.
fn model_difference(saved: &ModelConfig, asked: &ModelConfig) -> Option<String> {
    if saved.variant != asked.variant {
        return Some(format!(
            "a {} model, the config asks for {}",
            saved.variant.name(),
            asked.variant.name()
        ));
    }
    if saved.random_walk != asked.random_walk {
        let state = |on: bool| if on { "on" } else { "off" };
        return Some(format!(
            "a model with the random walk {}, the config asks for it {}",
            state(saved.random_walk),
            state(asked.random_walk)
        ));
    }
    if saved.base_channels != asked.base_channels {
        return Some(format!(
            "a model with base_channels {}, the config asks for {}",
            saved.base_channels, asked.base_channels
        ));
    }
    None
}

/// The model saved in a checkpoint by `ftfoot train`, built with the config saved beside it.
/// That config is untrusted: its model must fit in memory at its size before it is built.
/// Without a saved config (a file from another tool) the default one is assumed.
pub fn load_trained(path: &Path) -> Result<(FtFoot<f32>, TrainConfig)> {
    #[derive(Deserialize)]
    struct Trained {
        #[serde(default)]
        config: TrainConfig,
    }
    let Trained { config } = checkpoint::read_meta(path)?;
    memory::check_fits(
        &config.model,
        1,
        config.data.height,
        config.data.width,
        false,
    )
    .map_err(|m| Error::TooLarge(format!("{} asks for {m}", path.display())))?;
    let model = FtFoot::<f32>::new(config.model)?;
    let _: Trained = checkpoint::load(path, &model, None)?;
    Ok((model, config))
}
