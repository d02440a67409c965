//! Distance and duration estimates for a checked plan: what `rover check`
//! prints on success. Goto legs use grid A* over the inflated map; the other
//! actions use simple models, named in each row's note, until their real
//! modules land.

use super::check::Checked;
use super::plan::*;
use crate::plan::grid_astar;
use serde::Serialize;

/// Typical time to connect to a BLE sensor and read its data. Not in the seed.
pub const TYPICAL_BLE_READ_S: f64 = 5.0;
/// Time for the particle filter to settle after its spin. Not in the seed.
pub const LOCALIZE_SETTLE_S: f64 = 2.0;

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub mission: String,
    pub file: String,
    pub map: Option<String>,
    pub robot: String,
    pub speed_limit_mps: f64,
    pub steps: Vec<Row>,
    pub total_distance_m: f64,
    pub total_duration_s: f64,
    pub known_sensors: usize,
    /// The module each slot the plan uses runs, from the robot profile.
    pub modules: Vec<ModuleUse>,
    /// How often the camera's obstacle layer takes a frame while the robot drives.
    pub camera_obstacle_rate_hz: f64,
    /// How often the detector takes a frame in a step that looks.
    pub camera_detect_rate_hz: f64,
    /// The planned legs (goto paths and sweep paths) in metres, in order:
    /// what `rover check --png` and `rover render` draw.
    #[serde(skip)]
    pub route_m: Vec<Vec<(f64, f64)>>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ModuleUse {
    pub slot: crate::modules::Slot,
    pub module: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub depth: usize,
    pub line: usize,
    pub text: String,
    pub distance_m: f64,
    pub duration_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// The step runs the camera and the detector module.
    pub uses_camera: bool,
}

struct Estimator<'c> {
    checked: &'c Checked,
    speed_mps: f64,
    turn_rate_rad_s: f64,
    x: f64,
    y: f64,
    sensor: Option<(String, f64, f64)>,
    rows: Vec<Row>,
    route_m: Vec<Vec<(f64, f64)>>,
}

#[derive(Clone, Copy, Default)]
struct Cost {
    distance_m: f64,
    duration_s: f64,
}

pub fn summarize(checked: &Checked) -> Summary {
    let plan = &checked.plan;
    let (x, y) = checked
        .bundle
        .as_ref()
        .and_then(|b| b.start.as_ref())
        .map_or((0.0, 0.0), |(_, p)| (p.x_m, p.y_m));
    let mut e = Estimator {
        checked,
        speed_mps: plan.speed_limit_mps,
        turn_rate_rad_s: checked.robot.estimate_turn_rate_deg_s.to_radians(),
        x,
        y,
        sensor: None,
        rows: Vec::new(),
        route_m: Vec::new(),
    };
    let total = e.steps(&plan.steps, 0);
    Summary {
        mission: plan.name.clone(),
        file: plan.source.display().to_string(),
        map: plan.map.as_ref().map(|p| relative_to_cwd(p)),
        robot: plan.robot.clone(),
        speed_limit_mps: plan.speed_limit_mps,
        steps: e.rows,
        total_distance_m: total.distance_m,
        total_duration_s: total.duration_s,
        known_sensors: checked
            .bundle
            .as_ref()
            .map_or(0, |b| b.places.sensors.len()),
        camera_obstacle_rate_hz: checked.robot.camera.obstacle_rate_hz,
        camera_detect_rate_hz: checked.robot.camera.detect_rate_hz,
        route_m: e.route_m,
        modules: {
            let set = checked.robot.module_set();
            plan.slots_used()
                .into_iter()
                .map(|slot| ModuleUse {
                    slot,
                    module: set.name(slot),
                })
                .collect()
        },
    }
}

