//! Checkpoints as safetensors files: every parameter, buffer and counter under its state_dict
//! name (so a file saved by PyTorch's `safetensors.torch.save_file(model.state_dict())` with the
//! same names loads, and ours load in PyTorch), plus, optionally, the optimizer: its slot
//! buffers as tensors named `optimizer/<param name>/<slot>` (the `/` keeps them apart from any
//! dotted module name) and its rule, groups and step counts as JSON in the header metadata.
//! The caller's own metadata (epoch and step, or any serde struct) goes into the header too,
//! each field under its own key as JSON text. safetensors is plain data: loading never runs
//! code.
//!
//! Saving writes a temporary file in the same folder and renames it over the target, so a
//! crash never leaves a half-written checkpoint ([`remove_interrupted_saves`] clears what a
//! kill leaves). Neither side accepts a NaN or an infinity: saving refuses them, and loading
//! checks every name, shape, dtype and value first and reports every problem at once; the
//! module is only changed if all is well.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::Path;

use autograd::{Float, Tensor};
use safetensors::tensor::{Dtype, SafeTensors, TensorView, View};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;
use serde_json::Value;

use crate::module::{Entry, Module};
use crate::optim::{Optimizer, ParamGroup, ParamState, Rule};
use crate::{Error, Result};

const FORMAT: &str = "footprints-checkpoint-1";
const OPTIMIZER_PREFIX: &str = "optimizer/";
/// Header keys of the file format itself, not available to the caller's metadata.
const RESERVED_KEYS: [&str; 2] = ["format", "optimizer"];

/// Where training stood when the checkpoint was written: the metadata of callers that keep
/// nothing else. Those that do save their own serde struct instead.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    #[serde(default)]
    pub epoch: u64,
    #[serde(default)]
    pub step: u64,
}

#[derive(Serialize, Deserialize)]
struct OptimizerHeader {
    rule: Rule,
    groups: Vec<ParamGroup>,
    /// Step count of each parameter that has state, by name.
    steps: BTreeMap<String, u64>,
}

/// A tensor to be written: dtype, shape and little-endian bytes.
struct Raw {
    dtype: Dtype,
    shape: Vec<usize>,
    bytes: Vec<u8>,
}

impl View for &Raw {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        Cow::Borrowed(&self.bytes)
    }
    fn data_len(&self) -> usize {
        self.bytes.len()
    }
}

fn float_dtype<T: Float>() -> Dtype {
    if std::mem::size_of::<T>() == 4 {
        Dtype::F32
    } else {
        Dtype::F64
    }
}

fn raw_float<T: Float>(t: &Tensor<T>) -> Raw {
    Raw {
        dtype: float_dtype::<T>(),
        shape: t.shape().to_vec(),
        bytes: T::to_le_bytes_vec(t.data()),
    }
}

