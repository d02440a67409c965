//! The checker: `Ast` + map bundle + robot profile → `Plan`, or every error at
//! once. Nothing here moves a robot; it proves, before anything moves, that
//! each name exists, each quantity has the right dimension and fits the robot,
//! and each place is in free space and reachable from the start.

use super::ast::{self, BleTarget as AstBle, GotoTarget, Item, PolicyKind, SettingKind, StepKind};
use super::fmt::step_headline;
use super::plan::*;
use super::workspace::Workspace;
use crate::bundle::Bundle;
use crate::diagnostic::{Diagnostic, did_you_mean};
use crate::map::{Map, MapError};
use crate::places::{Places, places_path};
use crate::profile::RobotProfile;
use crate::source::{Source, Span};
use crate::units::{Dimension, Unit};
use std::path::{Path, PathBuf};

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

struct Settings {
    speed_limit_mps: Option<f64>,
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

    // ---- settings ----

    fn settings(&mut self, body: &ast::Block) -> Settings {
        let (mut map, mut robot, mut speed): (
            Option<&ast::Text>,
            Option<&ast::Name>,
            Option<&ast::Quantity>,
        ) = (None, None, None);
        for item in &body.items {
            let Item::Setting(s) = item else { continue };
            let (slot_taken, what) = match &s.kind {
                SettingKind::Map(t) => (map.replace(t).is_some(), "map"),
                SettingKind::Robot(n) => (robot.replace(n).is_some(), "robot"),
                SettingKind::SpeedLimit(q) => (speed.replace(q).is_some(), "speed limit"),
            };
            if slot_taken {
                self.error(
                    s.span,
                    format!("`{what}` is set twice"),
                    format!("keep one `{what}` setting"),
                );
            }
        }
        if let Some(name) = robot {
            self.load_robot(name);
        }
        let speed_limit_mps = speed.and_then(|q| {
            let v = self.quantity(q, Dimension::Speed, "a speed limit")?;
            let max = self.robot.max_speed_mps();
            if v <= 0.0 {
                self.error(q.span, "the speed limit must be above zero", "");
                None
            } else if v > max + 1e-9 {
                self.error(
                    q.span,
                    format!(
                        "speed limit {:.2} m/s is above what `{}` can drive ({:.2} m/s = {} km/h)",
                        v, self.robot.name, max, self.robot.max_wheel_speed_kmh
                    ),
                    format!("use at most {} km/h", self.robot.max_wheel_speed_kmh),
                );
                None
            } else {
                if v < self.robot.min_reliable_speed_kmh / 3.6 {
                    self.warn(
                        q.span,
                        format!(
                            "below {} km/h the wheel controllers of `{}` struggle",
                            self.robot.min_reliable_speed_kmh, self.robot.name
                        ),
                        "",
                    );
                }
                Some(v)
            }
        });
        if let Some(t) = map {
            self.map_span = t.span;
            self.load_bundle(t);
        }
        Settings { speed_limit_mps }
    }

