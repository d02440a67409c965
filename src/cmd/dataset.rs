//! `rover vision dataset`: the training set of stage two (the classifier of
//! 64 × 64 crops round stage-one blobs), cut by the same code the detector
//! runs (`vision::{segment_rgb, blobs, crop_rgb}`).
//!
//! - Simulated: random rooms (machines as boxes, sensors on machine faces and
//!   walls, blue distractors), the camera at poses with a sensor or
//!   distractor 0.3–4 m ahead (and some anywhere); every blob's crop is
//!   labelled by what its pixels show (the renderer says, per pixel).
//! - `--from DIR_IN`: photos with YOLO or Pascal VOC boxes; a blob is a
//!   sensor when it overlaps a labelled sensor box.
//!
//! Splits are by world (or by photo), so test worlds are never trained on.
//! Deterministic for a seed.

use crate::cmd::vision::{load_image, write_png};
use crate::exit::Outcome;
use crate::map::{Map, OccupancyGrid};
use crate::profile::RobotProfile;
use crate::robot::Pose2;
use crate::vision::{CROP_PX, blobs, crop_rgb, segment_rgb};
use crate::world::{BoxObstacle, Noise, SensorData, World, WorldSensor};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::json;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Room cells.
const CELL_M: f64 = 0.05;
/// Sensors and distractors are looked at from this far, metres.
const VIEW_M: (f64, f64) = (0.3, 4.0);
/// This share of frames is taken from anywhere in the room.
const RANDOM_POSE_FRACTION: f64 = 0.2;
/// A sensor counts as visible in frames.jsonl from this share unoccluded
/// and this many pixels across its projected box.
const VISIBLE_FRACTION: f64 = 0.5;
const VISIBLE_SIDE_PX: u32 = 4;
/// A blob is a sensor's when at least this share of its blue pixels are.
const POSITIVE_SHARE: f64 = 0.5;

pub struct SimSpec {
    pub out: PathBuf,
    pub worlds: u32,
    pub frames_per_world: u32,
    pub seed: u64,
    pub save_frames: bool,
    pub cutouts: u32,
}

/// What a scene box is, for the manifest's `kind`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Sensor,
    Bin,
    HoseReel,
    Paint,
    Jacket,
    Pipe,
    Other,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Sensor => "sensor",
            Kind::Bin => "bin",
            Kind::HoseReel => "hose-reel",
            Kind::Paint => "paint",
            Kind::Jacket => "jacket",
            Kind::Pipe => "pipe",
            Kind::Other => "other",
        }
    }
}

fn split_of_world(w: u32) -> &'static str {
    match w % 10 {
        8 => "val",
        9 => "test",
        _ => "train",
    }
}

/// The writer of crops/, manifest.jsonl and frames.jsonl, and the counts.
struct Sink {
    out: PathBuf,
    manifest: String,
    frames: String,
    crops: usize,
    frames_n: usize,
    per_kind: BTreeMap<(&'static str, u8), usize>,
}

impl Sink {
    fn new(out: &Path) -> Result<Sink, Outcome> {
        for sub in ["crops", "frames", "cutouts"] {
            if let Err(e) = std::fs::create_dir_all(out.join(sub)) {
                eprintln!("error: cannot create {}: {e}", out.join(sub).display());
                return Err(Outcome::IoError);
            }
        }
        Ok(Sink {
            out: out.to_path_buf(),
            manifest: String::new(),
            frames: String::new(),
            crops: 0,
            frames_n: 0,
            per_kind: BTreeMap::new(),
        })
    }

    /// Write the crop of `box_px`; its index.
    fn crop(
        &mut self,
        w: usize,
        h: usize,
        rgb: &[u8],
        box_px: [u32; 4],
    ) -> Result<(String, usize), Outcome> {
        let pixels = crop_rgb(w, h, rgb, box_px);
        let name = format!("crops/{:06}.png", self.crops);
        let img = image::RgbImage::from_raw(CROP_PX as u32, CROP_PX as u32, pixels)
            .ok_or(Outcome::IoError)?;
        write_png(&image::DynamicImage::ImageRgb8(img), &self.out.join(&name))?;
        self.crops += 1;
        Ok((name, self.crops - 1))
    }

