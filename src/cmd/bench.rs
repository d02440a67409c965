//! `rover bench`: how fast the simulator runs missions, in simulated
//! seconds per wall second.

use super::exec::{simulator, usage};
use crate::exec::record::{Outcome as RunOutcome, Report, RunDir};
use crate::exec::run::{self as run_loop, RunOptions};
use crate::exit::{Outcome, eprint_diags, read_mission};
use crate::mission::check::{self, Checked};
use crate::mission::plan::{Action, PlanStep};
use crate::source::Source;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// What `rover bench` runs when given no missions.
fn default_missions() -> Vec<PathBuf> {
    [
        "missions/known-sensors.mis",
        "missions/route.mis",
        "missions/test-course.mis",
        "missions/plant.mis",
    ]
    .into_iter()
    .map(PathBuf::from)
    .collect()
}

/// `rover bench`: each mission twice, into a temporary run folder: with no
/// camera at all, and as `exec` runs it (frames rendered for the obstacle
/// layer while the robot drives, and run through the detector while a
/// step looks, each at its rate).
/// `world` and `seed` (`--sim`, `--seed`) override each mission's own.
pub fn run(missions: &[PathBuf], world: Option<&Path>, seed: Option<u64>) -> Outcome {
    let defaults = default_missions();
    let missions = if missions.is_empty() {
        &defaults[..]
    } else {
        missions
    };
    let scratch = std::env::temp_dir().join(format!("rover-bench-{}", std::process::id()));
    println!(
        "{:<32} {:>8} {:>10} {:>12} {:>10} {:>12}",
        "mission", "sim s", "wall s", "x real time", "wall s", "x real time"
    );
    println!(
        "{:<32} {:>8} {:>23} {:>23}",
        "", "", "no camera", "as exec runs"
    );
    let mut worst = Outcome::Ok;
    for mission in missions {
        let (source, checked) = match checked_mission(mission, &scratch) {
            Ok(c) => c,
            Err(o) => return o,
        };
        let mut cells = Vec::new();
        let mut sim_s = 0.0;
        for camera in [false, true] {
            let sim = SimChoice { world, seed };
            let (report, _) =
                match bench_once(&checked, &source, mission, &scratch, camera, false, sim) {
                    Ok(r) => r,
                    Err(o) => return o,
                };
            if report.outcome != RunOutcome::Succeeded {
                worst = Outcome::Invalid;
            }
            sim_s = report.sim_time_s;
            cells.push(format!(
                "{:>10.2} {:>12.1}",
                report.wall_time_s,
                report.sim_time_s / report.wall_time_s.max(1e-9)
            ));
        }
        println!(
            "{:<32} {:>8.1} {} {}",
            mission.display(),
            sim_s,
            cells[0],
            cells[1]
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
    worst
}

/// `rover bench --record`: each mission as `exec` runs it (camera on),
/// with `run.mcap` recorded and without, one after the other on the same
/// seed: the wall time of each run and the recording's size.
pub fn run_record(missions: &[PathBuf], world: Option<&Path>, seed: Option<u64>) -> Outcome {
    let defaults = default_missions();
    let missions = if missions.is_empty() {
        &defaults[..]
    } else {
        missions
    };
    let scratch = std::env::temp_dir().join(format!("rover-bench-record-{}", std::process::id()));
    println!(
        "{:<32} {:>8} {:>12} {:>12} {:>9} {:>10}",
        "mission", "sim s", "wall s off", "wall s on", "cost", "run.mcap"
    );
    let mut worst = Outcome::Ok;
    for mission in missions {
        let (source, checked) = match checked_mission(mission, &scratch) {
            Ok(c) => c,
            Err(o) => return o,
        };
        let mut wall_s = [0.0; 2];
        let mut sim_s = 0.0;
        let mut size_bytes = 0;
        for (i, record) in [false, true].into_iter().enumerate() {
            let sim = SimChoice { world, seed };
            let (report, dir) =
                match bench_once(&checked, &source, mission, &scratch, true, record, sim) {
                    Ok(r) => r,
                    Err(o) => return o,
                };
            if report.outcome != RunOutcome::Succeeded {
                worst = Outcome::Invalid;
            }
            sim_s = report.sim_time_s;
            wall_s[i] = report.wall_time_s;
            if record {
                size_bytes = std::fs::metadata(dir.join("run.mcap")).map_or(0, |m| m.len());
            }
        }
        println!(
            "{:<32} {:>8.1} {:>12.2} {:>12.2} {:>8.1}% {:>7.1} MB",
            mission.display(),
            sim_s,
            wall_s[0],
            wall_s[1],
            100.0 * (wall_s[1] - wall_s[0]) / wall_s[0].max(1e-9),
            size_bytes as f64 / 1e6
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
    worst
}

/// A mission read and checked, its diagnostics printed when it is not valid.
/// The checked mission, its `map room` steps saving under `scratch`.
fn checked_mission(mission: &Path, scratch: &Path) -> Result<(Source, Checked), Outcome> {
    let source = read_mission(mission)?;
    match check::check_source(&source) {
        Ok(mut c) => {
            let maps = scratch.join("maps");
            std::fs::create_dir_all(&maps)
                .map_err(|e| usage(format!("cannot create {}: {e}", maps.display())))?;
            save_maps_into(&mut c.plan.steps, &maps);
            Ok((source, c))
        }
        Err(diags) => {
            eprint_diags(&diags, Some(&source));
            Err(Outcome::Invalid)
        }
    }
}

/// A benchmark leaves the workspace as it was: `map room` saves into
/// `dir`, not where the mission says, which may hold the room's real map
/// (a simulated survey replaced it before).
fn save_maps_into(steps: &mut [PlanStep], dir: &Path) {
    for step in steps {
        if let Action::MapRoom {
            save_to: Some(path),
            ..
        } = &mut step.action
        {
            if let Some(name) = path.file_name() {
                *path = dir.join(name);
            }
        }
        for body in step.action.body_mut() {
            save_maps_into(body, dir);
        }
    }
}

/// The world and seed to simulate (`None`: the mission's own).
#[derive(Clone, Copy)]
struct SimChoice<'a> {
    world: Option<&'a Path>,
    seed: Option<u64>,
}

/// One run of `mission` as `exec` makes it, into a fresh run folder under
/// `scratch`: its report and the folder.
fn bench_once(
    checked: &Checked,
    source: &Source,
    mission: &Path,
    scratch: &Path,
    camera: bool,
    record: bool,
    choice: SimChoice,
) -> Result<(Report, PathBuf), Outcome> {
    let (mut sim, truth_layout) =
        simulator(checked, mission, choice.world, choice.seed, None, camera)?;
    let stem = mission
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut dir = RunDir::create(scratch, &stem)
        .map_err(|e| usage(format!("cannot create {}: {e}", scratch.display())))?;
    let options = RunOptions {
        realtime: false,
        interrupt: Arc::new(AtomicBool::new(false)),
        progress: None,
        truth_layout: Some(truth_layout),
        record,
    };
    let report = run_loop::run(
        checked,
        &source.text,
        &mut sim,
        &mut dir,
        None,
        &options,
        None,
    )
    .map_err(usage)?;
    Ok((report, dir.path))
}
