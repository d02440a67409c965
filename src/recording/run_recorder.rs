//! What a run records: the executor and the run loop call these as things
//! happen (where they also write the trace), and the recorder turns them
//! into Foxglove messages, throttled where a message is large. It does no
//! more than write: an error is a warning (once) and recording stops.

use super::foxglove::{self as fx, Entity};
use super::mcap_file::{LogClock, McapFile};
use crate::exec::record::{StepRecord, StepStatus};
use crate::map::OccupancyGrid;
use crate::plan::ObstacleLayer;
use crate::profile::RobotProfile;
use crate::robot::{CameraFrame, LaserScan, Pose2};
use std::path::{Path, PathBuf};

/// The obstacle layer is sent at most this often, and only when it changed.
pub const OBSTACLES_PERIOD_S: f64 = 1.0;
/// A camera frame is sent at most this often (the camera runs at 2–15 Hz
/// while it works; a JPEG is ~30 kB as base64).
pub const CAMERA_PERIOD_S: f64 = 1.0;
/// JPEG quality of the recorded frames.
pub const JPEG_QUALITY: u8 = 70;
/// Frames are recorded at 1/this of the camera's width and height: JPEG
/// encoding at full size was a fifth of a simulated run's time (perf).
pub const CAMERA_DOWNSCALE: usize = 2;
/// Sightings stay in the scene this long.
pub const SIGHTING_LIFETIME_S: f64 = 2.0;

const KNOWN_SENSOR: fx::Rgba = [0.2, 0.8, 0.3, 0.9];
const DETECTED_SENSOR: fx::Rgba = [1.0, 0.55, 0.0, 0.9];
const SIGHTING: fx::Rgba = [0.2, 0.5, 1.0, 0.7];
const PATH: fx::Rgba = [1.0, 0.9, 0.1, 0.9];

pub struct RunRecorder {
    file: Option<McapFile>,
    clock: LogClock,
    next_obstacles_s: f64,
    obstacle_count: usize,
    next_frame_s: f64,
}

impl RunRecorder {
    /// Records nothing (`--no-record`, `rover bench`).
    pub fn off() -> RunRecorder {
        RunRecorder {
            file: None,
            clock: LogClock {
                epoch_ns: 0,
                t0_s: 0.0,
            },
            next_obstacles_s: 0.0,
            obstacle_count: 0,
            next_frame_s: 0.0,
        }
    }

    /// Record into `path`, robot time `t0_s` being the start.
    pub fn create(path: &Path, t0_s: f64) -> Result<RunRecorder, String> {
        Ok(RunRecorder {
            file: Some(McapFile::create(path)?),
            clock: LogClock::starting_now(t0_s),
            ..RunRecorder::off()
        })
    }

    fn write(
        &mut self,
        topic: &fx::Topic,
        t_s: f64,
        message: impl FnOnce(u64) -> serde_json::Value,
    ) {
        if let Some(f) = self.file.as_mut().filter(|f| f.is_open()) {
            let ns = self.clock.ns(t_s);
            f.write(topic, ns, &message(ns));
        }
    }

    pub fn is_on(&self) -> bool {
        self.file.as_ref().is_some_and(McapFile::is_open)
    }

    /// The map (at the start, and when `map room` replaces it).
    pub fn map(&mut self, t_s: f64, grid: &OccupancyGrid) {
        self.write(&fx::MAP, t_s, |ns| fx::grid(ns, fx::MAP_FRAME, grid));
    }

    /// The fixed frames: `map` → `odom` (the estimate is already in the
    /// map frame: the localizer corrects the odometry itself, so `odom`
    /// coincides with `map`), `base_link` → `laser` and `camera`.
    pub fn fixed_frames(&mut self, t_s: f64, profile: &RobotProfile) {
        let at = |x_m| Pose2 {
            x_m,
            y_m: 0.0,
            theta_rad: 0.0,
        };
        self.write(&fx::TF, t_s, |ns| {
            fx::frame_transform(ns, fx::MAP_FRAME, fx::ODOM_FRAME, at(0.0), 0.0)
        });
        let lidar = &profile.lidar;
        self.write(&fx::TF, t_s, |ns| {
            fx::frame_transform(
                ns,
                fx::BASE_FRAME,
                fx::LASER_FRAME,
                at(lidar.mount_forward_m),
                lidar.scan_height_m,
            )
        });
        let camera_forward_m = profile.footprint_radius_m - profile.camera.behind_bumper_m;
        self.write(&fx::TF, t_s, |ns| {
            fx::frame_transform(
                ns,
                fx::BASE_FRAME,
                fx::CAMERA_FRAME,
                at(camera_forward_m),
                profile.camera.height_m,
            )
        });
    }

