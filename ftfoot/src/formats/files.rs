//! Whole files and folders, with errors that name them: the plumbing under every writer.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use super::error::{FormatError, Result};

/// Creates `dir` and its parents.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| FormatError::write(dir, e))
}

/// Opens `path` for writing, buffered.
pub fn create_file(path: &Path) -> Result<BufWriter<File>> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|e| FormatError::write(path, e))
}

/// Writes `bytes` to `path`, replacing it.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut file = create_file(path)?;
    file.write_all(bytes)
        .and_then(|_| file.flush())
        .map_err(|e| FormatError::write(path, e))
}

/// Reads the whole of `path`; a zero-byte file is an error (see [`check_not_empty`]).
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::read(path, e))?;
    not_empty(path, bytes.len() as u64)?;
    Ok(bytes)
}

/// Reads the whole of `path` as text; a zero-byte file is an error.
pub fn read_text(path: &Path) -> Result<String> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::read(path, e))?;
    not_empty(path, text.len() as u64)?;
    Ok(text)
}

/// Checks, without reading it, that `path` exists and is not empty. No dataset file is
/// legitimately zero bytes, so an empty one is an error rather than "no points" or "no
/// poses".
pub fn check_not_empty(path: &Path) -> Result<()> {
    let meta = std::fs::metadata(path).map_err(|e| FormatError::read(path, e))?;
    not_empty(path, meta.len())
}

fn not_empty(path: &Path, bytes: u64) -> Result<()> {
    match bytes {
        0 => Err(FormatError::Empty {
            path: path.to_path_buf(),
        }),
        _ => Ok(()),
    }
}

/// Mirrors the folder `from` at `to`, every file hard-linked (copied where the file system
/// cannot link), except the entries of `from` named in `skip`: a second view of a dataset
/// that costs no space.
pub fn link_tree(from: &Path, to: &Path, skip: &[&str]) -> Result<()> {
    create_dir(to)?;
    let entries = std::fs::read_dir(from).map_err(|e| FormatError::read(from, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| FormatError::read(from, e))?;
        let name = entry.file_name();
        if skip.iter().any(|s| name == *s) {
            continue;
        }
        let (src, dst) = (entry.path(), to.join(&name));
        if entry.path().is_dir() {
            link_tree(&src, &dst, &[])?;
        } else if std::fs::hard_link(&src, &dst).is_err() {
            std::fs::copy(&src, &dst).map_err(|e| FormatError::write(&dst, e))?;
        }
    }
    Ok(())
}
