//! `rover report RUN [--html OUT] [--store PATH]`: the run report, one
//! self-contained HTML page (default `RUN/report.html`).

use super::render::{add_run, check_mission};
use crate::exit::Outcome;
use crate::report::html::{self, Extras, Figure};
use crate::report::map_picture::{self, Overlay};
use crate::report::plots::{self, Series};
use crate::report::run_folder::RunFolder;
use crate::store::{Filter, Store, StoredReading, time};
use plotters::style::RGBColor;
use std::path::Path;

pub fn run(dir: &Path, out: Option<&Path>, store: Option<&Path>) -> Outcome {
    let run = match RunFolder::load(dir) {
        Ok(r) => r,
        Err((outcome, e)) => {
            eprintln!("error: {e}");
            return outcome;
        }
    };
    let (map, map_missing) = match map_figure(&run) {
        Ok(f) => (Some(f), None),
        Err(why) => (None, Some(why)),
    };
    let (store, store_note) = open_store(store);
    let stored: Vec<StoredReading> = match (&store, &run.store_run_id) {
        (Some(s), Some(id)) => s.run_readings(id).unwrap_or_default(),
        _ => Vec::new(),
    };
    let store_note = match (&store, &run.store_run_id) {
        (Some(_), Some(id)) => format!(
            "{store_note}: {} of this run's readings (run {id})",
            stored.len()
        ),
        (Some(_), None) => format!("{store_note}: the run folder names no run of it"),
        (None, _) => store_note,
    };
    let trends = store.as_ref().map(|s| trends(s, &run)).unwrap_or_default();
    let extras = Extras {
        map,
        map_missing,
        plots: tracking_plots(&run),
        trends,
        stored: &stored,
        store_note,
    };
    let page = html::page(&run, &extras);
    let default_out = dir.join("report.html");
    let out = out.unwrap_or(&default_out);
    match crate::files::write_atomically(out, page.as_bytes()) {
        Ok(()) => {
            println!("{}", out.display());
            Outcome::Ok
        }
        Err(e) => {
            eprintln!(
                "error: cannot write {}: {}",
                out.display(),
                crate::yaml::io_reason(&e)
            );
            Outcome::IoError
        }
    }
}

/// The map with the mission's route and the run on it; `Err` says why not.
fn map_figure(run: &RunFolder) -> Result<Figure, String> {
    // The mission file as `rover exec` was given it: from the folder it ran
    // in, which is here or, for the default `runs/<run>`, two levels up.
    let given = Path::new(&run.report.mission_file);
    let beside = run
        .path
        .parent()
        .and_then(Path::parent)
        .map(|p| p.join(given));
    let mission = match beside {
        Some(b) if !given.is_file() && b.is_file() => b,
        _ => given.to_path_buf(),
    };
    let mission = mission.as_path();
    // The checker prints its own errors; the page says it in a line.
    let checked = check_mission(mission)
        .map_err(|_| format!("the mission {} does not check here", mission.display()))?;
    let Some(b) = &checked.bundle else {
        return Err(format!("the mission {} names no map", mission.display()));
    };
    let mut overlay = Overlay {
        title: format!("mission \"{}\"", checked.plan.name),
        places: Some(&b.places),
        route_m: crate::mission::summary::summarize(&checked).route_m,
        ..Overlay::default()
    };
    add_run(&mut overlay, run);
    let png = map_picture::draw(&b.map.grid, &overlay)?;
    Ok(Figure {
        title: format!(
            "{} with the planned route and the driven path",
            b.path.display()
        ),
        png,
    })
}

fn open_store(store: Option<&Path>) -> (Option<Store>, String) {
    let path = match store.map_or_else(crate::store::default_path, |p| Ok(p.to_path_buf())) {
        Ok(p) => p,
        Err(e) => return (None, format!("no readings store: {e}")),
    };
    match Store::open_existing(&path) {
        Ok(s) => (Some(s), format!("readings store {}", path.display())),
        Err(e) => (None, format!("no readings store: {e}")),
    }
}

/// Each sensor the run read: its RMS over every run the store holds.
fn trends(store: &Store, run: &RunFolder) -> Vec<Figure> {
    let mut sensors: Vec<String> = run
        .report
        .readings
        .iter()
        .map(|r| {
            r.sensor
                .clone()
                .unwrap_or_else(|| r.reading.address.clone())
        })
        .collect();
    sensors.sort();
    sensors.dedup();
    sensors
        .into_iter()
        .filter_map(|sensor| {
            let readings = store
                .readings(&Filter {
                    sensor: Some(sensor.clone()),
                    ..Filter::default()
                })
                .ok()?;
            let first = readings.first()?;
            let (quantity, unit) = (first.quantity.clone(), first.unit.clone());
            let points: Vec<(i64, f64)> = readings
                .iter()
                .filter(|r| r.unit == unit && r.quantity == quantity && r.rms().is_finite())
                .filter_map(|r| Some((time::parse(&r.time_utc).ok()?, r.rms())))
                .collect();
            let title = format!("{sensor}: the RMS of each reading");
            let png = super::readings::draw(&points, &title, &format!("{quantity} ({unit}), RMS"))
                .ok()?;
            Some(Figure {
                title: format!("{title} ({} readings in the store)", points.len()),
                png,
            })
        })
        .collect()
}

fn tracking_plots(run: &RunFolder) -> Vec<Figure> {
    let cte = Series {
        name: "cross-track error",
        color: RGBColor(30, 90, 220),
        points: run
            .poses
            .iter()
            .map(|p| (p.t_s, p.cross_track_error_m))
            .collect(),
    };
    let pose = Series {
        name: "|true − estimated| position",
        color: RGBColor(200, 60, 200),
        points: run
            .poses
            .iter()
            .filter_map(|p| Some((p.t_s, p.position_error_m()?)))
            .collect(),
    };
    let mut out = Vec::new();
    for (title, s) in [
        ("cross-track error", cte),
        ("pose error (simulation: against the true pose)", pose),
    ] {
        if let Ok(Some(png)) = plots::over_time(title, "metres", &[s]) {
            out.push(Figure {
                title: title.to_string(),
                png,
            });
        }
    }
    out
}
