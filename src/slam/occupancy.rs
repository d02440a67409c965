//! Occupancy grid mapping with log-odds (Moravec & Elfes 1985; Thrun,
//! Burgard & Fox, *Probabilistic Robotics*, ch. 9): each beam lowers the
//! odds of the cells it crosses (free) and raises the odds of the cell it
//! ends in (occupied); the sum over scans is thresholded into a trinary
//! [`OccupancyGrid`] as map_saver writes it.

use crate::map::{FREE, OCCUPIED, OccupancyGrid, UNKNOWN};
use crate::robot::Pose2;

/// Tuning of the grid mapper. Defaults are GMapping-like.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OccupancyOptions {
    pub resolution_m: f64,
    /// Log-odds added for a hit and for a pass (ln(p/(1−p)) of p ≈ 0.7 and 0.4).
    pub hit_log_odds: f32,
    pub miss_log_odds: f32,
    /// Clamp so that a changed world can be re-learnt.
    pub min_log_odds: f32,
    pub max_log_odds: f32,
    /// Thresholds of map_saver's trinary output: occupied above p = 0.65,
    /// free below p = 0.196.
    pub occupied_p: f32,
    pub free_p: f32,
    /// Free space around the seen area.
    pub margin_m: f64,
    /// The grid never gets more cells than this a side: the resolution is
    /// coarsened instead (a broken trajectory must not allocate gigabytes).
    pub max_side_cells: usize,
}

impl Default for OccupancyOptions {
    fn default() -> Self {
        OccupancyOptions {
            resolution_m: 0.05,
            hit_log_odds: 0.85,
            miss_log_odds: -0.4,
            min_log_odds: -2.0,
            max_log_odds: 3.5,
            occupied_p: 0.65,
            free_p: 0.196,
            margin_m: 1.0,
            max_side_cells: 8000,
        }
    }
}

impl OccupancyOptions {
    /// For a finished map: the counting model, a cell's share of the beams
    /// reaching it that end in it (GMapping's final map counts hits over
    /// visits per cell the same way), in log-odds form. Unclamped, the sum
    /// weighs every beam alike however old: a cell is occupied once
    /// `0.85 h − 1.2 m > 0.62`, i.e. (for many beams) when more than 59 %
    /// of the beams that reach it end in it, and free after two passes
    /// without a hit. The clamped default lets a live map re-learn a changed
    /// world, but its hit outweighs two misses, so the cell in front of a
    /// wall, where about half the beams end on noisy ranges, came out
    /// occupied: walls a cell thick on the free side. (0.5 or 0.59 made no
    /// difference larger than a run's own spread in `map room`.)
    pub fn counting() -> OccupancyOptions {
        OccupancyOptions {
            miss_log_odds: -1.2,
            min_log_odds: f32::NEG_INFINITY,
            max_log_odds: f32::INFINITY,
            ..OccupancyOptions::default()
        }
    }
}

/// A log-odds grid, row 0 at the bottom like [`OccupancyGrid`].
#[derive(Debug, Clone, PartialEq)]
pub struct LogOddsGrid {
    pub width: usize,
    pub height: usize,
    pub resolution_m: f64,
    pub origin_x_m: f64,
    pub origin_y_m: f64,
    log_odds: Vec<f32>,
    opts: OccupancyOptions,
}

