//! A run folder read back: `report.json` (required) and what `trace.jsonl`
//! holds for pictures and plots (poses, routes, obstacles, step times).
//! A trace line that does not parse is skipped: a run killed mid-write
//! leaves a torn last line, and the rest is still worth showing.

use crate::exec::record::Report;
use crate::exit::Outcome;
use std::collections::BTreeMap;
use std::io::BufRead as _;
use std::path::{Path, PathBuf};

/// One `pose` event.
#[derive(Debug, Clone, Copy)]
pub struct PoseSample {
    pub t_s: f64,
    pub estimated_m: (f64, f64),
    /// Ground truth: the simulator only.
    pub true_m: Option<(f64, f64)>,
    pub cross_track_error_m: f64,
}

impl PoseSample {
    /// Between the true and the estimated position, where there is a truth.
    pub fn position_error_m(&self) -> Option<f64> {
        self.true_m.map(|(x, y)| {
            let (ex, ey) = self.estimated_m;
            ((x - ex).powi(2) + (y - ey).powi(2)).sqrt()
        })
    }
}

/// When a step first started and last ended, in robot time.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepTimes {
    pub started_s: Option<f64>,
    pub ended_s: Option<f64>,
}

pub struct RunFolder {
    pub path: PathBuf,
    pub report: Report,
    pub poses: Vec<PoseSample>,
    /// Each `route` event's points: what the run planned as it drove.
    pub routes_m: Vec<Vec<(f64, f64)>>,
    /// Cells the camera's obstacle layer marked.
    pub obstacles_m: Vec<(f64, f64)>,
    /// Where the bumper fired.
    pub bumps_m: Vec<(f64, f64)>,
    /// By step id (`2.1`).
    pub step_times: BTreeMap<String, StepTimes>,
    /// The run's id in the readings store, from its checkpoint.
    pub store_run_id: Option<String>,
}

impl RunFolder {
    /// Read `dir`; the error names the file and says what is wrong, with
    /// the exit code: 2 for a missing or unreadable file, 1 for a report
    /// that is not one.
    pub fn load(dir: &Path) -> Result<RunFolder, (Outcome, String)> {
        let report_path = dir.join("report.json");
        if !dir.is_dir() {
            let msg = format!("{}: not a run folder (no such folder)", dir.display());
            return Err((Outcome::IoError, msg));
        }
        let text = std::fs::read_to_string(&report_path).map_err(|e| {
            let msg = format!(
                "{}: {}; is {} a run folder (`rover exec` leaves runs/<timestamp>-<mission>/)?",
                report_path.display(),
                crate::yaml::io_reason(&e),
                dir.display()
            );
            (Outcome::IoError, msg)
        })?;
        let report: Report = serde_json::from_str(&text).map_err(|e| {
            let msg = format!("{}: not a run report: {e}", report_path.display());
            (Outcome::Invalid, msg)
        })?;
        let store_run_id = std::fs::read_to_string(dir.join("checkpoint.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v.get("run_id")?.as_str().map(str::to_string));
        let mut run = RunFolder {
            path: dir.to_path_buf(),
            report,
            poses: Vec::new(),
            routes_m: Vec::new(),
            obstacles_m: Vec::new(),
            bumps_m: Vec::new(),
            step_times: BTreeMap::new(),
            store_run_id,
        };
        // A run that stopped before the robot moved has no trace.
        if let Ok(file) = std::fs::File::open(dir.join("trace.jsonl")) {
            for line in std::io::BufReader::new(file).lines() {
                let Ok(line) = line else { break };
                if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) {
                    run.take(&v);
                }
            }
        }
        Ok(run)
    }

    fn take(&mut self, v: &serde_json::Value) {
        let t = v.get("t").and_then(|t| t.as_f64()).unwrap_or(0.0);
        match v.get("event").and_then(|e| e.as_str()) {
            Some("pose") => {
                let Some(estimated_m) = v.get("estimated").and_then(xy) else {
                    return;
                };
                self.poses.push(PoseSample {
                    t_s: t,
                    estimated_m,
                    true_m: v.get("true").and_then(xy),
                    cross_track_error_m: v
                        .get("cross_track_error_m")
                        .and_then(|e| e.as_f64())
                        .unwrap_or(0.0),
                });
            }
            Some("route") => {
                if let Some(p) = v.get("points_m").and_then(points) {
                    self.routes_m.push(p);
                }
            }
            Some("camera_obstacle") => {
                if let Some(p) = v.get("cells_m").and_then(points) {
                    self.obstacles_m.extend(p);
                }
            }
            Some("bump") => {
                if let Some(p) = xy(v) {
                    self.bumps_m.push(p);
                }
            }
            Some("status") => {
                // Step nodes are named `[ID] text`.
                let Some(id) = v
                    .get("name")
                    .and_then(|n| n.as_str())
                    .and_then(|n| n.strip_prefix('['))
                    .and_then(|n| n.split_once(']'))
                    .map(|(id, _)| id.to_string())
                else {
                    return;
                };
                let e = self.step_times.entry(id).or_default();
                if v.get("to").and_then(|s| s.as_str()) == Some("running") {
                    e.started_s.get_or_insert(t);
                } else {
                    e.started_s.get_or_insert(t);
                    e.ended_s = Some(t);
                }
            }
            _ => {}
        }
    }
}

/// `{"x_m": .., "y_m": ..}` as a point.
fn xy(v: &serde_json::Value) -> Option<(f64, f64)> {
    Some((v.get("x_m")?.as_f64()?, v.get("y_m")?.as_f64()?))
}

/// `[[x, y], ..]` as points.
fn points(v: &serde_json::Value) -> Option<Vec<(f64, f64)>> {
    v.as_array()?
        .iter()
        .map(|p| Some((p.get(0)?.as_f64()?, p.get(1)?.as_f64()?)))
        .collect()
}
