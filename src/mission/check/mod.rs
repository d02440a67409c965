//! The checker: `Ast` + map bundle + robot profile → `Plan`, or every error at
//! once. Nothing here moves a robot; it proves, before anything moves, that
//! each name exists, each quantity has the right dimension and fits the robot,
//! and each place is in free space and reachable from the start.
//!
//! One file per concern, each an `impl Checker`: `settings` (the settings
//! block, robot profile, map bundle), `steps` (blocks, steps, actions),
//! `places` (names looked up in the bundle, goals, save paths), `geometry`
//! (where the robot can be) and `quantities` (units and counts).

mod geometry;
mod places;
mod quantities;
mod settings;
mod steps;

use super::ast;
use super::plan::Plan;
use super::workspace::Workspace;
use crate::bundle::Bundle;
use crate::diagnostic::Diagnostic;
use crate::map::MapError;
use crate::profile::RobotProfile;
use crate::source::{Source, Span};
use std::path::Path;

/// Defaults for what a mission may leave out. Not in the seed; rover's choices.
pub const DEFAULT_STANDOFF_M: f64 = 0.8;
pub const DEFAULT_SWEEP_SPACING_M: f64 = 1.0;
pub const DEFAULT_BLE_TIMEOUT_S: f64 = 15.0;
pub const DEFAULT_LOCALIZE_TOLERANCE_M: f64 = 0.1;
/// The seed's room was 10 m × 10 m (DESIGN.md §3, issue 5).
pub const DEFAULT_ROOM_SIZE_M: f64 = 10.0;
pub const MAX_ROOM_SIZE_M: f64 = 200.0;
pub const MAX_COUNT: f64 = 10_000.0;

const ADD_MAP_HELP: &str = "add `map \"../maps/NAME.yaml\"` to the mission";

pub struct Checked {
    pub plan: Plan,
    pub bundle: Option<Bundle>,
    pub robot: RobotProfile,
    pub warnings: Vec<Diagnostic>,
}

/// Parse and check a mission file's text. `Err` holds every error (and the warnings).
pub fn check_source(source: &Source) -> Result<Checked, Vec<Diagnostic>> {
    let (mission, parse_diags) = super::parser::parse_partial(source)?;
    match check(source, &mission) {
        Ok(c) if parse_diags.is_empty() => Ok(c),
        Ok(c) => Err(parse_diags.into_iter().chain(c.warnings).collect()),
        Err(d) => {
            let (mut errors, warnings): (Vec<_>, Vec<_>) =
                d.into_iter().partition(Diagnostic::is_error);
            errors.splice(0..0, parse_diags);
            errors.sort_by_key(position);
            Err(errors.into_iter().chain(warnings).collect())
        }
    }
}

fn position(d: &Diagnostic) -> usize {
    match d.location {
        crate::diagnostic::Location::Span(s) => s.start,
        _ => 0,
    }
}

/// Check a parsed mission. `Err` holds every error (and the warnings).
pub fn check(source: &Source, mission: &ast::Mission) -> Result<Checked, Vec<Diagnostic>> {
    let workspace = Workspace::for_mission(source.path());
    let mut c = Checker {
        src: source,
        workspace,
        diags: Vec::new(),
        robot: RobotProfile::default(),
        bundle: None,
        map_span: mission.name.span,
        for_each_depth: 0,
        may_have_sensors: false,
    };
    let settings = c.settings(&mission.body);
    let steps = c.block(&mission.body.items);
    let plan = Plan {
        name: mission.name.value.clone(),
        source: source.path().to_path_buf(),
        map: c.bundle.as_ref().map(|b| b.path.clone()),
        robot: c.robot.name.clone(),
        speed_limit_mps: settings.speed_limit_mps.unwrap_or(c.robot.max_speed_mps()),
        steps,
    };
    let (errors, warnings): (Vec<_>, Vec<_>) = c.diags.into_iter().partition(Diagnostic::is_error);
    if errors.is_empty() {
        Ok(Checked {
            plan,
            bundle: c.bundle,
            robot: c.robot,
            warnings,
        })
    } else {
        Err(errors.into_iter().chain(warnings).collect())
    }
}

struct Checker<'s> {
    src: &'s Source,
    workspace: Workspace,
    diags: Vec<Diagnostic>,
    robot: RobotProfile,
    bundle: Option<Bundle>,
    map_span: Span,
    for_each_depth: usize,
    /// A detect, sweep or map room ran before: a `for each sensor` may find some.
    may_have_sensors: bool,
}

/// A map error as a diagnostic in the map's own file.
pub fn map_diagnostic(e: &MapError) -> Diagnostic {
    let (message, help) = match e {
        MapError::Io {
            action,
            source,
            help,
            ..
        } => (
            format!("cannot {action}: {}", crate::yaml::io_reason(source)),
            help,
        ),
        MapError::Yaml { message, help, .. } => (message.clone(), help),
        MapError::Pgm {
            offset,
            message,
            help,
            ..
        } => (format!("byte {offset}: {message}"), help),
        MapError::Invalid { message, help, .. } => (message.clone(), help),
    };
    let mut d = Diagnostic::file_error(e.path(), message);
    if let MapError::Yaml {
        line: Some(l),
        column,
        ..
    } = e
    {
        d = d.at_line_col(*l, column.unwrap_or(1));
    }
    if !help.is_empty() {
        d = d.with_help(help.clone());
    }
    d
}

impl Checker<'_> {
    fn file(&self) -> &Path {
        self.src.path()
    }

    fn error(&mut self, span: Span, msg: impl Into<String>, help: impl Into<String>) {
        let help = help.into();
        let mut d = Diagnostic::error(self.file(), span, msg);
        if !help.is_empty() {
            d = d.with_help(help);
        }
        self.diags.push(d);
    }

    fn warn(&mut self, span: Span, msg: impl Into<String>, help: impl Into<String>) {
        let help = help.into();
        let mut d = Diagnostic::warning(self.file(), span, msg);
        if !help.is_empty() {
            d = d.with_help(help);
        }
        self.diags.push(d);
    }

    fn line(&self, span: Span) -> usize {
        self.src.line_col(span.start).0
    }
}
