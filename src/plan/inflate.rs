//! Obstacle inflation: a round robot of radius r fits at a cell when no
//! occupied or unknown cell lies within r of the cell centre (exact Euclidean
//! distance between centres).

use crate::map::OccupancyGrid;

#[derive(Debug, Clone, Copy)]
pub struct Footprint {
    pub radius_m: f64,
}

/// Which cells the robot's centre may occupy.
#[derive(Debug, Clone)]
pub struct Traversability {
    pub width: usize,
    pub height: usize,
    pub resolution_m: f64,
    /// Row-major, row 0 = bottom, as the occupancy grid.
    pub free: Vec<bool>,
}

impl Footprint {
    /// Stamp a disk around every cell that is not free. Unknown space counts
    /// as blocked: the robot does not plan through what nobody has seen.
    pub fn inflate(&self, grid: &OccupancyGrid) -> Traversability {
        let (w, h) = (grid.width, grid.height);
        let r_cells = (self.radius_m / grid.resolution_m).max(0.0);
        let reach = r_cells.floor() as isize;
        let r2 = r_cells * r_cells;
        let offsets: Vec<(isize, isize)> = (-reach..=reach)
            .flat_map(|dy| (-reach..=reach).map(move |dx| (dx, dy)))
            .filter(|&(dx, dy)| ((dx * dx + dy * dy) as f64) <= r2)
            .collect();
        let mut free: Vec<bool> = (0..w * h).map(|i| grid.is_free(i % w, i / w)).collect();
        let blocked: Vec<bool> = free.iter().map(|f| !f).collect();
        for cy in 0..h {
            for cx in 0..w {
                if !blocked[cy * w + cx] || !touches_free(&blocked, w, h, cx, cy) {
                    continue;
                }
                for &(dx, dy) in &offsets {
                    let (x, y) = (cx as isize + dx, cy as isize + dy);
                    if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                        free[y as usize * w + x as usize] = false;
                    }
                }
            }
        }
        Traversability {
            width: w,
            height: h,
            resolution_m: grid.resolution_m,
            free,
        }
    }
}

/// Only blocked cells next to free space need stamping: interior ones are
/// covered by their neighbours' disks.
fn touches_free(blocked: &[bool], w: usize, h: usize, cx: usize, cy: usize) -> bool {
    let neighbours = [(-1isize, 0isize), (1, 0), (0, -1), (0, 1)];
    neighbours.iter().any(|&(dx, dy)| {
        let (x, y) = (cx as isize + dx, cy as isize + dy);
        x >= 0
            && y >= 0
            && (x as usize) < w
            && (y as usize) < h
            && !blocked[y as usize * w + x as usize]
    })
}

impl Traversability {
    /// A grid where every cell is free (tests, open spaces).
    pub fn all_free(width: usize, height: usize, resolution_m: f64) -> Traversability {
        Traversability {
            width,
            height,
            resolution_m,
            free: vec![true; width * height],
        }
    }

    pub fn is_free(&self, cx: usize, cy: usize) -> bool {
        cx < self.width && cy < self.height && self.free[cy * self.width + cx]
    }

    /// Mark a cell blocked (keepout zones, obstacles the map does not hold).
    pub fn block(&mut self, cx: usize, cy: usize) {
        if cx < self.width && cy < self.height {
            self.free[cy * self.width + cx] = false;
        }
    }

    /// Every cell reachable from `start` with the same moves as [`super::grid_astar`].
    pub fn reachable_from(&self, start: (usize, usize)) -> Vec<bool> {
        let mut seen = vec![false; self.free.len()];
        if !self.is_free(start.0, start.1) {
            return seen;
        }
        let mut stack = vec![start];
        seen[start.1 * self.width + start.0] = true;
        while let Some((x, y)) = stack.pop() {
            for (nx, ny, _) in super::grid_astar::moves(self, x, y) {
                let i = ny * self.width + nx;
                if !seen[i] {
                    seen[i] = true;
                    stack.push((nx, ny));
                }
            }
        }
        seen
    }
}

/// How far [`nearest_free`] looks: 10 cells on the 5 cm maps it was set on.
pub const NEAREST_FREE_RADIUS_M: f64 = 0.5;

/// The cell itself when free, else the nearest free cell within
/// [`NEAREST_FREE_RADIUS_M`] (ring by ring): a robot may stand a little
/// inside an inflated zone (a tight dock, a margin) and must still be planned
/// from.
pub fn nearest_free(t: &Traversability, c: (usize, usize)) -> Option<(usize, usize)> {
    if t.is_free(c.0, c.1) {
        return Some(c);
    }
    let rings = super::metres_to_cells(NEAREST_FREE_RADIUS_M, t.resolution_m) as isize;
    for r in 1..=rings {
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (c.0 as isize + dx, c.1 as isize + dy);
                if x >= 0 && y >= 0 && t.is_free(x as usize, y as usize) {
                    return Some((x as usize, y as usize));
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 40×40 grid blocked but for column 39; the query is at column 27,
    /// 12 cells from free.
    fn walled(resolution_m: f64) -> Traversability {
        let mut t = Traversability::all_free(40, 40, resolution_m);
        for y in 0..40 {
            for x in 0..39 {
                t.block(x, y);
            }
        }
        t
    }

    #[test]
    fn nearest_free_looks_as_far_in_metres_at_any_resolution() {
        // 12 cells: 0.36 m at 3 cm, within reach; 0.6 m at 5 cm, beyond it.
        assert_eq!(nearest_free(&walled(0.03), (27, 20)), Some((39, 8)));
        assert_eq!(nearest_free(&walled(0.05), (27, 20)), None);
        // 10 cells at 5 cm is 0.5 m: just within.
        assert!(nearest_free(&walled(0.05), (29, 20)).is_some());
    }
}
