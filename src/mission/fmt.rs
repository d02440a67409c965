//! `rover fmt`: print a mission in its canonical form.
//!
//! Canonical means: lower-case keywords, two-space indentation, names in
//! quotes, units in their short spelling, optional clauses in one order, at
//! most one blank line between steps. Comments are kept: a comment on a line
//! of its own stays before the step that followed it; a comment after code
//! stays at the end of that line. Formatting a formatted file changes nothing.

use super::ast::*;
use crate::source::Source;
use crate::units::Unit;

struct Comment {
    start: usize,
    text: String,
}

/// Every `#` comment outside a string, in order, as the grammar reads them.
fn comments(text: &str) -> Vec<Comment> {
    let mut out = Vec::new();
    let mut in_string = false;
    let mut iter = text.char_indices().peekable();
    while let Some((i, c)) = iter.next() {
        match c {
            '\n' => in_string = false,
            '"' => in_string = !in_string,
            '#' if !in_string => {
                let end = text[i..].find('\n').map_or(text.len(), |n| i + n);
                out.push(Comment {
                    start: i,
                    text: text[i..end].trim_end().to_string(),
                });
                while iter.peek().is_some_and(|(j, _)| *j < end) {
                    iter.next();
                }
            }
            _ => {}
        }
    }
    out
}

/// Parse and format a mission's text: what `rover fmt` writes and the
/// language server's formatting answers. `Err` holds the parse errors.
pub fn format_source(source: &Source) -> Result<String, Vec<crate::diagnostic::Diagnostic>> {
    let mission = super::parser::parse(source)?;
    Ok(format(source, &mission))
}

pub fn format(source: &Source, mission: &Mission) -> String {
    let mut p = Printer {
        src: source,
        out: String::new(),
        comments: comments(&source.text),
        next: 0,
        indent: 0,
        at_block_start: true,
    };
    p.own_line_comments_before(mission.span.start);
    p.line(
        mission.span.start,
        &format!("mission {} {{", quote(&mission.name.value)),
    );
    p.trailing_comment(mission.body.open.end);
    p.block_items(&mission.body);
    p.close(mission.body.close, "}");
    p.own_line_comments_before(usize::MAX);
    p.out
}

struct Printer<'s> {
    src: &'s Source,
    out: String,
    comments: Vec<Comment>,
    next: usize,
    indent: usize,
    at_block_start: bool,
}

impl Printer<'_> {
    /// Emit one line for code that starts at `start` in the source, keeping one
    /// blank line where the source had any.
    fn line(&mut self, start: usize, text: &str) {
        self.blank_line_if_source_had_one(start);
        self.push(text);
    }

    fn push(&mut self, text: &str) {
        for _ in 0..self.indent {
            self.out.push_str("  ");
        }
        self.out.push_str(text);
        self.out.push('\n');
        self.at_block_start = false;
    }

    fn blank_line_if_source_had_one(&mut self, start: usize) {
        if self.at_block_start || self.out.is_empty() {
            return;
        }
        let (line, _) = self.src.line_col(start);
        if line > 1 && self.src.line_text(line - 1).trim().is_empty() {
            self.out.push('\n');
        }
    }

    fn own_line_comments_before(&mut self, offset: usize) {
        while let Some(c) = self.comments.get(self.next) {
            if c.start >= offset {
                break;
            }
            let (text, start) = (c.text.clone(), c.start);
            self.next += 1;
            self.line(start, &text);
        }
    }

    /// A comment that starts on the same source line as `end`, after it.
    fn trailing_comment(&mut self, end: usize) {
        let Some(c) = self.comments.get(self.next) else {
            return;
        };
        let between = self.src.text.get(end..c.start).unwrap_or("\n");
        if between.chars().all(|ch| ch == ' ' || ch == '\t') {
            self.out.pop(); // the newline
            self.out.push_str("  ");
            self.out.push_str(&c.text);
            self.out.push('\n');
            self.next += 1;
        }
    }

    fn block_items(&mut self, block: &Block) {
        self.indent += 1;
        self.at_block_start = true;
        for item in &block.items {
            self.own_line_comments_before(item.span().start);
            match item {
                Item::Setting(s) => {
                    self.line(s.span.start, &setting(s));
                    self.trailing_comment(s.span.end);
                }
                Item::Step(s) => self.step(s),
            }
        }
        self.own_line_comments_before(block.close.start);
        self.indent -= 1;
    }

    fn close(&mut self, close: crate::source::Span, text: &str) {
        self.push(text);
        self.trailing_comment(close.end);
    }

    fn step(&mut self, step: &Step) {
        let policy = step.policy.as_ref().map(policy).unwrap_or_default();
        let start = step.span.start;
        let block_step = |p: &mut Self, header: String, block: &Block| {
            p.line(start, &format!("{header} {{"));
            p.trailing_comment(block.open.end);
            p.block_items(block);
            p.close(block.close, &format!("}}{policy}"));
        };
        match &step.kind {
            StepKind::ForEachSensor(b) => block_step(self, "for each sensor".into(), b),
            StepKind::Repeat(c, b) => block_step(self, format!("repeat {}", times(c)), b),
            StepKind::Retry(c, b) => block_step(self, format!("retry {}", times(c)), b),
            StepKind::Timeout(q, b) => block_step(self, format!("timeout {}", quantity(q)), b),
            StepKind::Try(b, None) => block_step(self, "try".into(), b),
            StepKind::Try(b, Some(e)) => {
                self.line(start, "try {");
                self.trailing_comment(b.open.end);
                self.block_items(b);
                self.push("} else {");
                self.trailing_comment(e.open.end);
                self.block_items(e);
                self.close(e.close, &format!("}}{policy}"));
            }
            other => {
                self.line(start, &format!("{}{policy}", action(other)));
                self.trailing_comment(step.span.end);
            }
        }
    }
}

