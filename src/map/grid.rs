//! The occupancy grid, laid out as ROS `nav_msgs/OccupancyGrid`.
//!
//! Why a type apart from the image: the image is a picture (row 0 on top, grey
//! values), the grid is what planners query (row 0 at the BOTTOM, `y` up,
//! occupancy values). Keeping ROS's layout means a grid from here can be
//! published or compared with one from ROS cell for cell.
//!
//! Cell values:
//! - `-1`: unknown;
//! - `0..=100`: occupancy in percent; **free** means `0 <= v < 50`,
//!   **occupied** means `v >= 50` ([`OCCUPIED_MIN`]). Trinary maps hold only 0,
//!   100 and -1; the 50 split only matters for scale and raw maps.
//! - any other negative value counts as unknown, any value above 100 as occupied.
//!
//! Geometry: cell `(cx, cy)` covers `[cx, cx+1) x [cy, cy+1)` times
//! `resolution_m` in the grid frame, whose origin is the pose
//! `(origin_x_m, origin_y_m, origin_yaw_rad)` in the map frame.

/// Occupancy value of an unknown cell.
pub const UNKNOWN: i8 = -1;
/// Occupancy value of a certainly free cell.
pub const FREE: i8 = 0;
/// Occupancy value of a certainly occupied cell.
pub const OCCUPIED: i8 = 100;
/// The lowest value that counts as occupied.
pub const OCCUPIED_MIN: i8 = 50;

#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    /// Columns (cells along the grid's `x` axis).
    pub width: usize,
    /// Rows (cells along the grid's `y` axis).
    pub height: usize,
    /// Edge length of one cell, in metres.
    pub resolution_m: f64,
    /// Map-frame pose of the corner of cell (0, 0).
    pub origin_x_m: f64,
    pub origin_y_m: f64,
    pub origin_yaw_rad: f64,
    /// Row-major, row 0 = bottom (`data[cy * width + cx]`).
    pub data: Vec<i8>,
}

/// Shares of cells by class; they sum to 1 (all 0 for an empty grid).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CellFractions {
    pub free: f64,
    pub occupied: f64,
    pub unknown: f64,
}

impl OccupancyGrid {
    /// A `width` x `height` grid of `value`, origin at (0, 0, 0).
    pub fn filled(width: usize, height: usize, resolution_m: f64, value: i8) -> OccupancyGrid {
        OccupancyGrid {
            width,
            height,
            resolution_m,
            origin_x_m: 0.0,
            origin_y_m: 0.0,
            origin_yaw_rad: 0.0,
            data: vec![value; width.saturating_mul(height)],
        }
    }

    fn index(&self, cx: usize, cy: usize) -> Option<usize> {
        if cx >= self.width || cy >= self.height {
            return None;
        }
        cy.checked_mul(self.width)?.checked_add(cx)
    }

    /// The value of cell `(cx, cy)`, or `None` outside the grid.
    pub fn get(&self, cx: usize, cy: usize) -> Option<i8> {
        self.data.get(self.index(cx, cy)?).copied()
    }

    /// The value of the cell holding map-frame point `(x_m, y_m)`, or `None` off the grid.
    pub fn get_world(&self, x_m: f64, y_m: f64) -> Option<i8> {
        let (cx, cy) = self.world_to_cell(x_m, y_m)?;
        self.get(cx, cy)
    }

    /// Sets cell `(cx, cy)`; returns false (and changes nothing) outside the grid.
    pub fn set(&mut self, cx: usize, cy: usize, value: i8) -> bool {
        match self.index(cx, cy).and_then(|i| self.data.get_mut(i)) {
            Some(cell) => {
                *cell = value;
                true
            }
            None => false,
        }
    }

    /// `0 <= value < 50`; false outside the grid.
    pub fn is_free(&self, cx: usize, cy: usize) -> bool {
        self.get(cx, cy).is_some_and(is_free_value)
    }

    /// `value >= 50`; false outside the grid.
    pub fn is_occupied(&self, cx: usize, cy: usize) -> bool {
        self.get(cx, cy).is_some_and(is_occupied_value)
    }

    /// Negative; false outside the grid.
    pub fn is_unknown(&self, cx: usize, cy: usize) -> bool {
        self.get(cx, cy).is_some_and(|v| v < 0)
    }

    /// The cells within `radius_m` of map-frame point `(x_m, y_m)` (a disc
    /// of whole cells about the point's cell), clipped to the grid; none
    /// when the point is off it.
    pub fn cells_in_disc(&self, x_m: f64, y_m: f64, radius_m: f64) -> Vec<(usize, usize)> {
        let r = (radius_m / self.resolution_m).ceil() as isize;
        let Some((cx, cy)) = self.world_to_cell(x_m, y_m) else {
            return Vec::new();
        };
        let mut cells = Vec::new();
        for dy in -r..=r {
            for dx in -r..=r {
                let (nx, ny) = (cx as isize + dx, cy as isize + dy);
                if nx >= 0
                    && ny >= 0
                    && (nx as usize) < self.width
                    && (ny as usize) < self.height
                    && dx * dx + dy * dy <= r * r
                {
                    cells.push((nx as usize, ny as usize));
                }
            }
        }
        cells
    }