/// Writes `module` (and `optimizer`, if given) to `path` atomically, with `meta` (a struct,
/// such as [`CheckpointMeta`]) in the header.
pub fn save<T: Float, M: Serialize>(
    path: &Path,
    module: &dyn Module<T>,
    optimizer: Option<&Optimizer<T>>,
    meta: &M,
) -> Result<()> {
    let mut tensors: Vec<(String, Raw)> = Vec::new();
    for (name, entry) in module.state_entries() {
        let raw = match entry {
            Entry::Param(p) => raw_finite(path, &name, &p.value())?,
            Entry::Buffer(b) => raw_finite(path, &name, &b.value())?,
            Entry::Counter(c) => Raw {
                dtype: Dtype::I64,
                shape: vec![],
                bytes: c.get().to_le_bytes().to_vec(),
            },
            Entry::Mode(_) => continue,
        };
        tensors.push((name, raw));
    }
    let mut header = header_from(path, meta)?;
    header.insert("format".into(), FORMAT.into());
    if let Some(opt) = optimizer {
        let mut steps = BTreeMap::new();
        for (name, p) in module.named_parameters() {
            let Some(state) = opt.state(p.id()) else {
                continue;
            };
            steps.insert(name.clone(), state.step);
            for (slot, values) in opt.rule().slot_names().iter().zip(&state.slots) {
                if values.is_empty() {
                    continue; // SGD without momentum keeps no buffer
                }
                let t = Tensor::from_vec(values.clone(), &p.shape())?;
                let key = format!("{OPTIMIZER_PREFIX}{name}/{slot}");
                tensors.push((key.clone(), raw_finite(path, &key, &t)?));
            }
        }
        let h = OptimizerHeader {
            rule: opt.rule(),
            groups: opt.groups().to_vec(),
            steps,
        };
        let json = serde_json::to_string(&h).map_err(|e| Error::file(path, e.to_string()))?;
        header.insert("optimizer".into(), json);
    }
    let bytes = safetensors::serialize(tensors.iter().map(|(n, r)| (n.as_str(), r)), Some(header))
        .map_err(|e| Error::file(path, format!("cannot serialise: {e}")))?;
    write_atomically(path, &bytes)
}

/// The tensor's bytes, or an error naming it if it holds a NaN or an infinity: a checkpoint
/// is only ever written with values a later load accepts.
fn raw_finite<T: Float>(path: &Path, name: &str, t: &Tensor<T>) -> Result<Raw> {
    match first_non_finite(t.data()) {
        Some((i, v)) => Err(Error::file(
            path,
            format!("not written: {name} holds {v} at index {i}"),
        )),
        None => Ok(raw_float(t)),
    }
}

fn first_non_finite<T: Float>(values: &[T]) -> Option<(usize, f64)> {
    values
        .iter()
        .position(|v| !v.is_finite())
        .map(|i| (i, values[i].to_f64()))
}

/// The name of the temporary file a save of `name` writes before renaming it.
fn temporary_name(name: &str) -> String {
    format!(".{name}.tmp{}", std::process::id())
}

/// Removes what interrupted saves (a kill, a full disk) left in `dir`: files named like
/// [`temporary_name`]'s for any process. Returns the files removed.
pub fn remove_interrupted_saves(dir: &Path) -> Result<Vec<std::path::PathBuf>> {
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(removed); // nothing there yet
    };
    for entry in entries {
        let path = entry.map_err(|e| Error::file(dir, e.to_string()))?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        let interrupted = name.is_some_and(|n| {
            n.starts_with('.')
                && n.rsplit_once(".tmp").is_some_and(|(_, pid)| {
                    !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())
                })
        });
        if interrupted {
            std::fs::remove_file(&path).map_err(|e| Error::file(&path, e.to_string()))?;
            removed.push(path);
        }
    }
    Ok(removed)
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| Error::file(path, e.to_string());
    let name = path
        .file_name()
        .ok_or_else(|| Error::file(path, "not a file path"))?;
    let tmp = path.with_file_name(temporary_name(&name.to_string_lossy()));
    let mut f = std::fs::File::create(&tmp).map_err(io)?;
    f.write_all(bytes).map_err(io)?;
    f.sync_all().map_err(io)?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

/// The caller's metadata of a checkpoint, without loading any tensor (to read the config a
/// model must be built with before its weights can be loaded).
pub fn read_meta<M: DeserializeOwned>(path: &Path) -> Result<M> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, e.to_string()))?;
    let (_, header) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| Error::file(path, format!("not a safetensors file: {e}")))?;
    meta_from(path, header.metadata().clone().unwrap_or_default())
}

