//! The command line. Exit codes: 0 success, 1 the input is invalid (or, for
//! `fmt --check`, not formatted), 2 usage or I/O error.

//! The command bodies live in `cmd/`; this file holds the clap definitions
//! and the dispatch.

use crate::exit::Outcome;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "rover",
    version,
    about = "Declarative mission plans for indoor inspection robots"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check a mission against its map bundle and robot profile, before anything moves.
    Check {
        mission: PathBuf,
        /// Print the plan summary and diagnostics as JSON on stdout.
        #[arg(long)]
        json: bool,
        /// Also draw the planned route on the map, as a PNG.
        #[arg(long, value_name = "OUT")]
        png: Option<PathBuf>,
    },
    /// Draw a map bundle as a PNG: places, zones, keepout and sensors; with
    /// --mission its planned route; with --run the driven path (true and
    /// estimated), the obstacles seen and the sensors detected.
    Render {
        /// The map bundle's .yaml.
        map: PathBuf,
        /// A mission on this map: its route, planned as `rover check` plans it.
        #[arg(long, value_name = "MISSION")]
        mission: Option<PathBuf>,
        /// A run folder (runs/<timestamp>-<mission>/).
        #[arg(long, value_name = "RUN")]
        run: Option<PathBuf>,
        #[arg(long, value_name = "OUT")]
        png: PathBuf,
    },
    /// Write a run's report: one self-contained HTML page (outcome, steps,
    /// map, readings, trends, tracking plots, timing) that needs no network.
    Report {
        /// The run folder (runs/<timestamp>-<mission>/).
        run: PathBuf,
        /// Where to write it; default RUN/report.html.
        #[arg(long, value_name = "OUT")]
        html: Option<PathBuf>,
        /// The readings store for the trend plots; default as `rover exec`.
        #[arg(long, value_name = "PATH")]
        store: Option<PathBuf>,
    },
    /// Starting files: a commented mission on a map bundle, or a map bundle from a floor plan.
    New {
        #[command(subcommand)]
        command: NewCommand,
    },
    /// A language server for editors, over stdio (README: Editors).
    Lsp,
    /// Rewrite missions in canonical form (comments are kept).
    Fmt {
        #[arg(required = true)]
        missions: Vec<PathBuf>,
        /// Change nothing; exit 1 if a file is not formatted.
        #[arg(long)]
        check: bool,
    },
    /// Run a mission: on the simulator when its map bundle has a world file
    /// (or with --sim). Leaves runs/<timestamp>-<mission>/ with report.json,
    /// checkpoint.json and trace.jsonl.
    Exec {
        /// The mission; optional with --resume (the checkpoint names it).
        mission: Option<PathBuf>,
        /// Simulate this world instead of the bundle's NAME.world.yaml.
        #[arg(long, value_name = "WORLD")]
        sim: Option<PathBuf>,
        /// Pace simulated time to the wall clock.
        #[arg(long)]
        realtime: bool,
        /// Put the run folder under DIR instead of runs/.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Continue an interrupted run from its first unfinished step.
        #[arg(long, value_name = "RUN")]
        resume: Option<PathBuf>,
        /// Override the world's RNG seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Run on the real robot: its motor board at serial:PORT[@BAUD]
        /// (115200 by default), at wall-clock pace.
        #[arg(long, value_name = "serial:PORT", requires = "lidar")]
        robot: Option<String>,
        /// The robot's URG-04LX: scip:PORT, or scip-tcp:HOST:PORT for an
        /// Ethernet model (or `rover sim-device --tcp`).
        #[arg(long, value_name = "scip:PORT", requires = "robot")]
        lidar: Option<String>,
        /// The robot's camera: v4l2:NODE (a RealSense D435's colour node,
        /// or a webcam; `rover camera list`), or sim-tcp:HOST:PORT (`rover
        /// sim-device --camera-tcp`). Without one, missions with camera
        /// steps are refused.
        #[arg(long, value_name = "v4l2:NODE", requires = "robot")]
        camera: Option<String>,
        /// The depth of a v4l2 camera: v4l2:NODE, a D435's Z16 node,
        /// registered into the colour by the profile's `camera.depth`.
        #[arg(long, value_name = "v4l2:NODE", requires = "camera")]
        depth: Option<String>,
        /// The readings store (SQLite); default
        /// $XDG_DATA_HOME/rover/readings.sqlite, else ~/.local/share/rover/readings.sqlite.
        #[arg(long, value_name = "PATH")]
        store: Option<PathBuf>,
        /// Publish readings and run and step status at QoS 1 to the
        /// plant's broker, mqtt://HOST:PORT/PREFIX or mqtts:// for TLS
        /// (README: Fleet: MQTT). Messages wait in the store's outbox
        /// while it is unreachable.
        #[arg(long, value_name = "mqtt[s]://HOST:PORT/PREFIX")]
        publish: Option<String>,
        /// The broker's credentials and TLS files: a YAML file with
        /// `username`, `password`, `ca_file`, `client_cert`, `client_key`
        /// (else ROVER_MQTT_USERNAME, _PASSWORD, _CA_FILE, _CLIENT_CERT,
        /// _CLIENT_KEY).
        #[arg(long, value_name = "PATH", requires = "publish")]
        mqtt_config: Option<PathBuf>,
        /// Do not record run.mcap (README: Recording: MCAP for Foxglove).
        #[arg(long)]
        no_record: bool,
    },
    /// Print a run's step timeline from its recording (RUN/run.mcap).
    Replay {
        /// The run folder.
        run: PathBuf,
    },
    /// Send the store's outbox (messages left unsent by `exec --publish`)
    /// to the broker. Exit 0 when all are sent, 1 when some remain.
    Publish {
        /// Flush the pending messages (the only mode for now).
        #[arg(long, required = true)]
        pending: bool,
        /// The broker: mqtt://HOST:PORT/PREFIX, or mqtts:// for TLS.
        #[arg(long, value_name = "mqtt[s]://HOST:PORT/PREFIX")]
        publish: String,
        /// The broker's credentials and TLS files, as for `rover exec
        /// --mqtt-config`.
        #[arg(long, value_name = "PATH")]
        mqtt_config: Option<PathBuf>,
        /// The readings store (default as for `rover exec`).
        #[arg(long, value_name = "PATH")]
        store: Option<PathBuf>,
        /// Give up after this many seconds, leaving the rest pending.
        #[arg(long, value_name = "SECONDS", default_value_t = 10)]
        wait: u64,
    },
    /// The readings store: list readings (a table, or --csv / --json), or
    /// `plot` a sensor's trend.
    #[command(args_conflicts_with_subcommands = true)]
    Readings {
        #[command(subcommand)]
        command: Option<ReadingsCommand>,
        /// Only this sensor: its id or its BLE address.
        #[arg(long, value_name = "ID")]
        sensor: Option<String>,
        /// Only readings taken at or after T: RFC 3339 (2026-12-14T08:00:00Z) or a date (2026-12-14, UTC).
        #[arg(long, value_name = "T")]
        since: Option<String>,
        /// Only this run (its id: the run folder's name).
        #[arg(long, value_name = "RUN")]
        run: Option<String>,
        /// Print CSV, one row per reading.
        #[arg(long, conflicts_with = "json")]
        csv: bool,
        /// Print a JSON list, one object per reading.
        #[arg(long)]
        json: bool,
        /// The readings store (default as for `rover exec`).
        #[arg(long, value_name = "PATH")]
        store: Option<PathBuf>,
    },
    /// Emulate the seed robot's devices, backed by the simulator at
    /// wall-clock pace: the motor board and the URG-04LX on pseudo-terminals
    /// (and the lidar on TCP), for `rover exec --robot serial:… --lidar
    /// scip:…`. Faults are typed on stdin (see docs/hardware.md).
    SimDevice {
        world: PathBuf,
        /// The robot profile (default: the seed's robot).
        #[arg(long, value_name = "PROFILE")]
        robot: Option<PathBuf>,
        /// Make DIR/board and DIR/lidar links to the ports; they survive
        /// an unplug and plug back in.
        #[arg(long, value_name = "DIR")]
        dir: Option<PathBuf>,
        /// Also serve the lidar on 127.0.0.1:PORT (0: any free port).
        #[arg(long, value_name = "PORT")]
        tcp: Option<u16>,
        /// Serve the simulated camera on 127.0.0.1:PORT (0: any free port),
        /// for `rover exec --camera sim-tcp:…`.
        #[arg(long, value_name = "PORT")]
        camera_tcp: Option<u16>,
        /// Override the world's RNG seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Emulate a board of this protocol version (tests).
        #[arg(long, value_name = "N")]
        board_version: Option<u8>,
        /// Stop after this many seconds.
        #[arg(long, value_name = "SECONDS")]
        duration: Option<f64>,
        /// Write every scan the simulator made to FILE (JSON lines).
        #[arg(long, value_name = "FILE")]
        scan_log: Option<PathBuf>,
        /// Write the robot's true pose to FILE at 10 Hz (JSON lines).
        #[arg(long, value_name = "FILE")]
        truth_log: Option<PathBuf>,
    },
    /// Measure how fast the simulator runs missions: simulated seconds per
    /// wall second, with the camera off (as `exec` runs today) and on (every
    /// sensor at its real rate).
    Bench {
        /// Missions to run; default: the ones `exec` can run to the end.
        missions: Vec<PathBuf>,
        /// Instead, time each mission as `exec` runs it with run.mcap
        /// recorded and without, and give the recording's size.
        #[arg(long)]
        record: bool,
        /// Simulate this world for every mission (one with no map bundle,
        /// like `map room`'s survey, has no world of its own).
        #[arg(long, value_name = "WORLD")]
        sim: Option<PathBuf>,
        /// The simulator's seed instead of the world file's.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Plan a route on a map (skeleton roadmap + A* + cubic spline), or run
    /// a Moving AI benchmark scenario file with --scen.
    Plan {
        /// The map bundle's .yaml (not with --scen).
        #[arg(required_unless_present = "scen", conflicts_with = "scen")]
        map: Option<PathBuf>,
        /// Start, X,Y in metres.
        #[arg(long, value_name = "X,Y", value_parser = crate::cmd::plan::parse_point, required_unless_present = "scen", allow_hyphen_values = true)]
        from: Option<(f64, f64)>,
        /// Goal, X,Y in metres.
        #[arg(long, value_name = "X,Y", value_parser = crate::cmd::plan::parse_point, required_unless_present = "scen", allow_hyphen_values = true)]
        to: Option<(f64, f64)>,
        /// A Moving AI `.map.scen` file: every problem, found vs optimal length.
        #[arg(long, value_name = "FILE")]
        scen: Option<PathBuf>,
        #[arg(long)]
        json: bool,
        /// Write a picture of the map, the skeleton and the path.
        #[arg(long, value_name = "OUT")]
        png: Option<PathBuf>,
    },
    /// SLAM on recorded logs: build a map from a CARMEN or BreezySLAM log,
    /// optimise a g2o pose graph (--optimize), or score a trajectory against
    /// ground-truth relations (--score).
    Slam {
        /// The log: CARMEN (.log/.clf, plain or .gz) or BreezySLAM URG-04LX (.dat).
        #[arg(required_unless_present_any = ["optimize", "score"])]
        log: Option<PathBuf>,
        /// The map bundle to write (NAME.yaml + NAME.pgm); with --optimize, the optimised .g2o.
        #[arg(long, value_name = "OUT")]
        out: Option<PathBuf>,
        /// Write `timestamp x y theta` per scan.
        #[arg(long, value_name = "POSES.txt")]
        poses: Option<PathBuf>,
        /// Write the keyframe pose graph (after optimisation) as g2o.
        #[arg(long, value_name = "GRAPH.g2o")]
        graph: Option<PathBuf>,
        /// Write a picture of the map and the trajectory.
        #[arg(long, value_name = "OUT.png")]
        png: Option<PathBuf>,
        /// Record the mapping for Foxglove: scans, poses, the growing and
        /// the final map.
        #[arg(long, value_name = "OUT.mcap")]
        mcap: Option<PathBuf>,
        /// Optimise a 2D g2o pose graph (VERTEX_SE2 / EDGE_SE2).
        #[arg(long, value_name = "GRAPH.g2o", conflicts_with_all = ["log", "score"])]
        optimize: Option<PathBuf>,
        /// Score POSES.txt against a relations file (Kümmerle et al. 2009).
        #[arg(long, num_args = 2, value_names = ["RELATIONS", "POSES.txt"], conflicts_with_all = ["log", "optimize"])]
        score: Option<Vec<PathBuf>>,
        /// Seconds added to POSES.txt timestamps before matching them to the
        /// relations' (e.g. 976052857.338 for the relative-time Intel log).
        #[arg(
            long,
            value_name = "S",
            default_value_t = 0.0,
            allow_hyphen_values = true
        )]
        time_offset: f64,
        /// Where each pose prediction comes from: `odometry` (the log's), or,
        /// not trusting it, `constant-velocity` or `zero` motion.
        #[arg(long, value_name = "PRIOR", default_value = "odometry",
              value_parser = ["odometry", "constant-velocity", "zero"])]
        prior: String,
        /// The scan matcher: `point-to-line` (PL-ICP) or `point-to-point`.
        #[arg(long, value_name = "METRIC", default_value = "point-to-line",
              value_parser = ["point-to-line", "point-to-point"])]
        icp: String,
        #[arg(long)]
        json: bool,
    },
    /// List the algorithm slots (planner, follower, localizer, mapper,
    /// detector) and every module that can fill each; a robot profile
    /// chooses under `modules:`.
    Modules {
        #[arg(long)]
        json: bool,
    },
    /// The camera: sensors, free floor, and what the simulated camera sees.
    Vision {
        #[command(subcommand)]
        command: VisionCommand,
    },
    /// Inspect map bundles.
    Map {
        #[command(subcommand)]
        command: MapCommand,
    },
    /// The Hokuyo URG-04LX lidar and its SCIP 2.0 protocol.
    Lidar {
        #[command(subcommand)]
        command: LidarCommand,
    },
    /// The robot's camera over V4L2 (a RealSense D435's nodes, or a webcam).
    Camera {
        #[command(subcommand)]
        command: CameraCommand,
    },
    /// BLE sensors, for technicians: on the robot (BlueZ), or with --sim
    /// on the simulator's radio.
    Ble {
        #[command(subcommand)]
        command: BleCommand,
    },
}