impl Estimator<'_> {
    fn steps(&mut self, steps: &[PlanStep], depth: usize) -> Cost {
        let mut total = Cost::default();
        for s in steps {
            let c = self.step(s, depth);
            total.distance_m += c.distance_m;
            total.duration_s += c.duration_s;
        }
        total
    }

    fn row(&mut self, step: &PlanStep, depth: usize, note: Option<String>) -> usize {
        self.rows.push(Row {
            depth,
            line: step.line,
            text: step.text.clone(),
            distance_m: 0.0,
            duration_s: 0.0,
            note,
            uses_camera: matches!(step.action, Action::Sweep { .. } | Action::Detect { .. })
                && self.checked.robot.module_set().detector != crate::modules::DetectorKind::None,
        });
        self.rows.len() - 1
    }

    fn step(&mut self, step: &PlanStep, depth: usize) -> Cost {
        let at = self.row(step, depth, None);
        let (cost, note) = match &step.action {
            Action::ForEachSensor { body } => {
                let sensors: Vec<(String, f64, f64)> = self
                    .checked
                    .bundle
                    .as_ref()
                    .map(|b| {
                        b.places
                            .sensors
                            .iter()
                            .map(|s| (s.id.clone(), s.x_m, s.y_m))
                            .collect()
                    })
                    .unwrap_or_default();
                let mut total = Cost::default();
                for s in &sensors {
                    self.sensor = Some(s.clone());
                    let first_row = self.rows.len();
                    let c = self.steps(body, depth + 1);
                    if let Some(r) = self.rows.get_mut(first_row) {
                        r.note.get_or_insert_with(|| format!("sensor {}", s.0));
                    }
                    total = add(total, c);
                }
                self.sensor = None;
                (
                    total,
                    Some(format!(
                        "{} known sensors, plus any detected",
                        sensors.len()
                    )),
                )
            }
            Action::Repeat { times, body } => {
                let first = self.steps(body, depth + 1);
                let rows = self.rows.len();
                let again = if *times > 1 {
                    self.steps(body, depth + 1)
                } else {
                    Cost::default()
                };
                self.rows.truncate(rows); // show the body once
                let n = f64::from(times.saturating_sub(1));
                (
                    add(
                        first,
                        Cost {
                            distance_m: again.distance_m * n,
                            duration_s: again.duration_s * n,
                        },
                    ),
                    Some(format!("{times} times")),
                )
            }
            Action::Retry { body, .. } => (
                self.steps(body, depth + 1),
                Some("if the first attempt succeeds".into()),
            ),
            Action::Timeout { limit_s, body } => {
                let c = self.steps(body, depth + 1);
                (
                    Cost {
                        duration_s: c.duration_s.min(*limit_s),
                        ..c
                    },
                    None,
                )
            }
            Action::Try { body, otherwise } => {
                let c = self.steps(body, depth + 1);
                let (x, y, rows, legs) = (self.x, self.y, self.rows.len(), self.route_m.len());
                self.steps(otherwise, depth + 1);
                self.rows.truncate(rows);
                self.route_m.truncate(legs);
                (self.x, self.y) = (x, y);
                (c, Some("if the try block succeeds".into()))
            }
            Action::Goto { goal } => self.goto(goal),
            Action::Localize { .. } => {
                let t = std::f64::consts::TAU / self.turn_rate_rad_s + LOCALIZE_SETTLE_S;
                (
                    Cost {
                        distance_m: 0.0,
                        duration_s: t,
                    },
                    Some("one spin".into()),
                )
            }
            Action::Detect { spin_rad } => (
                Cost {
                    distance_m: 0.0,
                    duration_s: spin_rad / self.turn_rate_rad_s,
                },
                None,
            ),
            Action::Sweep { spacing_m, zone } => self.sweep(*spacing_m, zone.as_deref()),
            Action::MapRoom {
                max_width_m,
                max_height_m,
                ..
            } => {
                // Frontier exploration sees a band twice the reliable lidar range wide.
                let band = 2.0 * self.checked.robot.lidar.reliable_range_m;
                let d = max_width_m * max_height_m / band + max_width_m.max(*max_height_m);
                (
                    Cost {
                        distance_m: d,
                        duration_s: d / self.speed_mps,
                    },
                    Some("rough: area / lidar band".into()),
                )
            }
            Action::ReadBle { timeout_s, .. } => (
                Cost {
                    distance_m: 0.0,
                    duration_s: TYPICAL_BLE_READ_S.min(*timeout_s),
                },
                None,
            ),
            Action::Wait { duration_s } => (
                Cost {
                    distance_m: 0.0,
                    duration_s: *duration_s,
                },
                None,
            ),
            Action::Log { .. } => (Cost::default(), None),
        };
        let r = &mut self.rows[at];
        r.distance_m = cost.distance_m;
        r.duration_s = cost.duration_s;
        if r.note.is_none() {
            r.note = note;
        }
        cost
    }

    fn goto(&mut self, goal: &Goal) -> (Cost, Option<String>) {
        let target = match goal {
            Goal::Place(p) => Some((p.pose.x_m, p.pose.y_m)),
            Goal::Pose(p) => Some((p.x_m, p.y_m)),
            Goal::Start => self
                .checked
                .bundle
                .as_ref()
                .and_then(|b| b.start.as_ref())
                .map(|(_, p)| (p.x_m, p.y_m)),
            Goal::Sensor { id, standoff_m } => {
                let sensor = match id {
                    Some(id) => self
                        .checked
                        .bundle
                        .as_ref()
                        .and_then(|b| b.places.sensor(id))
                        .map(|s| (s.x_m, s.y_m)),
                    None => self.sensor.as_ref().map(|s| (s.1, s.2)),
                };
                sensor.and_then(|(sx, sy)| {
                    self.checked.bundle.as_ref()?.approach_point(
                        sx,
                        sy,
                        *standoff_m,
                        (self.x, self.y),
                    )
                })
            }
        };
        let Some((tx, ty)) = target else {
            return (
                Cost::default(),
                Some("no estimate: target unknown until run time".into()),
            );
        };
        let d = self.path_length(tx, ty);
        (self.x, self.y) = (tx, ty);
        match d {
            Some(d) => (
                Cost {
                    distance_m: d,
                    duration_s: d / self.speed_mps,
                },
                None,
            ),
            None => (Cost::default(), Some("no path on the map".into())),
        }
    }

    fn path_length(&mut self, tx: f64, ty: f64) -> Option<f64> {
        let checked = self.checked;
        let Some(b) = &checked.bundle else {
            self.route_m.push(vec![(self.x, self.y), (tx, ty)]);
            return Some(((tx - self.x).powi(2) + (ty - self.y).powi(2)).sqrt());
        };
        let g = &b.map.grid;
        let from = g.world_to_cell(self.x, self.y)?;
        let to = g.world_to_cell(tx, ty)?;
        // The route planner where there is room for its margin, else the
        // grid search on the bare footprint (a tight dock, a door).
        let (cells, length_cells) = match b.planner().plan(from, to) {
            Ok(p) => (p.turns, p.length_cells),
            Err(_) => grid_astar(&b.traversable, from, to).map(|p| (p.cells, p.length_cells))?,
        };
        let mut leg: Vec<(f64, f64)> = cells
            .iter()
            .map(|&(cx, cy)| g.cell_to_world(cx, cy))
            .collect();
        // The ends are the points themselves, not their cells' centres.
        leg.insert(0, (self.x, self.y));
        leg.push((tx, ty));
        self.route_m.push(leg);
        Some(length_cells * g.resolution_m)
    }

    /// The coverage path `sweep` drives (the same planner and margin as the
    /// executor), plus the time its turns take on the spot.
    fn sweep(&mut self, spacing_m: f64, zone: Option<&str>) -> (Cost, Option<String>) {
        let Some(b) = &self.checked.bundle else {
            return (Cost::default(), Some("no estimate without a map".into()));
        };
        let zone = zone.and_then(|z| b.places.zones.get(z));
        let params = crate::plan::coverage::CoverageParams {
            start_m: Some((self.x, self.y)),
            ..crate::plan::coverage::CoverageParams::new(spacing_m)
        };
        let traversable = &b.planner().traversable;
        let coverage =
            match crate::plan::coverage::plan_coverage(&b.map.grid, traversable, zone, &params) {
                Ok(c) => c,
                Err(e) => return (Cost::default(), Some(format!("no sweep path: {e}"))),
            };
        let p = &coverage.points_m;
        let turns: Vec<f64> = p
            .windows(3)
            .map(|w| {
                let h0 = (w[1].1 - w[0].1).atan2(w[1].0 - w[0].0);
                let h1 = (w[2].1 - w[1].1).atan2(w[2].0 - w[1].0);
                crate::localize::odometry::wrap_angle(h1 - h0).abs()
            })
            .collect();
        let turn_rad: f64 = turns.iter().sum();
        let corners = turns.iter().filter(|&&t| t > SHARP_CORNER_RAD).count();
        if let Some(&(x, y)) = p.last() {
            (self.x, self.y) = (x, y);
        }
        self.route_m.push(p.clone());
        let d = coverage.length_m;
        (
            Cost {
                distance_m: d,
                duration_s: d / self.speed_mps
                    + turn_rad / self.turn_rate_rad_s
                    + corners as f64 * SHARP_CORNER_S,
            },
            Some(format!(
                "{:.0} % of the floor",
                100.0 * coverage.area.region_fraction()
            )),
        )
    }
}

/// The follower slows into every turn sharper than this (its default
/// `corner_angle_deg`).
const SHARP_CORNER_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// What slowing into and out of a sharp corner costs: measured, not derived
/// (`missions/hall-sweep.mis` in the simulator: 46 corners took ~120 s more
/// than distance and turn time say).
const SHARP_CORNER_S: f64 = 2.5;

fn add(a: Cost, b: Cost) -> Cost {
    Cost {
        distance_m: a.distance_m + b.distance_m,
        duration_s: a.duration_s + b.duration_s,
    }
}

/// A path as the user would type it from here, when it lies below the current folder.
fn relative_to_cwd(p: &std::path::Path) -> String {
    std::env::current_dir()
        .ok()
        .and_then(|cwd| p.strip_prefix(cwd).ok().map(|r| r.display().to_string()))
        .unwrap_or_else(|| p.display().to_string())
}
