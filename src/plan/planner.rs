//! The seed's route planner end to end (thesis §7): workspace → skeleton →
//! roadmap → A* → shortcut → cubic spline, with grid A* as the fallback and
//! for short hops. Build once per map (the roadmap is the slow part), then
//! query as often as needed.
//!
//! Distances: the workspace is the Euclidean inflation by the footprint
//! ([`super::Footprint`]); clearances are exact Euclidean distances
//! ([`super::distance_transform`]); the brushfire is not used here.

use super::{Roadmap, Traversability, grid_astar, line_of_sight, shortcut};
use std::time::{Duration, Instant};

type Cell = (usize, usize);

/// A skeletonisation method: (width, height, foreground) → skeleton.
pub type Skeletonize = fn(usize, usize, &[bool]) -> Vec<bool>;

#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct BuildTimes {
    pub clearance_us: u128,
    pub skeleton_us: u128,
    pub roadmap_us: u128,
}

pub struct RoadmapPlanner {
    pub traversable: Traversability,
    /// Distance from every cell to the nearest non-traversable cell, cells.
    pub clearance_cells: Vec<f64>,
    pub skeleton: Vec<bool>,
    pub roadmap: Roadmap,
    pub build_times: BuildTimes,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Route {
    /// Start and goal see each other: one straight hop.
    Direct,
    Roadmap,
    /// The roadmap could not join or connect them; grid A* did.
    Grid,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct CellPath {
    /// Turn points, start and goal included.
    pub turns: Vec<Cell>,
    pub length_cells: f64,
    /// Smallest clearance along the path (sampled along every segment), cells.
    pub min_clearance_cells: f64,
    pub route: Route,
    pub search_us: u128,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("the start is not in free space for the robot")]
    StartBlocked,
    #[error("the goal is not in free space for the robot")]
    GoalBlocked,
    #[error("no path: the goal cannot be reached from the start")]
    NoPath,
}

/// The opening before skeletonising removes free specks and slivers about
/// this wide, so they grow no skeleton spurs: one cell on the 5 cm maps, as
/// the seed had it.
pub const OPENING_RADIUS_M: f64 = 0.05;

/// Morphological opening by a square of `radius` cells (erode, then dilate),
/// as the seed did before skeletonising (with one cell): it removes spurs and
/// specks narrower than the square. Each pass is `radius` 3×3 passes.
fn open(w: usize, h: usize, img: &[bool], radius: usize) -> Vec<bool> {
    let mut out = img.to_vec();
    for _ in 0..radius {
        out = pass3(w, h, &out, true);
    }
    for _ in 0..radius {
        out = pass3(w, h, &out, false);
    }
    out
}

/// One 3×3 erosion (`erode`) or dilation.
fn pass3(w: usize, h: usize, img: &[bool], erode: bool) -> Vec<bool> {
    let at = |v: &[bool], x: isize, y: isize| {
        x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h && v[y as usize * w + x as usize]
    };
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as isize, (i / w) as isize);
            let mut all = true;
            let mut any = false;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let v = at(img, x + dx, y + dy);
                    all &= v;
                    any |= v;
                }
            }
            if erode { all } else { any }
        })
        .collect()
}

impl RoadmapPlanner {
    pub fn new(traversable: Traversability, skeletonize: Skeletonize) -> RoadmapPlanner {
        let (w, h) = (traversable.width, traversable.height);
        let t0 = Instant::now();
        let clearance_cells = super::distance_transform(w, h, |x, y| !traversable.is_free(x, y));
        let t1 = Instant::now();
        let radius = super::roadmap::metres_to_cells(OPENING_RADIUS_M, traversable.resolution_m);
        let opened: Vec<bool> = open(w, h, &traversable.free, radius)
            .iter()
            .zip(&traversable.free)
            .map(|(o, f)| *o && *f)
            .collect();
        let skeleton = skeletonize(w, h, &opened);
        let t2 = Instant::now();
        let roadmap = Roadmap::build(&skeleton, w, h, &clearance_cells);
        let t3 = Instant::now();
        let us = |d: Duration| d.as_micros();
        RoadmapPlanner {
            traversable,
            clearance_cells,
            skeleton,
            roadmap,
            build_times: BuildTimes {
                clearance_us: us(t1 - t0),
                skeleton_us: us(t2 - t1),
                roadmap_us: us(t3 - t2),
            },
        }
    }

    /// A route between two cells: direct when they see each other, along the
    /// roadmap otherwise, on the grid when the roadmap cannot.
    pub fn plan(&self, start: Cell, goal: Cell) -> Result<CellPath, PlanError> {
        let t = &self.traversable;
        let began = Instant::now();
        if !t.is_free(start.0, start.1) {
            return Err(PlanError::StartBlocked);
        }
        if !t.is_free(goal.0, goal.1) {
            return Err(PlanError::GoalBlocked);
        }
        let (cells, route) = if line_of_sight(t, start, goal) {
            (vec![start, goal], Route::Direct)
        } else if let Some((cells, _)) = self.roadmap.route(t, start, goal) {
            (cells, Route::Roadmap)
        } else {
            let p = grid_astar(t, start, goal).ok_or(PlanError::NoPath)?;
            (p.cells, Route::Grid)
        };
        let turns = if route == Route::Direct {
            cells
        } else {
            shortcut(t, &cells)
        };
        let length_cells = turns.windows(2).map(|w| dist(w[0], w[1])).sum();
        let min_clearance_cells = self.min_clearance(&turns);
        Ok(CellPath {
            turns,
            length_cells,
            min_clearance_cells,
            route,
            search_us: began.elapsed().as_micros(),
        })
    }

    fn min_clearance(&self, turns: &[Cell]) -> f64 {
        let w = self.traversable.width;
        let mut m = f64::INFINITY;
        for seg in turns.windows(2) {
            let (a, b) = (seg[0], seg[1]);
            let n = (dist(a, b) * 2.0).ceil().max(1.0) as usize;
            for k in 0..=n {
                let f = k as f64 / n as f64;
                let x = (a.0 as f64 + f * (b.0 as f64 - a.0 as f64)).round() as usize;
                let y = (a.1 as f64 + f * (b.1 as f64 - a.1 as f64)).round() as usize;
                if let Some(&c) = self.clearance_cells.get(y * w + x) {
                    m = m.min(c);
                }
            }
        }
        if turns.len() == 1 {
            m = self
                .clearance_cells
                .get(turns[0].1 * w + turns[0].0)
                .copied()
                .unwrap_or(0.0);
        }
        m
    }
}

fn dist(a: Cell, b: Cell) -> f64 {
    ((a.0 as f64 - b.0 as f64).powi(2) + (a.1 as f64 - b.1 as f64).powi(2)).sqrt()
}
