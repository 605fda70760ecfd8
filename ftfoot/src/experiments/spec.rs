//! What an experiment file (`experiments/*.toml`) says: the worlds, the variants trained on
//! them, the seeds, the testing worlds each run is scored on, the table's baseline rows, the
//! claims to check, and the smaller `[quick]` settings.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::planning::benchmark::BenchmarkConfig;
use crate::train::config::{nearest_key_hint, overlay, read_toml};
use crate::train::TrainConfig;
use crate::world::{Lighting, PlatformKind};

/// An experiment file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentSpec {
    /// Names the experiment's output folder.
    pub name: String,
    /// One line on what it measures (the head of its results).
    #[serde(default)]
    pub description: String,
    /// Each seed is one run per variant: `seed` (data order) and `model.seed` (the
    /// initialisation) are both set to it. The worlds do not change with it.
    pub seeds: Vec<u64>,
    /// The worlds' size and frame counts.
    #[serde(default)]
    pub world: WorldSizes,
    /// TrainConfig keys every run starts from, over the demo's settings (ORFD layout,
    /// footprints below each future pose, per-frame batch-norm statistics, selection by
    /// validation IoU).
    #[serde(default)]
    pub train: toml::Table,
    #[serde(rename = "variant")]
    pub variants: Vec<VariantSpec>,
    /// The testing worlds every run is scored on; absent: one, the day world.
    #[serde(default = "day_only", rename = "test")]
    pub tests: Vec<Conditions>,
    /// Rows of the evaluation's baselines to print under the variants.
    #[serde(default)]
    pub baselines: Vec<BaselineRow>,
    /// `[left, op, right]` over row names, op one of `>=`, `>`, `<=`, `<` (on the means of
    /// `claim_metric`) or `/` (the ratio of the means); checked on every testing world, or
    /// once across them where a side is `row @ test`.
    #[serde(default)]
    pub claims: Vec<[String; 3]>,
    #[serde(default)]
    pub claim_metric: Metric,
    #[serde(default)]
    pub quick: QuickSettings,
    /// Experiment 5: the planning benchmark for every variant's models.
    #[serde(default)]
    pub planning: Option<PlanningSpec>,
}

/// `[planning]`: the benchmark on one testing world for the variants' `model_best` at each
/// seed (`crate::experiments::planning`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanningSpec {
    /// The `[[test]]` world planned on (default: the first); its platform drives.
    #[serde(default)]
    pub test: Option<String>,
    /// Benchmark keys over the defaults (`ftfoot benchmark-planning --print-config`).
    #[serde(default)]
    pub benchmark: toml::Table,
}

/// A row of the table: a model trained with `train`'s keys over the experiment's.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantSpec {
    pub name: String,
    #[serde(default)]
    pub train: toml::Table,
    /// Who drives the training and validation worlds (and whose ground truth they carry).
    #[serde(default = "warthog")]
    pub platform: PlatformKind,
}

/// The sensing conditions of a world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conditions {
    pub name: String,
    #[serde(default = "day")]
    pub lighting: Lighting,
    /// Fog extinction per metre (0 clear).
    #[serde(default)]
    pub fog: f32,
    /// Who drives the testing world, and whose ground truth it carries.
    #[serde(default = "warthog")]
    pub platform: PlatformKind,
    /// Scores the same frames against another platform's ground truth (the world's
    /// per-platform truth, `world/<split>/traversability/<platform>/`).
    #[serde(default)]
    pub truth: Option<PlatformKind>,
    /// Scores only the pixels where the ground truth and this platform's differ: the rest is
    /// left out of both sides, and the table shows the ground-only scores.
    #[serde(default)]
    pub disagreeing_with: Option<PlatformKind>,
}

impl Conditions {
    /// The platform whose ground truth the frames are scored against.
    pub fn truth(&self) -> PlatformKind {
        self.truth.unwrap_or(self.platform)
    }

    /// Whether the table shows the ground-only scores (the world marks what is left out).
    pub fn ground_only(&self) -> bool {
        self.disagreeing_with.is_some()
    }

    /// The same frames with the driver's own ground truth, everything scored.
    pub fn as_driven(&self) -> Conditions {
        Conditions {
            truth: None,
            disagreeing_with: None,
            ..self.clone()
        }
    }
}

