//! Generation at scale: `isotherm generate SCENARIO --count N [--seed-start S] [--shard I/M]`
//! writes `DIR/<name>-<seed>/` for seeds S … S+N−1, keeping those with (seed − S) mod M = I.
//!
//! Deterministic and resumable: a sequence whose manifest exists is complete (the simulator
//! renames a finished directory into place and writes the manifest last) and is skipped; an
//! incomplete one — and any staging directory left by a killed process — is removed and
//! redone. Shards never share a seed, so any number of processes or machines (see
//! `tools/ray_generate.py`) can fill one folder.

use super::cache::is_complete;
use crate::error::{HarnessError, Result};
use isotherm_sim::generate::{generate, GenerateOptions};
use isotherm_sim::scenario::LoadedScenario;
use std::path::{Path, PathBuf};

/// A shard `index` of `count` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based index.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("bad shard {s:?}: expected I/N with 0 <= I < N"))?;
        let (index, count): (u64, u64) = (
            i.trim().parse().map_err(|_| format!("bad shard index {i:?}"))?,
            n.trim().parse().map_err(|_| format!("bad shard count {n:?}"))?,
        );
        if count == 0 || index >= count {
            return Err(format!("bad shard {s:?}: need 0 <= I < N"));
        }
        Ok(Self { index, count })
    }
}

/// What a batch did.
#[derive(Debug, Clone, Default)]
pub struct BatchSummary {
    /// Sequences generated now.
    pub generated: Vec<PathBuf>,
    /// Complete sequences found and skipped.
    pub skipped: Vec<PathBuf>,
}

/// The folder name of a seed.
pub fn sequence_name(scenario_name: &str, seed: u64) -> String {
    format!("{}-{seed}", super::file_safe(scenario_name, "-_"))
}

/// The seeds of a shard.
pub fn shard_seeds(count: u64, seed_start: u64, shard: Shard) -> Vec<u64> {
    (0..count).filter(|k| k % shard.count == shard.index).map(|k| seed_start.wrapping_add(k)).collect()
}

fn remove_stale_staging(out: &Path, name: &str) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(out) else { return Ok(()) };
    let prefix = format!(".{name}.partial-");
    for entry in entries.flatten() {
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            std::fs::remove_dir_all(entry.path()).map_err(|e| HarnessError::io(entry.path(), e))?;
        }
    }
    Ok(())
}

/// Generates the shard's sequences into `out`, skipping complete ones; `progress(done, total)`.
pub fn generate_batch(
    loaded: &LoadedScenario,
    count: u64,
    seed_start: u64,
    shard: Shard,
    out: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BatchSummary> {
    std::fs::create_dir_all(out).map_err(|e| HarnessError::io(out, e))?;
    let seeds = shard_seeds(count, seed_start, shard);
    let mut summary = BatchSummary::default();
    for (i, &seed) in seeds.iter().enumerate() {
        let name = sequence_name(&loaded.scenario.name, seed);
        let dir = out.join(&name);
        if is_complete(&dir) {
            summary.skipped.push(dir);
        } else {
            remove_stale_staging(out, &name)?;
            let options = GenerateOptions { out: dir.clone(), force: true, seed: Some(seed), frames: None };
            generate(loaded, &options, &|_, _| {})?;
            summary.generated.push(dir);
        }
        progress(i + 1, seeds.len());
    }
    Ok(summary)
}
