//! Where the robot can be: a pose is in the map, in free space, clear of
//! keepout, fits the footprint and is reachable; a sensor can be approached.

use super::Checker;
use crate::source::Span;

impl Checker<'_> {
    /// The pose lies in the map, in free space, outside keepout zones, and is
    /// reachable from the start with the robot's footprint.
    pub(super) fn pose_is_usable(&mut self, span: Span, what: &str, x: f64, y: f64) -> bool {
        let Some(b) = &self.bundle else { return true };
        let grid = &b.map.grid;
        let Some((cx, cy)) = grid.world_to_cell(x, y) else {
            let (x0, y0) = (grid.origin_x_m, grid.origin_y_m);
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) is outside the map"),
                format!(
                    "the map spans x {x0:.2}..{:.2} m, y {y0:.2}..{:.2} m",
                    x0 + grid.width_m(),
                    y0 + grid.height_m()
                ),
            );
            return false;
        };
        if let Some((zone, _)) = b.places.keepout.iter().find(|(_, z)| z.contains(x, y)) {
            let zone = zone.clone();
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) is inside keepout zone `{zone}`"),
                "pick a place outside the zone",
            );
            return false;
        }
        let r = self.robot.footprint_radius_m;
        if let Some((zone, _)) = b
            .places
            .keepout
            .iter()
            .find(|(_, z)| z.boundary_distance_m(x, y) <= r)
        {
            let zone = zone.clone();
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) is closer than {r} m to keepout zone `{zone}`: the robot's body would enter it"),
                "move it further from the zone",
            );
            return false;
        }
        if !grid.is_free(cx, cy) {
            let kind = if grid.is_unknown(cx, cy) {
                "unknown space"
            } else {
                "an obstacle"
            };
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) is in {kind} on the map"),
                "pick a place in free space",
            );
            return false;
        }
        if !b.traversable.is_free(cx, cy) {
            self.error(span, format!("{what} ({x:.2}, {y:.2}) is closer than {} m to an obstacle: `{}` does not fit there", self.robot.footprint_radius_m, self.robot.name), "move it further from walls and machines");
            return false;
        }
        if b.start.is_some() && !b.reachable[cy * grid.width + cx] {
            let from = b.start.as_ref().map(|s| s.0.clone()).unwrap_or_default();
            self.error(
                span,
                format!("{what} ({x:.2}, {y:.2}) cannot be reached from `{from}`"),
                "is a door closed, or is the place walled in on the map?",
            );
            return false;
        }
        true
    }

    /// A free, reachable cell within `standoff + slack` of a sensor exists.
    pub(super) fn sensor_is_approachable(&self, x: f64, y: f64, standoff_m: f64) -> bool {
        let Some(b) = &self.bundle else { return true };
        let grid = &b.map.grid;
        let limit = standoff_m + grid.resolution_m.max(0.25);
        let r = (limit / grid.resolution_m).ceil() as isize;
        let Some((sx, sy)) = grid.world_to_cell(x, y) else {
            return false;
        };
        let usable = |cx: usize, cy: usize| {
            b.traversable.is_free(cx, cy)
                && (b.start.is_none() || b.reachable[cy * grid.width + cx])
        };
        (-r..=r).any(|dy| {
            (-r..=r).any(|dx| {
                let (cx, cy) = (sx as isize + dx, sy as isize + dy);
                if cx < 0 || cy < 0 {
                    return false;
                }
                let (cx, cy) = (cx as usize, cy as usize);
                let (wx, wy) = grid.cell_to_world(cx, cy);
                ((wx - x).powi(2) + (wy - y).powi(2)).sqrt() <= limit && usable(cx, cy)
            })
        })
    }
}
