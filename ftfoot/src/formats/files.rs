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

/// Reads the whole of `path`.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| FormatError::read(path, e))
}

/// Reads the whole of `path` as text.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| FormatError::read(path, e))
}
