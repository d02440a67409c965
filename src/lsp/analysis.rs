//! What the language server answers about one mission text: diagnostics
//! (`rover check`'s), completion, hover, definition and formatting. Each
//! function takes the mission's path (for its workspace and map bundle) and
//! its current text, as the editor holds it; none keeps state.

use super::position::{offset_to_position, position_to_offset, range_of};
use crate::diagnostic::{Diagnostic, Location, Severity};
use crate::mission::workspace::Workspace;
use crate::mission::{check, fmt, summary};
use crate::places::{Places, places_path};
use crate::source::{Source, Span};
use lsp_types as lsp;
use std::path::{Path, PathBuf};

/// `rover check`'s diagnostics of `text`, as LSP diagnostics. A diagnostic
/// about another file (the map YAML, the places file) is shown on the
/// mission's `map` line, naming that file and its position.
pub fn diagnostics(path: &Path, text: &str) -> Vec<lsp::Diagnostic> {
    let source = Source::new(path, text);
    let diags = match check::check_source(&source) {
        Ok(checked) => checked.warnings,
        Err(diags) => diags,
    };
    let map_line = map_setting(text).map(|(span, _)| range_of(&source, span));
    diags.iter().map(|d| to_lsp(d, &source, map_line)).collect()
}

fn to_lsp(d: &Diagnostic, source: &Source, map_line: Option<lsp::Range>) -> lsp::Diagnostic {
    let mut message = d.message.clone();
    let range = match (&d.location, d.file == source.path) {
        (Location::Span(span), true) => range_of(source, *span),
        (location, _) => {
            let at = match location {
                Location::LineCol { line, column } => format!(":{line}:{column}"),
                _ => String::new(),
            };
            message = format!("{}{at}: {message}", d.file.display());
            map_line.unwrap_or_default()
        }
    };
    if let Some(help) = &d.help {
        message = format!("{message}\nhelp: {help}");
    }
    lsp::Diagnostic {
        range,
        severity: Some(match d.severity {
            Severity::Error => lsp::DiagnosticSeverity::ERROR,
            Severity::Warning => lsp::DiagnosticSeverity::WARNING,
        }),
        source: Some("rover".into()),
        message,
        ..Default::default()
    }
}

/// The `map "…"` setting of a mission, found by its line alone so that it
/// works on a text that does not parse yet: its span and the path written.
pub fn map_setting(text: &str) -> Option<(Span, String)> {
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let code = line.split('#').next().unwrap_or("");
        let trimmed = code.trim_start();
        let lower = trimmed.to_ascii_lowercase();
        if lower.starts_with("map") && !lower[3..].trim_start().starts_with("room") {
            let rest = &trimmed[3..];
            if let (Some(a), true) = (rest.find('"'), rest.starts_with(char::is_whitespace)) {
                if let Some(len) = rest[a + 1..].find('"') {
                    let start = offset + (code.len() - trimmed.len()) + 3 + a;
                    return Some((
                        Span::new(start, start + len + 2),
                        rest[a + 1..a + 1 + len].to_string(),
                    ));
                }
            }
        }
        offset += line.len();
    }
    None
}

/// The places file of the bundle the mission names, and its contents.
pub fn bundle_places(path: &Path, text: &str) -> Option<(PathBuf, Places)> {
    let (span, map) = map_setting(text)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let map_path = Workspace::for_mission(path)
        .resolve(path, span, dir, &map)
        .ok()?;
    let file = places_path(&map_path);
    let places = Places::load(&file).ok()?;
    Some((file, places))
}

const KEYWORDS: &[&str] = &[
    "mission",
    "map",
    "robot",
    "speed limit",
    "goto",
    "go to",
    "sweep",
    "cover",
    "spacing",
    "in",
    "zone",
    "localize",
    "near",
    "within",
    "detect sensors",
    "spin",
    "read ble",
    "of sensor",
    "timeout",
    "wait",
    "log",
    "for each sensor",
    "repeat",
    "times",
    "retry",
    "try",
    "else",
    "on failure",
    "skip",
    "abort",
    "return to",
    "map room",
    "up to",
    "save to",
    "sensor",
    "standoff",
    "start",
    "heading",
];