    fn line(&mut self, manifest: bool, v: &serde_json::Value) {
        let target = if manifest {
            &mut self.manifest
        } else {
            &mut self.frames
        };
        let _ = writeln!(target, "{v}");
    }

    fn finish(&self) -> Result<(), Outcome> {
        for (name, text) in [
            ("manifest.jsonl", &self.manifest),
            ("frames.jsonl", &self.frames),
        ] {
            let path = self.out.join(name);
            crate::files::write_atomically(&path, text.as_bytes()).map_err(|e| {
                eprintln!("error: cannot write {}: {e}", path.display());
                Outcome::IoError
            })?;
        }
        let (pos, neg): (usize, usize) = self.per_kind.iter().fold(
            (0, 0),
            |(p, n), (&(_, l), &c)| {
                if l == 1 { (p + c, n) } else { (p, n + c) }
            },
        );
        println!(
            "{}: {} frames, {} crops: {pos} positive, {neg} negative",
            self.out.display(),
            self.frames_n,
            self.crops
        );
        for (&(kind, label), &count) in &self.per_kind {
            println!("  {kind:<10} label {label}: {count}");
        }
        Ok(())
    }
}

fn r2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

/// A point to look at (x, y, height) and the way its face looks.
type Target = ((f64, f64, f64), (f64, f64));

/// A random room: its layout, its world, and what each scene box is.
struct RandomWorld {
    world: World,
    layout: Map,
    /// Per scene box (obstacles, distractors, sensors): its kind and a
    /// point to look at with the way its face looks (for poses).
    kinds: Vec<Kind>,
    targets: Vec<Target>,
    room_m: (f64, f64),
    sensors_from: usize,
}

fn blue(rng: &mut StdRng) -> [u8; 3] {
    [
        rng.random_range(5..70),
        rng.random_range(30..120),
        rng.random_range(150..245),
    ]
}

fn build_world(seed: u64) -> RandomWorld {
    let mut rng = StdRng::seed_from_u64(seed);
    let (rw, rd) = (rng.random_range(5.0..12.0), rng.random_range(4.0..10.0));
    // The layout: a room with one-cell walls, origin at its inside corner.
    let (cw, ch) = ((rw / CELL_M) as usize + 2, (rd / CELL_M) as usize + 2);
    let mut data = vec![0i8; cw * ch];
    for y in 0..ch {
        for x in 0..cw {
            if x == 0 || y == 0 || x == cw - 1 || y == ch - 1 {
                data[y * cw + x] = 100;
            }
        }
    }
    let grid = OccupancyGrid {
        width: cw,
        height: ch,
        resolution_m: CELL_M,
        origin_x_m: -CELL_M,
        origin_y_m: -CELL_M,
        origin_yaw_rad: 0.0,
        data,
    };
    let (rw, rd) = ((cw - 2) as f64 * CELL_M, (ch - 2) as f64 * CELL_M);
    let layout = Map::from_grid(grid, "dataset.pgm");
    let mut obstacles = Vec::new();
    let mut kinds = Vec::new();
    let mut targets = Vec::new();
    // Machines: boxes away from the walls.
    for i in 0..rng.random_range(2..7) {
        let (w, d) = (rng.random_range(0.5..2.0), rng.random_range(0.4..1.4));
        let x = rng.random_range(0.6 + w / 2.0..(rw - 0.6 - w / 2.0).max(0.7 + w / 2.0));
        let y = rng.random_range(0.6 + d / 2.0..(rd - 0.6 - d / 2.0).max(0.7 + d / 2.0));
        let grey = rng.random_range(90..190u8);
        let tint = [
            grey,
            grey.saturating_sub(rng.random_range(0..25)),
            grey.saturating_sub(rng.random_range(0..40)),
        ];
        obstacles.push(BoxObstacle {
            name: format!("machine-{i}"),
            x_m: x,
            y_m: y,
            width_m: w,
            depth_m: d,
            height_m: rng.random_range(0.6..1.8),
            yaw_deg: 0.0,
            z_m: 0.0,
            color_rgb: Some(tint),
        });
        kinds.push(Kind::Other);
        targets.push(((x, y, 0.5), (0.0, 0.0)));
    }
    // A mount: a point on a machine face or a wall, and its outward normal.
    let mount = |rng: &mut StdRng, obstacles: &[BoxObstacle]| -> ((f64, f64), (f64, f64), f64) {
        if rng.random_bool(0.6) && !obstacles.is_empty() {
            let m = &obstacles[rng.random_range(0..obstacles.len())];
            let (hw, hd) = (m.width_m / 2.0, m.depth_m / 2.0);
            let a = rng.random_range(-0.8..0.8);
            let p = match rng.random_range(0..4) {
                0 => ((m.x_m + hw, m.y_m + a * hd), (1.0, 0.0)),
                1 => ((m.x_m - hw, m.y_m + a * hd), (-1.0, 0.0)),
                2 => ((m.x_m + a * hw, m.y_m + hd), (0.0, 1.0)),
                _ => ((m.x_m + a * hw, m.y_m - hd), (0.0, -1.0)),
            };
            (p.0, p.1, m.height_m)
        } else {
            let p = match rng.random_range(0..4) {
                0 => ((0.0, rng.random_range(0.3..rd - 0.3)), (1.0, 0.0)),
                1 => ((rw, rng.random_range(0.3..rd - 0.3)), (-1.0, 0.0)),
                2 => ((rng.random_range(0.3..rw - 0.3), 0.0), (0.0, 1.0)),
                _ => ((rng.random_range(0.3..rw - 0.3), rd), (0.0, -1.0)),
            };
            (p.0, p.1, 2.5)
        }
    };
    let mut distractors = Vec::new();
    for i in 0..rng.random_range(1..6) {
        let kind = [
            Kind::Bin,
            Kind::HoseReel,
            Kind::Paint,
            Kind::Jacket,
            Kind::Pipe,
        ][rng.random_range(0..5)];
        let ((px, py), n, top) = mount(&mut rng, &obstacles);
        // Size across the face, out of it, tall; and the bottom's height.
        let (across, out, tall, z): (f64, f64, f64, f64) = match kind {
            Kind::Bin => {
                let s = rng.random_range(0.3..0.55);
                (s, s, rng.random_range(0.3..0.7), 0.0)
            }
            Kind::HoseReel => (0.32, 0.2, 0.32, rng.random_range(0.2..1.0)),
            Kind::Paint => (
                rng.random_range(0.08..0.4),
                0.01,
                rng.random_range(0.06..0.3),
                rng.random_range(0.1..1.3),
            ),
            Kind::Jacket => (
                0.4,
                0.12,
                rng.random_range(0.6..0.9),
                rng.random_range(0.3..0.8),
            ),
            _ => {
                if rng.random_bool(0.5) {
                    (
                        rng.random_range(0.8..2.5),
                        0.1,
                        rng.random_range(0.05..0.12),
                        rng.random_range(0.15..1.5),
                    )
                } else {
                    (rng.random_range(0.05..0.12), 0.1, 2.0, 0.0)
                }
            }
        };
        let z = z.min((top - tall).max(0.0));
        let (cx, cy) = (
            px + n.0 * (out / 2.0 + 0.005),
            py + n.1 * (out / 2.0 + 0.005),
        );
        let (w, d) = if n.0.abs() > 0.5 {
            (out, across)
        } else {
            (across, out)
        };
        let name = format!("{} {i}", kind.name().replace('-', " "));
        distractors.push(BoxObstacle {
            name,
            x_m: cx,
            y_m: cy,
            width_m: w,
            depth_m: d,
            height_m: tall,
            yaw_deg: 0.0,
            z_m: z,
            color_rgb: Some(blue(&mut rng)),
        });
        kinds.push(kind);
        targets.push(((cx, cy, z + tall / 2.0), n));
    }
    let sensors_from = kinds.len();
    let mut sensors = Vec::new();
    for i in 0..rng.random_range(1..5) {
        let ((px, py), n, top) = mount(&mut rng, &obstacles);
        let z = rng.random_range(0.2..1.2f64).min(top - 0.08);
        let depth = crate::sim::SceneParams::default().sensor_box_depth_m;
        let (cx, cy) = (px + n.0 * depth / 2.0, py + n.1 * depth / 2.0);
        sensors.push(WorldSensor {
            id: format!("s{i}"),
            ble_address: format!("C4:7C:8D:6A:13:{i:02X}"),
            x_m: cx,
            y_m: cy,
            z_m: z,
            facing_deg: n.1.atan2(n.0).to_degrees(),
            radio_range_m: 5.0,
            data: SensorData {
                quantity: "velocity_rms".into(),
                unit: "mm/s".into(),
                sample_rate_hz: 1.0,
                values: vec![1.0],
            },
        });
        kinds.push(Kind::Sensor);
        targets.push(((cx, cy, z), n));
    }
    let world = World {
        layout: "dataset.yaml".into(),
        seed: rng.random(),
        start: crate::places::Pose {
            x_m: rw / 2.0,
            y_m: rd / 2.0,
            heading_deg: 0.0,
        },
        sensors,
        obstacles,
        distractors,
        doors: Vec::new(),
        noise: Noise {
            lighting_variation_fraction: rng.random_range(0.05..0.5),
            ..Noise::default()
        },
    };
    let mut room = RandomWorld {
        world,
        layout,
        kinds,
        targets,
        room_m: (rw, rd),
        sensors_from,
    };
    // The simulator needs a start on free floor: the first free point of a
    // coarse grid (a room has one: machines stand 0.6 m off the walls).
    let spots = (1..40)
        .flat_map(|i| (1..40).map(move |j| (rw * f64::from(i) / 40.0, rd * f64::from(j) / 40.0)));
    if let Some((x, y)) = spots.into_iter().find(|&(x, y)| free(&room, x, y)) {
        room.world.start.x_m = x;
        room.world.start.y_m = y;
    }
    room
}

/// A pose where the robot fits: in the room, off every box.
fn free(rw: &RandomWorld, x: f64, y: f64) -> bool {
    let r = 0.25;
    let (w, d) = rw.room_m;
    x > r
        && y > r
        && x < w - r
        && y < d - r
        && rw
            .world
            .obstacles
            .iter()
            .chain(&rw.world.distractors)
            .all(|b| {
                (x - b.x_m).abs() > b.width_m / 2.0 + r || (y - b.y_m).abs() > b.depth_m / 2.0 + r
            })
}

/// A camera pose: looking at a target from 0.3–4 m in front of its face,
/// or anywhere.
fn pick_pose(rw: &RandomWorld, rng: &mut StdRng) -> Pose2 {
    let (w, d) = rw.room_m;
    for _ in 0..50 {
        if rng.random_bool(RANDOM_POSE_FRACTION) || rw.targets.len() <= rw.world.obstacles.len() {
            let (x, y) = (rng.random_range(0.0..w), rng.random_range(0.0..d));
            if free(rw, x, y) {
                return Pose2 {
                    x_m: x,
                    y_m: y,
                    theta_rad: rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
                };
            }
            continue;
        }
        let k = rng.random_range(rw.world.obstacles.len()..rw.targets.len());
        let ((tx, ty, _), n) = rw.targets[k];
        let dist = rng.random_range(VIEW_M.0..VIEW_M.1);
        let off = n.1.atan2(n.0) + rng.random_range(-1.0..1.0);
        // The lens is ahead of the robot's centre: step back by it.
        let (x, y) = (tx + dist * off.cos(), ty + dist * off.sin());
        let look = (ty - y).atan2(tx - x) + rng.random_range(-0.35..0.35);
        let ahead = 0.145;
        let (x, y) = (x - ahead * look.cos(), y - ahead * look.sin());
        if free(rw, x, y) {
            return Pose2 {
                x_m: x,
                y_m: y,
                theta_rad: look,
            };
        }
    }
    Pose2 {
        x_m: w / 2.0,
        y_m: d / 2.0,
        theta_rad: rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
    }
}

pub fn simulated(spec: &SimSpec) -> Outcome {
    match run_simulated(spec) {
        Ok(()) => Outcome::Ok,
        Err(o) => o,
    }
}

fn run_simulated(spec: &SimSpec) -> Result<(), Outcome> {
    let started = std::time::Instant::now();
    let profile = RobotProfile::default();
    let hsv = profile.camera.sensor_hsv;
    let min_area = profile.camera.min_blob_area_px;
    let mut sink = Sink::new(&spec.out)?;
    let mut cutouts_done = 0u32;
    for wi in 0..spec.worlds {
        let world_seed = spec.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ u64::from(wi);
        let rw = build_world(world_seed);
        let mut rng = StdRng::seed_from_u64(world_seed ^ 0xDA7A);
        let mut params = crate::sim::CameraParams {
            pixel_noise_levels: rng.random_range(1.0..6.0),
            ..crate::sim::CameraParams::default()
        };
        let g = rng.random_range(110..190u8);
        params.wall_rgb = [g, g, g.saturating_sub(rng.random_range(0..12))];
        let f = rng.random_range(160..220u8);
        params.floor_rgb = [
            f,
            f.saturating_sub(rng.random_range(0..10)),
            f.saturating_sub(rng.random_range(0..25)),
        ];
        let options = crate::sim::SimOptions {
            camera_enabled: true,
            camera: params,
            ..crate::sim::SimOptions::default()
        };
        let mut sim =
            crate::sim::Sim::new(&rw.world, &rw.layout, &profile, options).map_err(|e| {
                eprintln!("error: random world {wi}: {e}");
                Outcome::IoError
            })?;
        let split = split_of_world(wi);
        for fi in 0..spec.frames_per_world {
            let pose = pick_pose(&rw, &mut rng);
            let Some(lf) = sim.labelled_frame(pose, u64::from(fi)) else {
                eprintln!("error: the simulated camera gave no frame");
                return Err(Outcome::IoError);
            };
            let (w, h) = (lf.frame.width, lf.frame.height);
            let rgb = &lf.frame.rgb;
            let mask = segment_rgb(w as u32, h as u32, rgb, &hsv);
            let found = blobs(&mask, min_area);
            // Which crop matched each sensor (its object id).
            let mut matched: BTreeMap<u16, usize> = BTreeMap::new();
            for b in &found {
                let [x, y, bw, bh] = b.box_px;
                let mut votes: BTreeMap<u16, usize> = BTreeMap::new();
                let mut depths = Vec::new();
                let mut blue = 0usize;
                for r in y..y + bh {
                    for c in x..x + bw {
                        let k = r as usize * w + c as usize;
                        if mask.as_raw().get(k).copied().unwrap_or(0) == 0 {
                            continue;
                        }
                        blue += 1;
                        *votes.entry(lf.object_px[k]).or_default() += 1;
                        if lf.frame.depth_m[k] > 0.0 {
                            depths.push(lf.frame.depth_m[k]);
                        }
                    }
                }
                let (id, n) = votes
                    .iter()
                    .max_by_key(|&(id, n)| (*n, *id))
                    .map_or((0, 0), |(&i, &n)| (i, n));
                let kind = if id == 0 {
                    Kind::Other
                } else {
                    rw.kinds
                        .get(usize::from(id) - 1)
                        .copied()
                        .unwrap_or(Kind::Other)
                };
                let label =
                    u8::from(kind == Kind::Sensor && n as f64 >= POSITIVE_SHARE * blue as f64);
                let kind = if kind == Kind::Sensor && label == 0 {
                    Kind::Other
                } else {
                    kind
                };
                depths.sort_by(f32::total_cmp);
                let distance = depths.get(depths.len() / 2).map(|&d| r2(f64::from(d)));
                let (name, index) = sink.crop(w, h, rgb, b.box_px)?;
                if label == 1 {
                    matched.entry(id).or_insert(index);
                }
                *sink.per_kind.entry((kind.name(), label)).or_default() += 1;
                sink.line(
                    true,
                    &json!({
                        "crop": name, "world": wi, "frame": fi, "label": label, "kind": kind.name(),
                        "distance_m": distance, "box_px": b.box_px, "split": split,
                    }),
                );
            }
            // Every sensor in view, occluded or not, for recall.
            let mut sensors = Vec::new();
            for (k, kind) in rw.kinds.iter().enumerate() {
                if *kind != Kind::Sensor {
                    continue;
                }
                let id = k as u16 + 1;
                let Some((full, Some(_))) = sim.footprint(pose, k) else {
                    continue;
                };
                let mut seen = 0usize;
                let (mut l, mut t, mut r, mut bt) = (u32::MAX, u32::MAX, 0u32, 0u32);
                for (p, &o) in lf.object_px.iter().enumerate() {
                    if o == id {
                        seen += 1;
                        let (x, y) = ((p % w) as u32, (p / w) as u32);
                        (l, t, r, bt) = (l.min(x), t.min(y), r.max(x), bt.max(y));
                    }
                }
                let fraction = seen as f64 / full.max(1) as f64;
                if seen == 0
                    || fraction < VISIBLE_FRACTION
                    || (r - l + 1).max(bt - t + 1) < VISIBLE_SIDE_PX
                {
                    continue;
                }
                let ((sx, sy, _), _) = rw.targets[k];
                let lens = (
                    pose.x_m + 0.145 * pose.theta_rad.cos(),
                    pose.y_m + 0.145 * pose.theta_rad.sin(),
                );
                sensors.push(json!({
                    "box_px": [l, t, r - l + 1, bt - t + 1],
                    "distance_m": r2((sx - lens.0).hypot(sy - lens.1)),
                    "visible_fraction": r2(fraction.min(1.0)),
                    "crop_index": matched.get(&id),
                }));
            }
            let image = if spec.save_frames {
                let name = format!("frames/{wi:03}-{fi:04}.png");
                let img = image::RgbImage::from_raw(w as u32, h as u32, lf.frame.rgb.clone())
                    .ok_or(Outcome::IoError)?;
                write_png(&image::DynamicImage::ImageRgb8(img), &spec.out.join(&name))?;
                Some(name)
            } else {
                None
            };
            let mut line = json!({"world": wi, "frame": fi, "sensors": sensors, "split": split});
            if let Some(name) = image {
                line["image"] = json!(name);
            }
            sink.line(false, &line);
            sink.frames_n += 1;
        }
        // Cutouts: spread over the worlds.
        let due =
            (u64::from(spec.cutouts) * u64::from(wi + 1) / u64::from(spec.worlds.max(1))) as u32;
        let mut tries = 0;
        while cutouts_done < due && tries < 40 {
            tries += 1;
            if cutout(&rw, &mut sim, &mut rng, &spec.out, cutouts_done)? {
                cutouts_done += 1;
            }
        }
        eprintln!(
            "world {}/{}: {} frames, {} crops so far ({:.0} s)",
            wi + 1,
            spec.worlds,
            sink.frames_n,
            sink.crops,
            started.elapsed().as_secs_f64()
        );
    }
    sink.finish()
}

/// One sensor cut out: the pixels it shows (housing, label, cable, stud)
/// with alpha 255, the rest transparent. `false` when none was in full view.
fn cutout(
    rw: &RandomWorld,
    sim: &mut crate::sim::Sim,
    rng: &mut StdRng,
    out: &Path,
    n: u32,
) -> Result<bool, Outcome> {
    let sensors = rw.sensors_from..rw.kinds.len();
    if sensors.is_empty() {
        return Ok(false);
    }
    let k = rng.random_range(sensors);
    let ((tx, ty, _), nrm) = rw.targets[k];
    let dist = rng.random_range(0.3..2.5);
    let off = nrm.1.atan2(nrm.0) + rng.random_range(-1.0..1.0);
    let (x, y) = (tx + dist * off.cos(), ty + dist * off.sin());
    let look = (ty - y).atan2(tx - x);
    let pose = Pose2 {
        x_m: x - 0.145 * look.cos(),
        y_m: y - 0.145 * look.sin(),
        theta_rad: look,
    };
    let Some(lf) = sim.labelled_frame(pose, 10_000 + u64::from(n)) else {
        return Ok(false);
    };
    let Some((full, _)) = sim.footprint(pose, k) else {
        return Ok(false);
    };
    let id = k as u16 + 1;
    let w = lf.frame.width;
    let seen: Vec<usize> = (0..lf.object_px.len())
        .filter(|&p| lf.object_px[p] == id)
        .collect();
    if seen.len() < 20 || (seen.len() as f64) < 0.95 * full as f64 {
        return Ok(false);
    }
    let (l, r) = seen
        .iter()
        .fold((usize::MAX, 0), |(l, r), &p| (l.min(p % w), r.max(p % w)));
    let (t, b) = (seen[0] / w, seen[seen.len() - 1] / w);
    let pad = 4;
    let (l, t) = (l.saturating_sub(pad), t.saturating_sub(pad));
    let (r, b) = ((r + pad).min(w - 1), (b + pad).min(lf.frame.height - 1));
    let mut img = image::RgbaImage::new((r - l + 1) as u32, (b - t + 1) as u32);
    for (x, y, px) in img.enumerate_pixels_mut() {
        let p = (t + y as usize) * w + l + x as usize;
        let c = &lf.frame.rgb[3 * p..3 * p + 3];
        let a = if lf.object_px[p] == id { 255 } else { 0 };
        *px = image::Rgba([c[0], c[1], c[2], a]);
    }
    write_png(
        &image::DynamicImage::ImageRgba8(img),
        &out.join(format!("cutouts/{n:04}.png")),
    )?;
    Ok(true)
}

/// A labelled box of a photo, pixels: left, top, width, height.
type LabelBox = [f64; 4];

/// YOLO lines `class cx cy w h` (normalised); class 0 is a sensor.
fn parse_yolo(path: &Path, text: &str, w: f64, h: f64) -> Result<Vec<LabelBox>, String> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let bad = |why: &str| {
            format!(
                "{}:{}: {why} (expected `class cx cy w h`, normalised to 0..1)",
                path.display(),
                i + 1
            )
        };
        if fields.len() != 5 {
            return Err(bad(&format!("{} fields", fields.len())));
        }
        let class: u32 = fields[0]
            .parse()
            .map_err(|_| bad(&format!("class `{}` is not a whole number", fields[0])))?;
        let mut v = [0.0; 4];
        for (k, f) in fields[1..].iter().enumerate() {
            v[k] = f
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && (0.0..=1.0).contains(x))
                .ok_or_else(|| bad(&format!("`{f}` is not a number in 0..1")))?;
        }
        if class == 0 {
            out.push([
                (v[0] - v[2] / 2.0) * w,
                (v[1] - v[3] / 2.0) * h,
                v[2] * w,
                v[3] * h,
            ]);
        }
    }
    Ok(out)
}

