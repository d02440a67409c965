//! A loaded map bundle: the map, its places (sensors, zones, keepout), where
//! a robot of a given footprint may put its centre, where it starts and what
//! it can reach from there. The checker builds it; the executor, the summary
//! and the planners use it.

use crate::map::Map;
use crate::mission::plan::PoseSi;
use crate::places::Places;
use crate::plan::{Footprint, Traversability};
use std::path::PathBuf;

/// A map bundle as the checker and the estimator use it.
pub struct Bundle {
    pub path: PathBuf,
    pub map: Map,
    pub places: Places,
    /// Where the robot's centre may be: the map inflated by the footprint,
    /// keepout zones removed.
    pub traversable: Traversability,
    /// The pose the mission starts from (place `start`, else `dock`).
    pub start: Option<(String, PoseSi)>,
    /// Cells reachable from the start.
    pub reachable: Vec<bool>,
    /// The route planner on the map inflated by the footprint plus
    /// [`CLEARANCE_MARGIN_M`], built when first asked for (checking alone
    /// does not need it); `goto` and the estimates use it.
    planner: std::sync::OnceLock<crate::plan::RoadmapPlanner>,
    footprint_radius_m: f64,
}

/// A copy without the route planner, which the copy builds again when first
/// asked for: the checker's bundle cache hands out copies.
impl Clone for Bundle {
    fn clone(&self) -> Bundle {
        Bundle {
            path: self.path.clone(),
            map: self.map.clone(),
            places: self.places.clone(),
            traversable: self.traversable.clone(),
            start: self.start.clone(),
            reachable: self.reachable.clone(),
            planner: std::sync::OnceLock::new(),
            footprint_radius_m: self.footprint_radius_m,
        }
    }
}

/// Extra clearance the planner keeps from obstacles where there is room,
/// for tracking and pose error. Not in the seed; rover's choice.
pub const CLEARANCE_MARGIN_M: f64 = 0.1;

impl Bundle {
    /// A loaded map and its places, readied for a robot of
    /// `footprint_radius_m`: where it may go, where it starts (place
    /// `start`, else `dock`), what it can reach from there, and the planner.
    pub fn new(path: PathBuf, map: Map, places: Places, footprint_radius_m: f64) -> Bundle {
        let traversable = traversability(&map, &places, footprint_radius_m);
        let start = ["start", "dock"].iter().find_map(|n| {
            places.places.get(*n).map(|p| {
                let pose = PoseSi {
                    x_m: p.x_m,
                    y_m: p.y_m,
                    heading_rad: Some(p.heading_deg.to_radians()),
                };
                (n.to_string(), pose)
            })
        });
        let start_cell = start
            .as_ref()
            .and_then(|(_, p)| map.grid.world_to_cell(p.x_m, p.y_m))
            .filter(|c| traversable.is_free(c.0, c.1));
        let reachable = match start_cell {
            Some(c) => traversable.reachable_from(c),
            None => vec![false; traversable.free.len()],
        };
        Bundle {
            path,
            map,
            places,
            traversable,
            start,
            reachable,
            planner: std::sync::OnceLock::new(),
            footprint_radius_m,
        }
    }

    /// The route planner (skeleton roadmap), built on first use.
    pub fn planner(&self) -> &crate::plan::RoadmapPlanner {
        self.planner.get_or_init(|| {
            let roomy = traversability(
                &self.map,
                &self.places,
                self.footprint_radius_m + CLEARANCE_MARGIN_M,
            );
            crate::plan::RoadmapPlanner::new(roomy, crate::plan::skeleton::zhang)
        })
    }

    /// The start place is in the robot's free space.
    pub fn start_is_free(&self) -> bool {
        self.start
            .as_ref()
            .and_then(|(_, p)| self.map.grid.world_to_cell(p.x_m, p.y_m))
            .is_some_and(|c| self.traversable.is_free(c.0, c.1))
    }

    /// Where a robot of `radius_m` may put its centre: the map inflated,
    /// keepout zones removed.
    pub fn traversability(&self, radius_m: f64) -> Traversability {
        traversability(&self.map, &self.places, radius_m)
    }

    /// Whether the robot's centre can be at a cell and get there from the start.
    pub fn usable_cell(&self, cx: usize, cy: usize) -> bool {
        self.traversable.is_free(cx, cy)
            && (self.start.is_none() || self.reachable[cy * self.map.grid.width + cx])
    }

