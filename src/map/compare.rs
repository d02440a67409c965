//! How well a built map matches the truth (the simulator's layout): the
//! figures `map room` puts into the run report. The maps may differ in
//! size and origin; they are compared at the truth's cell centres.

use super::OccupancyGrid;
use crate::robot::Pose2;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Agreement {
    /// Truth cells that are known (free or occupied) inside the region.
    pub compared_cells: usize,
    /// Of those, the ones the built map also knows.
    pub known_cells: usize,
    /// Of those, the ones where it says the same (free / occupied).
    pub agreeing_cells: usize,
    /// `agreeing_cells / compared_cells`: unknown in the built map counts
    /// as disagreement, so an unexplored corner lowers it.
    pub agreement: f64,
    /// `agreement` over the truth cells a lidar can see: free ones, and
    /// occupied ones next to a free one. The inside of a 20 cm wall or of a
    /// cabinet is never seen, and in the seed room and the plant it holds
    /// about 11 % of the known truth cells, so a perfect survey scores
    /// 88.7 % and 89.8 % on `agreement` but 100 % on this.
    #[serde(default)]
    pub visible_agreement: f64,
    /// Intersection over union of the free space of both maps.
    pub free_iou: f64,
    /// Truth-occupied cells the built map marks occupied within one cell:
    /// walls drawn, allowing half a beam's footprint of misregistration.
    pub walls_found: f64,
}

/// Compares `built` with `truth` at the truth's cells inside `region`
/// (truth frame: x_min, y_min, x_max, y_max; all of the truth without one).
/// `built_frame` is the pose of the built map's frame in the truth's (a map
/// built from where the robot started has its origin there).
pub fn compare(
    truth: &OccupancyGrid,
    built: &OccupancyGrid,
    built_frame: Pose2,
    region: Option<(f64, f64, f64, f64)>,
) -> Agreement {
    let (s, c) = built_frame.theta_rad.sin_cos();
    let to_built = |x: f64, y: f64| {
        let (dx, dy) = (x - built_frame.x_m, y - built_frame.y_m);
        (c * dx + s * dy, -s * dx + c * dy)
    };
    let (mut compared, mut known, mut agreeing) = (0usize, 0usize, 0usize);
    let (mut inter, mut union) = (0usize, 0usize);
    let (mut walls, mut walls_found) = (0usize, 0usize);
    let (mut visible, mut visible_agreeing) = (0usize, 0usize);
    let faces_free = |cx: usize, cy: usize| {
        (-1..=1).any(|dy: isize| {
            (-1..=1).any(|dx: isize| {
                let (x, y) = (cx as isize + dx, cy as isize + dy);
                x >= 0 && y >= 0 && truth.is_free(x as usize, y as usize)
            })
        })
    };
    let built_at = |x: f64, y: f64| {
        let (bx, by) = to_built(x, y);
        built
            .world_to_cell(bx, by)
            .and_then(|(cx, cy)| built.get(cx, cy))
    };
    let built_occupied_near = |x: f64, y: f64| {
        let r = built.resolution_m;
        (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                built_at(x + dx as f64 * r, y + dy as f64 * r)
                    .is_some_and(|v| v >= super::OCCUPIED_MIN)
            })
        })
    };
    for cy in 0..truth.height {
        for cx in 0..truth.width {
            let (x, y) = truth.cell_to_world(cx, cy);
            if region.is_some_and(|(x0, y0, x1, y1)| x < x0 || x > x1 || y < y0 || y > y1) {
                continue;
            }
            let t_free = truth.is_free(cx, cy);
            let t_occ = truth.is_occupied(cx, cy);
            let b = built_at(x, y);
            let b_free = b == Some(super::FREE);
            let b_occ = b.is_some_and(|v| v >= super::OCCUPIED_MIN);
            if t_free || b_free {
                union += 1;
                if t_free && b_free {
                    inter += 1;
                }
            }
            if !(t_free || t_occ) {
                continue;
            }
            compared += 1;
            let seen = t_free || faces_free(cx, cy);
            visible += usize::from(seen);
            if b_free || b_occ {
                known += 1;
                if t_free == b_free {
                    agreeing += 1;
                    visible_agreeing += usize::from(seen);
                }
            }
            if t_occ {
                walls += 1;
                if built_occupied_near(x, y) {
                    walls_found += 1;
                }
            }
        }
    }
    let share = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    Agreement {
        compared_cells: compared,
        known_cells: known,
        agreeing_cells: agreeing,
        agreement: share(agreeing, compared),
        visible_agreement: share(visible_agreeing, visible),
        free_iou: share(inter, union),
        walls_found: share(walls_found, walls),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{FREE, OCCUPIED, UNKNOWN};

    fn room() -> OccupancyGrid {
        let mut g = OccupancyGrid::filled(20, 20, 0.1, FREE);
        for i in 0..20 {
            for (x, y) in [(i, 0), (i, 19), (0, i), (19, i)] {
                g.set(x, y, OCCUPIED);
            }
        }
        g
    }

    #[test]
    fn a_map_agrees_with_itself_and_not_with_nothing() {
        let t = room();
        let same = compare(&t, &t, Pose2::default(), None);
        assert_eq!(same.agreement, 1.0);
        assert_eq!(same.visible_agreement, 1.0);
        assert_eq!(same.free_iou, 1.0);
        assert_eq!(same.walls_found, 1.0);
        let blank = OccupancyGrid::filled(20, 20, 0.1, UNKNOWN);
        let none = compare(&t, &blank, Pose2::default(), None);
        assert_eq!(none.agreement, 0.0);
        assert_eq!(none.free_iou, 0.0);
        assert_eq!(none.known_cells, 0);
    }

    #[test]
    fn half_explored_is_about_half() {
        let t = room();
        let mut b = room();
        for y in 0..20 {
            for x in 10..20 {
                b.set(x, y, UNKNOWN);
            }
        }
        let a = compare(&t, &b, Pose2::default(), None);
        assert!((a.agreement - 0.5).abs() < 0.01, "{a:?}");
        assert!((a.visible_agreement - 0.5).abs() < 0.01, "{a:?}");
        assert!(a.free_iou > 0.4 && a.free_iou < 0.6, "{a:?}");
    }
}
