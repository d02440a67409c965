//! The seed's lidar obstacle detection (DESIGN.md §3.8): a reading whose
//! endpoint lies in space the static map calls free, farther than a
//! threshold from any mapped obstacle, is an obstacle the map does not hold.
//! Such cells go into a temporary layer over the map; the route is checked
//! against it and re-planned.
//!
//! The camera adds what the lidar's scan plane passes over (not in the
//! seed, which never fused the two): the floor it sees free clears its
//! own marks, and where the free floor ends at something standing, that
//! cell is marked ([`ObstacleLayer::add_floor_view`]). Lidar beams do not
//! clear camera marks: they pass above a low obstacle.

use super::{Footprint, Traversability};
use crate::map::OccupancyGrid;

/// The camera clears its marks only this far short of where it sees the
/// free floor end. Rover's choice: three cells.
const CAMERA_CLEAR_SHORT_M: f64 = 0.15;

/// One ray of the camera's floor view, in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorRay {
    pub from: (f64, f64),
    pub to: (f64, f64),
    /// Something stands here, at or just beyond `to`.
    pub obstacle: Option<(f64, f64)>,
}

#[derive(Debug, Clone)]
pub struct ObstacleLayer {
    pub width: usize,
    pub height: usize,
    /// Hits per cell; a cell counts once it has `min_hits`.
    hits: Vec<u16>,
    /// The camera's evidence per cell: up when an obstacle is seen there,
    /// down when the floor there is seen free; counts from `camera_min_hits`.
    camera: Vec<u8>,
    /// Frames that must agree before the camera's obstacle is believed.
    /// Rover's choice: 2 frames, half a second apart at 2 Hz.
    pub camera_min_hits: u8,
    /// Readings this close to a mapped obstacle agree with the map. Not in
    /// the seed (it names "a threshold"); two cells at 5 cm.
    pub agree_distance_m: f64,
    /// Hits before a cell is believed, against single noisy returns.
    pub min_hits: u16,
    /// Only readings this short mark obstacles: the pose error of dead
    /// reckoning grows with range (1° of heading is 6 cm at 3.5 m). Not in
    /// the seed; rover's choice until the particle filter lands.
    pub max_mark_range_m: f64,
}

impl ObstacleLayer {
    pub fn new(grid: &OccupancyGrid) -> ObstacleLayer {
        ObstacleLayer {
            width: grid.width,
            height: grid.height,
            hits: vec![0; grid.width * grid.height],
            camera: vec![0; grid.width * grid.height],
            camera_min_hits: 2,
            agree_distance_m: 0.15,
            min_hits: 3,
            max_mark_range_m: 2.0,
        }
    }

    /// Add the endpoints of one scan taken from `sensor` (x, y, θ in the map
    /// frame); `ranges_m[i]` is at `angle_min + i·step`. A beam also clears
    /// the cells it passed through, so an obstacle that moved away (or a
    /// reading that was misplaced) fades. Returns how many cells became
    /// obstacles.
    pub fn add_scan(
        &mut self,
        grid: &OccupancyGrid,
        sensor: (f64, f64, f64),
        angle_min_rad: f64,
        angle_step_rad: f64,
        ranges_m: &[f32],
        max_range_m: f64,
    ) -> usize {
        let reach = (self.agree_distance_m / grid.resolution_m).ceil() as isize;
        let mut new = 0;
        for (i, &r) in ranges_m.iter().enumerate() {
            let r = f64::from(r);
            if !(r.is_finite() && r > 0.0 && r <= max_range_m) {
                continue;
            }
            let a = sensor.2 + angle_min_rad + i as f64 * angle_step_rad;
            let (x, y) = (sensor.0 + r * a.cos(), sensor.1 + r * a.sin());
            let Some((cx, cy)) = grid.world_to_cell(x, y) else {
                continue;
            };
            let near_mapped = (-reach..=reach).any(|dy| {
                (-reach..=reach).any(|dx| {
                    let (nx, ny) = (cx as isize + dx, cy as isize + dy);
                    nx >= 0 && ny >= 0 && !grid.is_free(nx as usize, ny as usize)
                })
            });
            if near_mapped {
                continue;
            }
            let i = cy * self.width + cx;
            self.hits[i] = self.hits[i].saturating_add(1);
            if self.hits[i] == self.min_hits {
                new += 1;
            }
        }
        new
    }

    /// Mark a disc as obstacle for good (a bumper contact: something the
    /// lidar cannot see, so its beams must not clear it).
    pub fn mark_disc(&mut self, grid: &OccupancyGrid, x: f64, y: f64, radius_m: f64) {
        for (cx, cy) in grid.cells_in_disc(x, y, radius_m) {
            if cx < self.width && cy < self.height {
                self.hits[cy * self.width + cx] = u16::MAX;
            }
        }
    }

