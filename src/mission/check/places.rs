//! What the mission looks up in the map bundle: places and sensors by name,
//! `goto` targets (checked to be usable), and where a mapped room is saved.

use super::{ADD_MAP_HELP, Checker, DEFAULT_STANDOFF_M};
use crate::diagnostic::did_you_mean;
use crate::mission::ast::{self, GotoTarget};
use crate::mission::plan::{Goal, NamedPose, PoseSi};
use crate::places::places_path;
use crate::units::Dimension;
use std::path::{Path, PathBuf};

impl Checker<'_> {
    pub(super) fn place(&mut self, name: &ast::Name) -> Option<NamedPose> {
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

    pub(super) fn sensor(&mut self, id: &ast::Name) -> Option<(String, String, f64, f64)> {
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

    pub(super) fn goal(&mut self, target: &GotoTarget) -> Option<Goal> {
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

    pub(super) fn save_path(&mut self, t: &ast::Text) -> Option<PathBuf> {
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