fn warthog() -> PlatformKind {
    PlatformKind::Warthog
}

fn day() -> Lighting {
    Lighting::Day
}

fn day_only() -> Vec<Conditions> {
    vec![Conditions {
        name: "day".into(),
        lighting: Lighting::Day,
        fog: 0.0,
        platform: PlatformKind::Warthog,
        truth: None,
        disagreeing_with: None,
    }]
}

/// The worlds: ORFD layout, the three splits on the maps of `worlds::SPLITS`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldSizes {
    pub height: usize,
    pub width: usize,
    /// Frames of each drive of the training split (one drive per map).
    pub train_frames: usize,
    pub val_frames: usize,
    pub test_frames: usize,
    /// Keep every k-th 10 Hz pose as a frame.
    pub frame_every: usize,
    /// Map side, metres.
    pub size_m: f32,
    /// A 32 x 256 LiDAR instead of the 64 x 1024 one (as `GenerateConfig::small`).
    pub small_lidar: bool,
}

impl Default for WorldSizes {
    /// The demo's (`scripts/demo.sh`).
    fn default() -> Self {
        WorldSizes {
            height: 180,
            width: 320,
            train_frames: 400,
            val_frames: 133,
            test_frames: 400,
            frame_every: 3,
            size_m: 200.0,
            small_lidar: false,
        }
    }
}

/// `--quick`: a smoke run that shows the experiment runs and writes its outputs, not a result.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuickSettings {
    pub seeds: Vec<u64>,
    pub world: WorldSizes,
    pub epochs: usize,
    pub max_steps_per_epoch: usize,
}

impl Default for QuickSettings {
    fn default() -> Self {
        QuickSettings {
            seeds: vec![0, 1],
            world: WorldSizes {
                height: 48,
                width: 80,
                train_frames: 24,
                val_frames: 4,
                test_frames: 6,
                frame_every: 1,
                size_m: 60.0,
                small_lidar: true,
            },
            epochs: 2,
            max_steps_per_epoch: 2,
        }
    }
}

/// A baseline the evaluation scores beside the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaselineRow {
    Geometry,
    Footprint,
    RowOracle,
    AllTraversable,
}

impl BaselineRow {
    /// The row's name in tables and claims.
    pub fn name(self) -> &'static str {
        match self {
            BaselineRow::Geometry => "geometry",
            BaselineRow::Footprint => "footprint mask",
            BaselineRow::RowOracle => "row-only oracle",
            BaselineRow::AllTraversable => "all traversable",
        }
    }
}

/// The five freespace scores, in the paper's column order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    Accuracy,
    Precision,
    Recall,
    #[serde(rename = "f")]
    FScore,
    #[default]
    Iou,
}

impl Metric {
    pub const ALL: [Metric; 5] = [
        Metric::Accuracy,
        Metric::Precision,
        Metric::Recall,
        Metric::FScore,
        Metric::Iou,
    ];

    pub fn name(self) -> &'static str {
        ["accuracy", "precision", "recall", "F", "IoU"][self as usize]
    }
}

impl ExperimentSpec {
    /// Reads and checks `path`: unknown keys (with the nearest suggested), claims on rows
    /// that do not exist, and variants whose training keys do not make a config are errors
    /// naming the file.
    pub fn read(path: &Path) -> Result<ExperimentSpec> {
        let spec: ExperimentSpec = read_toml(path)?;
        let bad = |m: String| Error::Config(format!("{}: {m}", path.display()));
        if spec.seeds.is_empty() || spec.quick.seeds.is_empty() {
            return Err(bad("seeds and quick.seeds need at least one seed".into()));
        }
        if spec.variants.is_empty() {
            return Err(bad("no [[variant]]".into()));
        }
        let rows = spec.row_names();
        for (k, name) in rows.iter().enumerate() {
            if rows[..k].contains(name) {
                return Err(bad(format!("two rows are named {name:?}")));
            }
        }
        for [left, op, right] in &spec.claims {
            for side in [left, right] {
                let known = match crate::experiments::aggregate::split_side(side) {
                    Some((row, test)) => {
                        rows.iter().any(|r| r == row) && spec.tests.iter().any(|t| t.name == test)
                    }
                    None => rows.contains(side),
                };
                if !known {
                    return Err(bad(format!(
                        "the claim [{left:?}, {op:?}, {right:?}] names {side:?}, which is not \
                         a row, nor `row @ test` of a [[test]] (rows: {})",
                        rows.join(", ")
                    )));
                }
            }
            if !["/", ">=", ">", "<=", "<"].contains(&op.as_str()) {
                return Err(bad(format!(
                    "claim operator {op:?}: one of >=, >, <=, < or /"
                )));
            }
        }
        if spec.planning.is_some() {
            spec.planning_config(false)
                .map_err(|e| bad(format!("[planning]: {e}")))?;
        }
        for v in &spec.variants {
            spec.train_config(v, 0, false)
                .and_then(|c| c.validate())
                .map_err(|e| bad(format!("variant {:?}: {e}", v.name)))?;
        }
        Ok(spec)
    }