/// Pascal VOC: every `<object>` named `sensor` with its `<bndbox>`.
fn parse_voc(path: &Path, text: &str) -> Result<Vec<LabelBox>, String> {
    let tag = |s: &str, name: &str| -> Option<String> {
        let (open, close) = (format!("<{name}>"), format!("</{name}>"));
        let a = s.find(&open)? + open.len();
        let b = s[a..].find(&close)? + a;
        Some(s[a..b].trim().to_string())
    };
    let line_of = |offset: usize| text[..offset].lines().count().max(1);
    let mut out = Vec::new();
    let mut rest = 0;
    while let Some(start) = text[rest..].find("<object>") {
        let a = rest + start;
        let Some(end) = text[a..].find("</object>") else {
            return Err(format!(
                "{}:{}: `<object>` is not closed",
                path.display(),
                line_of(a)
            ));
        };
        let obj = &text[a..a + end];
        rest = a + end;
        if tag(obj, "name").as_deref() != Some("sensor") {
            continue;
        }
        let mut v = [0.0; 4];
        for (k, name) in ["xmin", "ymin", "xmax", "ymax"].iter().enumerate() {
            v[k] = tag(obj, name)
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{}:{}: the sensor's `<bndbox>` needs a number in `<{name}>`",
                        path.display(),
                        line_of(a)
                    )
                })?;
        }
        if v[2] < v[0] || v[3] < v[1] {
            return Err(format!(
                "{}:{}: `xmax`/`ymax` are below `xmin`/`ymin`",
                path.display(),
                line_of(a)
            ));
        }
        out.push([v[0], v[1], v[2] - v[0], v[3] - v[1]]);
    }
    Ok(out)
}