/// What to offer at `pos`: units right after a number, names inside quotes
/// (zones after `in`, sensors after `sensor`, places elsewhere), else
/// keywords and every name.
pub fn completion(path: &Path, text: &str, pos: lsp::Position) -> Vec<lsp::CompletionItem> {
    let source = Source::new(path, text);
    let offset = position_to_offset(&source, pos);
    let line_start = source.line_start(source.line_col(offset).0);
    let before = &text[line_start..offset];
    let item = |label: String, kind, detail: String| lsp::CompletionItem {
        label,
        kind: Some(kind),
        detail: Some(detail),
        ..Default::default()
    };
    if after_number(before) {
        return crate::units::all_units()
            .map(|u| {
                item(
                    u.symbol.to_string(),
                    lsp::CompletionItemKind::UNIT,
                    format!("unit: {}", u.dimension),
                )
            })
            .collect();
    }
    let in_quotes = before.matches('"').count() % 2 == 1;
    let names = bundle_places(path, text)
        .map(|(_, p)| p)
        .unwrap_or_default();
    let mut out = Vec::new();
    let context = before
        .rsplit_once('"')
        .map_or(before, |(head, _)| head)
        .split_whitespace()
        .last()
        .unwrap_or("")
        .to_ascii_lowercase();
    let quoted = |n: &str| {
        if in_quotes {
            n.to_string()
        } else {
            format!("\"{n}\"")
        }
    };
    let mut push = |name: &str, kind, detail: String, first: bool| {
        let mut it = item(name.to_string(), kind, detail);
        it.insert_text = Some(quoted(name));
        it.sort_text = Some(format!("{}{name}", if first { 0 } else { 1 }));
        out.push(it);
    };
    for (n, p) in &names.places {
        let first = !matches!(context.as_str(), "in" | "zone" | "sensor");
        let detail = format!("place at {:.2}, {:.2} m", p.x_m, p.y_m);
        push(n, lsp::CompletionItemKind::VALUE, detail, first);
    }
    for n in names.zones.keys() {
        let first = matches!(context.as_str(), "in" | "zone");
        push(n, lsp::CompletionItemKind::MODULE, "zone".into(), first);
    }
    for s in &names.sensors {
        let first = context == "sensor";
        let detail = format!("sensor {}: {}", s.ble_address, s.description);
        push(&s.id, lsp::CompletionItemKind::CONSTANT, detail, first);
    }
    if !in_quotes {
        out.extend(KEYWORDS.iter().map(|k| {
            let mut it = item(
                k.to_string(),
                lsp::CompletionItemKind::KEYWORD,
                "keyword".into(),
            );
            it.sort_text = Some(format!("2{k}"));
            it
        }));
    }
    out
}

/// Does the text before the cursor end in a number, perhaps with a space
/// and the start of a unit (`15`, `15 `, `15 m`, `2 km/`)?
fn after_number(before: &str) -> bool {
    let unit_start =
        before.trim_end_matches(|c: char| c.is_ascii_alphabetic() || c == '/' || c == '%');
    let partial_unit = unit_start.len() < before.len();
    let number = unit_start.trim_end();
    let spaced = number.len() < unit_start.len();
    let digits = number.trim_end_matches(|c: char| c.is_ascii_digit() || c == '.');
    let is_number = digits.len() < number.len()
        && number.chars().last().is_some_and(|c| c.is_ascii_digit())
        && !digits.ends_with(|c: char| c.is_ascii_alphanumeric() || c == '_' || c == '"');
    // `15` alone offers units too: the editor filters as the user types on.
    is_number && (spaced || partial_unit || !before.is_empty())
}

/// The name under the cursor: a quoted string's contents or a bare word,
/// with its span.
fn token_at(source: &Source, offset: usize) -> Option<(Span, String)> {
    let (line, _) = source.line_col(offset);
    let start = source.line_start(line);
    let text = source.line_text(line);
    let col = offset - start;
    // Inside quotes?
    let mut q = None;
    for (i, c) in text.char_indices() {
        if c == '#' && q.is_none() {
            break;
        }
        if c == '"' {
            match q {
                None => q = Some(i),
                Some(open) if (open..=i).contains(&col) => {
                    return Some((
                        Span::new(start + open, start + i + 1),
                        text[open + 1..i].into(),
                    ));
                }
                Some(_) => q = None,
            }
        }
    }
    let is_word = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == ':';
    let a = text[..col.min(text.len())]
        .rfind(|c: char| !is_word(c))
        .map_or(0, |i| i + 1);
    let b = text[col.min(text.len())..]
        .find(|c: char| !is_word(c))
        .map_or(text.len(), |i| col + i);
    (a < b).then(|| (Span::new(start + a, start + b), text[a..b].to_string()))
}

