//! `rover plan MAP.yaml --from X,Y --to X,Y` and `rover map roadmap MAP.yaml`:
//! the route planner on a map bundle, with its figures and a picture.

use super::picture::Picture;
use crate::exit::Outcome;
use crate::map::Map;
use crate::plan::{RoadmapPlanner, Skeletonize, smooth};
use crate::profile::RobotProfile;
use std::path::Path;
use std::time::Instant;

/// Samples of the smoothed path are at most this far apart. Rover's choice.
const SAMPLE_STEP_M: f64 = 0.05;

/// A point typed as `X,Y` in metres.
pub fn parse_point(s: &str) -> Result<(f64, f64), String> {
    let (x, y) = s
        .split_once(',')
        .ok_or_else(|| format!("`{s}` is not a point; write X,Y in metres, e.g. 1.5,2"))?;
    let num = |t: &str| {
        t.trim()
            .trim_end_matches('m')
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{t}` in `{s}` is not a number of metres"))
    };
    Ok((num(x)?, num(y)?))
}

struct Loaded {
    map: Map,
    planner: RoadmapPlanner,
    load_us: u128,
    inflate_us: u128,
}

fn load(map_path: &Path, skeletonize: Skeletonize) -> Result<Loaded, Outcome> {
    let t0 = Instant::now();
    let (map, places) = super::load_map_and_places(map_path)?;
    let t1 = Instant::now();
    let profile = RobotProfile::default();
    let traversable = crate::bundle::traversability(&map, &places, profile.footprint_radius_m);
    if !traversable.free.iter().any(|&f| f) {
        eprintln!(
            "error: {}: the map has no free space wide enough for the robot ({} m radius)",
            map_path.display(),
            profile.footprint_radius_m
        );
        return Err(Outcome::Invalid);
    }
    let t2 = Instant::now();
    let planner = RoadmapPlanner::new(traversable, skeletonize);
    Ok(Loaded {
        map,
        planner,
        load_us: (t1 - t0).as_micros(),
        inflate_us: (t2 - t1).as_micros(),
    })
}

pub fn run_plan(
    map_path: &Path,
    from: (f64, f64),
    to: (f64, f64),
    json: bool,
    png: Option<&Path>,
    skeletonize: Skeletonize,
) -> Outcome {
    let l = match load(map_path, skeletonize) {
        Ok(l) => l,
        Err(o) => return o,
    };
    let grid = &l.map.grid;
    let res = grid.resolution_m;
    let cell = |p: (f64, f64), what: &str| {
        grid.world_to_cell(p.0, p.1).ok_or_else(|| {
            eprintln!(
                "error: the {what} ({}, {}) is outside the map (x {:.2}..{:.2} m, y {:.2}..{:.2} m)",
                p.0,
                p.1,
                grid.origin_x_m,
                grid.origin_x_m + grid.width_m(),
                grid.origin_y_m,
                grid.origin_y_m + grid.height_m()
            );
            Outcome::Invalid
        })
    };
    let (start, goal) = match (cell(from, "start"), cell(to, "goal")) {
        (Ok(s), Ok(g)) => (s, g),
        (Err(o), _) | (_, Err(o)) => return o,
    };
    let path = match l.planner.plan(start, goal) {
        Ok(p) => p,
        Err(e) => {
            eprintln!(
                "error: {}: from ({}, {}) to ({}, {}): {e}",
                map_path.display(),
                from.0,
                from.1,
                to.0,
                to.1
            );
            return Outcome::Invalid;
        }
    };
    let t = Instant::now();
    let mut turns_m: Vec<(f64, f64)> = path
        .turns
        .iter()
        .map(|&(cx, cy)| grid.cell_to_world(cx, cy))
        .collect();
    // The ends are the points asked for, not their cells' centres.
    if let Some(first) = turns_m.first_mut() {
        *first = from;
    }
    if let Some(last) = turns_m.last_mut() {
        *last = to;
    }
    let samples = smooth(&turns_m, SAMPLE_STEP_M, &l.planner.traversable, |x, y| {
        grid.world_to_cell(x, y)
    });
    let smooth_us = t.elapsed().as_micros();
    let length_m: f64 = samples
        .windows(2)
        .map(|w| ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt())
        .sum();
    let b = &l.planner.build_times;
    let times = serde_json::json!({
        "load_us": l.load_us, "inflate_us": l.inflate_us, "clearance_us": b.clearance_us,
        "skeleton_us": b.skeleton_us, "roadmap_us": b.roadmap_us, "search_us": path.search_us, "smooth_us": smooth_us,
    });
    if let Some(out) = png {
        let mut pic = Picture::of_grid(grid);
        pic.tint(
            &l.planner
                .traversable
                .free
                .iter()
                .map(|f| !f)
                .collect::<Vec<_>>(),
            [120, 160, 230],
        );
        for (i, &s) in l.planner.skeleton.iter().enumerate() {
            if s {
                pic.set(i % grid.width, i / grid.width, [140, 200, 140]);
            }
        }
        let cells: Vec<(usize, usize)> = samples
            .iter()
            .filter_map(|&(x, y)| grid.world_to_cell(x, y))
            .collect();
        for w in cells.windows(2) {
            pic.line(w[0], w[1], [220, 30, 30]);
        }
        pic.dot(start, 2, [30, 150, 30]);
        pic.dot(goal, 2, [200, 120, 0]);
        if let Err(e) = pic.save(out) {
            eprintln!("error: cannot write {}: {e}", out.display());
            return Outcome::IoError;
        }
    }
    if json {
        let out = serde_json::json!({
            "map": map_path.display().to_string(),
            "from": [from.0, from.1], "to": [to.0, to.1],
            "route": path.route,
            "length_m": length_m,
            "turns_length_m": path.length_cells * res,
            "min_clearance_m": path.min_clearance_cells * res,
            "turns": path.turns.iter().map(|&(cx, cy)| grid.cell_to_world(cx, cy)).collect::<Vec<_>>(),
            "path": samples,
            "times": times,
        });
        println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
    } else {
        println!(
            "path from ({}, {}) to ({}, {}) on {}",
            from.0,
            from.1,
            to.0,
            to.1,
            map_path.display()
        );
        println!(
            "  route          {:?}, {} turn points, {} samples",
            path.route,
            path.turns.len(),
            samples.len()
        );
        println!(
            "  length         {length_m:.2} m (through the turn points: {:.2} m)",
            path.length_cells * res
        );
        println!(
            "  min clearance  {:.2} m (to the inflated obstacles; add {} m for the walls themselves)",
            path.min_clearance_cells * res,
            RobotProfile::default().footprint_radius_m
        );
        println!(
            "  times          load {} µs, inflate {} µs, clearance {} µs, skeleton {} µs, roadmap {} µs, search {} µs, smooth {} µs",
            l.load_us,
            l.inflate_us,
            b.clearance_us,
            b.skeleton_us,
            b.roadmap_us,
            path.search_us,
            smooth_us
        );
    }
    Outcome::Ok
}

pub fn run_roadmap(
    map_path: &Path,
    json: bool,
    png: Option<&Path>,
    skeletonize: Skeletonize,
) -> Outcome {
    let l = match load(map_path, skeletonize) {
        Ok(l) => l,
        Err(o) => return o,
    };
    let grid = &l.map.grid;
    let res = grid.resolution_m;
    let r = &l.planner.roadmap;
    let b = &l.planner.build_times;
    if let Some(out) = png {
        let mut pic = Picture::of_grid(grid);
        pic.tint(
            &l.planner
                .traversable
                .free
                .iter()
                .map(|f| !f)
                .collect::<Vec<_>>(),
            [120, 160, 230],
        );
        for e in &r.edges {
            for &c in &e.cells {
                pic.set(c.0, c.1, [30, 140, 30]);
            }
        }
        for n in &r.nodes {
            pic.dot(n.cell, 1, [200, 30, 30]);
        }
        if let Err(e) = pic.save(out) {
            eprintln!("error: cannot write {}: {e}", out.display());
            return Outcome::IoError;
        }
    }
    let total_m: f64 = r.edges.iter().map(|e| e.length_cells * res).sum();
    if json {
        let nodes: Vec<_> = r.nodes.iter().map(|n| serde_json::json!({ "position_m": grid.cell_to_world(n.cell.0, n.cell.1), "kind": n.kind })).collect();
        let edges: Vec<_> = r
            .edges
            .iter()
            .map(|e| serde_json::json!({ "a": e.a, "b": e.b, "length_m": e.length_cells * res, "min_clearance_m": e.min_clearance_cells * res }))
            .collect();
        let out = serde_json::json!({
            "map": map_path.display().to_string(), "nodes": nodes, "edges": edges, "total_length_m": total_m,
            "times": { "load_us": l.load_us, "inflate_us": l.inflate_us, "clearance_us": b.clearance_us, "skeleton_us": b.skeleton_us, "roadmap_us": b.roadmap_us },
        });
        println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
    } else {
        let min_c = r
            .edges
            .iter()
            .map(|e| e.min_clearance_cells)
            .fold(f64::INFINITY, f64::min);
        println!("roadmap of {}", map_path.display());
        println!(
            "  nodes          {} ({} junctions, {} ends)",
            r.nodes.len(),
            r.nodes
                .iter()
                .filter(|n| n.kind == crate::plan::NodeKind::Junction)
                .count(),
            r.nodes
                .iter()
                .filter(|n| n.kind == crate::plan::NodeKind::End)
                .count()
        );
        println!(
            "  edges          {}, {total_m:.1} m in all, min clearance {:.2} m",
            r.edges.len(),
            if min_c.is_finite() { min_c * res } else { 0.0 }
        );
        println!(
            "  times          load {} µs, inflate {} µs, clearance {} µs, skeleton {} µs, roadmap {} µs",
            l.load_us, l.inflate_us, b.clearance_us, b.skeleton_us, b.roadmap_us
        );
    }
    Outcome::Ok
}
