//! The disk cache of preprocessed frames (depth, footprints, normals), laid out like the
//! reference's `-custom` folders: `<cache root>/<kind>/<frame>.<ext>`. Settings other than
//! the reference defaults get their own folder, `<kind>-<hash of the settings>`, with a
//! `settings.txt` inside saying what they were, so that changing an option never reads stale
//! files.

use std::path::{Path, PathBuf};

use crate::data::error::{DataError, Result};

/// What a cached file is: its kind (folder), the settings it was made with, the reference's
/// settings (which keep the plain folder name) and its file name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CacheKey {
    pub kind: &'static str,
    pub settings: String,
    pub default_settings: String,
    pub file: String,
}

/// One cache root, e.g. `Rellis-3D-custom/00000` or `ORFD-custom/training`.
#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
}

/// FNV-1a, stable across runs and platforms (std's hasher is not).
fn stable_hash(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

impl Cache {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Cache { root: root.into() }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The file a key names.
    pub fn file(&self, key: &CacheKey) -> PathBuf {
        let folder = if key.settings == key.default_settings {
            key.kind.to_string()
        } else {
            format!("{}-{:016x}", key.kind, stable_hash(&key.settings))
        };
        self.root.join(folder).join(&key.file)
    }

    /// Reads `path` if it exists, else computes the value and stores it (written to a
    /// temporary name first, then renamed, so parallel loaders never see half a file).
    pub fn load_or_compute<T>(
        &self,
        key: &CacheKey,
        read: impl Fn(&Path) -> Result<T>,
        compute: impl FnOnce() -> Result<T>,
        write: impl Fn(&Path, &T) -> Result<()>,
    ) -> Result<T> {
        let path = &self.file(key);
        if path.exists() {
            return read(path);
        }
        let value = compute()?;
        let folder = path.parent().expect("cache files live in a folder");
        std::fs::create_dir_all(folder).map_err(|e| DataError::io(folder, e))?;
        let settings_file = folder.join("settings.txt");
        if !settings_file.exists() {
            std::fs::write(&settings_file, &key.settings)
                .map_err(|e| DataError::io(&settings_file, e))?;
        }
        // The temporary keeps the extension: writers pick the format from it.
        let file_name = path.file_name().expect("cache file name").to_string_lossy();
        let thread =
            format!("{:?}", std::thread::current().id()).replace(|c: char| !c.is_ascii_digit(), "");
        let temporary = folder.join(format!(".tmp-{}-{thread}-{file_name}", std::process::id()));
        write(&temporary, &value)?;
        std::fs::rename(&temporary, path).map_err(|e| DataError::io(path, e))?;
        Ok(value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_default_settings_get_their_own_folder() {
        let cache = Cache::new("/c");
        let key = |settings: &str| CacheKey {
            kind: "foot_print",
            settings: settings.into(),
            default_settings: "a".into(),
            file: "1.png".into(),
        };
        assert_eq!(cache.file(&key("a")), PathBuf::from("/c/foot_print/1.png"));
        let other = cache.file(&key("b"));
        assert_ne!(other, PathBuf::from("/c/foot_print/1.png"));
        assert_eq!(other, cache.file(&key("b")));
    }
}
