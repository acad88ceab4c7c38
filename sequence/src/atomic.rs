//! Crash-safe outputs: a sequence is assembled in a hidden sibling directory and renamed into
//! place only when complete, so an interrupted run never leaves a directory that looks finished.
//! Single files are written to `NAME.tmp` and renamed.

use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// A directory being assembled; renamed to its final path by [`StagingDir::commit`], removed on drop otherwise.
#[derive(Debug)]
pub struct StagingDir {
    staging: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl StagingDir {
    /// Prepares to write `target`. Fails if `target` exists and is non-empty, unless `force`.
    pub fn create(target: &Path, force: bool) -> Result<Self> {
        if target.exists() {
            let non_empty = match std::fs::read_dir(target) {
                Ok(mut entries) => entries.next().is_some(),
                Err(_) => true,
            };
            if non_empty && !force {
                return Err(Error::OutputExists { path: target.to_path_buf() });
            }
        }
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "sequence".into());
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        }
        std::fs::create_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        Ok(Self { staging, target: target.to_path_buf(), committed: false })
    }

    /// Where files are written until commit.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the finished directory into place (replacing an existing one).
    pub fn commit(mut self) -> Result<PathBuf> {
        if self.target.exists() {
            std::fs::remove_dir_all(&self.target).map_err(|e| Error::io(&self.target, e))?;
        }
        std::fs::rename(&self.staging, &self.target).map_err(|e| Error::io(&self.target, e))?;
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for StagingDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(parent) = path.parent() {
        if !parent.as_os_str().is_empty() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
    }
    let tmp = tmp_path(path);
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// The temporary sibling used while writing `path`.
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Creates a directory and its parents, naming it in the error.
pub fn create_dir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncommitted_staging_is_removed_and_target_never_appears() {
        let root = std::env::temp_dir().join(format!("isotherm-atomic-{}", std::process::id()));
        let target = root.join("seq");
        {
            let staging = StagingDir::create(&target, false).unwrap();
            write_file(&staging.path().join("a.txt"), b"x").unwrap();
            assert!(staging.path().join("a.txt").exists());
        }
        assert!(!target.exists());
        let staging = StagingDir::create(&target, false).unwrap();
        write_file(&staging.path().join("a.txt"), b"x").unwrap();
        staging.commit().unwrap();
        assert!(target.join("a.txt").exists());
        assert!(matches!(StagingDir::create(&target, false), Err(Error::OutputExists { .. })));
        assert!(StagingDir::create(&target, true).is_ok());
        std::fs::remove_dir_all(&root).unwrap();
    }
}
