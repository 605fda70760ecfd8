//! The crate's error type: tensor errors from `autograd`, plus what can go wrong with
//! module configuration, optimizers and checkpoint files.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Tensor(#[from] autograd::Error),
    /// A module built or called with arguments that do not fit together.
    #[error("{module}: {message}")]
    Config {
        module: &'static str,
        message: String,
    },
    /// A checkpoint whose entries do not match the module: every problem is kept, the
    /// message shows the first few.
    #[error("{path}: cannot load the checkpoint into the module:\n{}", summarise(.problems))]
    CheckpointMismatch {
        path: PathBuf,
        problems: Vec<String>,
    },
    /// Checkpoint metadata that does not (de)serialise as the caller's type.
    #[error("{path}: checkpoint metadata: {source}")]
    Metadata {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// A file that cannot be read or written as a checkpoint.
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    /// An optimizer or schedule asked to do something inconsistent.
    #[error("{optimizer}: {message}")]
    Optimizer {
        optimizer: &'static str,
        message: String,
    },
}

pub type Result<T> = std::result::Result<T, Error>;

/// The first problems, one per line, and how many more there are.
fn summarise(problems: &[String]) -> String {
    const SHOWN: usize = 8;
    let mut text = problems
        .iter()
        .take(SHOWN)
        .map(|p| format!("  {p}"))
        .collect::<Vec<_>>()
        .join("\n");
    if problems.len() > SHOWN {
        text.push_str(&format!("\n  ... and {} more", problems.len() - SHOWN));
    }
    text
}

impl Error {
    /// A configuration error of `module` (also for modules built on this crate).
    pub fn config(module: &'static str, message: impl Into<String>) -> Self {
        Error::Config {
            module,
            message: message.into(),
        }
    }

    pub(crate) fn file(path: &std::path::Path, message: impl Into<String>) -> Self {
        Error::File {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    pub(crate) fn metadata(path: &std::path::Path, source: serde_json::Error) -> Self {
        Error::Metadata {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn optimizer(optimizer: &'static str, message: impl Into<String>) -> Self {
        Error::Optimizer {
            optimizer,
            message: message.into(),
        }
    }
}
