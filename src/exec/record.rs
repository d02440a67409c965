//! What a run leaves behind, in `runs/<timestamp>-<mission>/`:
//! `report.json` (the outcome), `checkpoint.json` (where to resume) and
//! `trace.jsonl` (every node status change, and the true and estimated
//! poses). Files that are replaced are written beside and renamed, so an
//! interrupted write never leaves half a report.

use crate::robot::{BleReading, Pose2};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepStatus {
    NotStarted,
    Running,
    Done,
    Skipped,
    Failed,
    /// It was running when the run stopped (Ctrl-C, an abort, a fault) or
    /// when a decorator halted it; a resume runs it again.
    Interrupted,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StepRecord {
    /// `3` for the third top-level step, `3.1` for the first step inside it.
    pub id: String,
    pub line: usize,
    pub text: String,
    pub status: StepStatus,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// How often the step ran (loops, retries).
    pub runs: u32,
    /// What an interrupted step had done in its last run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub progress: Option<StepProgress>,
    /// When its last run started (robot time) and the odometry distance
    /// then: what `progress` is measured from. Not saved.
    #[serde(skip)]
    pub started_at: Option<(f64, f64)>,
}

/// How far an interrupted step got.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepProgress {
    pub distance_m: f64,
    pub time_s: f64,
}

impl StepRecord {
    /// A running step stops here: `now_s` robot time, `odometry_m` the
    /// odometry's distance. Other statuses are left as they are.
    /// Returns whether it was running.
    pub fn interrupt(&mut self, now_s: f64, odometry_m: f64) -> bool {
        if self.status != StepStatus::Running {
            return false;
        }
        self.status = StepStatus::Interrupted;
        self.progress = self.started_at.map(|(t, d)| StepProgress {
            distance_m: (odometry_m - d).max(0.0),
            time_s: (now_s - t).max(0.0),
        });
        true
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Succeeded,
    Failed,
    Aborted,
    Interrupted,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Reading {
    pub sensor: Option<String>,
    pub sim_time_s: f64,
    #[serde(flatten)]
    pub reading: BleReading,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    pub mission: String,
    pub mission_file: String,
    pub outcome: Outcome,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    pub steps: Vec<StepRecord>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub distance_m: f64,
    /// Against the true pose where the robot has ground truth (the
    /// simulator), else against the estimate.
    pub max_cross_track_error_m: f64,
    /// The largest distance between the true and the estimated position,
    /// where there is ground truth.
    pub max_position_error_m: Option<f64>,
    pub readings: Vec<Reading>,
    /// The mission's `log` lines and what actions report (a sweep's summary).
    pub log: Vec<String>,
    /// What each `map room` built, and how it matches the truth.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mapped: Vec<super::explore::MappedRoom>,
    pub collisions: u32,
    pub resumed_from: Option<String>,
    /// The module that filled each slot.
    #[serde(default)]
    pub modules: crate::modules::ModuleSet,
    /// Sensors the camera found that the bundle does not place.
    #[serde(default)]
    pub sensors_detected: Vec<super::looking::DetectedSensor>,
    /// Known sensors the camera saw, and where it placed them.
    #[serde(default)]
    pub sensors_confirmed: Vec<ConfirmedSensor>,
    /// What the camera's obstacle layer saw.
    #[serde(default)]
    pub floor_camera: super::floor::FloorCameraStats,
    /// Device link quality (hardware runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub links: Option<serde_json::Value>,
}

/// A known sensor the camera saw: its place in the bundle and the camera's estimate.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ConfirmedSensor {
    pub id: String,
    pub x_m: f64,
    pub y_m: f64,
    pub sigma_m: f64,
    pub sightings: u32,
    /// Between the camera's estimate and the places file's position.
    pub offset_m: f64,
}

/// Enough to continue a run from its first unfinished top-level step.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub mission_file: String,
    /// A hash of the mission text: resuming a changed mission is refused.
    pub mission_hash: u64,
    /// Top-level steps that finished (done or skipped), by index.
    pub finished_steps: Vec<usize>,
    /// Sensors a `for each sensor` already handled, per top-level step index.
    pub visited_sensors: Vec<(usize, Vec<String>)>,
    pub sim_time_s: f64,
    pub estimated_pose: Pose2,
    pub true_pose: Option<Pose2>,
    pub distance_m: f64,
    pub max_cross_track_error_m: f64,
    pub readings: Vec<Reading>,
    pub collisions: u32,
    /// What the camera found before the checkpoint.
    #[serde(default)]
    pub sensors_detected: Vec<super::looking::DetectedSensor>,
    /// The run's id in the readings store; a resumed run keeps it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
}