    /// The estimate (and the truth, in simulation), with `odom` → `base_link`.
    pub fn poses(&mut self, t_s: f64, estimate: Pose2, truth: Option<Pose2>) {
        self.write(&fx::TF, t_s, |ns| {
            fx::frame_transform(ns, fx::ODOM_FRAME, fx::BASE_FRAME, estimate, 0.0)
        });
        self.write(&fx::POSE_ESTIMATE, t_s, |ns| {
            fx::pose_in_frame(ns, fx::MAP_FRAME, estimate)
        });
        if let Some(truth) = truth {
            self.write(&fx::POSE_TRUE, t_s, |ns| {
                fx::pose_in_frame(ns, fx::MAP_FRAME, truth)
            });
        }
    }

    /// Every scan, at its own stamp.
    pub fn scan(&mut self, scan: &LaserScan) {
        self.write(&fx::SCAN, scan.stamp_s, |ns| {
            fx::laser_scan(ns, fx::LASER_FRAME, scan)
        });
    }

    /// The obstacle layer (100 obstacle, 0 not), when its count changed,
    /// at most every [`OBSTACLES_PERIOD_S`]; `force` sends it regardless of
    /// the period (the run's end).
    pub fn obstacles(
        &mut self,
        t_s: f64,
        layer: &ObstacleLayer,
        grid: &OccupancyGrid,
        force: bool,
    ) {
        if !self.is_on() || (!force && t_s < self.next_obstacles_s) {
            return;
        }
        self.next_obstacles_s = t_s + OBSTACLES_PERIOD_S;
        let count = layer.count();
        if count == self.obstacle_count {
            return;
        }
        self.obstacle_count = count;
        let mut cells = vec![0u8; grid.width * grid.height];
        for (i, c) in cells.iter_mut().enumerate() {
            if layer.is_obstacle(i % grid.width, i / grid.width) {
                *c = 100;
            }
        }
        self.write(&fx::OBSTACLES, t_s, |ns| {
            fx::grid_of(ns, fx::MAP_FRAME, grid, &cells)
        });
    }