    fn load_robot(&mut self, name: &ast::Name) {
        let n = &name.value;
        if n.is_empty()
            || !n
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            self.error(
                name.span,
                format!("`{n}` is not a robot profile name"),
                "name a profile in robots/, e.g. \"nexus-2wd\"",
            );
            return;
        }
        let path = self.workspace.root.join("robots").join(format!("{n}.yaml"));
        if path.is_file() {
            match RobotProfile::load(&path) {
                Ok(p) => self.robot = p,
                Err(d) => self.diags.push(d),
            }
        } else if n != "nexus-2wd" {
            let known = list_profiles(&self.workspace.root.join("robots"));
            let help = did_you_mean(n, known.iter().map(String::as_str))
                .map(|s| format!("did you mean `{s}`?"))
                .unwrap_or_else(|| {
                    format!(
                        "profiles live in {}; the built-in one is \"nexus-2wd\"",
                        self.workspace.root.join("robots").display()
                    )
                });
            self.error(name.span, format!("unknown robot profile `{n}`"), help);
        }
    }

    fn load_bundle(&mut self, text: &ast::Text) {
        let base = self.file().parent().unwrap_or(Path::new(".")).to_path_buf();
        let path = match self
            .workspace
            .resolve(self.file(), text.span, &base, &text.value)
        {
            Ok(p) => p,
            Err(d) => return self.diags.push(d),
        };
        if path.extension().is_none_or(|e| e != "yaml" && e != "yml") {
            return self.error(
                text.span,
                format!("`{}` is not a map bundle", text.value),
                "name the bundle's .yaml file, e.g. \"../maps/plant.yaml\"",
            );
        }
        if !path.is_file() {
            return self.error(
                text.span,
                format!("map bundle `{}` does not exist", text.value),
                format!("looked for {}", path.display()),
            );
        }
        // The image a map YAML names must stay in the workspace too.
        if let Ok(yaml) = std::fs::read_to_string(&path)
            && let Ok(meta) = crate::map::MapMeta::parse(&yaml)
            && !self.workspace.contains(&meta.image_path(&path))
        {
            return self.error(
                text.span,
                format!(
                    "the image of map `{}` lies outside the workspace",
                    text.value
                ),
                "keep the map's image next to its yaml",
            );
        }
        let map = match Map::load(&path) {
            Ok(m) => m,
            Err(e) => {
                self.diags.push(map_diagnostic(&e));
                return self.error(
                    text.span,
                    format!("map bundle `{}` cannot be loaded", text.value),
                    "see the error above",
                );
            }
        };
        let ppath = places_path(&path);
        let places = if ppath.is_file() {
            match Places::load(&ppath) {
                Ok(p) => p,
                Err(d) => {
                    self.diags.push(d);
                    return;
                }
            }
        } else {
            Places::default()
        };
        let bundle = Bundle::new(path, map, places, self.robot.footprint_radius_m);
        match &bundle.start {
            Some((name, pose)) if !bundle.start_is_free() => self.error(
                text.span,
                format!(
                    "the start pose (place `{name}` at {:.2}, {:.2}) is not in free space for `{}`",
                    pose.x_m, pose.y_m, self.robot.name
                ),
                format!(
                    "move `{name}` in {} at least {} m away from walls",
                    ppath.display(),
                    self.robot.footprint_radius_m
                ),
            ),
            Some(_) => {}
            None => self.warn(
                text.span,
                "the map bundle has no `start` or `dock` place, so reachability is not checked",
                format!("add a `start` place to {}", ppath.display()),
            ),
        }
        self.bundle = Some(bundle);
    }

    // ---- quantities ----

    /// The SI value of a quantity of the given dimension, or a diagnostic.
    fn quantity(&mut self, q: &ast::Quantity, want: Dimension, what: &str) -> Option<f64> {
        let Some(unit_text) = &q.unit else {
            self.error(
                q.span,
                format!("`{}` needs a unit: {what} is {want}", q.number),
                format!("write it with {}", want.examples()),
            );
            return None;
        };
        let unit = Unit::parse(&unit_text.value)?;
        if unit.dimension != want {
            self.error(
                q.span,
                format!(
                    "`{} {}` is {}, but {what} is {want}",
                    q.number, unit_text.value, unit.dimension
                ),
                format!("use {}", want.examples()),
            );
            return None;
        }
        let v = q.value * unit.to_si;
        if !v.is_finite() {
            self.error(q.span, "this number is too large", "");
            return None;
        }
        Some(v)
    }

    fn positive(&mut self, q: &ast::Quantity, want: Dimension, what: &str) -> Option<f64> {
        let v = self.quantity(q, want, what)?;
        if v <= 0.0 {
            self.error(q.span, format!("{what} must be above zero"), "");
            return None;
        }
        Some(v)
    }

    fn count(&mut self, c: &ast::Count, what: &str) -> Option<u32> {
        if let Some(u) = &c.unit {
            self.error(
                u.span,
                format!("{what} is a plain count, not a quantity in `{}`", u.value),
                format!("write e.g. `{} times`", c.number),
            );
            return None;
        }
        if c.value.fract() != 0.0 || c.value < 1.0 || c.value > MAX_COUNT {
            self.error(
                c.span,
                format!("{what} must be a whole number from 1 to {MAX_COUNT}"),
                "",
            );
            return None;
        }
        Some(c.value as u32)
    }

    // ---- places ----

    fn place(&mut self, name: &ast::Name) -> Option<NamedPose> {
        let Some(b) = &self.bundle else {
            self.error(
                name.span,
                format!("no map bundle to look up place `{}` in", name.value),
                ADD_MAP_HELP,
            );
            return None;
        };
        match b.places.places.get(&name.value) {
            Some(p) => Some(NamedPose {
                name: name.value.clone(),
                pose: PoseSi {
                    x_m: p.x_m,
                    y_m: p.y_m,
                    heading_rad: Some(p.heading_deg.to_radians()),
                },
            }),
            None => {
                let help =
                    match did_you_mean(&name.value, b.places.places.keys().map(String::as_str)) {
                        Some(s) => format!("did you mean `{s}`?"),
                        None if b.places.places.is_empty() => format!(
                            "the bundle defines no places; add them to {}",
                            places_path(&b.path).display()
                        ),
                        None => format!(
                            "known places: {}",
                            b.places
                                .places
                                .keys()
                                .cloned()
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    };
                self.error(name.span, format!("unknown place `{}`", name.value), help);
                None
            }
        }
    }

    /// The pose lies in the map, in free space, outside keepout zones, and is
    /// reachable from the start with the robot's footprint.
    fn pose_is_usable(&mut self, span: Span, what: &str, x: f64, y: f64) -> bool {
        let Some(b) = &self.bundle else { return true };
        let grid = &b.map.grid;
        let Some((cx, cy)) = grid.world_to_cell(x, y) else {
            let (x0, y0) = (grid.origin_x_m, grid.origin_y_m);
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) is outside the map"),
                format!(
                    "the map spans x {x0:.2}..{:.2} m, y {y0:.2}..{:.2} m",
                    x0 + grid.width_m(),
                    y0 + grid.height_m()
                ),
            );
            return false;
        };
        if let Some((zone, _)) = b.places.keepout.iter().find(|(_, z)| z.contains(x, y)) {
            let zone = zone.clone();
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) is inside keepout zone `{zone}`"),
                "pick a place outside the zone",
            );
            return false;
        }
        let r = self.robot.footprint_radius_m;
        if let Some((zone, _)) = b
            .places
            .keepout
            .iter()
            .find(|(_, z)| z.boundary_distance_m(x, y) <= r)
        {
            let zone = zone.clone();
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) is closer than {r} m to keepout zone `{zone}`: the robot's body would enter it"),
                "move it further from the zone",
            );
            return false;
        }
        if !grid.is_free(cx, cy) {
            let kind = if grid.is_unknown(cx, cy) {
                "unknown space"
            } else {
                "an obstacle"
            };
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) is in {kind} on the map"),
                "pick a place in free space",
            );
            return false;
        }
        if !b.traversable.is_free(cx, cy) {
            self.error(span, format!("{what} ({x:.2}, {y:.2}) is closer than {} m to an obstacle: `{}` does not fit there", self.robot.footprint_radius_m, self.robot.name), "move it further from walls and machines");
            return false;
        }
        if b.start.is_some() && !b.reachable[cy * grid.width + cx] {
            let from = b.start.as_ref().map(|s| s.0.clone()).unwrap_or_default();
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) cannot be reached from `{from}`"),
                "is a door closed, or is the place walled in on the map?",
            );
            return false;
        }
        true
    }

    /// A free, reachable cell within `standoff + slack` of a sensor exists.
    fn sensor_is_approachable(&self, x: f64, y: f64, standoff_m: f64) -> bool {
        let Some(b) = &self.bundle else { return true };
        let grid = &b.map.grid;
        let limit = standoff_m + grid.resolution_m.max(0.25);
        let r = (limit / grid.resolution_m).ceil() as isize;
        let Some((sx, sy)) = grid.world_to_cell(x, y) else {
            return false;
        };
        let usable = |cx: usize, cy: usize| {
            b.traversable.is_free(cx, cy)
                && (b.start.is_none() || b.reachable[cy * grid.width + cx])
        };
        (-r..=r).any(|dy| {
            (-r..=r).any(|dx| {
                let (cx, cy) = (sx as isize + dx, sy as isize + dy);
                if cx < 0 || cy < 0 {
                    return false;
                }
                let (cx, cy) = (cx as usize, cy as usize);
                let (wx, wy) = grid.cell_to_world(cx, cy);
                ((wx - x).powi(2) + (wy - y).powi(2)).sqrt() <= limit && usable(cx, cy)
            })
        })
    }

    fn sensor(&mut self, id: &ast::Name) -> Option<(String, String, f64, f64)> {
        let Some(b) = &self.bundle else {
            self.error(
                id.span,
                format!("no map bundle to look up sensor `{}` in", id.value),
                ADD_MAP_HELP,
            );
            return None;
        };
        match b.places.sensor(&id.value) {
            Some(s) => Some((s.id.clone(), s.ble_address.clone(), s.x_m, s.y_m)),
            None => {
                let help = did_you_mean(&id.value, b.places.sensors.iter().map(|s| s.id.as_str()))
                    .map(|s| format!("did you mean `{s}`?"))
                    .unwrap_or_else(|| {
                        format!(
                            "known sensors: {}",
                            b.places
                                .sensors
                                .iter()
                                .map(|s| s.id.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        )
                    });
                self.error(id.span, format!("unknown sensor `{}`", id.value), help);
                None
            }
        }
    }

    // ---- steps ----

    fn block(&mut self, items: &[Item]) -> Vec<PlanStep> {
        let mut out = Vec::new();
        for item in items {
            match item {
                Item::Setting(_) => {}
                Item::Step(s) => {
                    if let Some(step) = self.step(s) {
                        out.push(step);
                    }
                }
            }
        }
        out
    }

    /// Settings belong at the top of the mission, not inside a block.
    fn nested_block(&mut self, block: &ast::Block) -> Vec<PlanStep> {
        for item in &block.items {
            if let Item::Setting(s) = item {
                self.error(
                    s.span,
                    "settings go at the top of the mission, not inside a block",
                    "move this line up, under `mission \"...\" {`",
                );
            }
        }
        self.block(&block.items)
    }

    fn step(&mut self, step: &ast::Step) -> Option<PlanStep> {
        let action = self.action(step);
        let on_failure = match &step.policy {
            None => Some(FailurePolicy::Propagate),
            Some(p) => match &p.kind {
                PolicyKind::Skip => Some(FailurePolicy::Skip),
                PolicyKind::Abort => Some(FailurePolicy::Abort),
                PolicyKind::Retry(c) => self
                    .count(c, "a retry count")
                    .map(|times| FailurePolicy::Retry { times }),
                PolicyKind::Return(n) => self
                    .place(n)
                    .filter(|p| {
                        self.pose_is_usable(
                            n.span,
                            &format!("place `{}`", p.name),
                            p.pose.x_m,
                            p.pose.y_m,
                        )
                    })
                    .map(FailurePolicy::ReturnTo),
            },
        };
        Some(PlanStep {
            line: self.line(step.span),
            text: step_headline(step),
            action: action?,
            on_failure: on_failure?,
        })
    }

    fn action(&mut self, step: &ast::Step) -> Option<Action> {
        Some(match &step.kind {
            StepKind::ForEachSensor(block) => {
                if self.for_each_depth > 0 {
                    self.error(
                        step.span,
                        "`for each sensor` inside another `for each sensor`",
                        "`sensor` would be ambiguous: use one loop",
                    );
                }
                let known = self.bundle.as_ref().map_or(0, |b| b.places.sensors.len());
                if known == 0 && !self.may_have_sensors {
                    self.warn(step.span, "`for each sensor` has no sensors to visit: the map bundle lists none and nothing is detected before it", "put `detect` or `sweep` before the loop, or list known sensors in the places file");
                }
                if let Some(b) = &self.bundle {
                    let far: Vec<String> = b
                        .places
                        .sensors
                        .iter()
                        .filter(|s| !self.sensor_is_approachable(s.x_m, s.y_m, standoff_in(block)))
                        .map(|s| s.id.clone())
                        .collect();
                    for id in far {
                        self.warn(
                            step.span,
                            format!("known sensor `{id}` cannot be approached from the start"),
                            "the loop's failure policy decides what happens there",
                        );
                    }
                }
                self.for_each_depth += 1;
                let body = self.nested_block(block);
                self.for_each_depth -= 1;
                Action::ForEachSensor { body }
            }
            StepKind::Repeat(c, b) => {
                let times = self.count(c, "a repeat count");
                let body = self.nested_block(b);
                Action::Repeat {
                    times: times?,
                    body,
                }
            }
            StepKind::Retry(c, b) => {
                let attempts = self.count(c, "a retry count");
                let body = self.nested_block(b);
                Action::Retry {
                    attempts: attempts?,
                    body,
                }
            }
            StepKind::Timeout(q, b) => {
                let limit = self.positive(q, Dimension::Time, "a timeout");
                let body = self.nested_block(b);
                Action::Timeout {
                    limit_s: limit?,
                    body,
                }
            }
            StepKind::Try(b, e) => {
                let body = self.nested_block(b);
                let otherwise = e.as_ref().map(|e| self.nested_block(e)).unwrap_or_default();
                Action::Try { body, otherwise }
            }
            StepKind::MapRoom { size, save } => {
                let (w, h) = match size {
                    Some((w, h)) => {
                        let w = self.positive(w, Dimension::Length, "a room width");
                        let h = self.positive(h, Dimension::Length, "a room length");
                        (w?, h?)
                    }
                    None => (DEFAULT_ROOM_SIZE_M, DEFAULT_ROOM_SIZE_M),
                };
                if w > MAX_ROOM_SIZE_M || h > MAX_ROOM_SIZE_M {
                    let span = size.as_ref().map_or(step.span, |(a, b)| a.span.to(b.span));
                    self.error(span, format!("a room of {w} m x {h} m is larger than rover maps in one go ({MAX_ROOM_SIZE_M} m)"), "");
                }
                let save_to = save.as_ref().and_then(|t| self.save_path(t));
                self.may_have_sensors = true;
                Action::MapRoom {
                    max_width_m: w,
                    max_height_m: h,
                    save_to,
                }
            }
            StepKind::Localize { near, within } => {
                let near = near.as_ref().and_then(|n| {
                    let p = self.place(n)?;
                    self.pose_is_usable(
                        n.span,
                        &format!("place `{}`", p.name),
                        p.pose.x_m,
                        p.pose.y_m,
                    )
                    .then_some(p)
                });
                let tol = match within {
                    Some(q) => self.positive(q, Dimension::Length, "a localization tolerance")?,
                    None => DEFAULT_LOCALIZE_TOLERANCE_M,
                };
                Action::Localize {
                    near,
                    tolerance_m: tol,
                }
            }
            StepKind::Sweep { spacing, zone } => {
                let spacing_m = match spacing {
                    Some(q) => self.positive(q, Dimension::Length, "a sweep spacing")?,
                    None => DEFAULT_SWEEP_SPACING_M,
                };
                let range = self.robot.camera.detection_range_m;
                if let Some(q) = spacing
                    && spacing_m > 2.0 * range
                {
                    self.warn(q.span, format!("lanes {spacing_m} m apart leave gaps: the camera detects sensors up to {range} m away"), format!("use a spacing of at most {} m", 2.0 * range));
                }
                if let Some(q) = spacing
                    && spacing_m < self.robot.footprint_radius_m
                {
                    self.warn(
                        q.span,
                        format!("lanes {spacing_m} m apart are closer than the robot is wide"),
                        "",
                    );
                }
                let zone = match zone {
                    None => None,
                    Some(z) => match &self.bundle {
                        None => {
                            self.error(
                                z.span,
                                format!("no map bundle to look up zone `{}` in", z.value),
                                ADD_MAP_HELP,
                            );
                            return None;
                        }
                        Some(b) if !b.places.zones.contains_key(&z.value) => {
                            let help =
                                did_you_mean(&z.value, b.places.zones.keys().map(String::as_str))
                                    .map(|s| format!("did you mean `{s}`?"))
                                    .unwrap_or_else(|| {
                                        format!(
                                            "known zones: {}",
                                            b.places
                                                .zones
                                                .keys()
                                                .cloned()
                                                .collect::<Vec<_>>()
                                                .join(", ")
                                        )
                                    });
                            self.error(z.span, format!("unknown zone `{}`", z.value), help);
                            return None;
                        }
                        Some(_) => Some(z.value.clone()),
                    },
                };
                self.may_have_sensors = true;
                Action::Sweep { spacing_m, zone }
            }
            StepKind::Goto(target) => Action::Goto {
                goal: self.goal(target)?,
            },
            StepKind::Detect { spin } => {
                let spin_rad = match spin {
                    Some(q) => self.positive(q, Dimension::Angle, "a spin")?,
                    None => std::f64::consts::TAU,
                };
                self.may_have_sensors = true;
                Action::Detect { spin_rad }
            }
            StepKind::ReadBle { target, timeout } => {
                let timeout_s = match timeout {
                    Some(q) => self.positive(q, Dimension::Time, "a read timeout")?,
                    None => DEFAULT_BLE_TIMEOUT_S,
                };
                let target = match target {
                    None if self.for_each_depth > 0 => BleTarget::Current,
                    None => {
                        self.error(step.span, "`read ble` needs a sensor here", "inside `for each sensor` it reads the current one; elsewhere write `read ble of sensor \"id\"`");
                        return None;
                    }
                    Some(AstBle::Sensor(id)) => {
                        let (id, address, _, _) = self.sensor(id)?;
                        BleTarget::Sensor { id, address }
                    }
                    Some(AstBle::Address(a)) => match &self.bundle {
                        Some(b) if b.places.sensor_by_address(&a.value).is_some() => {
                            BleTarget::Address {
                                address: a.value.clone(),
                            }
                        }
                        Some(b) => {
                            let help = format!(
                                "the bundle lists: {}",
                                b.places
                                    .sensors
                                    .iter()
                                    .map(|s| s.ble_address.as_str())
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            );
                            self.error(
                                a.span,
                                format!(
                                    "BLE address {} is not a sensor of this map bundle",
                                    a.value
                                ),
                                help,
                            );
                            return None;
                        }
                        None => {
                            self.error(a.span, "BLE reads are only allowed of addresses the map bundle lists, and this mission has no map bundle", ADD_MAP_HELP);
                            return None;
                        }
                    },
                };
                Action::ReadBle { target, timeout_s }
            }
            StepKind::Wait(q) => {
                let d = self.quantity(q, Dimension::Time, "a wait")?;
                if d < 0.0 {
                    self.error(q.span, "a wait cannot be negative", "");
                    return None;
                }
                Action::Wait { duration_s: d }
            }
            StepKind::Log(t) => Action::Log {
                message: t.value.clone(),
            },
        })
    }

    fn goal(&mut self, target: &GotoTarget) -> Option<Goal> {
        match target {
            GotoTarget::Start(_) => Some(Goal::Start),
            GotoTarget::Place(n) => {
                let p = self.place(n)?;
                self.pose_is_usable(
                    n.span,
                    &format!("place `{}`", p.name),
                    p.pose.x_m,
                    p.pose.y_m,
                )
                .then_some(Goal::Place(p))
            }
            GotoTarget::Coord { x, y, heading } => {
                let xv = self.quantity(x, Dimension::Length, "a coordinate");
                let yv = self.quantity(y, Dimension::Length, "a coordinate");
                let h = match heading {
                    Some(q) => Some(self.quantity(q, Dimension::Angle, "a heading")?),
                    None => None,
                };
                let (xv, yv) = (xv?, yv?);
                if self.bundle.is_none() {
                    self.error(
                        x.span.to(y.span),
                        "a coordinate needs a map bundle to be checked against",
                        ADD_MAP_HELP,
                    );
                    return None;
                }
                self.pose_is_usable(x.span.to(y.span), "the point", xv, yv)
                    .then_some(Goal::Pose(PoseSi {
                        x_m: xv,
                        y_m: yv,
                        heading_rad: h,
                    }))
            }
            GotoTarget::Sensor { id, standoff, span } => {
                let standoff_m = match standoff {
                    Some(q) => self.positive(q, Dimension::Length, "a standoff")?,
                    None => DEFAULT_STANDOFF_M,
                };
                let range = self.robot.ble.range_m;
                if standoff_m > range {
                    let s = standoff.as_ref().map_or(*span, |q| q.span);
                    self.error(
                        s,
                        format!("a standoff of {standoff_m} m is beyond BLE range ({range} m)"),
                        format!("stand at most {range} m from the sensor"),
                    );
                    return None;
                }
                match id {
                    None if self.for_each_depth > 0 => Some(Goal::Sensor {
                        id: None,
                        standoff_m,
                    }),
                    None => {
                        self.error(*span, "`goto sensor` needs a sensor here", "inside `for each sensor` it goes to the current one; elsewhere write `goto sensor \"id\"`");
                        None
                    }
                    Some(n) => {
                        let (sid, _, x, y) = self.sensor(n)?;
                        if !self.sensor_is_approachable(x, y, standoff_m) {
                            self.error(n.span, format!("sensor `{sid}` cannot be approached to {standoff_m} m from the start"), "is it walled in, or inside a keepout zone?");
                            return None;
                        }
                        Some(Goal::Sensor {
                            id: Some(sid),
                            standoff_m,
                        })
                    }
                }
            }
        }
    }

    fn save_path(&mut self, t: &ast::Text) -> Option<PathBuf> {
        let base = self.file().parent().unwrap_or(Path::new(".")).to_path_buf();
        let path = match self.workspace.resolve(self.file(), t.span, &base, &t.value) {
            Ok(p) => p,
            Err(d) => {
                self.diags.push(d);
                return None;
            }
        };
        if path.extension().is_none_or(|e| e != "yaml") {
            self.error(
                t.span,
                "a map is saved as a ROS map bundle: the path must end in `.yaml`",
                "e.g. save \"../maps/hall3.yaml\"",
            );
            return None;
        }
        if !path.parent().is_some_and(Path::is_dir) {
            self.error(
                t.span,
                format!("the folder of `{}` does not exist", t.value),
                "create it first",
            );
            return None;
        }
        if path.exists() {
            self.warn(
                t.span,
                format!("`{}` exists; mapping will replace it", t.value),
                "",
            );
        }
        Some(path)
    }
}

/// The standoff the loop body asks for (first `goto sensor`), for the
/// approachability warning.
fn standoff_in(block: &ast::Block) -> f64 {
    block
        .items
        .iter()
        .find_map(|i| match i {
            Item::Step(step) => match &step.kind {
                StepKind::Goto(GotoTarget::Sensor {
                    standoff: Some(q), ..
                }) => q
                    .unit
                    .as_ref()
                    .and_then(|u| Unit::parse(&u.value))
                    .filter(|u| u.dimension == Dimension::Length)
                    .map(|u| q.value * u.to_si),
                _ => None,
            },
            _ => None,
        })
        .unwrap_or(DEFAULT_STANDOFF_M)
}

fn list_profiles(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            e.path()
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
        })
        .collect();
    names.push("nexus-2wd".into());
    names.sort();
    names.dedup();
    names
}
