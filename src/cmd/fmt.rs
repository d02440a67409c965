//! `rover fmt`: rewrite missions in canonical form, comments kept; with
//! `--check`, change nothing and exit 1 if a file is not formatted.

use crate::exit::{Outcome, eprint_diags, read_mission};
use crate::files::write_atomically;
use crate::mission::fmt;
use std::path::PathBuf;

pub fn run(paths: &[PathBuf], check_only: bool) -> Outcome {
    let mut worst = Outcome::Ok;
    for path in paths {
        let source = match read_mission(path) {
            Ok(s) => s,
            Err(o) => {
                worst = worst.worst(o);
                continue;
            }
        };
        let formatted = match fmt::format_source(&source) {
            Ok(f) => f,
            Err(diags) => {
                eprint_diags(&diags, Some(&source));
                worst = worst.worst(Outcome::Invalid);
                continue;
            }
        };
        if formatted == source.text {
            continue;
        }
        if check_only {
            eprintln!(
                "{}: not formatted; run `rover fmt {}`",
                path.display(),
                path.display()
            );
            worst = worst.worst(Outcome::Invalid);
        } else if let Err(e) = write_atomically(path, formatted.as_bytes()) {
            eprintln!("error: cannot write {}: {e}", path.display());
            worst = worst.worst(Outcome::IoError);
        }
    }
    worst
}
