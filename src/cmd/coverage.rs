//! `rover map coverage MAP.yaml --spacing 1.0m [--zone NAME] [--png OUT] [--json]`:
//! the coverage planner on a map bundle (its places sidecar too, for zones,
//! keepout and the start), with its figures and a picture.
//!
//! The robot is the seed's ([`RobotProfile::default`]): its footprint for
//! where the centre may go, its camera's range and field of view for the
//! wall view. A differential drive turns on the spot, so the view poses
//! are planned spinning; the figure for the camera looking ahead while it
//! drives the path is printed beside them.

use super::picture::Picture;
use crate::diagnostic::{Diagnostic, did_you_mean};
use crate::exit::{Outcome, eprint_diags};
use crate::map::Map;
use crate::places::{Places, places_path};
use crate::plan::coverage::{
    Coverage, CoverageError, CoverageParams, LegKind, WallViewParams, plan_coverage,
};
use crate::profile::RobotProfile;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

const SWEEP_COLOUR: [u8; 3] = [220, 30, 30];
const TRANSIT_COLOUR: [u8; 3] = [40, 90, 230];
const POSE_COLOUR: [u8; 3] = [0, 150, 60];
const WALL_SEEN: [u8; 3] = [30, 170, 90];
const WALL_UNSEEN: [u8; 3] = [255, 150, 0];
const WALL_HIDDEN: [u8; 3] = [200, 0, 200];

/// The `rover map coverage` subcommand.
pub fn run(
    map_path: &Path,
    spacing_m: f64,
    zone: Option<&str>,
    png: Option<&Path>,
    json: bool,
) -> Outcome {
    let t0 = Instant::now();
    let (map, places) = match super::load_map_and_places(map_path) {
        Ok(m) => m,
        Err(o) => return o,
    };
    let ppath = places_path(map_path);
    let zone_polygon = match zone {
        None => None,
        Some(name) => match places.zones.get(name) {
            Some(z) => Some(z.clone()),
            None => {
                eprint_diags(&[unknown_zone(&ppath, name, &places)], None);
                return Outcome::Invalid;
            }
        },
    };
    let load = t0.elapsed();

    let profile = RobotProfile::default();
    let t1 = Instant::now();
    let start = ["start", "dock"]
        .iter()
        .find_map(|n| places.places.get(*n))
        .map(|p| (p.x_m, p.y_m));
    let traversable = crate::bundle::traversability(&map, &places, profile.footprint_radius_m);
    let inflate = t1.elapsed();

    let params = CoverageParams {
        spacing_m,
        start_m: start,
        wall_view: WallViewParams {
            detection_range_m: profile.camera.detection_range_m,
            field_of_view_deg: profile.camera.field_of_view_deg,
            spin_at_viewpoints: true,
            ..WallViewParams::default()
        },
    };
    let coverage = match plan_coverage(&map.grid, &traversable, zone_polygon.as_ref(), &params) {
        Ok(c) => c,
        Err(e) => {
            let help = match e {
                CoverageError::NoFreeSpace => format!(
                    "the robot needs {} m from walls and unknown space; is the map empty, or all unknown?",
                    profile.footprint_radius_m
                ),
                CoverageError::EmptyZone => format!(
                    "check the polygon of zone `{}` in {}: it must hold free space at least {} m from walls and outside keepout zones",
                    zone.unwrap_or_default(),
                    ppath.display(),
                    profile.footprint_radius_m
                ),
                CoverageError::BadSpacing(_) => "write e.g. `--spacing 1.0m`".to_string(),
                CoverageError::GridMismatch { .. } => String::new(),
            };
            let d = Diagnostic::file_error(map_path, e.to_string());
            eprint_diags(
                &[if help.is_empty() {
                    d
                } else {
                    d.with_help(help)
                }],
                None,
            );
            return Outcome::Invalid;
        }
    };

    if let Some(out) = png {
        let picture = picture(&map, &coverage);
        if let Err(e) = picture.save(out) {
            eprintln!("error: {}: cannot write the picture: {e}", out.display());
            return Outcome::IoError;
        }
    }

    let mut times: Vec<(&str, f64)> = vec![
        ("load", load.as_secs_f64() * 1e3),
        ("inflate", inflate.as_secs_f64() * 1e3),
    ];
    times.extend(
        coverage
            .times
            .iter()
            .map(|(n, d)| (*n, d.as_secs_f64() * 1e3)),
    );
    let report = if json {
        render_json(
            map_path, zone, spacing_m, &profile, &params, &coverage, &times,
        )
    } else {
        render_text(map_path, zone, spacing_m, &profile, &coverage, &times)
    };
    // A closed pipe (`| head`) is not worth a panic.
    let _ = std::io::stdout().lock().write_all(report.as_bytes());
    Outcome::Ok
}

