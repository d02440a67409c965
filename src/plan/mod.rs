//! Path search on occupancy grids. Data in, data out: no I/O, no missions.
//!
//! Entry points: [`Footprint::inflate`] turns an occupancy grid into a
//! [`Traversability`] grid for a round robot; [`grid_astar`] finds the shortest
//! 8-connected path on it; [`Traversability::reachable_from`] floods it.
//! The planning issue adds the brushfire workspace and Voronoi roadmap here.

mod brushfire;
pub mod coverage;
mod distance;
pub mod frontier;
mod grid_astar;
mod inflate;
pub mod movingai;
mod obstacle_layer;
mod planner;
mod roadmap;
mod shortcut;
pub mod skeleton;
mod spline;

pub use brushfire::{brushfire, brushfire_workspace};
pub use distance::distance_transform;
pub use grid_astar::{GridPath, grid_astar};
pub use inflate::{Footprint, NEAREST_FREE_RADIUS_M, Traversability, nearest_free};
pub use obstacle_layer::{FloorRay, ObstacleLayer};
pub use planner::{
    BuildTimes, CellPath, OPENING_RADIUS_M, PlanError, RoadmapPlanner, Route, Skeletonize,
};
pub use roadmap::{
    JOIN_MAX_RADIUS_M, JOIN_RADIUS_M, NodeKind, RoadEdge, RoadNode, Roadmap, metres_to_cells,
};
pub use shortcut::{densify, line_of_sight, shortcut};
pub use spline::smooth;
