//! Blocks, steps and their actions: each step's action and failure policy
//! become a `PlanStep`; settings inside a block are errors.

use super::{
    ADD_MAP_HELP, Checker, DEFAULT_BLE_TIMEOUT_S, DEFAULT_LOCALIZE_TOLERANCE_M,
    DEFAULT_ROOM_SIZE_M, DEFAULT_STANDOFF_M, DEFAULT_SWEEP_SPACING_M, MAX_ROOM_SIZE_M,
};
use crate::diagnostic::did_you_mean;
use crate::mission::ast::{self, BleTarget as AstBle, GotoTarget, Item, PolicyKind, StepKind};
use crate::mission::fmt::step_headline;
use crate::mission::plan::{Action, BleTarget, FailurePolicy, PlanStep};
use crate::units::{Dimension, Unit};

impl Checker<'_> {
    pub(super) fn block(&mut self, items: &[Item]) -> Vec<PlanStep> {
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
                if near.is_none()
                    && self.robot.module_set().localizer == crate::modules::LocalizerKind::ScanMatch
                {
                    self.error(
                        step.span,
                        format!(
                            "robot `{}` localizes with `scan-match`, which only tracks: it cannot find the robot without `near`",
                            self.robot.name
                        ),
                        "write `localize near \"PLACE\"`, or choose `localizer: particle-filter` under `modules:` in the robot profile",
                    );
                }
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
                if self.robot.module_set().detector == crate::modules::DetectorKind::None {
                    self.error(
                        step.span,
                        format!(
                            "robot `{}` has no sensor detector (`detector: none`), so `detect` would find nothing",
                            self.robot.name
                        ),
                        "choose `detector: mobilenet` (or `hsv`) under `modules:` in the robot profile",
                    );
                }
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