fn unknown_zone(ppath: &Path, name: &str, places: &Places) -> Diagnostic {
    let d = Diagnostic::file_error(ppath, format!("unknown zone `{name}`"));
    match did_you_mean(name, places.zones.keys().map(String::as_str)) {
        Some(s) => d.with_help(format!("did you mean `{s}`?")),
        None if places.zones.is_empty() => d.with_help(format!(
            "{} defines no zones; add one under `zones:`",
            ppath.display()
        )),
        None => d.with_help(format!(
            "the zones are {}",
            places
                .zones
                .keys()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}

fn render_text(
    map_path: &Path,
    zone: Option<&str>,
    spacing_m: f64,
    profile: &RobotProfile,
    c: &Coverage,
    times: &[(&str, f64)],
) -> String {
    let mut out = String::new();
    let res = c.region.cells.resolution_m;
    let w = &c.walls;
    let _ = writeln!(
        out,
        "coverage {}{}, lanes {spacing_m} m apart",
        map_path.display(),
        zone.map(|z| format!(" (zone {z})")).unwrap_or_default()
    );
    let _ = writeln!(
        out,
        "  robot      footprint radius {} m; camera {}° wide, {} m range, spinning at view poses",
        profile.footprint_radius_m,
        profile.camera.field_of_view_deg,
        profile.camera.detection_range_m
    );
    let _ = writeln!(
        out,
        "  cells      {} boustrophedon cells over {:.1} m²{}",
        c.decomposition.cells.len(),
        c.area.region_cells as f64 * res * res,
        if c.region.unreachable_cells > 0 {
            format!(
                " ({:.1} m² unreachable, left out)",
                c.region.unreachable_cells as f64 * res * res
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        out,
        "  path       {:.1} m ({:.1} m of it between cells), {} turn points",
        c.length_m,
        c.transit_length_m(),
        c.points_m.len()
    );
    let _ = writeln!(
        out,
        "  area       {:.1} % of the traversable floor within {:.2} m of the path ({:.1} % of all free floor)",
        100.0 * c.area.region_fraction(),
        c.area.swath_radius_m,
        100.0 * c.area.floor_fraction()
    );
    let _ = writeln!(
        out,
        "  walls      {:.1} % of the visible wall seen, {:.1} % of all ({:.1} m, {:.1} m visible) from {} view poses",
        100.0 * w.seen_of_visible(),
        100.0 * w.seen_of_all(),
        w.wall_cells() as f64 * res,
        w.visible_cells() as f64 * res,
        w.poses.len()
    );
    let _ = writeln!(
        out,
        "  driving    {:.1} % of the visible wall seen looking ahead along the path",
        100.0 * w.driving_of_visible()
    );
    let _ = writeln!(
        out,
        "  times      {}",
        times
            .iter()
            .map(|(n, ms)| format!("{n} {ms:.1} ms"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    out
}

fn render_json(
    map_path: &Path,
    zone: Option<&str>,
    spacing_m: f64,
    profile: &RobotProfile,
    params: &CoverageParams,
    c: &Coverage,
    times: &[(&str, f64)],
) -> String {
    let res = c.region.cells.resolution_m;
    let w = &c.walls;
    let times: serde_json::Map<String, serde_json::Value> = times
        .iter()
        .map(|(n, ms)| (n.to_string(), serde_json::json!(ms)))
        .collect();
    let out = serde_json::json!({
        "map": map_path.display().to_string(),
        "zone": zone,
        "spacing_m": spacing_m,
        "footprint_radius_m": profile.footprint_radius_m,
        "wall_view": params.wall_view,
        "cells": c.decomposition.cells.len(),
        "unreachable_cells": c.region.unreachable_cells,
        "path": {
            "length_m": c.length_m,
            "transit_length_m": c.transit_length_m(),
            "points_m": c.points_m.iter().map(|&(x, y)| [x, y]).collect::<Vec<_>>(),
        },
        "area": {
            "swath_radius_m": c.area.swath_radius_m,
            "covered_fraction": c.area.region_fraction(),
            "floor_covered_fraction": c.area.floor_fraction(),
            "region_m2": c.area.region_cells as f64 * res * res,
            "floor_m2": c.area.floor_cells as f64 * res * res,
        },
        "walls": {
            "wall_cells": w.wall_cells(),
            "visible_cells": w.visible_cells(),
            "seen_cells": w.seen_cells(),
            "wall_length_m": w.wall_cells() as f64 * res,
            "seen_of_visible": w.seen_of_visible(),
            "seen_of_all": w.seen_of_all(),
            "driving_seen_of_visible": w.driving_of_visible(),
            "candidates": w.candidates,
        },
        "viewpoints": w.poses.iter().map(|p| serde_json::json!({
            "x_m": p.x_m,
            "y_m": p.y_m,
            "heading_deg": p.heading_rad.to_degrees(),
            "new_wall_cells": p.new_wall_cells,
        })).collect::<Vec<_>>(),
        "times_ms": times,
    });
    serde_json::to_string_pretty(&out).unwrap_or_default() + "\n"
}

/// The map in grey, each cell tinted, walls by whether they were seen, the
/// path (sweeps red, transits blue) and the view poses with their headings.
fn picture(map: &Map, c: &Coverage) -> Picture {
    let mut pic = Picture::of_grid(&map.grid);
    let label = &c.decomposition.label;
    for id in 0..c.decomposition.cells.len() {
        let mask: Vec<bool> = label.iter().map(|&l| l == id as u32).collect();
        pic.tint(&mask, palette(id));
    }
    let w = &c.walls;
    for (k, &(x, y)) in w.walls.iter().enumerate() {
        let colour = match (w.seen[k], w.visible[k]) {
            (true, _) => WALL_SEEN,
            (false, true) => WALL_UNSEEN,
            (false, false) => WALL_HIDDEN,
        };
        pic.set(x, y, colour);
    }
    for leg in &c.legs {
        let colour = match leg.kind {
            LegKind::Sweep { .. } => SWEEP_COLOUR,
            LegKind::Transit => TRANSIT_COLOUR,
        };
        for pair in leg.cells.windows(2) {
            pic.line(pair[0], pair[1], colour);
        }
    }
    let yaw = map.grid.origin_yaw_rad;
    for p in &w.poses {
        let reach = 6.0;
        let (dx, dy) = ((p.heading_rad - yaw).cos(), (p.heading_rad - yaw).sin());
        let tip = (
            (p.cell.0 as f64 + reach * dx).round().max(0.0) as usize,
            (p.cell.1 as f64 + reach * dy).round().max(0.0) as usize,
        );
        pic.line(p.cell, tip, POSE_COLOUR);
        pic.dot(p.cell, 2, POSE_COLOUR);
    }
    pic
}

/// Light, distinct tints (golden-angle hues).
fn palette(i: usize) -> [u8; 3] {
    let hue = (i as f64 * 137.508) % 360.0;
    let (s, v) = (0.45, 1.0);
    let c = v * s;
    let x = c * (1.0 - ((hue / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (hue / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r, g, b].map(|u| ((u + m) * 255.0).round() as u8)
}