/// A reading the readings store holds for this run: what
/// [`Checkpoint::absorb`] needs to count it on resume.
pub struct KeptReading {
    pub seq: u64,
    /// The step that read it (`2.2`).
    pub step_id: Option<String>,
    /// The `for each sensor` entry it was read for.
    pub loop_sensor: Option<String>,
    pub reading: Reading,
}

impl Checkpoint {
    /// Take in the readings stored after this checkpoint was written (the
    /// run was killed between a reading and the next checkpoint), so the
    /// resumed run neither reads those sensors again nor numbers a new
    /// reading like a stored one: a reading's `for each sensor` entry counts
    /// as visited, and a top-level `read ble` step as finished. The store
    /// commits each reading before the run counts it, so its readings of a
    /// run extend the checkpoint's. Returns how many were taken in.
    pub fn absorb(&mut self, mut kept: Vec<KeptReading>) -> usize {
        kept.sort_by_key(|k| k.seq);
        let mut taken = 0;
        for k in kept {
            let next = self.readings.len() as u64;
            if k.seq < next {
                continue;
            }
            if k.seq > next {
                // A gap: a store that missed readings; numbering goes on from it.
                break;
            }
            self.readings.push(k.reading);
            taken += 1;
            let Some(step) = k.step_id else { continue };
            let Some(top) = step
                .split('.')
                .next()
                .and_then(|s| s.parse::<usize>().ok())
                .and_then(|n| n.checked_sub(1))
            else {
                continue;
            };
            if step.contains('.') {
                let Some(sensor) = k.loop_sensor else {
                    continue;
                };
                match self.visited_sensors.iter_mut().find(|(i, _)| *i == top) {
                    Some((_, v)) if v.contains(&sensor) => {}
                    Some((_, v)) => v.push(sensor),
                    None => self.visited_sensors.push((top, vec![sensor])),
                }
            } else if !self.finished_steps.contains(&top) {
                self.finished_steps.push(top);
            }
        }
        taken
    }
}

pub struct RunDir {
    pub path: PathBuf,
    /// Opened at the first event: a run that stops before the robot moves
    /// (a module that cannot start) leaves only its report.
    trace: Option<BufWriter<File>>,
}

impl RunDir {
    /// A new folder `<parent>/<timestamp>-<mission>`; a suffix keeps it unique.
    pub fn create(parent: &Path, mission_stem: &str) -> std::io::Result<RunDir> {
        std::fs::create_dir_all(parent)?;
        let stamp = timestamp();
        let stem: String = mission_stem
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let mut path = parent.join(format!("{stamp}-{stem}"));
        let mut n = 1;
        while path.exists() {
            n += 1;
            path = parent.join(format!("{stamp}-{stem}-{n}"));
        }
        std::fs::create_dir(&path)?;
        RunDir::open(path)
    }