impl LogOddsGrid {
    /// A grid covering the box `[min, max]` (map frame) plus the margin.
    pub fn covering(min: [f64; 2], max: [f64; 2], opts: &OccupancyOptions) -> LogOddsGrid {
        let span = |a: f64, b: f64| {
            if (b - a).is_finite() {
                (b - a).max(0.0)
            } else {
                0.0
            }
        };
        let (sx, sy) = (
            span(min[0], max[0]) + 2.0 * opts.margin_m,
            span(min[1], max[1]) + 2.0 * opts.margin_m,
        );
        let limit = opts.max_side_cells.max(1) as f64;
        let resolution_m = opts.resolution_m.max(sx / limit).max(sy / limit).max(1e-3);
        // Cells lie on the map frame's lattice (edges at whole multiples of
        // the resolution from its origin), however far the scans reach: the
        // live map and the final one, cast over different extents, share
        // their cells.
        let origin = |a: f64| {
            if !a.is_finite() {
                return 0.0;
            }
            let edge_m = a - opts.margin_m;
            let cells = edge_m / resolution_m;
            // Already on it (-11 m at 5 cm is -220.00000000000003 cells):
            // kept as it is, not floored a cell further.
            if (cells - cells.round()).abs() < 1e-6 {
                edge_m
            } else {
                cells.floor() * resolution_m
            }
        };
        let (origin_x_m, origin_y_m) = (origin(min[0]), origin(min[1]));
        // Snapping moved the origin down by up to a cell: cover that too.
        let cells = |span_m: f64, a: f64, origin_m: f64| {
            let slack_m = if a.is_finite() {
                a - opts.margin_m - origin_m
            } else {
                0.0
            };
            (((span_m + slack_m) / resolution_m).ceil() as usize)
                .clamp(1, opts.max_side_cells.max(1))
        };
        let (width, height) = (cells(sx, min[0], origin_x_m), cells(sy, min[1], origin_y_m));
        LogOddsGrid {
            width,
            height,
            resolution_m,
            origin_x_m,
            origin_y_m,
            log_odds: vec![0.0; width * height],
            opts: *opts,
        }
    }

    /// An empty grid on this one's lattice (same resolution, cells on the
    /// same boundaries) covering the box `[min, max]` where it overlaps
    /// this grid, or `None` where it does not: the part of a map that a few
    /// scans touch, cast on its own and added in later ([`Self::add_moved`]).
    pub fn window(&self, min: [f64; 2], max: [f64; 2]) -> Option<LogOddsGrid> {
        let (x0, y0) = self.cell(min)?;
        let (x1, y1) = self.cell(max)?;
        let (w, h) = (self.width as i64, self.height as i64);
        let (x0, y0) = (x0.max(0), y0.max(0));
        let (x1, y1) = (x1.min(w - 1), y1.min(h - 1));
        if x0 > x1 || y0 > y1 {
            return None;
        }
        let (width, height) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
        Some(LogOddsGrid {
            width,
            height,
            resolution_m: self.resolution_m,
            origin_x_m: self.origin_x_m + x0 as f64 * self.resolution_m,
            origin_y_m: self.origin_y_m + y0 as f64 * self.resolution_m,
            log_odds: vec![0.0; width * height],
            opts: self.opts,
        })
    }

