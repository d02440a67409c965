//! Reading the YAML sidecar files (robot profiles, places, worlds) with
//! serde-saphyr, so every error names the file, line and column.

use crate::diagnostic::Diagnostic;
use serde::de::DeserializeOwned;
use std::path::Path;

/// Sidecar files are hand-written and small; anything bigger is the wrong file.
pub const MAX_YAML_BYTES: u64 = 4 << 20;

pub fn load<T: DeserializeOwned>(path: &Path, what: &str) -> Result<T, Diagnostic> {
    let text = read_text(path, what, MAX_YAML_BYTES)?;
    parse(path, &text)
}

pub fn parse<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, Diagnostic> {
    serde_saphyr::from_str::<T>(text).map_err(|e| {
        let message = first_line(&e.to_string());
        let mut d = Diagnostic::file_error(path, format!("invalid YAML: {message}"));
        if let Some(help) = unknown_field_help(&message) {
            d = d.with_help(help);
        }
        match e.location() {
            Some(loc) if loc.line() > 0 => {
                d.at_line_col(loc.line() as usize, loc.column() as usize)
            }
            _ => d,
        }
    })
}

/// Read a UTF-8 text file, refusing huge files and naming the file in errors.
pub fn read_text(path: &Path, what: &str, max_bytes: u64) -> Result<String, Diagnostic> {
    let meta = std::fs::metadata(path).map_err(|e| {
        Diagnostic::file_error(path, format!("cannot read {what}: {}", io_reason(&e)))
    })?;
    if !meta.is_file() {
        return Err(Diagnostic::file_error(
            path,
            format!("{what} is not a file"),
        ));
    }
    if meta.len() > max_bytes {
        return Err(Diagnostic::file_error(
            path,
            format!("{what} is {} bytes; the limit is {max_bytes}", meta.len()),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| {
        Diagnostic::file_error(path, format!("cannot read {what}: {}", io_reason(&e)))
    })?;
    String::from_utf8(bytes).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let text = String::from_utf8_lossy(&e.into_bytes()[..offset]).into_owned();
        let line = text.matches('\n').count() + 1;
        let column = text.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        Diagnostic::file_error(
            path,
            format!("{what} is not UTF-8 text (invalid byte at offset {offset})"),
        )
        .at_line_col(line, column)
    })
}

pub fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => e.to_string(),
    }
}

/// For serde's "unknown field `x`, expected one of a, b": did you mean?
fn unknown_field_help(message: &str) -> Option<String> {
    let rest = message.split("unknown field `").nth(1)?;
    let (wrong, rest) = rest.split_once('`')?;
    let expected = rest.split("expected one of ").nth(1)?;
    let names = expected.split(", ").map(|n| n.trim_matches('`'));
    crate::diagnostic::did_you_mean(wrong, names).map(|s| format!("did you mean `{s}`?"))
}

fn first_line(s: &str) -> String {
    s.lines().next().unwrap_or(s).to_string()
}
