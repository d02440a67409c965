//! The simulated world's geometry: the true layout's solid cells plus the
//! world file's boxes (obstacles, distractors, sensor boxes, doors), and the
//! three questions the sensors and the body ask of it.
//!
//! - **Contact** (the body): is the robot's footprint circle touching a solid
//!   cell, an obstacle or distractor whose bottom is below `body_height_m`, or
//!   a closed door? Sensor boxes hang on machines, which are solid cells
//!   already, so they never count.
//! - **Lidar range**: the nearest hit in the scan plane. Solid cells are
//!   tall; a box is seen only where it spans the plane's height, so a box
//!   lower than 0.125 m is invisible.
//! - **Camera column**: the nearest wall and every box in front of it, for
//!   the renderer to paint.
//!
//! Doors: a door is open unless `open: false`; one with `closes_at_s` closes
//! at that sim time, or — if the robot stands in the doorway then — as soon
//! as the robot's footprint is clear of the leaf (a closing door does not
//! cut through the robot). A closed door stays closed. Queries take a time,
//! so a sensor snapshot taken earlier is answered as the world was then.
//!
//! How world fields are read (the schema has no units beyond its names):
//! an obstacle's `width_m` runs along its own x axis and `depth_m` along its
//! y axis, turned by `yaw_deg`, standing on `z_m`; a door has no yaw, so
//! its `width_m` runs along map x and `depth_m` along map y, and its leaf is
//! `door_height_m` tall; a sensor box is centred at (`x_m`, `y_m`, `z_m`)
//! with its front (`sensor_box_depth_m` deep) facing `facing_deg`.

use super::error::SimError;
use super::layout::{Layout, WallHit};
use super::solid_box::{BoxCrossing, BoxKind, BoxStyle, SolidBox};
use crate::map::{Map, OCCUPIED, OccupancyGrid};
use crate::world::World;

/// How the world's things are built and coloured where the world file
/// says nothing. All rover's assumptions (the seed gives no numbers).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneParams {
    /// Boxes whose bottom is below this hit the body; higher ones pass over it.
    pub body_height_m: f64,
    /// Solid layout cells are walls this tall (for the camera).
    pub wall_height_m: f64,
    /// A closed door's leaf, from the floor.
    pub door_height_m: f64,
    /// A sensor box: across its face, out of the face, and tall.
    pub sensor_box_width_m: f64,
    pub sensor_box_depth_m: f64,
    pub sensor_box_height_m: f64,
    /// The saturated blue of the seed's sensor boxes.
    pub sensor_rgb: [u8; 3],
    /// Obstacles without `color_rgb`.
    pub obstacle_rgb: [u8; 3],
    /// Distractors without `color_rgb`: blue, as distractors are.
    pub distractor_rgb: [u8; 3],
    pub door_rgb: [u8; 3],
}

impl Default for SceneParams {
    fn default() -> Self {
        SceneParams {
            body_height_m: 0.3,
            wall_height_m: 2.5,
            door_height_m: 2.0,
            sensor_box_width_m: 0.08,
            sensor_box_depth_m: 0.05,
            sensor_box_height_m: 0.08,
            sensor_rgb: [30, 80, 220],
            obstacle_rgb: [125, 105, 85],
            distractor_rgb: [30, 60, 200],
            door_rgb: [150, 115, 80],
        }
    }
}

#[derive(Debug, Clone)]
pub(crate) struct Scene {
    layout: Layout,
    boxes: Vec<SolidBox>,
    /// Per door: when it closes (per the world), and when it did close.
    door_closes_at_s: Vec<Option<f64>>,
    door_closed_at_s: Vec<Option<f64>>,
    box_names: Vec<String>,
    body_height_m: f64,
    pub wall_height_m: f64,
}

/// The body touches something: what, and the unit vector from the touched
/// point to the robot's centre (`None` when the centre is inside it).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Contact {
    pub what: String,
    pub normal: Option<(f64, f64)>,
}

/// A box a camera column's ray crosses before the wall.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ColumnBox {
    pub crossing: BoxCrossing,
    pub index: usize,
}

