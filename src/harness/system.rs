//! Running a system under test from its command template.
//!
//! Placeholders are replaced by shell-quoted values and the command runs under `sh -c` in the
//! scenario's directory, in its own process group, with stdout and stderr captured in one
//! log file. Past the time limit the whole group is killed. A non-zero exit, a signal, a
//! time-out or a missing trajectory are reported as [`SystemOutcome`]s, never as harness errors.

use crate::error::{HarnessError, Result};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Values for the placeholders of a command template.
#[derive(Debug, Clone)]
pub struct Invocation {
    /// The sequence directory.
    pub sequence: PathBuf,
    /// Its calibration file.
    pub calibration: PathBuf,
    /// Where the system must write its TUM trajectory.
    pub trajectory: PathBuf,
    /// A folder for anything else it writes (renders/, maps, …).
    pub output_dir: PathBuf,
    /// The trial's seed.
    pub seed: u64,
    /// The scenario's directory (working directory of the command).
    pub scenario_dir: PathBuf,
}

/// How a run of the system ended.
#[derive(Debug, Clone, PartialEq)]
pub enum SystemOutcome {
    /// Exit status 0.
    Finished,
    /// Non-zero exit or killed by a signal.
    Crashed(String),
    /// Killed at the time limit.
    TimedOut(f64),
}

/// Single-quotes `text` for `sh -c`.
pub(crate) fn shell_quote(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

/// Fills in a command template (placeholders already checked by the scenario loader).
pub fn expand(template: &str, inv: &Invocation) -> String {
    let values = [
        ("sequence", shell_quote(&absolute(&inv.sequence).to_string_lossy())),
        ("calibration", shell_quote(&absolute(&inv.calibration).to_string_lossy())),
        ("trajectory", shell_quote(&absolute(&inv.trajectory).to_string_lossy())),
        ("output_dir", shell_quote(&absolute(&inv.output_dir).to_string_lossy())),
        ("seed", inv.seed.to_string()),
        ("scenario_dir", shell_quote(&absolute(&inv.scenario_dir).to_string_lossy())),
    ];
    let mut out = template.to_owned();
    for (name, value) in values {
        out = out.replace(&format!("{{{name}}}"), &value);
    }
    out
}

/// Runs the command, logging to `log`; returns how it ended and its wall time.
pub fn run(template: &str, inv: &Invocation, time_limit_s: f64, log: &Path) -> Result<(SystemOutcome, f64)> {
    let command = expand(template, inv);
    std::fs::create_dir_all(&inv.output_dir).map_err(|e| HarnessError::io(&inv.output_dir, e))?;
    let mut log_file = std::fs::File::create(log).map_err(|e| HarnessError::io(log, e))?;
    use std::io::Write as _;
    let _ = writeln!(log_file, "$ {command}");
    let stderr = log_file.try_clone().map_err(|e| HarnessError::io(log, e))?;
    let start = Instant::now();
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(&command)
        .current_dir(&inv.scenario_dir)
        .stdin(Stdio::null())
        .stdout(log_file)
        .stderr(stderr)
        .process_group(0)
        .spawn()
        .map_err(|e| HarnessError::io(Path::new("sh"), e))?;
    let limit = Duration::from_secs_f64(time_limit_s);
    loop {
        if let Some(status) = child.try_wait().map_err(|e| HarnessError::io(log, e))? {
            let wall_s = start.elapsed().as_secs_f64();
            let outcome = if status.success() {
                SystemOutcome::Finished
            } else if let Some(code) = status.code() {
                SystemOutcome::Crashed(format!("exited with status {code}"))
            } else {
                SystemOutcome::Crashed(format!("killed by signal {}", status.signal().unwrap_or(0)))
            };
            return Ok((outcome, wall_s));
        }
        if start.elapsed() > limit {
            // SAFETY: kill(2) on the child's process group (its pid, set by process_group(0)).
            unsafe {
                libc::kill(-(child.id() as i32), libc::SIGKILL);
            }
            let _ = child.wait();
            return Ok((SystemOutcome::TimedOut(time_limit_s), start.elapsed().as_secs_f64()));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn invocation(dir: &Path) -> Invocation {
        Invocation {
            sequence: dir.join("seq dir"),
            calibration: dir.join("seq dir/calibration.yaml"),
            trajectory: dir.join("out/traj.tum"),
            output_dir: dir.join("out"),
            seed: 4,
            scenario_dir: dir.to_path_buf(),
        }
    }

    #[test]
    fn expands_quoted_paths_and_reports_exits_and_time_outs() {
        let dir = std::env::temp_dir().join(format!("isotherm-system-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let inv = invocation(&dir);
        assert!(expand("x {sequence} {seed}", &inv).ends_with("seq dir' 4"));
        let log = dir.join("log.txt");
        let (ok, _) = run("echo hello > {trajectory}; echo to-log", &inv, 10.0, &log).unwrap();
        assert_eq!(ok, SystemOutcome::Finished);
        assert_eq!(std::fs::read_to_string(dir.join("out/traj.tum")).unwrap(), "hello\n");
        assert!(std::fs::read_to_string(&log).unwrap().contains("to-log"));
        assert_eq!(run("exit 3", &inv, 10.0, &log).unwrap().0, SystemOutcome::Crashed("exited with status 3".into()));
        let (timed_out, wall_s) = run("sleep 30 & sleep 30", &inv, 0.3, &log).unwrap();
        assert_eq!(timed_out, SystemOutcome::TimedOut(0.3));
        assert!(wall_s < 5.0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