    /// One camera frame's view of the floor, in the map frame: for each
    /// ray, the floor is free from `from` to `to`, and something may stand
    /// at its `obstacle`. Marks near a mapped obstacle agree with
    /// the map and are dropped, as the lidar's. Returns the cells that
    /// became obstacles.
    pub fn add_floor_view(
        &mut self,
        grid: &OccupancyGrid,
        rays: &[FloorRay],
    ) -> Vec<(usize, usize)> {
        let reach = (self.agree_distance_m / grid.resolution_m).ceil() as isize;
        let mut seen: Vec<usize> = rays
            .iter()
            .filter_map(|r| r.obstacle)
            .filter_map(|(x, y)| grid.world_to_cell(x, y))
            .filter(|&(cx, cy)| {
                !(-reach..=reach).any(|dy| {
                    (-reach..=reach).any(|dx| {
                        let (nx, ny) = (cx as isize + dx, cy as isize + dy);
                        nx >= 0 && ny >= 0 && !grid.is_free(nx as usize, ny as usize)
                    })
                })
            })
            .map(|(cx, cy)| cy * self.width + cx)
            .collect();
        seen.sort_unstable();
        seen.dedup();
        // Clear what was seen free, short of each ray's end by
        // `CAMERA_CLEAR_SHORT_M` (where an obstacle's boundary falls varies
        // by a cell or two from frame to frame: clearing up to it riddled
        // a seen tray with gaps the planner drove through), and not the
        // cells this frame marks.
        let step_m = grid.resolution_m / 2.0;
        for r in rays {
            let (dx, dy) = (r.to.0 - r.from.0, r.to.1 - r.from.1);
            let len = dx.hypot(dy);
            if len <= CAMERA_CLEAR_SHORT_M {
                continue;
            }
            let n = ((len - CAMERA_CLEAR_SHORT_M) / step_m).ceil() as usize;
            let k_len = (len - CAMERA_CLEAR_SHORT_M) / len;
            for k in 0..=n {
                let t = k_len * k as f64 / n.max(1) as f64;
                let Some(c) = grid.world_to_cell(r.from.0 + t * dx, r.from.1 + t * dy) else {
                    continue;
                };
                let i = c.1 * self.width + c.0;
                if seen.binary_search(&i).is_err() {
                    self.camera[i] = self.camera[i].saturating_sub(1);
                }
            }
        }
        let mut new = Vec::new();
        for i in seen {
            let was = self.is_obstacle_at(i);
            // Capped, so a moved obstacle fades after a few free views.
            self.camera[i] = (self.camera[i] + 1).min(self.camera_min_hits + 2);
            if !was && self.is_obstacle_at(i) {
                new.push((i % self.width, i / self.width));
            }
        }
        new
    }

    fn is_obstacle_at(&self, i: usize) -> bool {
        self.hits[i] >= self.min_hits || self.camera[i] >= self.camera_min_hits
    }

    pub fn is_obstacle(&self, cx: usize, cy: usize) -> bool {
        cx < self.width && cy < self.height && self.is_obstacle_at(cy * self.width + cx)
    }

    /// Cells only the camera holds as obstacles, as (x, y) cell indices.
    pub fn camera_cells(&self) -> Vec<(usize, usize)> {
        (0..self.hits.len())
            .filter(|&i| self.camera[i] >= self.camera_min_hits && self.hits[i] < self.min_hits)
            .map(|i| (i % self.width, i / self.width))
            .collect()
    }

    pub fn camera_count(&self) -> usize {
        self.camera_cells().len()
    }

    pub fn count(&self) -> usize {
        (0..self.hits.len())
            .filter(|&i| self.is_obstacle_at(i))
            .count()
    }

    /// Block every cell within the footprint of a detected obstacle.
    pub fn apply(&self, t: &mut Traversability, footprint: Footprint) {
        let r = footprint.radius_m / t.resolution_m;
        let reach = r.floor() as isize;
        for cy in 0..self.height {
            for cx in 0..self.width {
                if !self.is_obstacle(cx, cy) {
                    continue;
                }
                for dy in -reach..=reach {
                    for dx in -reach..=reach {
                        if ((dx * dx + dy * dy) as f64) <= r * r {
                            let (x, y) = (cx as isize + dx, cy as isize + dy);
                            if x >= 0 && y >= 0 {
                                t.block(x as usize, y as usize);
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reading_in_free_space_is_an_obstacle_and_one_at_a_wall_is_not() {
        let mut g = OccupancyGrid::filled(40, 40, 0.05, 0);
        for y in 0..40 {
            g.set(39, y, 100);
        }
        let mut layer = ObstacleLayer::new(&g);
        // From (0.5, 1.0) facing +x: a wall at x = 1.95 m, an obstacle at 1.0 m.
        let ranges = [1.45f32, 0.5];
        for _ in 0..3 {
            layer.add_scan(&g, (0.5, 1.0, 0.0), 0.0, 0.0, &ranges, 4.0);
        }
        assert_eq!(layer.count(), 1);
        let (cx, cy) = g.world_to_cell(1.0, 1.0).unwrap();
        assert!(layer.is_obstacle(cx, cy));
    }

    #[test]
    fn the_camera_marks_after_two_views_and_free_views_clear_it() {
        let mut g = OccupancyGrid::filled(40, 40, 0.05, 0);
        for y in 0..40 {
            g.set(39, y, 100);
        }
        let mut layer = ObstacleLayer::new(&g);
        let tray = FloorRay {
            from: (0.3, 1.0),
            to: (1.0, 1.0),
            obstacle: Some((1.0, 1.0)),
        };
        // The wall base, seen as an obstacle too, agrees with the map.
        let wall = FloorRay {
            from: (0.3, 1.5),
            to: (1.93, 1.5),
            obstacle: Some((1.93, 1.5)),
        };
        assert!(layer.add_floor_view(&g, &[tray, wall]).is_empty());
        assert_eq!(layer.add_floor_view(&g, &[tray, wall]).len(), 1);
        assert_eq!((layer.count(), layer.camera_count()), (1, 1));
        // Lidar beams over it do not clear it; seeing the floor free does.
        layer.add_scan(&g, (0.5, 1.0, 0.0), 0.0, 0.0, &[1.45], 4.0);
        assert_eq!(layer.count(), 1);
        let gone = FloorRay {
            from: (0.3, 1.0),
            to: (1.5, 1.0),
            obstacle: None,
        };
        for _ in 0..4 {
            layer.add_floor_view(&g, &[gone]);
        }
        assert_eq!(layer.count(), 0);
    }
}