impl Scene {
    pub fn new(world: &World, layout: &Map, p: &SceneParams) -> Result<Scene, SimError> {
        let layout = Layout::new(&layout.grid).ok_or_else(|| SimError::Layout {
            message: format!(
                "the layout grid is unusable ({} x {} cells of {} m, {} values)",
                layout.grid.width,
                layout.grid.height,
                layout.grid.resolution_m,
                layout.grid.data.len()
            ),
        })?;
        let mut boxes = Vec::new();
        let mut box_names = Vec::new();
        for (kind, list) in [
            (BoxKind::Obstacle, &world.obstacles),
            (BoxKind::Distractor, &world.distractors),
        ] {
            for b in list {
                let default_rgb = match kind {
                    BoxKind::Distractor => p.distractor_rgb,
                    _ => p.obstacle_rgb,
                };
                let solid = SolidBox::new(
                    kind,
                    (b.x_m, b.y_m),
                    (b.width_m, b.depth_m),
                    b.yaw_deg.to_radians(),
                    b.z_m,
                    b.height_m,
                    b.color_rgb.unwrap_or(default_rgb),
                );
                boxes.push(match kind {
                    BoxKind::Distractor => solid.with_style(BoxStyle::of_distractor(&b.name)),
                    _ => solid,
                });
                box_names.push(format!("box `{}`", b.name));
            }
        }
        for s in &world.sensors {
            boxes.push(SolidBox::new(
                BoxKind::Sensor,
                (s.x_m, s.y_m),
                (p.sensor_box_depth_m, p.sensor_box_width_m),
                s.facing_deg.to_radians(),
                s.z_m - p.sensor_box_height_m / 2.0,
                p.sensor_box_height_m,
                p.sensor_rgb,
            ));
            box_names.push(format!("sensor `{}`", s.id));
        }
        for (i, d) in world.doors.iter().enumerate() {
            boxes.push(SolidBox::new(
                BoxKind::Door(i),
                (d.x_m, d.y_m),
                (d.width_m, d.depth_m),
                0.0,
                0.0,
                p.door_height_m,
                p.door_rgb,
            ));
            box_names.push(format!("door `{}`", d.name));
        }
        Ok(Scene {
            layout,
            boxes,
            door_closes_at_s: world
                .doors
                .iter()
                .map(|d| if d.open { d.closes_at_s } else { Some(0.0) })
                .collect(),
            door_closed_at_s: world
                .doors
                .iter()
                .map(|d| (!d.open).then_some(f64::NEG_INFINITY))
                .collect(),
            box_names,
            body_height_m: p.body_height_m,
            wall_height_m: p.wall_height_m,
        })
    }

    pub fn boxes(&self) -> &[SolidBox] {
        &self.boxes
    }

    /// Whether door `i` is closed at `at_s`.
    pub fn door_closed(&self, i: usize, at_s: f64) -> bool {
        self.door_closed_at_s
            .get(i)
            .copied()
            .flatten()
            .is_some_and(|t| t <= at_s)
    }

    /// Close the doors whose time has come, unless the robot (a circle) is
    /// in the way.
    pub fn update_doors(&mut self, now_s: f64, x: f64, y: f64, radius_m: f64) {
        for (i, due) in self.door_closes_at_s.iter().enumerate() {
            if self.door_closed_at_s[i].is_some() || !due.is_some_and(|t| t <= now_s) {
                continue;
            }
            let leaf = self.boxes.iter().find(|b| b.kind == BoxKind::Door(i));
            if leaf.is_some_and(|b| !b.overlaps_circle(x, y, radius_m)) {
                self.door_closed_at_s[i] = Some(now_s);
            }
        }
    }

    /// A box exists at `at_s` (doors only while closed).
    fn present(&self, b: &SolidBox, at_s: f64) -> bool {
        match b.kind {
            BoxKind::Door(i) => self.door_closed(i, at_s),
            _ => true,
        }
    }

    fn blocks_body(&self, b: &SolidBox, at_s: f64) -> bool {
        match b.kind {
            BoxKind::Sensor => false,
            BoxKind::Obstacle | BoxKind::Distractor => b.bottom_m < self.body_height_m,
            BoxKind::Door(_) => self.present(b, at_s),
        }
    }