    /// Variant names, then baseline names: the rows of every table.
    pub fn row_names(&self) -> Vec<String> {
        let variants = self.variants.iter().map(|v| v.name.clone());
        variants
            .chain(self.baselines.iter().map(|b| b.name().to_string()))
            .collect()
    }

    pub fn seeds(&self, quick: bool) -> &[u64] {
        match quick {
            true => &self.quick.seeds,
            false => &self.seeds,
        }
    }

    pub fn sizes(&self, quick: bool) -> &WorldSizes {
        match quick {
            true => &self.quick.world,
            false => &self.world,
        }
    }

    /// The `[planning]` section's testing world and benchmark settings (`quick`: 2 paths per
    /// route and 5 trials per path, as `benchmark-planning --quick`); `None` without one.
    pub fn planning_config(&self, quick: bool) -> Result<Option<(&Conditions, BenchmarkConfig)>> {
        let Some(p) = &self.planning else {
            return Ok(None);
        };
        let test = match &p.test {
            None => &self.tests[0],
            Some(name) => self.tests.iter().find(|t| t.name == *name).ok_or_else(|| {
                Error::Config(format!("test {name:?} is not a [[test]] of the experiment"))
            })?,
        };
        let mut cfg = BenchmarkConfig::deserialize(toml::Value::Table(p.benchmark.clone()))
            .map_err(|e| {
                let hint = nearest_key_hint(e.message());
                Error::Config(format!("[planning.benchmark]: {}{hint}", e.message()))
            })?;
        if quick {
            cfg.paths_per_route = cfg.paths_per_route.min(2);
            cfg.trials_per_path = cfg.trials_per_path.min(5);
        }
        cfg.validate()?;
        Ok(Some((test, cfg)))
    }

    /// The run's config: the demo's settings, then the experiment's `[train]`, then the
    /// variant's, then the seed and (`quick`) the smoke-run limits. The data root and the
    /// output folder are the runner's to set.
    pub fn train_config(&self, v: &VariantSpec, seed: u64, quick: bool) -> Result<TrainConfig> {
        let mut base = toml::Table::try_from(demo_config(self.sizes(quick))?)?;
        overlay(&mut base, self.train.clone());
        overlay(&mut base, v.train.clone());
        let mut cfg = TrainConfig::deserialize(toml::Value::Table(base)).map_err(|e| {
            let hint = nearest_key_hint(e.message());
            Error::Config(format!("[train] or [variant.train]: {}{hint}", e.message()))
        })?;
        cfg.seed = seed;
        cfg.model.seed = seed;
        if quick {
            cfg.epochs = self.quick.epochs;
            cfg.max_steps_per_epoch = self.quick.max_steps_per_epoch;
            cfg.time_budget_minutes = 0.0;
        }
        Ok(cfg)
    }
}

/// `scripts/demo.sh`'s training settings at `sizes`: the keys of `scripts/demo.toml` (built
/// in, so that the experiments train as the demo does) and the flags the script passes.
fn demo_config(sizes: &WorldSizes) -> Result<TrainConfig> {
    let mut cfg: TrainConfig = toml::from_str(include_str!("../../../scripts/demo.toml"))
        .map_err(|e| Error::Config(format!("scripts/demo.toml: {}", e.message())))?;
    cfg.data.height = sizes.height;
    cfg.data.width = sizes.width;
    cfg.data.footprint_heights = crate::data::FootprintHeights::Poses;
    cfg.frame_statistics = true;
    Ok(cfg)
}
