//! The camera at work in a mission. While a step looks (`sweep`, `detect`),
//! the run loop hands each frame to the detector module; each detection
//! with a depth becomes a sighting in the map frame, and sightings are
//! fused into sensors ([`crate::vision::fusion`]). When the step ends, each
//! confirmed sensor is either a known sensor of the bundle (within
//! `KNOWN_WITHIN_M` of its place) or a new one, `detected-N`, which joins
//! every `for each sensor` list. Frames are rendered only while a step
//! looks, so the rest of a mission pays nothing for the camera.
//!
//! `detect sensors spin A` is the [`Detect`] action: turn on the spot
//! through A while looking.

use super::context::ExecContext;
use crate::bt::{Action, Status};
use crate::robot::CameraFrame;
use crate::vision::fusion::{FusionParams, Sighting, SightingFusion, Track};
use crate::vision::geometry::CameraGeometry;
use serde::Serialize;

/// A detected sensor this close to a known sensor's place is that sensor.
/// Rover's choice: the places file's positions are surveyed to ~0.1 m.
const KNOWN_WITHIN_M: f64 = 0.5;
/// A sighting's standard deviation: a floor for the pose error, plus the
/// depth error, which grows with the square of the range (the D435's 0.4 %
/// at 0.5 m and 5 % at 2 m, DESIGN.md §2, taken over a box's median).
const SIGHTING_SIGMA_M: f64 = 0.03;
const SIGHTING_SIGMA_PER_M2: f64 = 0.01;
/// A sensor hangs on a surface that faces the floor: one placed farther
/// than this from any free cell of the map (behind a wall, inside a
/// machine) was placed from a wrong pose, and is dropped. Rover's choice:
/// 4 map cells.
const ON_A_SURFACE_M: f64 = 0.2;
/// A track counts as in view this far inside the image's edges only: a
/// sensor cut by the edge is seldom found. Rover's choice.
const VIEW_MARGIN_PX: f64 = 24.0;
/// A track's pixel whose depth is nearer than the track by more than this
/// is hidden behind something. Rover's choice: twice the sightings' σ at 4 m.
const UNHIDDEN_M: f64 = 0.2;
/// Detections nearer than this are not placed: the D435's depth starts at
/// 0.2 m (DESIGN.md §2). The far limit is the profile's `detection_range_m`.
const MIN_RANGE_M: f64 = 0.2;

/// A sensor the camera found that the bundle does not place.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct DetectedSensor {
    pub id: String,
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    pub sigma_m: f64,
    pub sightings: u32,
    /// Set at its standoff, by pairing it with an advertised address of the inventory.
    pub ble_address: Option<String>,
    /// The inventory's name for that address, when it gives one.
    pub listed_id: Option<String>,
}

/// What the camera has found in this run.
pub struct SensorBook {
    /// A step is looking: the run loop takes and processes frames.
    pub looking: bool,
    fusion: SightingFusion,
    geometry: CameraGeometry,
    detection_range_m: f64,
    pub detected: Vec<DetectedSensor>,
    /// Known sensors the camera confirmed, with the camera's estimate.
    pub confirmed_known: Vec<(String, Track)>,
    pub frames: u64,
    pub detections: u64,
    /// The next frame is taken at this robot time (`camera.detect_rate_hz`).
    pub next_frame_s: f64,
    frame_period_s: f64,
}

impl SensorBook {
    pub fn new(profile: &crate::profile::RobotProfile) -> SensorBook {
        SensorBook {
            looking: false,
            fusion: SightingFusion::new(FusionParams::default()),
            geometry: CameraGeometry::from_profile(profile),
            detection_range_m: profile.camera.detection_range_m,
            detected: Vec::new(),
            confirmed_known: Vec::new(),
            frames: 0,
            detections: 0,
            next_frame_s: 0.0,
            frame_period_s: 1.0 / profile.camera.detect_rate_hz,
        }
    }

    /// A book that starts with what an earlier run found (`--resume`).
    pub fn with_detected(
        profile: &crate::profile::RobotProfile,
        detected: Vec<DetectedSensor>,
    ) -> SensorBook {
        SensorBook {
            detected,
            ..SensorBook::new(profile)
        }
    }

    /// Whether the run loop takes a frame now.
    pub fn frame_due(&mut self, now_s: f64) -> bool {
        if !self.looking || now_s + 1e-9 < self.next_frame_s {
            return false;
        }
        self.next_frame_s = now_s + self.frame_period_s;
        true
    }

    pub fn detected(&self, id: &str) -> Option<&DetectedSensor> {
        self.detected.iter().find(|s| s.id == id)
    }

    pub fn detected_mut(&mut self, id: &str) -> Option<&mut DetectedSensor> {
        self.detected.iter_mut().find(|s| s.id == id)
    }
}