    /// Where to stand to be `standoff_m` from a sensor at (`sx`, `sy`),
    /// coming from `from`: of the usable cells within one cell of the standoff
    /// ring, the nearest to `from` (straight-line); else the cell nearest the ring.
    pub fn approach_point(
        &self,
        sx: f64,
        sy: f64,
        standoff_m: f64,
        from: (f64, f64),
    ) -> Option<(f64, f64)> {
        self.approach_point_avoiding(sx, sy, standoff_m, from, &|_, _| false)
    }

    /// [`Bundle::approach_point`], also leaving out the cells `blocked` says
    /// are taken (what the lidar, the camera and the bumper found since the
    /// map was made). Cells with [`CLEARANCE_MARGIN_M`] to spare round the
    /// footprint come first: a standoff hard by a machine's corner is
    /// bumped into with the path follower's few centimetres of error.
    pub fn approach_point_avoiding(
        &self,
        sx: f64,
        sy: f64,
        standoff_m: f64,
        from: (f64, f64),
        blocked: &dyn Fn(usize, usize) -> bool,
    ) -> Option<(f64, f64)> {
        let g = &self.map.grid;
        // The map's cells free within the footprint and margin, and (as
        // `blocked` is already widened by the footprint) what was seen free
        // within the margin.
        let cells = |m: f64| (m / g.resolution_m).ceil() as isize;
        let (roomy_cells, margin_cells) = (
            cells(self.footprint_radius_m + CLEARANCE_MARGIN_M),
            cells(CLEARANCE_MARGIN_M),
        );
        let roomy = |cx: isize, cy: isize| {
            (-roomy_cells..=roomy_cells).all(|dy| {
                (-roomy_cells..=roomy_cells).all(|dx| {
                    let (x, y) = (cx + dx, cy + dy);
                    let d2 = dx * dx + dy * dy;
                    d2 > roomy_cells * roomy_cells
                        || (x >= 0
                            && y >= 0
                            && g.is_free(x as usize, y as usize)
                            && (d2 > margin_cells * margin_cells
                                || !blocked(x as usize, y as usize)))
                })
            })
        };
        let r = ((standoff_m + 1.0) / g.resolution_m).ceil() as isize;
        let (scx, scy) = g.world_to_cell(sx, sy)?;
        // (travel, point) on the ring, roomy first; (miss, point) nearest it.
        let mut on_ring: [Option<(f64, (f64, f64))>; 2] = [None, None];
        let mut nearest_ring: Option<(f64, (f64, f64))> = None;
        for dy in -r..=r {
            for dx in -r..=r {
                let (cx, cy) = (scx as isize + dx, scy as isize + dy);
                if cx < 0
                    || cy < 0
                    || !self.usable_cell(cx as usize, cy as usize)
                    || blocked(cx as usize, cy as usize)
                {
                    continue;
                }
                let (x, y) = g.cell_to_world(cx as usize, cy as usize);
                let miss = (((x - sx).powi(2) + (y - sy).powi(2)).sqrt() - standoff_m).abs();
                let travel = ((x - from.0).powi(2) + (y - from.1).powi(2)).sqrt();
                if miss <= g.resolution_m {
                    let k = usize::from(!roomy(cx, cy));
                    if on_ring[k].is_none_or(|(t, _)| travel < t) {
                        on_ring[k] = Some((travel, (x, y)));
                    }
                }
                if nearest_ring.is_none_or(|(m, _)| miss < m) {
                    nearest_ring = Some((miss, (x, y)));
                }
            }
        }
        on_ring[0].or(on_ring[1]).or(nearest_ring).map(|(_, p)| p)
    }
}

/// Where a robot of `radius_m` may put its centre on `map`: inflated, keepout removed.
pub fn traversability(map: &Map, places: &Places, radius_m: f64) -> Traversability {
    let mut t = Footprint { radius_m }.inflate(&map.grid);
    // Keepout is inflated like walls: no part of the body may enter it.
    for zone in places.keepout.values() {
        for cy in 0..map.grid.height {
            for cx in 0..map.grid.width {
                let (x, y) = map.grid.cell_to_world(cx, cy);
                if zone.touches_disc(x, y, radius_m) {
                    t.block(cx, cy);
                }
            }
        }
    }
    t
}