    /// An existing run folder (for `--resume`): the trace is appended to.
    pub fn open(path: PathBuf) -> std::io::Result<RunDir> {
        if !path.is_dir() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("{} is not a folder", path.display()),
            ));
        }
        Ok(RunDir { path, trace: None })
    }

    pub fn trace(&mut self, event: &serde_json::Value) {
        if self.trace.is_none() {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(self.path.join("trace.jsonl"));
            // A trace lost to a full disk must not stop the robot; the
            // report says whether the run finished.
            self.trace = file.ok().map(BufWriter::new);
        }
        if let Some(w) = self.trace.as_mut() {
            let _ = serde_json::to_writer(&mut *w, event);
            let _ = w.write_all(b"\n");
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.trace.as_mut().map_or(Ok(()), Write::flush)
    }

    pub fn write_report(&mut self, report: &Report) -> std::io::Result<()> {
        self.flush()?;
        write_json(&self.path.join("report.json"), report)
    }

    pub fn write_checkpoint(&mut self, checkpoint: &Checkpoint) -> std::io::Result<()> {
        self.flush()?;
        write_json(&self.path.join("checkpoint.json"), checkpoint)
    }

    pub fn read_checkpoint(path: &Path) -> Result<Checkpoint, String> {
        let file = path.join("checkpoint.json");
        let text = std::fs::read_to_string(&file)
            .map_err(|e| format!("{}: {}", file.display(), crate::yaml::io_reason(&e)))?;
        serde_json::from_str(&text).map_err(|e| {
            format!(
                "{}:{}:{}: not a rover checkpoint: {e}",
                file.display(),
                e.line(),
                e.column()
            )
        })
    }
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    crate::files::write_atomically(path, format!("{text}\n").as_bytes())
}

/// `20261214T205733Z`, from the system clock, UTC, without a date crate.
fn timestamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Howard Hinnant's days-to-civil algorithm.
pub(crate) fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// FNV-1a: a stable hash of the mission text for checkpoints.
pub fn text_hash(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(sensor: &str) -> Reading {
        Reading {
            sensor: Some(sensor.into()),
            sim_time_s: 1.0,
            reading: BleReading {
                address: format!("addr-{sensor}"),
                rssi_dbm: -50.0,
                quantity: "velocity_rms".into(),
                unit: "mm/s".into(),
                sample_rate_hz: 1.0,
                values: vec![1.0],
                raw: None,
            },
        }
    }

    fn kept(seq: u64, step: &str, sensor: &str) -> KeptReading {
        KeptReading {
            seq,
            step_id: Some(step.into()),
            loop_sensor: (step.contains('.')).then(|| sensor.to_string()),
            reading: reading(sensor),
        }
    }

    #[test]
    fn absorb_takes_only_readings_after_the_checkpoint() {
        let mut c = Checkpoint {
            mission_file: "m.mis".into(),
            mission_hash: 0,
            finished_steps: vec![],
            visited_sensors: vec![(1, vec!["a".into()])],
            sim_time_s: 0.0,
            estimated_pose: Pose2::default(),
            true_pose: None,
            distance_m: 0.0,
            max_cross_track_error_m: 0.0,
            readings: vec![reading("a")],
            collisions: 0,
            sensors_detected: vec![],
            run_id: Some("r".into()),
        };
        // The store has the checkpoint's reading, two more in step 2's
        // `for each sensor`, and one of a top-level `read ble` (step 3).
        let taken = c.absorb(vec![
            kept(2, "2.2", "c"),
            kept(0, "2.2", "a"),
            kept(1, "2.2", "b"),
            kept(3, "3", "d"),
            kept(5, "4.1", "gap"),
        ]);
        assert_eq!(taken, 3);
        let sensors: Vec<_> = c
            .readings
            .iter()
            .map(|r| r.sensor.clone().unwrap())
            .collect();
        assert_eq!(
            sensors,
            ["a", "b", "c", "d"],
            "after a gap nothing is taken"
        );
        assert_eq!(
            c.visited_sensors,
            vec![(1, vec!["a".to_string(), "b".into(), "c".into()])]
        );
        assert_eq!(c.finished_steps, vec![2]);
        assert_eq!(
            c.absorb(vec![kept(1, "2.2", "b")]),
            0,
            "absorbing again changes nothing"
        );
    }

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_801), (2026, 12, 14));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }
}
