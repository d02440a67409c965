//! A teach session: its marks and the path driven, in the form the
//! recovery file (`NAME.teach.json`) stores after every mark, so an
//! interrupted session loses nothing marked.

use crate::robot::Pose2;
use serde::{Deserialize, Serialize};

/// The recovery file's format version.
pub const SESSION_VERSION: u32 = 1;
/// The taught path keeps a pose every this far or this much turn: fine
/// enough to replay bends, small for a long round (rover's choice).
pub const PATH_STEP_M: f64 = 0.05;
pub const PATH_STEP_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Session {
    pub version: u32,
    /// The mission's name (`mission "NAME"`).
    pub name: String,
    /// The map bundle's .yaml, as given to `rover teach`.
    pub map: String,
    /// The mission file the session writes.
    pub out: String,
    pub started_utc: String,
    /// What was driven: `simulator WORLD (seed N)` or the robot's ports.
    pub robot: String,
    pub marks: Vec<Mark>,
    pub path: Vec<PathPoint>,
    /// Set when the session ended by quitting (the mission was written).
    #[serde(default)]
    pub finished: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mark {
    /// Seconds since the session began (the robot's clock).
    pub t_s: f64,
    pub utc: String,
    /// The estimate when the mark was taken.
    pub pose: Pose2,
    #[serde(flatten)]
    pub kind: MarkKind,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MarkKind {
    Waypoint,
    /// A named place; `added` once it is in the places file.
    Place {
        name: String,
        added: bool,
    },
    /// Read a sensor here; `why` says how it was chosen.
    Read {
        target: ReadTarget,
        why: String,
    },
    Wait {
        seconds: f64,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReadTarget {
    Sensor(String),
    Address(String),
}

/// One pose of the taught path: the estimate, and the truth where there
/// is one (the simulator), for scoring a replay.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathPoint {
    pub t_s: f64,
    pub pose: Pose2,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_pose: Option<Pose2>,
}

impl Session {
    pub fn new(name: &str, map: &str, out: &str, started_utc: &str, robot: &str) -> Session {
        Session {
            version: SESSION_VERSION,
            name: name.to_string(),
            map: map.to_string(),
            out: out.to_string(),
            started_utc: started_utc.to_string(),
            robot: robot.to_string(),
            marks: Vec::new(),
            path: Vec::new(),
            finished: false,
        }
    }

    /// Keep `point` on the path if it moved or turned enough since the
    /// last one kept; the first always. Whether it was kept.
    pub fn record(&mut self, point: PathPoint) -> bool {
        let keep = self.path.last().is_none_or(|last| {
            let moved = (point.pose.x_m - last.pose.x_m).hypot(point.pose.y_m - last.pose.y_m);
            let turned =
                crate::localize::odometry::wrap_angle(point.pose.theta_rad - last.pose.theta_rad);
            moved >= PATH_STEP_M || turned.abs() >= PATH_STEP_RAD
        });
        if keep {
            self.path.push(point);
        }
        keep
    }

    /// A mark at the present pose. The path gets that pose too, so the
    /// writer finds each mark's place on it.
    pub fn mark(
        &mut self,
        t_s: f64,
        utc: &str,
        pose: Pose2,
        true_pose: Option<Pose2>,
        kind: MarkKind,
    ) {
        if self.path.last().is_none_or(|p| p.pose != pose) {
            self.path.push(PathPoint {
                t_s,
                pose,
                true_pose,
            });
        }
        self.marks.push(Mark {
            t_s,
            utc: utc.to_string(),
            pose,
            kind,
        });
    }

    /// The recovery file's text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// A recovery file read back; `Err` says what is wrong with it.
    pub fn from_json(text: &str) -> Result<Session, String> {
        let s: Session = serde_json::from_str(text)
            .map_err(|e| format!("line {}, column {}: {e}", e.line(), e.column()))?;
        if s.version != SESSION_VERSION {
            return Err(format!(
                "version {} of the teach file; this rover reads version {SESSION_VERSION}",
                s.version
            ));
        }
        let finite = |p: &Pose2| p.x_m.is_finite() && p.y_m.is_finite() && p.theta_rad.is_finite();
        if let Some(i) = s
            .marks
            .iter()
            .position(|m| !finite(&m.pose) || !m.t_s.is_finite())
        {
            return Err(format!("mark {} has a pose that is not a number", i + 1));
        }
        if let Some(i) = s.path.iter().position(|p| !finite(&p.pose)) {
            return Err(format!(
                "path point {} has a pose that is not a number",
                i + 1
            ));
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_path_keeps_a_pose_per_step_moved_or_turned() {
        let mut s = Session::new("t", "m.yaml", "t.mis", "now", "sim");
        let at = |x, th| PathPoint {
            t_s: 0.0,
            pose: Pose2::new(x, 0.0, th),
            true_pose: None,
        };
        assert!(s.record(at(0.0, 0.0)));
        assert!(!s.record(at(0.02, 0.0)));
        assert!(s.record(at(0.06, 0.0)));
        assert!(!s.record(at(0.06, 0.05)));
        assert!(s.record(at(0.06, 0.1)));
        assert_eq!(s.path.len(), 3);
    }

    #[test]
    fn a_session_survives_its_recovery_file() {
        let mut s = Session::new(
            "round",
            "maps/plant.yaml",
            "missions/round.mis",
            "now",
            "sim",
        );
        s.mark(
            1.5,
            "u",
            Pose2::new(1.0, 2.0, 0.5),
            None,
            MarkKind::Place {
                name: "bench".into(),
                added: true,
            },
        );
        s.mark(
            2.5,
            "u",
            Pose2::new(1.5, 2.0, 0.5),
            Some(Pose2::new(1.5, 2.01, 0.5)),
            MarkKind::Read {
                target: ReadTarget::Address("C4:7C:8D:6A:12:01".into()),
                why: "strongest".into(),
            },
        );
        s.mark(
            3.0,
            "u",
            Pose2::new(1.5, 2.0, 0.5),
            None,
            MarkKind::Wait { seconds: 10.0 },
        );
        assert_eq!(Session::from_json(&s.to_json()).unwrap(), s);
    }

    #[test]
    fn a_broken_recovery_file_says_where() {
        let e = Session::from_json("{\n  \"version\": 1,\n  \"name\": 3\n}").unwrap_err();
        assert!(e.starts_with("line 3"), "{e}");
        let mut s = Session::new("r", "m", "o", "now", "sim");
        s.version = 9;
        assert!(
            Session::from_json(&s.to_json())
                .unwrap_err()
                .contains("version 9")
        );
    }
}
