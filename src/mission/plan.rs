//! The checked plan: what `rover check` proves valid and `rover exec` runs.
//! Every reference is resolved and every quantity is in SI units (m, s, rad,
//! m/s). Only `check.rs` builds it; only the lowering to a behaviour tree
//! reads it.

use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    pub name: String,
    pub source: PathBuf,
    pub map: Option<PathBuf>,
    pub robot: String,
    pub speed_limit_mps: f64,
    pub steps: Vec<PlanStep>,
}

#[derive(Debug, Clone, Serialize)]
pub struct PlanStep {
    /// 1-based line of the step in the mission file.
    pub line: usize,
    /// The step as `rover fmt` writes its first line.
    pub text: String,
    pub action: Action,
    pub on_failure: FailurePolicy,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoseSi {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Action {
    MapRoom {
        max_width_m: f64,
        max_height_m: f64,
        save_to: Option<PathBuf>,
    },
    Localize {
        near: Option<NamedPose>,
        tolerance_m: f64,
    },
    Sweep {
        spacing_m: f64,
        zone: Option<String>,
    },
    Goto {
        goal: Goal,
    },
    Detect {
        spin_rad: f64,
    },
    ReadBle {
        target: BleTarget,
        timeout_s: f64,
    },
    Wait {
        duration_s: f64,
    },
    Log {
        message: String,
    },
    ForEachSensor {
        body: Vec<PlanStep>,
    },
    Repeat {
        times: u32,
        body: Vec<PlanStep>,
    },
    Retry {
        attempts: u32,
        body: Vec<PlanStep>,
    },
    Timeout {
        limit_s: f64,
        body: Vec<PlanStep>,
    },
    Try {
        body: Vec<PlanStep>,
        otherwise: Vec<PlanStep>,
    },
}

#[derive(Debug, Clone, Serialize)]
pub struct NamedPose {
    pub name: String,
    pub pose: PoseSi,
}

#[derive(Debug, Clone, Serialize)]
#[serde(tag = "to", rename_all = "snake_case")]
pub enum Goal {
    Place(NamedPose),
    /// Where the robot was when the mission began.
    Start,
    Pose(PoseSi),
    /// A sensor, approached to `standoff_m`; `id: None` is the sensor of the
    /// enclosing `for each sensor`.
    Sensor {
        id: Option<String>,
        standoff_m: f64,
    },
}

#[derive(Debug, Clone, Serialize)]
#[serde(tag = "of", rename_all = "snake_case")]
pub enum BleTarget {
    /// The sensor of the enclosing `for each sensor`.
    Current,
    Sensor {
        id: String,
        address: String,
    },
    Address {
        address: String,
    },
}

#[derive(Debug, Clone, Default, Serialize)]
#[serde(tag = "policy", rename_all = "snake_case")]
pub enum FailurePolicy {
    /// No policy written: the failure goes to the enclosing step.
    #[default]
    Propagate,
    Retry {
        times: u32,
    },
    Skip,
    Abort,
    ReturnTo(NamedPose),
}

impl Plan {
    /// The module slots this plan's steps use, in slot order. Tracking (the
    /// localizer) runs under every mission that has a map or builds one.
    pub fn slots_used(&self) -> Vec<crate::modules::Slot> {
        use crate::modules::Slot;
        fn walk(steps: &[PlanStep], out: &mut Vec<Slot>) {
            for s in steps {
                let used: &[Slot] = match &s.action {
                    Action::Goto { .. } => &[Slot::Planner, Slot::Follower],
                    Action::Sweep { .. } => &[Slot::Follower, Slot::Detector],
                    Action::Detect { .. } => &[Slot::Detector],
                    Action::MapRoom { .. } => &[Slot::Follower, Slot::Mapper],
                    _ => &[],
                };
                out.extend_from_slice(used);
                if let FailurePolicy::ReturnTo(_) = s.on_failure {
                    out.extend_from_slice(&[Slot::Planner, Slot::Follower]);
                }
                for body in s.action.body() {
                    walk(body, out);
                }
            }
        }
        let mut out = vec![Slot::Localizer];
        walk(&self.steps, &mut out);
        out.sort_unstable();
        out.dedup();
        out
    }
}

impl Plan {
    /// The first step that looks for sensors with the camera (`sweep`,
    /// `detect`): its line and text.
    pub fn first_camera_step(&self) -> Option<(usize, String)> {
        fn walk(steps: &[PlanStep]) -> Option<(usize, String)> {
            steps.iter().find_map(|s| match &s.action {
                Action::Sweep { .. } | Action::Detect { .. } => Some((s.line, s.text.clone())),
                a => a.body().into_iter().find_map(walk),
            })
        }
        walk(&self.steps)
    }

    /// Whether any step reads a BLE sensor.
    pub fn reads_ble(&self) -> bool {
        fn walk(steps: &[PlanStep]) -> bool {
            steps.iter().any(|s| {
                matches!(s.action, Action::ReadBle { .. }) || s.action.body().into_iter().any(walk)
            })
        }
        walk(&self.steps)
    }
}

impl Action {
    pub fn body(&self) -> Vec<&[PlanStep]> {
        match self {
            Action::ForEachSensor { body }
            | Action::Repeat { body, .. }
            | Action::Retry { body, .. }
            | Action::Timeout { body, .. } => vec![body],
            Action::Try { body, otherwise } => vec![body, otherwise],
            _ => vec![],
        }
    }

    /// [`Action::body`], to change.
    pub fn body_mut(&mut self) -> Vec<&mut Vec<PlanStep>> {
        match self {
            Action::ForEachSensor { body }
            | Action::Repeat { body, .. }
            | Action::Retry { body, .. }
            | Action::Timeout { body, .. } => vec![body],
            Action::Try { body, otherwise } => vec![body, otherwise],
            _ => vec![],
        }
    }
}
