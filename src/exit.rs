//! How a command ends, and what it prints on the way: [`Outcome`] is the
//! exit code (0 ok, 1 invalid input or a failed mission, 2 usage or I/O
//! error); diagnostics are printed rustc-style. Below both `cli` (the
//! dispatch) and `cmd/` (the command bodies), so neither imports the other.

use crate::diagnostic::Diagnostic;
use crate::mission::parser;
use crate::source::Source;
use std::io::Write as _;
use std::path::Path;

/// How a command ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Ok,
    Invalid,
    IoError,
}

impl Outcome {
    pub fn code(self) -> u8 {
        match self {
            Outcome::Ok => 0,
            Outcome::Invalid => 1,
            Outcome::IoError => 2,
        }
    }

    /// The worse of two outcomes: I/O over invalid over ok.
    pub fn worst(self, other: Outcome) -> Outcome {
        if other.code() > self.code() {
            other
        } else {
            self
        }
    }
}

pub fn eprint_diags(diags: &[Diagnostic], source: Option<&Source>) {
    let mut err = std::io::stderr().lock();
    for d in diags {
        let _ = write!(err, "{}", d.render(source));
    }
}

/// Read a mission file; `Err` is an I/O problem (exit 2), reported here.
pub fn read_mission(path: &Path) -> Result<Source, Outcome> {
    match crate::yaml::read_text(path, "mission file", parser::MAX_SOURCE_BYTES as u64) {
        Ok(text) => Ok(Source::new(path, text)),
        Err(d) => {
            // Not UTF-8 is bad input (1); missing or unreadable is I/O (2).
            let invalid = d.message.contains("not UTF-8") || d.message.contains("the limit is");
            eprint_diags(&[d], None);
            Err(if invalid {
                Outcome::Invalid
            } else {
                Outcome::IoError
            })
        }
    }
}