/// The run loop's part: one frame through the detector, onto the map.
pub fn process_frame(ctx: &mut ExecContext, frame: &CameraFrame) {
    let pose = ctx.pose();
    let detections = ctx.nav.modules.detector.detect(frame);
    let book = &mut ctx.nav.sensors;
    book.frames += 1;
    // Which tracks this frame shows, well inside the image, in range and
    // not hidden behind something nearer (per the depth).
    let (geometry, range_m) = (book.geometry, book.detection_range_m);
    let (w, h) = (frame.width as f64, frame.height as f64);
    let depth = &frame.depth_m;
    book.fusion.looked(|x, y, z| {
        let Some((u, v, zc)) = geometry.to_pixel(pose, x, y, z) else {
            return false;
        };
        let inside = (VIEW_MARGIN_PX..w - VIEW_MARGIN_PX).contains(&u)
            && (VIEW_MARGIN_PX..h - VIEW_MARGIN_PX).contains(&v);
        if !inside || !(MIN_RANGE_M..=range_m).contains(&zc) {
            return false;
        }
        let i = v as usize * frame.width + u as usize;
        depth
            .get(i)
            .is_some_and(|&d| d > 0.0 && f64::from(d) >= zc - UNHIDDEN_M)
    });
    let mut placed = Vec::new();
    for d in &detections {
        let Some(z) = d
            .range_m
            .filter(|z| *z >= MIN_RANGE_M && *z <= book.detection_range_m)
        else {
            continue;
        };
        let [x, y, w, h] = d.box_px.map(f64::from);
        let (mx, my, mz) = book.geometry.to_map(pose, x + w / 2.0, y + h / 2.0, z);
        let sigma_m = SIGHTING_SIGMA_M + SIGHTING_SIGMA_PER_M2 * z * z;
        book.fusion.add(Sighting {
            x_m: mx,
            y_m: my,
            z_m: mz,
            sigma_m,
            score: d.score,
        });
        placed.push([mx, my, mz, f64::from(d.score)]);
    }
    book.detections += placed.len() as u64;
    if !placed.is_empty() {
        let t = ctx.link.robot.now_s();
        ctx.record.run.trace(&serde_json::json!({
            "t": t, "event": "sightings", "frame_s": frame.stamp_s,
            "xyz_score": placed,
        }));
        ctx.record.mcap.sightings(t, &placed);
    }
}

/// At the end of a looking step: confirmed sensors → known or new ones.
/// Returns a line for the run log.
pub fn conclude(ctx: &mut ExecContext, step: &str) -> String {
    let bundle = std::rc::Rc::clone(&ctx.nav.bundle);
    let t = ctx.link.robot.now_s();
    let tracks = ctx.nav.sensors.fusion.sensors();
    // Every track, for whoever tunes the fusion: sightings against looks.
    let all: Vec<serde_json::Value> = ctx
        .nav
        .sensors
        .fusion
        .tracks()
        .iter()
        .filter(|tr| tr.sightings >= 2)
        .map(|tr| {
            serde_json::json!([
                tr.x_m,
                tr.y_m,
                tr.z_m,
                tr.sightings,
                tr.looks,
                tr.mean_score
            ])
        })
        .collect();
    ctx.record.run.trace(&serde_json::json!({
        "t": t, "event": "tracks", "step": step, "xyz_sightings_looks_score": all,
    }));
    let mut new_ids = Vec::new();
    let mut known_ids = Vec::new();
    let mut dropped = 0;
    for tr in tracks {
        if !near_free_floor(&bundle.map.grid, tr.x_m, tr.y_m) {
            dropped += 1;
            continue;
        }
        let known = bundle
            .places
            .sensors
            .iter()
            .map(|s| ((s.x_m - tr.x_m).hypot(s.y_m - tr.y_m), s))
            .filter(|(d, _)| *d <= KNOWN_WITHIN_M)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let book = &mut ctx.nav.sensors;
        if let Some((_, s)) = known {
            book.confirmed_known.retain(|(id, _)| id != &s.id);
            book.confirmed_known.push((s.id.clone(), tr.clone()));
            known_ids.push(s.id.clone());
            continue;
        }
        // Seen in an earlier step: the same sensor, better placed now.
        let merge = book.fusion.params.merge_m;
        if let Some(d) = book
            .detected
            .iter_mut()
            .find(|d| (d.x_m - tr.x_m).hypot(d.y_m - tr.y_m) <= merge)
        {
            (d.x_m, d.y_m, d.z_m, d.sigma_m, d.sightings) =
                (tr.x_m, tr.y_m, tr.z_m, tr.sigma_m, tr.sightings);
            continue;
        }
        let id = format!("detected-{}", book.detected.len() + 1);
        book.detected.push(DetectedSensor {
            id: id.clone(),
            x_m: tr.x_m,
            y_m: tr.y_m,
            z_m: tr.z_m,
            sigma_m: tr.sigma_m,
            sightings: tr.sightings,
            ble_address: None,
            listed_id: None,
        });
        ctx.record.run.trace(&serde_json::json!({
            "t": t, "event": "sensor_detected", "id": id, "x_m": tr.x_m, "y_m": tr.y_m,
            "z_m": tr.z_m, "sigma_m": tr.sigma_m, "sightings": tr.sightings, "score": tr.mean_score,
        }));
        ctx.record
            .mcap
            .sensor(t, &id, [tr.x_m, tr.y_m, tr.z_m], true);
        new_ids.push(id);
    }
    // New sensors join every `for each sensor`, after the known ones.
    for id in &new_ids {
        for list in ctx.tree.sensor_lists.clone() {
            ctx.tree.blackboard.push(list, id.clone());
        }
    }
    let book = &ctx.nav.sensors;
    let mut line = format!(
        "{step}: camera looked at {} frames: {} known sensor{} confirmed",
        book.frames,
        known_ids.len(),
        if known_ids.len() == 1 { "" } else { "s" }
    );
    if !known_ids.is_empty() {
        line += &format!(" ({})", known_ids.join(", "));
    }
    if dropped > 0 {
        line += &format!(
            ", {dropped} dropped (placed more than {ON_A_SURFACE_M} m from the floor: behind a wall, so seen from a wrong pose)"
        );
    }
    if new_ids.is_empty() {
        line += ", no new sensor";
    } else {
        let new: Vec<String> = new_ids
            .iter()
            .filter_map(|id| book.detected(id))
            .map(|d| {
                format!(
                    "{} at ({:.2}, {:.2}) ±{:.2} m",
                    d.id, d.x_m, d.y_m, d.sigma_m
                )
            })
            .collect();
        line += &format!(", new: {}", new.join(", "));
    }
    line
}