/// Each field of `meta` under its own key, as the JSON text it serialises to.
fn header_from<M: Serialize>(path: &Path, meta: &M) -> Result<HashMap<String, String>> {
    let json = serde_json::to_string(meta).map_err(|e| Error::metadata(path, e))?;
    let fields: BTreeMap<String, Box<RawValue>> =
        serde_json::from_str(&json).map_err(|e| Error::metadata(path, e))?;
    let mut header = HashMap::new();
    for (key, value) in fields {
        if RESERVED_KEYS.contains(&key.as_str()) {
            return Err(Error::file(
                path,
                format!("metadata key {key:?} is reserved"),
            ));
        }
        header.insert(key, value.get().to_string());
    }
    Ok(header)
}

/// The caller's metadata from the header. A value that is not JSON text is read as a string
/// (files from other tools hold plain strings).
fn meta_from<M: DeserializeOwned>(path: &Path, header: HashMap<String, String>) -> Result<M> {
    let fields = header
        .into_iter()
        .filter(|(key, _)| !RESERVED_KEYS.contains(&key.as_str()))
        .map(|(key, text)| {
            let value = serde_json::from_str::<Value>(&text).unwrap_or(Value::String(text));
            (key, value)
        })
        .collect();
    serde_json::from_value(Value::Object(fields)).map_err(|e| Error::metadata(path, e))
}

/// Loads the module's entries from `path` (and the optimizer's state, if given). Every
/// mismatch (missing, unexpected, wrong shape or dtype) is reported together and nothing is
/// changed unless all entries fit. Returns the caller's metadata saved with them.
pub fn load<T: Float, M: DeserializeOwned>(
    path: &Path,
    module: &dyn Module<T>,
    optimizer: Option<&mut Optimizer<T>>,
) -> Result<M> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, e.to_string()))?;
    let file = SafeTensors::deserialize(&bytes)
        .map_err(|e| Error::file(path, format!("not a safetensors file: {e}")))?;
    let (_, header) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| Error::file(path, format!("not a safetensors file: {e}")))?;
    let metadata: HashMap<String, String> = header.metadata().clone().unwrap_or_default();
    let meta = meta_from(path, metadata.clone())?;

    let mut problems = Vec::new();
    let entries = module.state_entries();
    let mut known = std::collections::HashSet::new();
    let mut assignments: Vec<Box<dyn FnOnce() -> Result<()> + '_>> = Vec::new();
    for (name, entry) in entries {
        known.insert(name.clone());
        let view = match file.tensor(&name) {
            Ok(v) => v,
            Err(_) => {
                problems.push(format!("missing: {name}"));
                continue;
            }
        };
        match entry {
            Entry::Param(p) => match read_float::<T>(&name, &view, &p.shape()) {
                Ok(t) => assignments.push(Box::new(move || p.set(t))),
                Err(m) => problems.push(m),
            },
            Entry::Buffer(b) => match read_float::<T>(&name, &view, &b.shape()) {
                Ok(t) => assignments.push(Box::new(move || b.set(t))),
                Err(m) => problems.push(m),
            },
            Entry::Counter(c) => match read_count(&name, &view) {
                Ok(v) => assignments.push(Box::new(move || {
                    c.set(v);
                    Ok(())
                })),
                Err(m) => problems.push(m),
            },
            Entry::Mode(_) => {}
        }
    }
    let mut names = file.names();
    names.sort();
    for name in names {
        if !known.contains(name) && !name.starts_with(OPTIMIZER_PREFIX) {
            problems.push(format!("unexpected: {name}"));
        }
    }
    let optimizer_states = match optimizer {
        Some(opt) => Some((
            read_optimizer(module, &*opt, &file, &metadata, &mut problems),
            opt,
        )),
        None => None,
    };
    if !problems.is_empty() {
        return Err(Error::CheckpointMismatch {
            path: path.to_path_buf(),
            problems,
        });
    }
    for assign in assignments {
        assign()?;
    }
    if let Some((Some((groups, states)), opt)) = optimizer_states {
        opt.set_groups_lr(&groups)?;
        let params = module.named_parameters();
        for (name, state) in states {
            if let Some((_, p)) = params.iter().find(|(n, _)| *n == name) {
                opt.set_state(p, state)?;
            }
        }
    }
    Ok(meta)
}