#[derive(Subcommand)]
enum CameraCommand {
    /// The V4L2 nodes (/dev/video*): name, driver, formats and sizes.
    List {
        #[arg(long)]
        json: bool,
    },
    /// One frame, as `rover exec --camera v4l2:NODE` takes it.
    Grab {
        /// The colour node (`/dev/video4` on a D435, `/dev/video0` on a webcam).
        node: String,
        /// A D435's depth node (Z16), registered into the colour.
        #[arg(long, value_name = "NODE")]
        depth: Option<String>,
        #[arg(long, value_name = "OUT")]
        png: PathBuf,
        /// The registered depth, a 16-bit PNG in millimetres.
        #[arg(long, value_name = "OUT")]
        depth_png: Option<PathBuf>,
        /// A robot profile (YAML): the camera's sizes and calibration.
        #[arg(long, value_name = "PROFILE")]
        robot: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ReadingsCommand {
    /// Draw a sensor's trend: the RMS of each reading's values against its time.
    Plot {
        /// A sensor id or BLE address.
        sensor: String,
        #[arg(long, value_name = "OUT")]
        png: PathBuf,
        /// The readings store (default as for `rover exec`).
        #[arg(long, value_name = "PATH")]
        store: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum BleCommand {
    /// List what advertises, and which of it the map bundle lists.
    Scan {
        /// How long to listen.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        #[command(flatten)]
        radio: BleRadio,
    },
    /// Connect to a sensor the map bundle lists, read it and decode it.
    Read {
        address: String,
        /// Print the reading (with its raw payload in hex) as JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        radio: BleRadio,
    },
}

#[derive(clap::Args)]
struct BleRadio {
    /// The map bundle whose places file lists the sensors and their kinds
    /// (with --sim: the world's bundle unless given).
    #[arg(long, value_name = "BUNDLE")]
    map: Option<PathBuf>,
    /// Use this simulated world's radio instead of the adapter.
    #[arg(long, value_name = "WORLD")]
    sim: Option<PathBuf>,
    /// Where the simulated robot stands, X,Y in metres (default: the world's start).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    pose: Option<String>,
}

impl BleRadio {
    fn radio(self) -> crate::cmd::ble::Radio {
        crate::cmd::ble::radio(self.map.as_deref(), self.sim.as_deref(), self.pose)
    }
}

#[derive(Subcommand)]
enum LidarCommand {
    /// Decode a raw SCIP 2.0 capture (GD/GS/MD/MS replies, one after another).
    Decode {
        file: PathBuf,
        /// Print `index,step,angle_rad,range_mm` rows (index within each scan).
        #[arg(long)]
        csv: bool,
    },
    /// Read a URG-04LX: its identity, then scans (MD, 3-character).
    Scan {
        /// A serial port (`/dev/ttyACM0`), or HOST:PORT with --tcp.
        port: String,
        /// An Ethernet model (or `rover sim-device --tcp`).
        #[arg(long)]
        tcp: bool,
        /// How many scans.
        #[arg(long, default_value_t = 1)]
        count: u32,
        /// Draw the last scan, top-down, to OUT.
        #[arg(long, value_name = "OUT")]
        png: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum VisionCommand {
    /// Write the mask of the sensor blue (OpenCV HSV thresholds from the profile).
    Segment {
        image: PathBuf,
        #[arg(long, value_name = "OUT")]
        png: PathBuf,
        /// A robot profile (YAML); default: the seed robot.
        #[arg(long, value_name = "PROFILE")]
        robot: Option<PathBuf>,
    },
    /// The seed's free-floor pipeline on an image (median, Canny,
    /// sidefill, morphology): the free floor drawn over it, and where each
    /// column's free floor ends, on the floor plane.
    FreeSpace {
        image: PathBuf,
        #[arg(long, value_name = "OUT")]
        png: PathBuf,
        /// The aligned depth image (16-bit PNG, mm): edges with nothing
        /// rising above them are floor markings, filled past.
        #[arg(long, value_name = "DEPTH.png")]
        depth: Option<PathBuf>,
        /// Also write the free-floor mask (255 free).
        #[arg(long, value_name = "OUT")]
        mask: Option<PathBuf>,
        #[arg(long)]
        json: bool,
        /// A robot profile (YAML); default: the seed robot.
        #[arg(long, value_name = "PROFILE")]
        robot: Option<PathBuf>,
    },
    /// Render what the simulated camera sees from a pose in a world.
    Frame {
        /// The simulated world (NAME.world.yaml).
        world: PathBuf,
        #[arg(long, value_name = "X,Y,DEG", value_parser = crate::cmd::vision::parse_pose, allow_hyphen_values = true)]
        pose: (f64, f64, f64),
        #[arg(long, value_name = "OUT")]
        png: PathBuf,
        /// Also write the depth image: 16-bit PNG in millimetres, 0 = no return (as the RealSense).
        #[arg(long, value_name = "OUT")]
        depth: Option<PathBuf>,
    },
    /// Build a training set for stage two: stage-one crops of simulated
    /// frames (random worlds), or of labelled photos with --from.
    Dataset {
        /// Where to write crops/, manifest.jsonl and frames.jsonl.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Random worlds to build.
        #[arg(long, default_value_t = 40)]
        worlds: u32,
        /// Frames rendered in each world.
        #[arg(long, default_value_t = 60)]
        frames_per_world: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Also write every frame to frames/.
        #[arg(long)]
        save_frames: bool,
        /// Also write this many sensors cut out with an alpha mask to cutouts/.
        #[arg(long, default_value_t = 0, value_name = "K")]
        cutouts: u32,
        /// Labelled photos (PNG/JPEG with YOLO .txt or Pascal VOC .xml beside them) instead of simulated worlds.
        #[arg(long, value_name = "DIR_IN")]
        from: Option<PathBuf>,
        /// With --from: put every image in this split (default: by a hash of its name).
        #[arg(long, value_parser = ["train", "val", "test"])]
        split: Option<String>,
    },
    /// Find the sensors in an image with the profile's detector: boxes,
    /// scores and, with a depth image, positions in the robot frame.
    Detect {
        image: PathBuf,
        /// The aligned depth image: 16-bit PNG in millimetres (`rover vision frame --depth`).
        #[arg(long, value_name = "DEPTH.png")]
        depth: Option<PathBuf>,
        /// Draw the candidates (green: sensor, red: rejected) over the image.
        #[arg(long, value_name = "OUT")]
        png: Option<PathBuf>,
        /// Use this detector instead of the profile's (`hsv` or `mobilenet`).
        #[arg(long, value_name = "NAME")]
        detector: Option<String>,
        #[arg(long)]
        json: bool,
        /// A robot profile (YAML); default: the seed robot.
        #[arg(long, value_name = "PROFILE")]
        robot: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum NewCommand {
    /// NAME.mis: the bundle's places, zones and sensors as comments, a sweep
    /// and a `for each sensor` to edit.
    Mission {
        name: PathBuf,
        /// The map bundle's .yaml.
        #[arg(long)]
        map: PathBuf,
    },
    /// NAME.yaml, NAME.pgm and an empty NAME.places.yaml from a floor-plan
    /// image: pixels darker than half brightness are walls, the rest free.
    Map {
        name: PathBuf,
        /// The floor plan (PNG or JPEG).
        #[arg(long, value_name = "IMAGE")]
        from: PathBuf,
        /// The size of one pixel, e.g. 0.05m.
        #[arg(long, value_parser = parse_length)]
        resolution: f64,
    },
}

#[derive(Subcommand)]
enum MapCommand {
    /// Size, resolution, origin, cell fractions, places and sensors of a map bundle.
    Info {
        map: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Skeleton of a binary image (non-zero = foreground), as scikit-image computes it.
    Skeleton {
        input: PathBuf,
        output: PathBuf,
        #[arg(long, default_value = "zhang", value_parser = parse_method)]
        method: crate::plan::skeleton::Method,
    },
    /// The roadmap graph of a map: nodes, edges, clearances, stage times.
    Roadmap {
        map: PathBuf,
        #[arg(long, value_name = "OUT")]
        png: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Coverage of a map's free space: lawn-mower path, area and wall length seen.
    Coverage {
        map: PathBuf,
        /// Lane spacing, e.g. 1.0m.
        #[arg(long, value_parser = parse_length, default_value = "1m")]
        spacing: f64,
        /// Only this zone of the places file.
        #[arg(long)]
        zone: Option<String>,
        #[arg(long, value_name = "OUT")]
        png: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

fn parse_method(s: &str) -> Result<crate::plan::skeleton::Method, String> {
    s.parse()
        .map_err(|e: crate::plan::skeleton::UnknownMethod| {
            format!("unknown method `{}`: use zhang, lee or medial-axis", e.0)
        })
}

/// A length with its unit, as in missions: `1m`, `1.5 m`, `80cm`.
fn parse_length(s: &str) -> Result<f64, String> {
    let s = s.trim();
    let split = s
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .unwrap_or(s.len());
    let (num, unit) = s.split_at(split);
    let value: f64 = num
        .parse()
        .map_err(|_| format!("`{s}` is not a length like 1.0m"))?;
    let unit = crate::units::Unit::parse(unit.trim())
        .filter(|u| u.dimension == crate::units::Dimension::Length);
    match unit {
        Some(u) if value.is_finite() && value > 0.0 => Ok(value * u.to_si),
        Some(_) => Err(format!("`{s}`: the spacing must be above zero")),
        None => Err(format!("`{s}` needs a length unit: m, cm or mm, e.g. 1.0m")),
    }
}

pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let outcome = match cli.command {
        Command::Check { mission, json, png } => {
            crate::cmd::check::run(&mission, json, png.as_deref())
        }
        Command::Render {
            map,
            mission,
            run,
            png,
        } => crate::cmd::render::run(&map, mission.as_deref(), run.as_deref(), &png),
        Command::Report { run, html, store } => {
            crate::cmd::report::run(&run, html.as_deref(), store.as_deref())
        }
        Command::New { command } => match command {
            NewCommand::Mission { name, map } => crate::cmd::new::mission(&name, &map),
            NewCommand::Map {
                name,
                from,
                resolution,
            } => crate::cmd::new::map(&name, &from, resolution),
        },
        Command::Lsp => crate::lsp::run_stdio(),
        Command::Fmt { missions, check } => crate::cmd::fmt::run(&missions, check),
        Command::Map {
            command: MapCommand::Info { map, json },
        } => crate::cmd::map_info::run(&map, json),
        Command::Modules { json } => crate::cmd::modules::run(json),
        Command::Camera {
            command: CameraCommand::List { json },
        } => crate::cmd::camera::list(json),
        Command::Camera {
            command:
                CameraCommand::Grab {
                    node,
                    depth,
                    png,
                    depth_png,
                    robot,
                },
        } => crate::cmd::camera::grab(
            &node,
            depth.as_deref(),
            &png,
            depth_png.as_deref(),
            robot.as_deref(),
        ),
        Command::Lidar {
            command: LidarCommand::Decode { file, csv },
        } => crate::cmd::lidar::decode(&file, csv),
        Command::Ble {
            command: BleCommand::Scan { seconds, radio },
        } => crate::cmd::ble::scan(&radio.radio(), seconds),
        Command::Ble {
            command:
                BleCommand::Read {
                    address,
                    json,
                    radio,
                },
        } => crate::cmd::ble::read(&radio.radio(), &address, json),
        Command::Lidar {
            command:
                LidarCommand::Scan {
                    port,
                    tcp,
                    count,
                    png,
                },
        } => crate::cmd::lidar::scan_cmd(&port, tcp, count, png.as_deref()),
        Command::Vision {
            command: VisionCommand::Segment { image, png, robot },
        } => crate::cmd::vision::segment_cmd(&image, &png, robot.as_deref()),
        Command::Vision {
            command:
                VisionCommand::FreeSpace {
                    image,
                    png,
                    depth,
                    mask,
                    json,
                    robot,
                },
        } => crate::cmd::vision::free_space_cmd(&crate::cmd::vision::FreeSpaceArgs {
            image,
            png,
            depth,
            mask,
            json,
            robot,
        }),
        Command::Vision {
            command:
                VisionCommand::Frame {
                    world,
                    pose,
                    png,
                    depth,
                },
        } => crate::cmd::vision::frame_cmd(&world, pose, &png, depth.as_deref()),
        Command::Vision {
            command:
                VisionCommand::Dataset {
                    out,
                    worlds,
                    frames_per_world,
                    seed,
                    save_frames,
                    cutouts,
                    from,
                    split,
                },
        } => match from {
            Some(from) => crate::cmd::dataset::from_photos(&from, &out, split.as_deref()),
            None => crate::cmd::dataset::simulated(&crate::cmd::dataset::SimSpec {
                out,
                worlds,
                frames_per_world,
                seed,
                save_frames,
                cutouts,
            }),
        },
        Command::Vision {
            command:
                VisionCommand::Detect {
                    image,
                    depth,
                    png,
                    detector,
                    json,
                    robot,
                },
        } => crate::cmd::vision::detect_cmd(&crate::cmd::vision::DetectArgs {
            image,
            depth,
            png,
            detector,
            json,
            robot,
        }),
        Command::Bench {
            missions,
            record: false,
            sim,
            seed,
        } => crate::cmd::bench::run(&missions, sim.as_deref(), seed),
        Command::Bench {
            missions,
            record: true,
            sim,
            seed,
        } => crate::cmd::bench::run_record(&missions, sim.as_deref(), seed),
        Command::Plan {
            scen: Some(scen),
            json,
            ..
        } => crate::cmd::scen::run(&scen, json),
        Command::Plan {
            map: Some(map),
            from: Some(from),
            to: Some(to),
            json,
            png,
            ..
        } => crate::cmd::plan::run_plan(
            &map,
            from,
            to,
            json,
            png.as_deref(),
            crate::plan::skeleton::zhang,
        ),
        Command::Plan { .. } => {
            eprintln!("error: `rover plan` needs MAP --from X,Y --to X,Y, or --scen FILE");
            Outcome::IoError
        }
        Command::Map {
            command:
                MapCommand::Skeleton {
                    input,
                    output,
                    method,
                },
        } => crate::cmd::skeleton::run(&input, &output, method),
        Command::Map {
            command: MapCommand::Roadmap { map, png, json },
        } => {
            crate::cmd::plan::run_roadmap(&map, json, png.as_deref(), crate::plan::skeleton::zhang)
        }
        Command::Map {
            command:
                MapCommand::Coverage {
                    map,
                    spacing,
                    zone,
                    png,
                    json,
                },
        } => crate::cmd::coverage::run(&map, spacing, zone.as_deref(), png.as_deref(), json),
        Command::Slam {
            log,
            out,
            poses,
            graph,
            png,
            mcap,
            optimize,
            score,
            time_offset,
            prior,
            icp,
            json,
        } => match (log, optimize, score) {
            (_, Some(graph), _) => crate::cmd::graph::run_optimize(&graph, out.as_deref(), json),
            (_, _, Some(files)) => {
                crate::cmd::graph::run_score(&files[0], &files[1], time_offset, json)
            }
            (Some(log), None, None) => crate::cmd::slam::run_log(crate::cmd::slam::SlamArgs {
                log,
                out,
                poses,
                graph,
                png,
                mcap,
                prior,
                icp,
                json,
            }),
            (None, None, None) => {
                eprintln!(
                    "error: `rover slam` needs LOG, --optimize GRAPH or --score RELATIONS POSES"
                );
                Outcome::IoError
            }
        },
        Command::Exec {
            mission,
            sim,
            realtime,
            out,
            resume,
            seed,
            robot,
            lidar,
            camera,
            depth,
            store,
            publish,
            mqtt_config,
            no_record,
        } => crate::cmd::exec::exec(crate::cmd::exec::ExecArgs {
            mission,
            sim,
            realtime,
            out,
            resume,
            seed,
            robot,
            lidar,
            camera,
            depth,
            store,
            publish,
            mqtt_config,
            no_record,
        }),
        Command::Replay { run } => crate::cmd::replay::run(&run),
        Command::Publish {
            pending: _,
            publish,
            mqtt_config,
            store,
            wait,
        } => crate::cmd::publish::pending(crate::cmd::publish::PendingArgs {
            publish,
            mqtt_config,
            store,
            wait_s: wait,
        }),
        Command::Readings {
            command: Some(ReadingsCommand::Plot { sensor, png, store }),
            ..
        } => crate::cmd::readings::plot(&sensor, &png, store.as_deref()),
        Command::Readings {
            command: None,
            sensor,
            since,
            run,
            csv,
            json,
            store,
        } => crate::cmd::readings::list(crate::cmd::readings::ListArgs {
            sensor,
            since,
            run,
            format: if csv {
                crate::cmd::readings::Format::Csv
            } else if json {
                crate::cmd::readings::Format::Json
            } else {
                crate::cmd::readings::Format::Table
            },
            store,
        }),
        Command::SimDevice {
            world,
            robot,
            dir,
            tcp,
            camera_tcp,
            seed,
            board_version,
            duration,
            scan_log,
            truth_log,
        } => crate::cmd::sim_device::run(crate::cmd::sim_device::SimDeviceArgs {
            scan_log,
            truth_log,
            world,
            robot,
            dir,
            tcp,
            camera_tcp,
            seed,
            board_version,
            duration_s: duration,
        }),
    };
    ExitCode::from(outcome.code())
}
