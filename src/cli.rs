//! The command line. Exit codes: 0 success, 1 the input is invalid (or, for
//! `fmt --check`, not formatted), 2 usage or I/O error.

use crate::diagnostic::Diagnostic;
use crate::map::Map;
use crate::mission::{check, fmt, parser, summary};
use crate::places::{Places, places_path};
use crate::source::Source;
use crate::units::human_duration;
use clap::{Parser, Subcommand};
use std::io::Write as _;
use std::path::{Path, PathBuf};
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
    },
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
    },
    /// Measure how fast the simulator runs missions: simulated seconds per
    /// wall second, with the camera off (as `exec` runs today) and on (every
    /// sensor at its real rate).
    Bench {
        /// Missions to run; default: the ones `exec` can run to the end.
        missions: Vec<PathBuf>,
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
    /// Inspect map bundles.
    Map {
        #[command(subcommand)]
        command: MapCommand,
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

/// How a command ended.
pub enum Outcome {
    Ok,
    Invalid,
    IoError,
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
        Command::Check { mission, json } => cmd_check(&mission, json),
        Command::Fmt { missions, check } => cmd_fmt(&missions, check),
        Command::Map {
            command: MapCommand::Info { map, json },
        } => cmd_map_info(&map, json),
        Command::Bench { missions } => crate::exec::cmd::bench(&missions),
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
        } => crate::exec::cmd::exec(crate::exec::cmd::ExecArgs {
            mission,
            sim,
            realtime,
            out,
            resume,
            seed,
        }),
    };
    ExitCode::from(match outcome {
        Outcome::Ok => 0,
        Outcome::Invalid => 1,
        Outcome::IoError => 2,
    })
}

pub(crate) fn eprint_diags(diags: &[Diagnostic], source: Option<&Source>) {
    let mut err = std::io::stderr().lock();
    for d in diags {
        let _ = write!(err, "{}", d.render(source));
    }
}

/// Read a mission file; `Err` is an I/O problem (exit 2), reported here.
pub(crate) fn read_mission(path: &Path) -> Result<Source, Outcome> {
    match crate::yaml::read_text(path, "mission file", parser::MAX_SOURCE_BYTES as u64) {
        Ok(text) => Ok(Source::new(path, text)),
        Err(d) => {
            // Not UTF-8 is bad input (1); missing or unreadable is I/O (2).
            let invalid = d.message.contains("not UTF-8") || d.message.contains("the limit is");
            eprint_diags(&[d], None);
            Err(if invalid {
                Outcome::Invalid
            } else {
                Outcome::IoError
            })
        }
    }
}

fn cmd_check(path: &Path, json: bool) -> Outcome {
    let source = match read_mission(path) {
        Ok(s) => s,
        Err(o) => return o,
    };
    let result = check::check_source(&source);
    match result {
        Ok(checked) => {
            let s = summary::summarize(&checked);
            if json {
                let diags: Vec<_> = checked
                    .warnings
                    .iter()
                    .map(|d| d.to_json(Some(&source)))
                    .collect();
                let out = serde_json::json!({ "valid": true, "plan": checked.plan, "summary": s, "diagnostics": diags });
                println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
            } else {
                eprint_diags(&checked.warnings, Some(&source));
                print!("{}", render_summary(&s, checked.warnings.len()));
            }
            Outcome::Ok
        }
        Err(diags) => {
            if json {
                let d: Vec<_> = diags.iter().map(|d| d.to_json(Some(&source))).collect();
                let out = serde_json::json!({ "valid": false, "diagnostics": d });
                println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
            } else {
                eprint_diags(&diags, Some(&source));
                let n = diags.iter().filter(|d| d.is_error()).count();
                eprintln!(
                    "{}: {n} error{} found; the mission is not valid",
                    path.display(),
                    if n == 1 { "" } else { "s" }
                );
            }
            Outcome::Invalid
        }
    }
}

fn render_summary(s: &summary::Summary, warnings: usize) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: mission \"{}\" is valid{}",
        s.file,
        s.mission,
        match warnings {
            0 => String::new(),
            1 => " (1 warning)".into(),
            n => format!(" ({n} warnings)"),
        }
    );
    let map = s.map.as_deref().unwrap_or("none");
    let _ = writeln!(
        out,
        "  map {map}, robot {}, speed {:.2} m/s, {} known sensors\n",
        s.robot, s.speed_limit_mps, s.known_sensors
    );
    let _ = writeln!(
        out,
        "  {:>4}  {:<44} {:>9} {:>9}",
        "line", "step", "distance", "time"
    );
    for r in &s.steps {
        let text = format!("{}{}", "  ".repeat(r.depth), r.text);
        let note = r
            .note
            .as_deref()
            .map(|n| format!("  ({n})"))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "  {:>4}  {:<44} {:>7.1} m {:>9}{note}",
            r.line,
            text,
            r.distance_m,
            human_duration(r.duration_s)
        );
    }
    let _ = writeln!(
        out,
        "  {:>4}  {:<44} {:>7.1} m {:>9}",
        "",
        "total",
        s.total_distance_m,
        human_duration(s.total_duration_s)
    );
    out
}