/// Whether a free cell of the map lies within `ON_A_SURFACE_M` of (x, y).
fn near_free_floor(grid: &crate::map::OccupancyGrid, x_m: f64, y_m: f64) -> bool {
    let r = (ON_A_SURFACE_M / grid.resolution_m).ceil() as isize;
    let Some((cx, cy)) = grid.world_to_cell(x_m, y_m) else {
        return false;
    };
    (-r..=r).any(|dy| {
        (-r..=r).any(|dx| {
            let (x, y) = (cx as isize + dx, cy as isize + dy);
            x >= 0 && y >= 0 && (dx * dx + dy * dy) <= r * r && grid.is_free(x as usize, y as usize)
        })
    })
}

/// `detect sensors [spin A]`: turn on the spot through A, looking.
pub struct Detect {
    pub spin_rad: f64,
    turned_rad: f64,
    last_heading_rad: f64,
}

impl Detect {
    pub fn new(spin_rad: f64) -> Detect {
        Detect {
            spin_rad,
            turned_rad: 0.0,
            last_heading_rad: 0.0,
        }
    }
}

type Ctx<'a> = ExecContext<'a>;

impl<'a> Action<Ctx<'a>> for Detect {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.turned_rad = 0.0;
        self.last_heading_rad = ctx.pose().theta_rad;
        ctx.nav.sensors.looking = true;
        self.on_running(ctx)
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        let h = ctx.pose().theta_rad;
        self.turned_rad += crate::localize::odometry::wrap_angle(h - self.last_heading_rad).abs();
        self.last_heading_rad = h;
        if self.turned_rad + 1e-6 >= self.spin_rad {
            ctx.stop();
            ctx.nav.sensors.looking = false;
            let line = conclude(ctx, "detect");
            let t = ctx.now_s();
            ctx.record.log(t, &line);
            return Status::Success;
        }
        // At the turn rate the summary assumes, and no wheel below the speed
        // the seed's wheel PIDs hold (0.5 km/h).
        let p = &ctx.settings.profile;
        let min = p.min_reliable_speed_kmh / 3.6;
        let w = (p.estimate_turn_rate_deg_s.to_radians() * p.wheel_base_m / 2.0)
            .clamp(min, ctx.settings.speed_limit_mps.max(min));
        ctx.drive(-w, w);
        Status::Running
    }

    fn on_halted(&mut self, ctx: &mut Ctx<'a>) {
        ctx.stop();
        ctx.nav.sensors.looking = false;
    }

    fn name(&self) -> String {
        format!("detect sensors spin {:.0} deg", self.spin_rad.to_degrees())
    }
}
