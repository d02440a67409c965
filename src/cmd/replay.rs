//! `rover replay RUN`: the step timeline of a run, read back from its
//! recording (`RUN/run.mcap`, then a resumed run's `run-2.mcap`, …).

use crate::exit::Outcome;
use crate::recording::timeline::{self, TimelineError};
use std::path::Path;

pub fn run(run_dir: &Path) -> Outcome {
    let fail = |e: TimelineError| {
        eprintln!("error: {e}");
        match e {
            TimelineError::Invalid(..) => Outcome::Invalid,
            TimelineError::Missing(_) | TimelineError::Io(..) => Outcome::IoError,
        }
    };
    let files = match timeline::recordings(run_dir) {
        Ok(f) => f,
        Err(e) => return fail(e),
    };
    // Read every file before printing, so bad input prints no half timeline.
    let mut parts = Vec::new();
    for f in &files {
        match timeline::read_steps(f) {
            Ok(steps) => parts.push((f, steps)),
            Err(e) => return fail(e),
        }
    }
    println!("{:>10}  {:<6} {:<8} step", "time", "id", "status");
    for (file, steps) in parts {
        if files.len() > 1 {
            println!("# {}", file.display());
        }
        for s in steps {
            let reason = s.reason.map(|r| format!(" ({r})")).unwrap_or_default();
            println!(
                "{:>8.1} s  {:<6} {:<8} {}{reason}",
                s.robot_time_s, s.id, s.status, s.text
            );
        }
    }
    Outcome::Ok
}