    /// A frame the camera took, as JPEG, at most every [`CAMERA_PERIOD_S`].
    pub fn frame(&mut self, frame: &CameraFrame) {
        if !self.is_on() || frame.stamp_s < self.next_frame_s {
            return;
        }
        self.next_frame_s = frame.stamp_s + CAMERA_PERIOD_S;
        let (w, h, rgb) = downscale(frame, CAMERA_DOWNSCALE);
        // A frame whose buffer does not match its size is skipped (the
        // encoder would panic on it), not a reason to stop.
        if w == 0 || h == 0 || rgb.len() != w * h * 3 {
            return;
        }
        let mut jpeg = Vec::new();
        let encoded = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, JPEG_QUALITY)
            .encode(&rgb, w as u32, h as u32, image::ExtendedColorType::Rgb8);
        if encoded.is_ok() {
            self.write(&fx::CAMERA, frame.stamp_s, |ns| {
                fx::compressed_image(ns, fx::CAMERA_FRAME, "jpeg", &jpeg)
            });
        }
    }

    /// A sensor in the scene: known (from the places file) or detected.
    pub fn sensor(&mut self, t_s: f64, id: &str, at: [f64; 3], detected: bool) {
        let colour = if detected {
            DETECTED_SENSOR
        } else {
            KNOWN_SENSOR
        };
        let entity_id = format!("sensor/{id}");
        self.write(&fx::SCENE, t_s, |ns| {
            fx::scene_update(vec![fx::scene_entity(
                ns,
                &Entity {
                    id: &entity_id,
                    spheres: vec![(at, 0.15, colour)],
                    text: Some(([at[0], at[1], at[2] + 0.25], id.to_string())),
                    ..Default::default()
                },
            )])
        });
    }

    /// A frame's detections placed in the map: (x, y, z, score).
    pub fn sightings(&mut self, t_s: f64, placed: &[[f64; 4]]) {
        self.write(&fx::SCENE, t_s, |ns| {
            fx::scene_update(vec![fx::scene_entity(
                ns,
                &Entity {
                    id: "sightings",
                    lifetime_s: SIGHTING_LIFETIME_S,
                    spheres: placed
                        .iter()
                        .map(|p| ([p[0], p[1], p[2]], 0.08, SIGHTING))
                        .collect(),
                    ..Default::default()
                },
            )])
        });
    }

    /// The path a `goto` planned (replaces the previous one).
    pub fn path(&mut self, t_s: f64, to: &str, points_m: &[(f64, f64)]) {
        self.write(&fx::SCENE, t_s, |ns| {
            fx::scene_update(vec![fx::scene_entity(
                ns,
                &Entity {
                    id: "path",
                    line: Some((
                        points_m.iter().map(|&(x, y)| [x, y, 0.02]).collect(),
                        0.04,
                        PATH,
                    )),
                    text: points_m
                        .last()
                        .map(|&(x, y)| ([x, y, 0.3], format!("to {to}"))),
                    ..Default::default()
                },
            )])
        });
    }

    /// A behaviour-tree node changed status.
    pub fn node_status(
        &mut self,
        t_s: f64,
        node: usize,
        name: &str,
        from: Option<&str>,
        to: &str,
        reason: Option<&str>,
    ) {
        self.write(&fx::BT_STATUS, t_s, |ns| {
            serde_json::json!({
                "timestamp": fx::stamp(ns), "node": node, "name": name,
                "from": from, "to": to, "reason": reason,
            })
        });
    }

    /// A step ended (done, skipped, failed, or interrupted by the run's stop).
    pub fn step_ended(&mut self, t_s: f64, step: &StepRecord) {
        let status = match step.status {
            StepStatus::Done => "done",
            StepStatus::Skipped => "skipped",
            StepStatus::Failed => "failed",
            StepStatus::Interrupted => "interrupted",
            StepStatus::NotStarted | StepStatus::Running => return,
        };
        let robot_time_s = t_s - self.clock.t0_s;
        self.write(&fx::STEPS, t_s, |ns| {
            serde_json::json!({
                "timestamp": fx::stamp(ns), "robot_time_s": robot_time_s,
                "id": step.id, "line": step.line, "text": step.text,
                "status": status, "reason": step.reason, "runs": step.runs,
            })
        });
    }

    /// Finish the file; `Some` is the warning for the run's log (the
    /// recording was cut short or lost).
    pub fn finish(&mut self) -> Option<String> {
        self.file.as_mut()?.finish().err()
    }
}

/// The frame box-averaged over `k` × `k` pixels (empty when its buffer
/// does not match its size).
fn downscale(frame: &CameraFrame, k: usize) -> (usize, usize, Vec<u8>) {
    let (w, h) = (frame.width / k, frame.height / k);
    if w == 0 || h == 0 || frame.rgb.len() != frame.width * frame.height * 3 {
        return (w, h, Vec::new());
    }
    let mut out = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut sum = 0u32;
                for dy in 0..k {
                    let row = (y * k + dy) * frame.width;
                    for dx in 0..k {
                        sum += u32::from(frame.rgb[(row + x * k + dx) * 3 + c]);
                    }
                }
                out.push((sum / (k * k) as u32) as u8);
            }
        }
    }
    (w, h, out)
}

/// Where a run's recording goes: `run.mcap`, or `run-2.mcap`, … for a
/// resumed run, so the first part is kept.
pub fn run_mcap_path(run_dir: &Path) -> PathBuf {
    let first = run_dir.join("run.mcap");
    if !first.exists() {
        return first;
    }
    (2..)
        .map(|n| run_dir.join(format!("run-{n}.mcap")))
        .find(|p| !p.exists())
        .unwrap_or(first)
}
