//! The `planner` slot: a route from the robot's pose to a goal, on the map
//! bundle plus the obstacles the lidar and the bumper have added.
//!
//! - `roadmap` (the seed's, DESIGN.md §3.6): the skeleton roadmap of the
//!   map inflated by the footprint plus a clearance margin, A* over its
//!   nodes, line-of-sight shortcut, cubic spline. Once the lidar has seen
//!   something the map lacks, the roadmap no longer holds: grid A* on the
//!   map plus the obstacles, with the margin where there is room, else with
//!   the bare footprint, then the spline.
//! - `grid`: that fallback alone, always, with straight segments between
//!   the shortcut's turn points (no spline).

use super::PlannerKind;
use crate::bundle::{Bundle, CLEARANCE_MARGIN_M};
use crate::plan::{
    Footprint, ObstacleLayer, Traversability, densify, grid_astar, nearest_free, shortcut, smooth,
};
use crate::robot::Pose2;

/// Path points handed to the follower, at most this far apart. Not in the seed.
pub const PATH_STEP_M: f64 = 0.1;

/// What a route is planned on and between.
pub struct RouteRequest<'a> {
    pub bundle: &'a Bundle,
    pub obstacles: &'a ObstacleLayer,
    pub footprint_radius_m: f64,
    pub from: Pose2,
    pub to: (f64, f64),
    /// The goal as the mission names it, for messages.
    pub label: &'a str,
}

pub trait Planner {
    /// Points at most [`PATH_STEP_M`] apart from the pose to the goal, or
    /// why there is no route.
    fn route(&self, request: &RouteRequest) -> Result<Vec<(f64, f64)>, String>;
}

pub fn new_planner(kind: PlannerKind) -> Box<dyn Planner> {
    match kind {
        PlannerKind::Roadmap => Box::new(RoadmapRoute),
        PlannerKind::Grid => Box::new(GridRoute),
    }
}

struct RoadmapRoute;
struct GridRoute;

impl Planner for RoadmapRoute {
    fn route(&self, r: &RouteRequest) -> Result<Vec<(f64, f64)>, String> {
        let (from, to) = cells(r)?;
        let planner = r.bundle.planner();
        if r.obstacles.count() == 0
            && let Some(start) = nearest_free(&planner.traversable, from)
            && let Ok(p) = planner.plan(start, to)
        {
            return Ok(finish(r, &p.turns, Some(&planner.traversable)));
        }
        let (t, turns) = grid_route(r, from, to)?;
        Ok(finish(r, &turns, Some(&t)))
    }
}

impl Planner for GridRoute {
    fn route(&self, r: &RouteRequest) -> Result<Vec<(f64, f64)>, String> {
        let (from, to) = cells(r)?;
        let (_, turns) = grid_route(r, from, to)?;
        Ok(finish(r, &turns, None))
    }
}

/// A grid cell, (column, row).
type Cell = (usize, usize);

fn cells(r: &RouteRequest) -> Result<(Cell, Cell), String> {
    let grid = &r.bundle.map.grid;
    let from = grid.world_to_cell(r.from.x_m, r.from.y_m).ok_or_else(|| {
        format!(
            "the robot ({:.2}, {:.2}) is off the map",
            r.from.x_m, r.from.y_m
        )
    })?;
    let to = grid
        .world_to_cell(r.to.0, r.to.1)
        .ok_or_else(|| format!("{} ({:.2}, {:.2}) is off the map", r.label, r.to.0, r.to.1))?;
    Ok((from, to))
}

/// Grid A* over the map with the obstacles seen so far: with the clearance
/// margin where there is room for it, else with the bare footprint. Returns
/// the grid searched and the shortcut's turn points.
fn grid_route(
    r: &RouteRequest,
    from: Cell,
    to: Cell,
) -> Result<(Traversability, Vec<Cell>), String> {
    let radius = r.footprint_radius_m;
    let mut last_err = String::new();
    for (base, margin_r) in [
        (&r.bundle.planner().traversable, radius + CLEARANCE_MARGIN_M),
        (&r.bundle.traversable, radius),
    ] {
        let mut t = base.clone();
        r.obstacles.apply(&mut t, Footprint { radius_m: margin_r });
        // The robot may stand a little inside the inflated zone (a tight
        // dock, a margin): search from the nearest free cell.
        let Some(start) = nearest_free(&t, from) else {
            last_err = "the robot is boxed in: no free cell near it".into();
            continue;
        };
        if !t.is_free(to.0, to.1) {
            let why = if base.is_free(to.0, to.1) {
                " (an obstacle the map does not show is in the way)"
            } else {
                ""
            };
            last_err = format!("{} ({:.2}, {:.2}) is blocked{why}", r.label, r.to.0, r.to.1);
            continue;
        }
        let Some(path) = grid_astar(&t, start, to) else {
            let why = if r.obstacles.count() > 0 {
                ": blocked by obstacles the map does not show"
            } else {
                ""
            };
            last_err = format!("no path to {}{why}", r.label);
            continue;
        };
        let turns = shortcut(&t, &path.cells);
        return Ok((t, turns));
    }
    Err(last_err)
}

/// Turn points to map points from the pose to the goal: through a cubic
/// spline where `spline_on` is given (kept inside it), else straight.
fn finish(r: &RouteRequest, turns: &[Cell], spline_on: Option<&Traversability>) -> Vec<(f64, f64)> {
    let grid = &r.bundle.map.grid;
    let mut points: Vec<(f64, f64)> = turns
        .iter()
        .map(|&(cx, cy)| grid.cell_to_world(cx, cy))
        .collect();
    if let Some(first) = points.first_mut() {
        *first = (r.from.x_m, r.from.y_m);
    }
    if let Some(last) = points.last_mut() {
        *last = r.to;
    }
    match spline_on {
        Some(t) => densify(
            &smooth(&points, PATH_STEP_M, t, |x, y| grid.world_to_cell(x, y)),
            PATH_STEP_M,
        ),
        None => densify(&points, PATH_STEP_M),
    }
}
