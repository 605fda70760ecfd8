//! Epochs over a dataset: seeded shuffling, seeded flips, and parallel prefetch on the rayon
//! pool so that loading never stalls a training step. Samples come out in the shuffled order
//! whatever the thread timing, so a run is reproducible from its seed.

use std::collections::HashMap;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::error::Result;
use super::sample::Sample;

/// A dataset the loader can serve: RELLIS and ORFD implement it.
pub trait FrameSource: Send + Sync + 'static {
    /// Number of frames.
    fn len(&self) -> usize;
    /// True when there is no frame.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// A stable name of the frame (`<seq>_<frame>` for RELLIS, the timestamp for ORFD).
    fn frame_name(&self, index: usize) -> String;
    /// Probability that a sample is flipped.
    fn flip_probability(&self) -> f64;
    /// Loads one sample; `seed` drives any randomness of the preprocessing itself.
    fn load_sample(&self, index: usize, flip: bool, seed: u64) -> Result<Sample>;
    /// Computes and caches the frame's preprocessing (the reference's `data_prep` step)
    /// without building a sample; by default it builds one and drops it.
    fn prepare(&self, index: usize) -> Result<()> {
        self.load_sample(index, false, 0).map(|_| ())
    }
}

/// Runs [`FrameSource::prepare`] over every frame in parallel, calling `progress` after each
/// frame (from worker threads), and returns the frames that failed.
pub fn prepare_all<S: FrameSource>(source: &S, progress: impl Fn() + Sync) -> Vec<SkippedFrame> {
    use rayon::prelude::*;
    (0..source.len())
        .into_par_iter()
        .filter_map(|index| {
            let result = source.prepare(index);
            progress();
            result.err().map(|error| SkippedFrame {
                name: source.frame_name(index),
                error: error.to_string(),
            })
        })
        .collect()
}

/// How epochs are drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoaderConfig {
    pub seed: u64,
    pub shuffle: bool,
    /// Samples loaded ahead of the consumer (at least 1).
    pub prefetch: usize,
    /// Skip frames that fail to load (and count them) instead of returning the error.
    pub skip_bad_frames: bool,
}

impl Default for LoaderConfig {
    fn default() -> Self {
        LoaderConfig {
            seed: 0,
            shuffle: true,
            prefetch: 4,
            skip_bad_frames: false,
        }
    }
}

/// A frame that failed to load and was skipped.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkippedFrame {
    pub name: String,
    pub error: String,
}

/// A load's result under the `skip_bad_frames` rule: with `skip`, a failed frame is listed
/// in `skipped` (named, with its error) and `Ok(None)` returned; without it the error is.
pub fn skip_if_bad<S: FrameSource + ?Sized>(
    source: &S,
    index: usize,
    result: Result<Sample>,
    skip: bool,
    skipped: &mut Vec<SkippedFrame>,
) -> Result<Option<Sample>> {
    match result {
        Ok(sample) => Ok(Some(sample)),
        Err(error) if skip => {
            skipped.push(SkippedFrame {
                name: source.frame_name(index),
                error: error.to_string(),
            });
            Ok(None)
        }
        Err(error) => Err(error),
    }
}

/// The plan of one epoch: frame order and flips, fixed by (seed, epoch).
pub fn epoch_plan(
    len: usize,
    flip_probability: f64,
    cfg: &LoaderConfig,
    epoch: u64,
) -> Vec<(usize, bool, u64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ epoch.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let mut order: Vec<usize> = (0..len).collect();
    if cfg.shuffle {
        order.shuffle(&mut rng);
    }
    order
        .into_iter()
        .map(|i| {
            (
                i,
                rng.gen_bool(flip_probability.clamp(0.0, 1.0)),
                rng.gen::<u64>(),
            )
        })
        .collect()
}

/// Iterates over one epoch of samples, loading ahead in parallel.
pub struct EpochLoader<S: FrameSource> {
    source: Arc<S>,
    plan: Vec<(usize, bool, u64)>,
    prefetch: usize,
    skip_bad_frames: bool,
    next_spawn: usize,
    next_yield: usize,
    ready: HashMap<usize, Result<Sample>>,
    sender: Sender<(usize, Result<Sample>)>,
    receiver: Receiver<(usize, Result<Sample>)>,
    skipped: Vec<SkippedFrame>,
}

impl<S: FrameSource> EpochLoader<S> {
    pub fn new(source: Arc<S>, cfg: &LoaderConfig, epoch: u64) -> Self {
        let plan = epoch_plan(source.len(), source.flip_probability(), cfg, epoch);
        let (sender, receiver) = channel();
        EpochLoader {
            source,
            plan,
            prefetch: cfg.prefetch.max(1),
            skip_bad_frames: cfg.skip_bad_frames,
            next_spawn: 0,
            next_yield: 0,
            ready: HashMap::new(),
            sender,
            receiver,
            skipped: Vec::new(),
        }
    }

    /// Frames skipped so far because they failed to load.
    pub fn skipped(&self) -> &[SkippedFrame] {
        &self.skipped
    }

    /// Number of samples in the epoch (before skipping).
    pub fn planned(&self) -> usize {
        self.plan.len()
    }

