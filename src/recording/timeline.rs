//! The step timeline of a run, read back from its recordings (`rover
//! replay`): every `/steps` message of `run.mcap` and of a resumed run's
//! `run-2.mcap`, … in order.

use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Why a recording could not be read; `Missing` and `Io` are I/O problems
/// (exit 2), `Invalid` is a file that is not a whole MCAP recording (exit 1).
#[derive(Debug)]
pub enum TimelineError {
    Missing(PathBuf),
    Io(PathBuf, String),
    Invalid(PathBuf, String),
}

impl std::fmt::Display for TimelineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TimelineError::Missing(p) => write!(
                f,
                "{}: no recording here (a run recorded with --no-record, or not a run folder)",
                p.display()
            ),
            TimelineError::Io(p, e) => write!(f, "{}: {e}", p.display()),
            TimelineError::Invalid(p, e) => write!(f, "{}: {e}", p.display()),
        }
    }
}

/// One `/steps` message (`rover.StepOutcome`).
#[derive(Debug, Clone, Deserialize)]
pub struct StepOutcome {
    pub robot_time_s: f64,
    pub id: String,
    pub text: String,
    pub status: String,
    #[serde(default)]
    pub reason: Option<String>,
}

/// The recordings of a run folder, in order: `run.mcap`, `run-2.mcap`, …
pub fn recordings(run_dir: &Path) -> Result<Vec<PathBuf>, TimelineError> {
    let first = run_dir.join("run.mcap");
    if !run_dir.is_dir() {
        return Err(TimelineError::Io(
            run_dir.to_path_buf(),
            "not a run folder (no such folder)".into(),
        ));
    }
    if !first.is_file() {
        return Err(TimelineError::Missing(first));
    }
    let mut all = vec![first];
    for n in 2.. {
        let p = run_dir.join(format!("run-{n}.mcap"));
        if !p.is_file() {
            break;
        }
        all.push(p);
    }
    Ok(all)
}

/// Every step outcome in one recording, in log-time order.
pub fn read_steps(path: &Path) -> Result<Vec<StepOutcome>, TimelineError> {
    let bytes = std::fs::read(path)
        .map_err(|e| TimelineError::Io(path.to_path_buf(), crate::yaml::io_reason(&e)))?;
    let invalid = |why: String| TimelineError::Invalid(path.to_path_buf(), why);
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(invalid(
            "not an MCAP file (it does not start with MCAP's magic bytes)".into(),
        ));
    }
    // A recording cut off (a killed run, a full disk) has no footer and no
    // closing magic: refused as a whole, not read up to the cut.
    if !bytes.ends_with(mcap::MAGIC) || bytes.len() < 2 * mcap::MAGIC.len() {
        return Err(invalid(
            "the recording is truncated (no MCAP footer at its end)".into(),
        ));
    }
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| invalid(format!("not a readable MCAP file: {e}")))?;
    let mut steps = Vec::new();
    for message in stream {
        let m = message.map_err(|e| invalid(format!("corrupt MCAP data: {e}")))?;
        if m.channel.topic != "/steps" {
            continue;
        }
        let step: StepOutcome = serde_json::from_slice(&m.data).map_err(|e| {
            invalid(format!(
                "a /steps message (sequence {}) is not a rover.StepOutcome: {e}",
                m.sequence
            ))
        })?;
        steps.push((m.log_time, step));
    }
    steps.sort_by_key(|(t, _)| *t);
    Ok(steps.into_iter().map(|(_, s)| s).collect())
}