    /// What the footprint circle at `(x, y)` touches at `at_s`, if anything.
    pub fn contact(&self, x: f64, y: f64, radius_m: f64, at_s: f64) -> Option<Contact> {
        if let Some((_, normal)) = self.layout.nearest_solid(x, y, radius_m) {
            return Some(Contact {
                what: "a wall of the layout".into(),
                normal,
            });
        }
        for (i, b) in self.boxes.iter().enumerate() {
            if (b.centre_x_m - x).hypot(b.centre_y_m - y) > radius_m + b.bounding_radius_m()
                || !self.blocks_body(b, at_s)
            {
                continue;
            }
            let (px, py) = b.nearest_point(x, y);
            let d = (x - px).hypot(y - py);
            if d <= radius_m {
                return Some(Contact {
                    what: self.box_names[i].clone(),
                    normal: (d > 1e-12).then(|| ((x - px) / d, (y - py) / d)),
                });
            }
        }
        None
    }

    /// The boxes a sensor at `origin` looking along `forward` could see at
    /// `at_s` within `reach_m`: present, not wholly behind it, and (for a
    /// scan plane, `height_m`) spanning that height. Computed once per scan
    /// or frame so each ray tests only these.
    pub fn visible_boxes(
        &self,
        origin: (f64, f64),
        forward: Option<(f64, f64)>,
        reach_m: f64,
        height_m: Option<f64>,
        at_s: f64,
        out: &mut Vec<usize>,
    ) {
        out.clear();
        for (i, b) in self.boxes.iter().enumerate() {
            let (dx, dy) = (b.centre_x_m - origin.0, b.centre_y_m - origin.1);
            let r = b.bounding_radius_m();
            let near = dx.hypot(dy) - r <= reach_m;
            let ahead = forward.is_none_or(|f| dx * f.0 + dy * f.1 >= -r);
            let level = height_m.is_none_or(|h| b.bottom_m <= h && h <= b.top_m);
            if near && ahead && level && self.present(b, at_s) {
                out.push(i);
            }
        }
    }

    /// `layout` (the true layout's grid) with every cell whose centre lies
    /// in a box the scan plane at `height_m` meets at `at_s` marked
    /// occupied: what a lidar map of the world should show.
    pub fn scan_plane(&self, layout: &OccupancyGrid, height_m: f64, at_s: f64) -> OccupancyGrid {
        let mut grid = layout.clone();
        for b in &self.boxes {
            if !(b.bottom_m <= height_m && height_m <= b.top_m && self.present(b, at_s)) {
                continue;
            }
            // Once a run, so every cell: a rotated origin needs no care.
            for cy in 0..grid.height {
                for cx in 0..grid.width {
                    let (x, y) = grid.cell_to_world(cx, cy);
                    if b.contains(x, y) {
                        grid.set(cx, cy, OCCUPIED);
                    }
                }
            }
        }
        grid
    }

    /// Distance to the nearest solid cell or box of `boxes` (from
    /// [`Scene::visible_boxes`]) along the ray, up to `max_t_m`.
    pub fn range(
        &self,
        origin: (f64, f64),
        dir: (f64, f64),
        max_t_m: f64,
        boxes: &[usize],
    ) -> Option<f64> {
        let mut best = self.layout.cast(origin, dir, max_t_m).map(|h| h.t_m);
        for b in boxes.iter().filter_map(|&i| self.boxes.get(i)) {
            let limit = best.unwrap_or(max_t_m);
            if let Some(c) = b.cross(origin, dir, limit) {
                best = Some(c.t_in_m);
            }
        }
        best
    }

    /// The wall a camera column's ray meets (within `max_t_m`), and in `out`
    /// every box of `boxes` it crosses before that.
    pub fn column(
        &self,
        origin: (f64, f64),
        dir: (f64, f64),
        max_t_m: f64,
        boxes: &[usize],
        out: &mut Vec<ColumnBox>,
    ) -> Option<WallHit> {
        out.clear();
        let wall = self.layout.cast(origin, dir, max_t_m);
        let limit = wall.map_or(max_t_m, |w| w.t_m);
        for &index in boxes {
            let Some(b) = self.boxes.get(index) else {
                continue;
            };
            if let Some(crossing) = b.cross(origin, dir, limit) {
                out.push(ColumnBox { crossing, index });
            }
        }
        wall
    }
}