    /// The cell holding map-frame point `(x_m, y_m)`, or `None` outside the
    /// grid (or for a non-finite point).
    pub fn world_to_cell(&self, x_m: f64, y_m: f64) -> Option<(usize, usize)> {
        // Into the grid frame: undo the origin's translation, then its rotation.
        let (sin, cos) = self.origin_yaw_rad.sin_cos();
        let dx = x_m - self.origin_x_m;
        let dy = y_m - self.origin_y_m;
        let gx = (cos * dx + sin * dy) / self.resolution_m;
        let gy = (-sin * dx + cos * dy) / self.resolution_m;
        // `!(a >= 0)` also rejects NaN.
        if !(gx >= 0.0 && gy >= 0.0) {
            return None;
        }
        let (cx, cy) = (gx.floor(), gy.floor());
        if cx >= self.width as f64 || cy >= self.height as f64 {
            return None;
        }
        Some((cx as usize, cy as usize))
    }

    /// Map-frame centre of cell `(cx, cy)` (also for cells outside the grid).
    pub fn cell_to_world(&self, cx: usize, cy: usize) -> (f64, f64) {
        let gx = (cx as f64 + 0.5) * self.resolution_m;
        let gy = (cy as f64 + 0.5) * self.resolution_m;
        let (sin, cos) = self.origin_yaw_rad.sin_cos();
        (
            self.origin_x_m + cos * gx - sin * gy,
            self.origin_y_m + sin * gx + cos * gy,
        )
    }

    /// Extent along the grid's `x` axis, in metres.
    pub fn width_m(&self) -> f64 {
        self.width as f64 * self.resolution_m
    }

    /// Extent along the grid's `y` axis, in metres.
    pub fn height_m(&self) -> f64 {
        self.height as f64 * self.resolution_m
    }

    /// Shares of free, occupied and unknown cells.
    pub fn fractions(&self) -> CellFractions {
        let (mut free, mut occupied, mut unknown) = (0usize, 0usize, 0usize);
        for &v in &self.data {
            if v < 0 {
                unknown += 1;
            } else if is_free_value(v) {
                free += 1;
            } else {
                occupied += 1;
            }
        }
        let total = self.data.len();
        if total == 0 {
            return CellFractions {
                free: 0.0,
                occupied: 0.0,
                unknown: 0.0,
            };
        }
        let share = |n: usize| n as f64 / total as f64;
        CellFractions {
            free: share(free),
            occupied: share(occupied),
            unknown: share(unknown),
        }
    }
}

fn is_free_value(v: i8) -> bool {
    (0..OCCUPIED_MIN).contains(&v)
}

fn is_occupied_value(v: i8) -> bool {
    v >= OCCUPIED_MIN
}

impl OccupancyGrid {
    /// The same map at `resolution_m`, by nearest neighbour: each new cell
    /// takes the value of the old cell holding its centre. Same origin; the
    /// extent is rounded to whole new cells. Nothing finer than the old cells
    /// appears; this shows how resolution alone changes what reads a grid.
    /// `None` for a non-positive or non-finite resolution, or an empty result.
    pub fn resampled(&self, resolution_m: f64) -> Option<OccupancyGrid> {
        if !(resolution_m.is_finite() && resolution_m > 0.0) {
            return None;
        }
        let cells = |m: f64| (m / resolution_m).round();
        let (w, h) = (cells(self.width_m()), cells(self.height_m()));
        if !(w >= 1.0 && h >= 1.0 && w * h <= usize::MAX as f64) {
            return None;
        }
        let (w, h) = (w as usize, h as usize);
        let old = |c: usize, n: usize| {
            let v = ((c as f64 + 0.5) * resolution_m / self.resolution_m).floor();
            (v as usize).min(n.saturating_sub(1))
        };
        let cols: Vec<usize> = (0..w).map(|cx| old(cx, self.width)).collect();
        let mut data = Vec::with_capacity(w.checked_mul(h)?);
        for cy in 0..h {
            let row = old(cy, self.height) * self.width;
            data.extend(
                cols.iter()
                    .map(|&ox| self.data.get(row + ox).copied().unwrap_or(UNKNOWN)),
            );
        }
        Some(OccupancyGrid {
            width: w,
            height: h,
            resolution_m,
            origin_x_m: self.origin_x_m,
            origin_y_m: self.origin_y_m,
            origin_yaw_rad: self.origin_yaw_rad,
            data,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampled_keeps_extent_origin_and_cell_values() {
        // 6 × 4 cells of 5 cm, one occupied cell at (2, 1) = [0.10, 0.15) ×
        // [0.05, 0.10) m, origin moved off zero.
        let mut g = OccupancyGrid::filled(6, 4, 0.05, FREE);
        g.origin_x_m = -1.0;
        g.data[6 + 2] = OCCUPIED;
        let f = g.resampled(0.03).expect("3 cm");
        // 0.30 m × 0.20 m: 10 × 6.67 → 7 rows of 3 cm.
        assert_eq!((f.width, f.height, f.origin_x_m), (10, 7, -1.0));
        let occupied: Vec<(usize, usize)> = (0..f.height)
            .flat_map(|y| (0..f.width).map(move |x| (x, y)))
            .filter(|&(x, y)| f.data[y * f.width + x] == OCCUPIED)
            .collect();
        // New cells whose centres lie in the old cell: x centres 0.105,
        // 0.135 m; y centres 0.075 m.
        assert_eq!(occupied, vec![(3, 2), (4, 2)]);
        assert!(g.resampled(0.0).is_none());
        assert!(g.resampled(f64::NAN).is_none());
        // Back to 5 cm from 5 cm: the same grid.
        assert_eq!(g.resampled(0.05).as_ref(), Some(&g));
    }
}
