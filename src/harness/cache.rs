//! The sequence cache: a generated sequence is stored under a key that hashes (SHA-256) the
//! resolved simulation scenario (TOML, keys sorted), the seed, the generator version and git
//! hash, and the bytes of the files it reads (the scene file and a TUM trajectory), so a
//! repeated run reuses its sequence and any change regenerates it. Meshes referenced from
//! inside a scene file are covered by their paths only (documented in the README).
//!
//! A cached sequence is complete exactly when its `manifest.toml` exists (the simulator
//! writes it last and renames the whole directory into place).

use crate::error::Result;
use isotherm_sequence::layout::MANIFEST;
use isotherm_sim::generate::{generate, generator, GenerateOptions};
use isotherm_sim::scenario::LoadedScenario;
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The default cache folder: `$ISOTHERM_CACHE`, else `$XDG_CACHE_HOME/isotherm/sequences`, else `~/.cache/isotherm/sequences`.
pub fn default_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("ISOTHERM_CACHE") {
        return PathBuf::from(dir);
    }
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("isotherm").join("sequences")
}

/// The cache key of a scenario at a seed.
pub fn key(loaded: &LoadedScenario, seed: u64) -> String {
    let mut scenario = loaded.scenario.clone();
    scenario.seed = seed;
    let resolved = LoadedScenario { scenario, ..loaded.clone() }.resolved();
    let mut hasher = Sha256::new();
    hasher.update(toml::to_string(&resolved).unwrap_or_default().as_bytes());
    let g = generator();
    hasher.update(format!("\nseed={seed}\ngenerator={} {} {}\n", g.name, g.version, g.git_hash).as_bytes());
    let s = &loaded.scenario;
    let scene = s.scene.file.as_deref().filter(|f| !f.starts_with("builtin:")).map(PathBuf::from);
    let files = [scene, s.trajectory.tum.as_ref().map(|t| t.path.clone())];
    for file in files.into_iter().flatten() {
        hasher.update(file.to_string_lossy().as_bytes());
        hasher.update(std::fs::read(loaded.base_dir.join(file)).unwrap_or_default());
    }
    let digest = hasher.finalize();
    let hex: String = digest.iter().take(8).map(|b| format!("{b:02x}")).collect();
    format!("{}-{seed}-{hex}", super::file_safe(&s.name, "-_"))
}

/// A cache folder shared by the jobs of one run.
pub struct Cache {
    dir: PathBuf,
    locks: Mutex<HashMap<String, Arc<Mutex<()>>>>,
}

impl Cache {
    /// A cache in `dir`.
    pub fn new(dir: PathBuf) -> Self {
        Self { dir, locks: Mutex::new(HashMap::new()) }
    }

    /// The sequence of `loaded` at `seed`, generated unless cached; returns (directory, whether it was generated).
    pub fn sequence(&self, loaded: &LoadedScenario, seed: u64) -> Result<(PathBuf, bool)> {
        let key = key(loaded, seed);
        let lock = {
            let mut locks = self.locks.lock().unwrap_or_else(|p| p.into_inner());
            locks.entry(key.clone()).or_default().clone()
        };
        let _guard = lock.lock().unwrap_or_else(|p| p.into_inner());
        let dir = self.dir.join(&key);
        if is_complete(&dir) {
            return Ok((dir, false));
        }
        let options = GenerateOptions { out: dir.clone(), force: true, seed: Some(seed), frames: None };
        generate(loaded, &options, &|_, _| {})?;
        Ok((dir, true))
    }
}

/// Whether a sequence directory is complete (its manifest exists).
pub fn is_complete(dir: &Path) -> bool {
    dir.join(MANIFEST).is_file()
}