fn cmd_fmt(paths: &[PathBuf], check_only: bool) -> Outcome {
    let mut worst = Outcome::Ok;
    for path in paths {
        let source = match read_mission(path) {
            Ok(s) => s,
            Err(o) => {
                worst = max(worst, o);
                continue;
            }
        };
        let mission = match parser::parse(&source) {
            Ok(m) => m,
            Err(diags) => {
                eprint_diags(&diags, Some(&source));
                worst = max(worst, Outcome::Invalid);
                continue;
            }
        };
        let formatted = fmt::format(&source, &mission);
        if formatted == source.text {
            continue;
        }
        if check_only {
            eprintln!(
                "{}: not formatted; run `rover fmt {}`",
                path.display(),
                path.display()
            );
            worst = max(worst, Outcome::Invalid);
        } else if let Err(e) = write_atomically(path, formatted.as_bytes()) {
            eprintln!("error: cannot write {}: {e}", path.display());
            worst = max(worst, Outcome::IoError);
        }
    }
    worst
}

fn max(a: Outcome, b: Outcome) -> Outcome {
    let rank = |o: &Outcome| match o {
        Outcome::Ok => 0,
        Outcome::Invalid => 1,
        Outcome::IoError => 2,
    };
    if rank(&b) > rank(&a) { b } else { a }
}

/// Write to a temporary file beside `path`, then rename: the old file is
/// either fully replaced or left as it was.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.rover-tmp"));
    std::fs::write(&tmp, bytes)?;
    if let Ok(meta) = std::fs::metadata(path) {
        let _ = std::fs::set_permissions(&tmp, meta.permissions());
    }
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

fn cmd_map_info(path: &Path, json: bool) -> Outcome {
    let map = match Map::load(path) {
        Ok(m) => m,
        Err(e) => {
            let io = matches!(e, crate::map::MapError::Io { .. });
            eprint_diags(&[check::map_diagnostic(&e)], None);
            return if io {
                Outcome::IoError
            } else {
                Outcome::Invalid
            };
        }
    };
    let ppath = places_path(path);
    let places = if ppath.is_file() {
        match Places::load(&ppath) {
            Ok(p) => Some(p),
            Err(d) => {
                eprint_diags(&[d], None);
                return Outcome::Invalid;
            }
        }
    } else {
        None
    };
    let info = crate::map::info(&map);
    if json {
        let out = serde_json::json!({ "map": path.display().to_string(), "info": info, "places": places });
        println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
        return Outcome::Ok;
    }
    let f = &info.fractions;
    println!("map {}", path.display());
    println!(
        "  image       {} ({} x {} px)",
        info.image, info.width_px, info.height_px
    );
    println!(
        "  size        {:.2} m x {:.2} m at {} m/px",
        info.width_m, info.height_m, info.resolution_m
    );
    println!(
        "  origin      x {} m, y {} m, yaw {} rad",
        info.origin[0], info.origin[1], info.origin[2]
    );
    println!(
        "  mode        {} (negate {}, occupied > {}, free < {})",
        info.mode.as_str(),
        u8::from(info.negate),
        info.occupied_thresh,
        info.free_thresh
    );
    println!(
        "  cells       {:.1} % free, {:.1} % occupied, {:.1} % unknown",
        100.0 * f.free,
        100.0 * f.occupied,
        100.0 * f.unknown
    );
    for w in &info.warnings {
        println!("  warning     {w}");
    }
    if !info.unknown_keys.is_empty() {
        println!(
            "  ignored     {} (keys Nav2 does not read)",
            info.unknown_keys.join(", ")
        );
    }
    match places {
        None => println!("  places      none ({} does not exist)", ppath.display()),
        Some(p) => {
            let list = |v: Vec<String>| {
                if v.is_empty() {
                    "none".to_string()
                } else {
                    v.join(", ")
                }
            };
            println!(
                "  places      {}",
                list(
                    p.places
                        .iter()
                        .map(|(n, q)| format!("{n} ({:.2}, {:.2})", q.x_m, q.y_m))
                        .collect()
                )
            );
            println!(
                "  sensors     {}",
                list(
                    p.sensors
                        .iter()
                        .map(|s| format!("{} {} ({:.2}, {:.2})", s.id, s.ble_address, s.x_m, s.y_m))
                        .collect()
                )
            );
            println!(
                "  zones       {}",
                list(
                    p.zones
                        .iter()
                        .map(|(n, z)| format!("{n} ({:.1} m²)", z.area_m2()))
                        .collect()
                )
            );
            println!(
                "  keepout     {}",
                list(
                    p.keepout
                        .iter()
                        .map(|(n, z)| format!("{n} ({:.1} m²)", z.area_m2()))
                        .collect()
                )
            );
        }
    }
    Outcome::Ok
}