type SavedOptimizer<T> = (Vec<ParamGroup>, Vec<(String, ParamState<T>)>);

/// Reads and checks the optimizer part of a checkpoint; problems are appended to `problems`.
fn read_optimizer<T: Float>(
    module: &dyn Module<T>,
    opt: &Optimizer<T>,
    file: &SafeTensors<'_>,
    metadata: &HashMap<String, String>,
    problems: &mut Vec<String>,
) -> Option<SavedOptimizer<T>> {
    let Some(json) = metadata.get("optimizer") else {
        problems.push("no optimizer state in the file".into());
        return None;
    };
    let header: OptimizerHeader = match serde_json::from_str(json) {
        Ok(h) => h,
        Err(e) => {
            problems.push(format!("optimizer metadata unreadable: {e}"));
            return None;
        }
    };
    if std::mem::discriminant(&header.rule) != std::mem::discriminant(&opt.rule()) {
        problems.push(format!(
            "optimizer: file has {:?}, configured {:?}",
            header.rule,
            opt.rule()
        ));
        return None;
    }
    if header.groups.len() != opt.groups().len() {
        problems.push(format!(
            "optimizer: file has {} parameter groups, configured {}",
            header.groups.len(),
            opt.groups().len()
        ));
    }
    let mut states = Vec::new();
    for (name, p) in module.named_parameters() {
        let Some(&step) = header.steps.get(&name) else {
            continue;
        };
        let mut slots = Vec::new();
        for slot in opt.rule().slot_names() {
            let key = format!("{OPTIMIZER_PREFIX}{name}/{slot}");
            match file.tensor(&key) {
                Ok(view) => match read_float::<T>(&key, &view, &p.shape()) {
                    Ok(t) => slots.push(t.into_vec()),
                    Err(m) => problems.push(m),
                },
                // SGD without momentum saves no buffer.
                Err(_) => slots.push(Vec::new()),
            }
        }
        states.push((name, ParamState { step, slots }));
    }
    for name in header.steps.keys() {
        if !module.named_parameters().iter().any(|(n, _)| n == name) {
            problems.push(format!("unexpected optimizer state: {name}"));
        }
    }
    Some((header.groups, states))
}

fn read_float<T: Float>(
    name: &str,
    view: &TensorView<'_>,
    shape: &[usize],
) -> std::result::Result<Tensor<T>, String> {
    if view.shape() != shape {
        return Err(format!(
            "shape mismatch: {name} is {:?} in the file, {shape:?} in the module",
            view.shape()
        ));
    }
    let values: Vec<T> = match view.dtype() {
        Dtype::F32 => view
            .data()
            .chunks_exact(4)
            .map(|b| T::from_f64(f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64))
            .collect(),
        Dtype::F64 => view
            .data()
            .chunks_exact(8)
            .map(|b| {
                T::from_f64(f64::from_le_bytes([
                    b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7],
                ]))
            })
            .collect(),
        other => return Err(format!("dtype: {name} is {other:?}, expected F32 or F64")),
    };
    if let Some((i, v)) = first_non_finite(&values) {
        return Err(format!("not finite: {name} holds {v} at index {i}"));
    }
    Tensor::from_vec(values, shape).map_err(|e| format!("{name}: {e}"))
}

fn read_count(name: &str, view: &TensorView<'_>) -> std::result::Result<i64, String> {
    if view.shape().iter().product::<usize>() != 1 {
        return Err(format!(
            "shape mismatch: {name} is {:?} in the file, a single count in the module",
            view.shape()
        ));
    }
    let b = view.data();
    match view.dtype() {
        Dtype::I64 => Ok(i64::from_le_bytes([
            b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7],
        ])),
        Dtype::I32 => Ok(i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as i64),
        other => Err(format!("dtype: {name} is {other:?}, expected I64")),
    }
}
