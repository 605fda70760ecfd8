//! The run log: one JSON object per line for every step and every epoch, flushed as written
//! so that a run that stops early keeps everything up to its last step.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use autograd::{Float, Gradients};
use layers::Module;

use crate::error::{Error, Result};

pub struct JsonlLog {
    path: PathBuf,
    out: BufWriter<File>,
}

impl JsonlLog {
    /// For a run resumed after `steps` optimizer steps and `epochs` epochs: first drops the
    /// records of what the checkpoint does not hold (steps logged after it, numbered from 1, and
    /// a torn last line from a kill), so that no (epoch, step) is logged twice, then appends.
    pub fn open_resumed(path: &Path, steps: u64, epochs: u64) -> Result<Self> {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(Error::io("read", path)(e)),
        };
        let kept: String = text
            .lines()
            .filter(|line| {
                let Ok(record) = serde_json::from_str::<serde_json::Value>(line) else {
                    return false;
                };
                let number = |key: &str| record[key].as_u64();
                match record["kind"].as_str() {
                    Some("step") => number("step").is_some_and(|s| s <= steps),
                    Some("epoch") => number("epoch").is_some_and(|e| e < epochs),
                    _ => true,
                }
            })
            .map(|line| format!("{line}\n"))
            .collect();
        let tmp = path.with_extension("jsonl.tmp");
        std::fs::write(&tmp, kept).map_err(Error::io("write", &tmp))?;
        std::fs::rename(&tmp, path).map_err(Error::io("replace", path))?;
        Self::open(path)
    }

    /// Appends to `path`.
    pub fn open(path: &Path) -> Result<Self> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(Error::io("open", path))?;
        Ok(JsonlLog {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
        })
    }

    pub fn write(&mut self, record: &serde_json::Value) -> Result<()> {
        self.append(record).map_err(Error::io("write", &self.path))
    }

    fn append(&mut self, record: &serde_json::Value) -> std::io::Result<()> {
        serde_json::to_writer(&mut self.out, record)?;
        self.out.write_all(b"\n")?;
        self.out.flush()
    }
}

/// The L2 norm of the gradient reaching each top-level module (`layer1_0`, `guide1`, ...).
pub fn gradient_norms<T: Float>(
    model: &dyn Module<T>,
    grads: &Gradients<T>,
) -> BTreeMap<String, f64> {
    let mut sq: BTreeMap<String, f64> = BTreeMap::new();
    for (name, p) in model.named_parameters() {
        let module = name.split('.').next().unwrap_or(&name).to_string();
        let s = grads.param(p.id()).map_or(0.0, |g| {
            g.data().iter().map(|v| v.to_f64() * v.to_f64()).sum()
        });
        *sq.entry(module).or_default() += s;
    }
    sq.into_iter().map(|(k, v)| (k, v.sqrt())).collect()
}