    fn spawn_ahead(&mut self) {
        while self.next_spawn < self.plan.len() && self.next_spawn < self.next_yield + self.prefetch
        {
            let position = self.next_spawn;
            let (index, flip, seed) = self.plan[position];
            let source = Arc::clone(&self.source);
            let sender = self.sender.clone();
            rayon::spawn(move || {
                let result = source.load_sample(index, flip, seed);
                // The receiver is gone only if the loader was dropped: nothing to do then.
                let _ = sender.send((position, result));
            });
            self.next_spawn += 1;
        }
    }

    fn take_next(&mut self) -> Option<Result<Sample>> {
        if self.next_yield >= self.plan.len() {
            return None;
        }
        self.spawn_ahead();
        let position = self.next_yield;
        let result = loop {
            if let Some(result) = self.ready.remove(&position) {
                break result;
            }
            // On a pool worker, run queued loads here rather than block: with one worker
            // (RAYON_NUM_THREADS=1) the loads would otherwise wait for this very thread.
            let (p, r) = match self.receiver.try_recv() {
                Ok(message) => message,
                Err(_) if rayon::yield_now() == Some(rayon::Yield::Executed) => continue,
                Err(_) => self.receiver.recv().expect("the loader holds a sender"),
            };
            self.ready.insert(p, r);
        };
        self.next_yield += 1;
        self.spawn_ahead();
        Some(result)
    }
}

impl<S: FrameSource> Iterator for EpochLoader<S> {
    type Item = Result<Sample>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let index = self.plan.get(self.next_yield)?.0;
            let result = self.take_next()?;
            let skip = self.skip_bad_frames;
            match skip_if_bad(&*self.source, index, result, skip, &mut self.skipped) {
                Ok(Some(sample)) => return Some(Ok(sample)),
                Ok(None) => continue,
                Err(error) => return Some(Err(error)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::error::DataError;

    /// These frames fail; loading takes a varying time.
    const BAD: [usize; 5] = [0, 5, 10, 15, 20];
    struct Fake;

    impl FrameSource for Fake {
        fn len(&self) -> usize {
            23
        }
        fn frame_name(&self, index: usize) -> String {
            format!("f{index}")
        }
        fn flip_probability(&self) -> f64 {
            0.5
        }
        fn load_sample(&self, index: usize, flip: bool, _seed: u64) -> Result<Sample> {
            std::thread::sleep(std::time::Duration::from_millis((index % 4) as u64));
            if BAD.contains(&index) {
                return Err(DataError::Config(format!("bad frame {index}")));
            }
            Ok(Sample {
                name: format!("f{index}"),
                height: 1,
                width: 1,
                rgbd: vec![index as f32; 4],
                normals: vec![-1.0; 3],
                normal_valid: vec![0],
                footprint: None,
                freespace: None,
                ground_region: None,
                flipped: flip,
            })
        }
    }

    #[test]
    fn order_is_seeded_and_bad_frames_are_counted() {
        let cfg = LoaderConfig {
            seed: 3,
            prefetch: 3,
            skip_bad_frames: true,
            ..LoaderConfig::default()
        };
        let source = Arc::new(Fake);
        let mut first = EpochLoader::new(source.clone(), &cfg, 0);
        let names: Vec<String> = first.by_ref().map(|s| s.unwrap().name).collect();
        assert_eq!(names.len(), 23 - 5);
        assert_eq!(first.skipped().len(), 5);
        let plan = epoch_plan(23, 0.5, &cfg, 0);
        let expected: Vec<String> = plan
            .iter()
            .filter(|p| !BAD.contains(&p.0))
            .map(|p| format!("f{}", p.0))
            .collect();
        assert_eq!(names, expected);
        let again: Vec<String> = EpochLoader::new(source.clone(), &cfg, 0)
            .map(|s| s.unwrap().name)
            .collect();
        assert_eq!(names, again);
        let other: Vec<String> = EpochLoader::new(source.clone(), &cfg, 1)
            .map(|s| s.unwrap().name)
            .collect();
        assert_ne!(names, other, "a new epoch reshuffles");
        let flips = plan.iter().filter(|p| p.1).count();
        assert!(flips > 3 && flips < 20, "{flips}");
    }

    #[test]
    fn prepare_all_visits_every_frame_and_lists_the_failures() {
        let visited = std::sync::atomic::AtomicUsize::new(0);
        let failed = prepare_all(&Fake, || {
            visited.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        });
        assert_eq!(visited.into_inner(), 23);
        let mut names: Vec<String> = failed.into_iter().map(|f| f.name).collect();
        names.sort();
        assert_eq!(names, ["f0", "f10", "f15", "f20", "f5"]);
    }

    #[test]
    fn without_skipping_the_error_is_returned() {
        let cfg = LoaderConfig {
            shuffle: false,
            ..LoaderConfig::default()
        };
        let mut loader = EpochLoader::new(Arc::new(Fake), &cfg, 0);
        let first = loader.next().unwrap();
        assert!(matches!(first, Err(DataError::Config(ref m)) if m == "bad frame 0"));
        assert_eq!(loader.next().unwrap().unwrap().name, "f1");
    }
}