    /// Adds `part`'s log-odds (each cell clamped as a ray's update is),
    /// `part` first moved rigidly by `moved` (map frame to map frame): each
    /// cell here takes the part's cell its centre falls in. Costs the cells
    /// `part` covers, not its rays; with `moved` the identity and `part` on
    /// this lattice ([`Self::window`]) it adds cell to cell.
    pub fn add_moved(&mut self, part: &LogOddsGrid, moved: Pose2) {
        let res = self.resolution_m;
        let (pw, ph) = (part.width as f64, part.height as f64);
        let corner = |u: f64, v: f64| {
            let (x, y) = (
                part.origin_x_m + u * part.resolution_m,
                part.origin_y_m + v * part.resolution_m,
            );
            let (s, c) = moved.theta_rad.sin_cos();
            [moved.x_m + c * x - s * y, moved.y_m + s * x + c * y]
        };
        let corners = [
            corner(0.0, 0.0),
            corner(pw, 0.0),
            corner(0.0, ph),
            corner(pw, ph),
        ];
        let to_cell = |v: f64, origin: f64, n: usize| {
            let g = ((v - origin) / res).floor();
            if g.is_finite() {
                g.clamp(0.0, n as f64 - 1.0) as usize
            } else {
                0
            }
        };
        let span = |k: usize, origin: f64, n: usize| {
            let (lo, hi) = corners
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |a, c| {
                    (a.0.min(c[k]), a.1.max(c[k]))
                });
            (to_cell(lo, origin, n), to_cell(hi, origin, n))
        };
        let (gx0, gx1) = span(0, self.origin_x_m, self.width);
        let (gy0, gy1) = span(1, self.origin_y_m, self.height);
        // A cell centre here, in the part's cell units: the inverse motion,
        // affine in the cell index, so one step a column.
        let (s, c) = moved.theta_rad.sin_cos();
        let to_part = |gx: usize, gy: usize| {
            let qx = self.origin_x_m + (gx as f64 + 0.5) * res - moved.x_m;
            let qy = self.origin_y_m + (gy as f64 + 0.5) * res - moved.y_m;
            let (px, py) = (c * qx + s * qy, -s * qx + c * qy);
            [
                (px - part.origin_x_m) / part.resolution_m,
                (py - part.origin_y_m) / part.resolution_m,
            ]
        };
        let step = [c * res / part.resolution_m, -s * res / part.resolution_m];
        let (lo, hi) = (self.opts.min_log_odds, self.opts.max_log_odds);
        for gy in gy0..=gy1 {
            let mut p = to_part(gx0, gy);
            let row = &mut self.log_odds[gy * self.width..(gy + 1) * self.width];
            for v in &mut row[gx0..=gx1] {
                if p[0] >= 0.0 && p[1] >= 0.0 && p[0] < pw && p[1] < ph {
                    let d = part.log_odds[p[1] as usize * part.width + p[0] as usize];
                    if d != 0.0 {
                        *v = (*v + d).clamp(lo, hi);
                    }
                }
                p = [p[0] + step[0], p[1] + step[1]];
            }
        }
    }

    fn cell(&self, p: [f64; 2]) -> Option<(i64, i64)> {
        let gx = ((p[0] - self.origin_x_m) / self.resolution_m).floor();
        let gy = ((p[1] - self.origin_y_m) / self.resolution_m).floor();
        (gx.is_finite() && gy.is_finite() && gx.abs() < 1e9 && gy.abs() < 1e9)
            .then_some((gx as i64, gy as i64))
    }

    fn add(&mut self, cx: i64, cy: i64, delta: f32) {
        if cx >= 0 && cy >= 0 && (cx as usize) < self.width && (cy as usize) < self.height {
            let v = &mut self.log_odds[cy as usize * self.width + cx as usize];
            *v = (*v + delta).clamp(self.opts.min_log_odds, self.opts.max_log_odds);
        }
    }

    /// One beam from `from` to `to` (map frame): the cells crossed become
    /// freer, the end cell more occupied when `hit`.
    pub fn insert_ray(&mut self, from: [f64; 2], to: [f64; 2], hit: bool) {
        let (Some((x0, y0)), Some((x1, y1))) = (self.cell(from), self.cell(to)) else {
            return;
        };
        // Bresenham from the sensor cell to the end cell, end excluded.
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (mut x, mut y, mut err) = (x0, y0, dx + dy);
        let steps = dx.max(-dy);
        let (w, h) = (self.width as i64, self.height as i64);
        if x0.min(x1) >= 0 && y0.min(y1) >= 0 && x0.max(x1) < w && y0.max(y1) < h {
            // Both ends on the grid, so every cell between is: step the
            // index itself (map room recasts every scan after a closure,
            // half its run time in here).
            let (lo, hi) = (self.opts.min_log_odds, self.opts.max_log_odds);
            let miss = self.opts.miss_log_odds;
            let mut i = (y0 * w + x0) as usize;
            let (di_x, di_y) = (sx as isize, (sy * w) as isize);
            for _ in 0..steps {
                let v = &mut self.log_odds[i];
                *v = (*v + miss).clamp(lo, hi);
                let e2 = 2 * err;
                if e2 >= dy {
                    err += dy;
                    i = i.wrapping_add_signed(di_x);
                }
                if e2 <= dx {
                    err += dx;
                    i = i.wrapping_add_signed(di_y);
                }
            }
            if hit {
                self.add(x1, y1, self.opts.hit_log_odds);
            }
            return;
        }
        for _ in 0..steps {
            self.add(x, y, self.opts.miss_log_odds);
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
        if hit {
            self.add(x1, y1, self.opts.hit_log_odds);
        }
    }

    /// A scan's robot-frame end points, seen from `sensor` (robot frame), at
    /// `pose`; `free` are the ends of beams that hit nothing (cleared only).
    pub fn insert_scan(
        &mut self,
        pose: Pose2,
        sensor: [f64; 2],
        points: &[[f64; 2]],
        free: &[[f64; 2]],
    ) {
        let (s, c) = pose.theta_rad.sin_cos();
        let to_map = |p: [f64; 2]| {
            [
                pose.x_m + c * p[0] - s * p[1],
                pose.y_m + s * p[0] + c * p[1],
            ]
        };
        let origin = to_map(sensor);
        for &p in free {
            self.insert_ray(origin, to_map(p), false);
        }
        for &p in points {
            self.insert_ray(origin, to_map(p), true);
        }
    }

    /// The trinary grid: 100 occupied, 0 free, −1 unknown.
    pub fn to_grid(&self) -> OccupancyGrid {
        let logit = |p: f32| (p / (1.0 - p)).ln();
        let (occ, free) = (logit(self.opts.occupied_p), logit(self.opts.free_p));
        let mut grid = OccupancyGrid::filled(self.width, self.height, self.resolution_m, UNKNOWN);
        grid.origin_x_m = self.origin_x_m;
        grid.origin_y_m = self.origin_y_m;
        for (cell, &l) in grid.data.iter_mut().zip(&self.log_odds) {
            *cell = if l > occ {
                OCCUPIED
            } else if l < free {
                FREE
            } else {
                UNKNOWN
            };
        }
        grid
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_clear_and_hit() {
        let opts = OccupancyOptions {
            margin_m: 0.0,
            ..OccupancyOptions::default()
        };
        let mut g = LogOddsGrid::covering([0.0, 0.0], [2.0, 1.0], &opts);
        for _ in 0..5 {
            g.insert_ray([0.02, 0.52], [1.52, 0.52], true);
        }
        let grid = g.to_grid();
        assert_eq!(grid.get(0, 10), Some(FREE));
        assert_eq!(grid.get(29, 10), Some(FREE));
        assert_eq!(grid.get(30, 10), Some(OCCUPIED));
        assert_eq!(grid.get(31, 10), Some(UNKNOWN));
        assert_eq!(grid.get(10, 0), Some(UNKNOWN));
    }

    /// A fan of beams from near (1, 1) m, as a scan casts them.
    fn fan(g: &mut LogOddsGrid, dx_m: f64) {
        for i in 0..40 {
            let a = f64::from(i) * 0.15;
            let r = 0.5 + 0.02 * f64::from(i % 7);
            let from = [1.01 + dx_m, 1.02];
            g.insert_ray(
                from,
                [from[0] + r * a.cos(), from[1] + r * a.sin()],
                i % 3 > 0,
            );
        }
    }

    #[test]
    fn a_window_cast_apart_adds_in_as_if_cast_here() {
        let opts = OccupancyOptions::default();
        let mut direct = LogOddsGrid::covering([0.0, 0.0], [3.0, 2.0], &opts);
        fan(&mut direct, 0.0);
        let mut part = direct.window([0.3, 0.3], [1.7, 1.7]).expect("on the grid");
        assert!(part.width < direct.width && part.origin_x_m > direct.origin_x_m);
        fan(&mut part, 0.0);
        let mut composed = LogOddsGrid::covering([0.0, 0.0], [3.0, 2.0], &opts);
        composed.add_moved(&part, Pose2::default());
        assert_eq!(composed, direct);
        // Moved 1 m along x (20 cells), it lands where a fan cast 1 m on does.
        let mut shifted = LogOddsGrid::covering([0.0, 0.0], [3.0, 2.0], &opts);
        shifted.add_moved(
            &part,
            Pose2 {
                x_m: 1.0,
                y_m: 0.0,
                theta_rad: 0.0,
            },
        );
        let mut there = LogOddsGrid::covering([0.0, 0.0], [3.0, 2.0], &opts);
        fan(&mut there, 1.0);
        assert_eq!(shifted.to_grid().data, there.to_grid().data);
        assert!(shifted.to_grid().data.contains(&OCCUPIED));
    }

    #[test]
    fn a_turned_window_keeps_its_walls() {
        let opts = OccupancyOptions {
            margin_m: 0.0,
            ..OccupancyOptions::default()
        };
        let mut whole = LogOddsGrid::covering([-2.0, -2.0], [2.0, 2.0], &opts);
        let mut part = whole.window([-1.0, -1.0], [1.0, 1.0]).expect("on the grid");
        // A wall along x = 0.8 m, seen from the origin.
        for i in -10..=10 {
            let y = f64::from(i) * 0.05;
            for _ in 0..5 {
                part.insert_ray([0.01, 0.01], [0.81, y + 0.01], true);
            }
        }
        // Turned a quarter turn about the origin: the wall is along y = 0.8 m.
        let turn = Pose2 {
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: std::f64::consts::FRAC_PI_2,
        };
        whole.add_moved(&part, turn);
        let grid = whole.to_grid();
        for x_m in [-0.4, -0.2, 0.0, 0.2, 0.4] {
            let (cx, cy) = grid.world_to_cell(x_m + 0.01, 0.82).expect("on the grid");
            assert_eq!(grid.get(cx, cy), Some(OCCUPIED), "x {x_m}");
            // Not a cell off: the one before the wall is open.
            assert_ne!(grid.get(cx, cy - 1), Some(OCCUPIED), "x {x_m}");
        }
        for x_m in [-0.2, 0.0, 0.2] {
            let (fx, fy) = grid.world_to_cell(x_m + 0.01, 0.6).expect("on the grid");
            assert_eq!(grid.get(fx, fy), Some(FREE), "x {x_m}");
        }
    }

    #[test]
    fn cells_lie_on_the_frame_lattice_however_far_the_scans_reach() {
        let opts = OccupancyOptions::default();
        for (min, max) in [([0.013, -0.37], [2.2, 1.04]), ([-3.0, 0.5], [0.0, 0.51])] {
            let g = LogOddsGrid::covering(min, max, &opts);
            for o in [g.origin_x_m, g.origin_y_m] {
                let cells = o / g.resolution_m;
                assert!((cells - cells.round()).abs() < 1e-9, "origin {o}");
            }
            let origin = [g.origin_x_m, g.origin_y_m];
            let top = [
                g.origin_x_m + g.width as f64 * g.resolution_m,
                g.origin_y_m + g.height as f64 * g.resolution_m,
            ];
            for i in 0..2 {
                assert!(
                    origin[i] <= min[i] - opts.margin_m + 1e-9,
                    "{origin:?} {min:?}"
                );
                assert!(top[i] >= max[i] + opts.margin_m - 1e-9, "{top:?} {max:?}");
            }
        }
    }

    #[test]
    fn the_counting_model_keeps_noisy_ends_off_the_cell_before_the_wall() {
        // A wall face at x = 1.0 m, on a cell edge; ranges noisy by ±4 cm, so
        // about half the beams end in the free cell before it.
        let cast = |opts: &OccupancyOptions| {
            let mut g = LogOddsGrid::covering([0.0, 0.0], [2.0, 1.0], opts);
            let mut rng = 12345u64;
            for _ in 0..200 {
                rng = rng
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let noise_m = ((rng >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.08;
                g.insert_ray([0.02, 0.52], [1.0 + noise_m, 0.52], true);
            }
            let grid = g.to_grid();
            let at = |x: f64| {
                let (cx, cy) = grid.world_to_cell(x, 0.52).unwrap();
                grid.get(cx, cy)
            };
            (at(0.975), at(1.025), at(0.5))
        };
        let (before, face, open) = cast(&OccupancyOptions::counting());
        assert_eq!(
            (before, face, open),
            (Some(FREE), Some(OCCUPIED), Some(FREE))
        );
        // The live map's clamped model draws the wall a cell thick.
        let (before, face, _) = cast(&OccupancyOptions::default());
        assert_eq!((before, face), (Some(OCCUPIED), Some(OCCUPIED)));
    }

    #[test]
    fn a_huge_extent_coarsens_instead_of_allocating() {
        let g = LogOddsGrid::covering([0.0, 0.0], [1e6, 10.0], &OccupancyOptions::default());
        assert!(g.width <= 8000 && g.resolution_m > 100.0);
        let nan = LogOddsGrid::covering(
            [f64::NAN, 0.0],
            [1.0, f64::INFINITY],
            &OccupancyOptions::default(),
        );
        assert!(nan.width >= 1 && nan.height >= 1);
    }
}