/// A place's coordinates, a zone's area, a sensor's address and
/// description; on a step's keyword, the step's distance and time.
pub fn hover(path: &Path, text: &str, pos: lsp::Position) -> Option<lsp::Hover> {
    let source = Source::new(path, text);
    let offset = position_to_offset(&source, pos);
    let (span, name) = token_at(&source, offset)?;
    let range = Some(range_of(&source, span));
    let markdown = |value: String| lsp::Hover {
        contents: lsp::HoverContents::Markup(lsp::MarkupContent {
            kind: lsp::MarkupKind::Markdown,
            value,
        }),
        range,
    };
    if let Some((_, places)) = bundle_places(path, text) {
        if let Some(p) = places.places.get(&name) {
            return Some(markdown(format!(
                "place `{name}`: x {:.2} m, y {:.2} m, heading {:.0}°",
                p.x_m, p.y_m, p.heading_deg
            )));
        }
        if let Some(s) = places
            .sensor(&name)
            .or_else(|| places.sensor_by_address(&name))
        {
            return Some(markdown(format!(
                "sensor `{}`: BLE {}\n\n{}\n\nat x {:.2} m, y {:.2} m, z {:.2} m",
                s.id, s.ble_address, s.description, s.x_m, s.y_m, s.z_m
            )));
        }
        if let Some(z) = places.zones.get(&name) {
            return Some(markdown(format!("zone `{name}`: {:.1} m²", z.area_m2())));
        }
    }
    // A step's estimate: the plan is checked (and routed) only on hover.
    let line = source.line_col(offset).0;
    let checked = check::check_source(&source).ok()?;
    let s = summary::summarize(&checked);
    let row = s.steps.iter().find(|r| r.line == line)?;
    Some(markdown(format!(
        "`{}`: {:.1} m, {}",
        row.text,
        row.distance_m,
        crate::units::human_duration(row.duration_s)
    )))
}

/// Where a place, zone or sensor under the cursor is defined: its line in
/// the bundle's places file.
pub fn definition(path: &Path, text: &str, pos: lsp::Position) -> Option<(PathBuf, lsp::Range)> {
    let source = Source::new(path, text);
    let (_, name) = token_at(&source, position_to_offset(&source, pos))?;
    let (file, places) = bundle_places(path, text)?;
    let is_sensor = places.sensor(&name).is_some();
    if !is_sensor && !places.places.contains_key(&name) && !places.zones.contains_key(&name) {
        return None;
    }
    let yaml = std::fs::read_to_string(&file).ok()?;
    let bare = |s: &str| s.trim().trim_matches(|c| c == '"' || c == '\'').to_string();
    let (line, col) = yaml.lines().enumerate().find_map(|(i, l)| {
        let t = l.trim_start();
        let indent = l.len() - t.len();
        let hit = if is_sensor {
            let t = t.trim_start_matches("- ");
            t.strip_prefix("id:").is_some_and(|v| bare(v) == name)
        } else {
            indent > 0 && t.split_once(':').is_some_and(|(k, _)| bare(k) == name)
        };
        hit.then_some((i, indent))
    })?;
    let at = lsp::Position::new(line as u32, col as u32);
    Some((file, lsp::Range::new(at, at)))
}

/// The whole text in `rover fmt` form, as one edit; nothing if it already
/// is. `Err` is the first parse error, for the client to show.
pub fn formatting(path: &Path, text: &str) -> Result<Vec<lsp::TextEdit>, String> {
    let source = Source::new(path, text);
    let formatted = fmt::format_source(&source).map_err(|d| {
        let first = d.first().map_or_else(String::new, |d| match d.location {
            Location::Span(s) => {
                let (l, c) = source.line_col(s.start);
                format!("{l}:{c}: {}", d.message)
            }
            _ => d.message.clone(),
        });
        format!("cannot format: the mission does not parse ({first})")
    })?;
    if formatted == text {
        return Ok(Vec::new());
    }
    let end = offset_to_position(&source, text.len());
    Ok(vec![lsp::TextEdit {
        range: lsp::Range::new(lsp::Position::new(0, 0), end),
        new_text: formatted,
    }])
}