fn iou(a: LabelBox, b: LabelBox) -> f64 {
    let ix = (a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0]);
    let iy = (a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1]);
    if ix <= 0.0 || iy <= 0.0 {
        return 0.0;
    }
    let i = ix * iy;
    i / (a[2] * a[3] + b[2] * b[3] - i)
}

fn split_of_name(name: &str) -> &'static str {
    // FNV-1a: stable across runs and platforms.
    let h = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    });
    match h % 10 {
        8 => "val",
        9 => "test",
        _ => "train",
    }
}

pub fn from_photos(dir: &Path, out: &Path, split: Option<&str>) -> Outcome {
    match run_from(dir, out, split) {
        Ok(()) => Outcome::Ok,
        Err(o) => o,
    }
}

fn run_from(dir: &Path, out: &Path, split: Option<&str>) -> Result<(), Outcome> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        eprintln!("error: {}: {}", dir.display(), crate::yaml::io_reason(&e));
        Outcome::IoError
    })?;
    let mut images: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    images.sort();
    if images.is_empty() {
        eprintln!("error: {}: no *.png or *.jpg images", dir.display());
        return Err(Outcome::Invalid);
    }
    let profile = RobotProfile::default();
    let mut sink = Sink::new(out)?;
    for (fi, path) in images.iter().enumerate() {
        let img = load_image(path)?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        let (txt, xml) = (path.with_extension("txt"), path.with_extension("xml"));
        let read = |p: &Path| {
            std::fs::read_to_string(p).map_err(|e| {
                eprintln!("error: {}: {}", p.display(), crate::yaml::io_reason(&e));
                Outcome::IoError
            })
        };
        let labels = if txt.is_file() {
            parse_yolo(&txt, &read(&txt)?, w as f64, h as f64)
        } else if xml.is_file() {
            parse_voc(&xml, &read(&xml)?)
        } else {
            Ok(Vec::new())
        }
        .map_err(|m| {
            eprintln!("error: {m}");
            Outcome::Invalid
        })?;
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let split = split.unwrap_or_else(|| split_of_name(&name));
        let mask = segment_rgb(w as u32, h as u32, img.as_raw(), &profile.camera.sensor_hsv);
        let mut matched: Vec<Option<usize>> = vec![None; labels.len()];
        for b in blobs(&mask, profile.camera.min_blob_area_px) {
            let bb = b.box_px.map(f64::from);
            let (cx, cy) = (bb[0] + bb[2] / 2.0, bb[1] + bb[3] / 2.0);
            let hit = labels.iter().position(|l| {
                iou(bb, *l) >= 0.3
                    || (cx >= l[0] && cx <= l[0] + l[2] && cy >= l[1] && cy <= l[1] + l[3])
            });
            let label = u8::from(hit.is_some());
            let kind = if label == 1 { "sensor" } else { "other" };
            let (crop, index) = sink.crop(w, h, img.as_raw(), b.box_px)?;
            if let Some(k) = hit {
                matched[k].get_or_insert(index);
            }
            *sink.per_kind.entry((kind, label)).or_default() += 1;
            sink.line(true, &json!({
                "crop": crop, "image": name, "world": null, "frame": fi, "label": label, "kind": kind,
                "distance_m": null, "box_px": b.box_px, "split": split,
            }));
        }
        let sensors: Vec<_> = labels.iter().zip(&matched).map(|(l, m)| json!({
            "box_px": l.map(|v| v.round().max(0.0) as u32), "distance_m": null, "visible_fraction": null, "crop_index": m,
        })).collect();
        sink.line(
            false,
            &json!({"world": null, "frame": fi, "image": name, "sensors": sensors, "split": split}),
        );
        sink.frames_n += 1;
    }
    sink.finish()
}