fn setting(s: &Setting) -> String {
    match &s.kind {
        SettingKind::Map(t) => format!("map {}", quote(&t.value)),
        SettingKind::Robot(n) => format!("robot {}", quote(&n.value)),
        SettingKind::SpeedLimit(q) => format!("speed limit {}", quantity(q)),
    }
}

fn action(kind: &StepKind) -> String {
    let mut s = String::new();
    let opt = |s: &mut String, text: Option<String>| {
        if let Some(t) = text {
            s.push(' ');
            s.push_str(&t);
        }
    };
    match kind {
        StepKind::MapRoom { size, save } => {
            s.push_str("map room");
            opt(
                &mut s,
                size.as_ref()
                    .map(|(w, h)| format!("up to {} x {}", quantity(w), quantity(h))),
            );
            opt(
                &mut s,
                save.as_ref().map(|t| format!("save {}", quote(&t.value))),
            );
        }
        StepKind::Localize { near, within } => {
            s.push_str("localize");
            opt(
                &mut s,
                near.as_ref().map(|n| format!("near {}", quote(&n.value))),
            );
            opt(
                &mut s,
                within.as_ref().map(|q| format!("within {}", quantity(q))),
            );
        }
        StepKind::Sweep { spacing, zone } => {
            s.push_str("sweep");
            opt(
                &mut s,
                spacing.as_ref().map(|q| format!("spacing {}", quantity(q))),
            );
            opt(
                &mut s,
                zone.as_ref().map(|n| format!("in {}", quote(&n.value))),
            );
        }
        StepKind::Goto(t) => {
            s.push_str("goto ");
            s.push_str(&goto_target(t));
        }
        StepKind::Detect { spin } => {
            s.push_str("detect sensors");
            opt(
                &mut s,
                spin.as_ref().map(|q| format!("spin {}", quantity(q))),
            );
        }
        StepKind::ReadBle { target, timeout } => {
            s.push_str("read ble");
            opt(
                &mut s,
                target.as_ref().map(|t| match t {
                    BleTarget::Sensor(n) => format!("of sensor {}", quote(&n.value)),
                    BleTarget::Address(a) => format!("of {}", a.value),
                }),
            );
            opt(
                &mut s,
                timeout.as_ref().map(|q| format!("timeout {}", quantity(q))),
            );
        }
        StepKind::Wait(q) => s = format!("wait {}", quantity(q)),
        StepKind::Log(t) => s = format!("log {}", quote(&t.value)),
        _ => {}
    }
    s
}

pub(crate) fn goto_target(t: &GotoTarget) -> String {
    match t {
        GotoTarget::Place(n) => quote(&n.value),
        GotoTarget::Start(_) => "start".into(),
        GotoTarget::Coord { x, y, heading } => {
            let mut s = format!("{}, {}", quantity(x), quantity(y));
            if let Some(h) = heading {
                s.push_str(&format!(" heading {}", quantity(h)));
            }
            s
        }
        GotoTarget::Sensor { id, standoff, .. } => {
            let mut s = "sensor".to_string();
            if let Some(id) = id {
                s.push_str(&format!(" {}", quote(&id.value)));
            }
            if let Some(q) = standoff {
                s.push_str(&format!(" standoff {}", quantity(q)));
            }
            s
        }
    }
}

fn policy(p: &Policy) -> String {
    match &p.kind {
        PolicyKind::Retry(c) => format!(" on failure retry {}", count(c)),
        PolicyKind::Skip => " on failure skip".into(),
        PolicyKind::Abort => " on failure abort".into(),
        PolicyKind::Return(n) => format!(" on failure return {}", quote(&n.value)),
    }
}

pub(crate) fn quantity(q: &Quantity) -> String {
    match &q.unit {
        Some(u) => {
            let symbol = Unit::parse(&u.value).map_or(u.value.as_str(), |u| u.symbol);
            format!("{} {symbol}", q.number)
        }
        None => q.number.clone(),
    }
}

/// `3 times`; a count written with a unit keeps it, so the checker still sees it.
fn times(c: &Count) -> String {
    match &c.unit {
        Some(_) => count(c),
        None => format!("{} times", c.number),
    }
}

fn count(c: &Count) -> String {
    match &c.unit {
        Some(u) => format!("{} {}", c.number, u.value),
        None => c.number.clone(),
    }
}

pub(crate) fn quote(s: &str) -> String {
    format!("\"{s}\"")
}

/// One line of text for a step, as `fmt` would print its first line. Used by
/// the plan summary.
pub fn step_headline(step: &Step) -> String {
    match &step.kind {
        StepKind::ForEachSensor(_) => "for each sensor".into(),
        StepKind::Repeat(c, _) => format!("repeat {}", times(c)),
        StepKind::Retry(c, _) => format!("retry {}", times(c)),
        StepKind::Timeout(q, _) => format!("timeout {}", quantity(q)),
        StepKind::Try(..) => "try".into(),
        other => action(other),
    }
}
