//! `rover render MAP.yaml [--mission M] [--run RUN] --png OUT` and
//! `rover check --png OUT`: the map picture of `report::map_picture`, with a
//! mission's planned route (planned as `rover check` plans it) and what a
//! run did.

use crate::exit::{Outcome, eprint_diags, read_mission};
use crate::map::Map;
use crate::mission::check::{Checked, check_source};
use crate::mission::summary::summarize;
use crate::report::map_picture::{self, Overlay};
use crate::report::run_folder::RunFolder;
use std::path::Path;

pub fn run(map_path: &Path, mission: Option<&Path>, run: Option<&Path>, png: &Path) -> Outcome {
    let checked = match mission.map(check_mission).transpose() {
        Ok(c) => c,
        Err(o) => return o,
    };
    if let (Some(c), Some(m)) = (&checked, mission)
        && !same_map(c, map_path)
    {
        let theirs = c
            .plan
            .map
            .as_ref()
            .map_or("no map".to_string(), |p| format!("map {}", p.display()));
        eprintln!(
            "error: {}: the mission is for {theirs}, not {}\n  help: render it on its own map, or leave --mission out",
            m.display(),
            map_path.display()
        );
        return Outcome::Invalid;
    }
    let (map, places) = match super::load_map_and_places(map_path) {
        Ok(m) => m,
        Err(o) => return o,
    };
    let run = match run.map(RunFolder::load).transpose() {
        Ok(r) => r,
        Err((outcome, e)) => {
            eprintln!("error: {e}");
            return outcome;
        }
    };
    let mut overlay = Overlay {
        title: map_path.display().to_string(),
        places: Some(&places),
        ..Overlay::default()
    };
    if let Some(c) = &checked {
        overlay.title = format!("{}: mission \"{}\"", overlay.title, c.plan.name);
        overlay.route_m = summarize(c).route_m;
    }
    if let Some(r) = &run {
        add_run(&mut overlay, r);
    }
    let outcome = write_picture(&map, &overlay, png);
    if outcome == Outcome::Ok {
        println!("{}", png.display());
    }
    outcome
}

/// `rover check --png OUT`, after the mission checked valid.
pub fn check_png(checked: &Checked, png: &Path) -> Outcome {
    let Some(b) = &checked.bundle else {
        eprintln!(
            "error: {}: the mission names no map, so there is no route to draw",
            checked.plan.source.display()
        );
        return Outcome::Invalid;
    };
    let overlay = Overlay {
        title: format!("mission \"{}\"", checked.plan.name),
        places: Some(&b.places),
        route_m: summarize(checked).route_m,
        ..Overlay::default()
    };
    write_picture(&b.map, &overlay, png)
}

/// What a run did: its routes, the driven path, obstacles, bumps and the sensors the camera found.
pub fn add_run(overlay: &mut Overlay, run: &RunFolder) {
    overlay.title = format!("{}; run {}", overlay.title, run_name(run));
    overlay.run_routes_m = run.routes_m.clone();
    overlay.true_path_m = run.poses.iter().filter_map(|p| p.true_m).collect();
    overlay.estimated_path_m = run.poses.iter().map(|p| p.estimated_m).collect();
    overlay.obstacles_m = run.obstacles_m.clone();
    overlay.bumps_m = run.bumps_m.clone();
    overlay.detected_m = run
        .report
        .sensors_detected
        .iter()
        .map(|d| {
            (
                d.listed_id.clone().unwrap_or_else(|| d.id.clone()),
                d.x_m,
                d.y_m,
            )
        })
        .collect();
}

fn run_name(run: &RunFolder) -> String {
    run.path.file_name().map_or_else(
        || run.path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Check a mission as `rover check` does; errors are printed.
pub fn check_mission(path: &Path) -> Result<Checked, Outcome> {
    let source = read_mission(path)?;
    check_source(&source).map_err(|diags| {
        eprint_diags(&diags, Some(&source));
        eprintln!("{}: the mission is not valid", path.display());
        Outcome::Invalid
    })
}

fn same_map(checked: &Checked, map_path: &Path) -> bool {
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    checked
        .plan
        .map
        .as_deref()
        .is_some_and(|m| canon(m) == canon(map_path))
}

fn write_picture(map: &Map, overlay: &Overlay, png: &Path) -> Outcome {
    let bytes = match map_picture::draw(&map.grid, overlay) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: cannot draw the picture: {e}");
            return Outcome::IoError;
        }
    };
    match crate::files::write_atomically(png, &bytes) {
        Ok(()) => Outcome::Ok,
        Err(e) => {
            eprintln!(
                "error: cannot write {}: {}",
                png.display(),
                crate::yaml::io_reason(&e)
            );
            Outcome::IoError
        }
    }
}
