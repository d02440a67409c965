//! Candidate poses for global localization, as the seed designed it
//! (DESIGN.md §3 row 5): render the current scan as a small image of the
//! cells its beams hit, and template-match it (TM_CCOEFF_NORMED,
//! [`super::template_match`]) against an image of the map's walls at a set
//! of headings; the best-scoring, mutually distinct placements are the
//! candidates the particle filter is seeded around.
//!
//! - The map image is coarser than the map (0.1 m rather than 0.05 m) so a
//!   full search over position × heading takes tenths of a second.
//! - Only wall *surfaces* are drawn (occupied cells next to free ones; a
//!   scan never sees the inside of a pillar), blurred by a Gaussian of the
//!   distance to them so a placement a cell or a few degrees off still scores.
//! - The template is binary (hit or not), which makes each placement cost
//!   O(hits) ([`BinaryTemplateMatcher`]).
//! - Only placements that put the robot in free space with clearance count.

use super::template_match::{BinaryTemplate, BinaryTemplateMatcher, Image};
use crate::map::OccupancyGrid;
use crate::plan::distance_transform;
use crate::robot::Pose2;
use std::f64::consts::TAU;

/// Placements kept for non-maximum suppression.
const CANDIDATE_POOL: usize = 20_000;

#[derive(Debug, Clone, PartialEq)]
pub struct TemplateLocatorParams {
    /// Pixel size of both images (rounded to a whole number of map cells). Rover's choice.
    pub resolution_m: f64,
    /// Headings tried, evenly over 360° (72: every 5°). Rover's choice.
    pub rotations: usize,
    /// σ of the blur of the wall image, pixels.
    pub blur_px: f64,
    /// Candidates returned.
    pub top_k: usize,
    /// Two candidates closer than both of these are one.
    pub separation_m: f64,
    pub separation_rad: f64,
    /// The robot's centre is at least this far from obstacles.
    pub min_clearance_m: f64,
    /// Fewer hit pixels than this and the scan says too little to match.
    pub min_hits: usize,
}

impl Default for TemplateLocatorParams {
    fn default() -> Self {
        TemplateLocatorParams {
            resolution_m: 0.1,
            rotations: 72,
            blur_px: 1.0,
            top_k: 10,
            separation_m: 0.5,
            separation_rad: 20f64.to_radians(),
            min_clearance_m: 0.15,
            min_hits: 10,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub pose: Pose2,
    /// TM_CCOEFF_NORMED, −1..1.
    pub score: f32,
}

pub struct TemplateLocator {
    params: TemplateLocatorParams,
    matcher: BinaryTemplateMatcher,
    /// Coarse pixels where the robot's centre may be.
    free: Vec<bool>,
    width: usize,
    height: usize,
    /// Coarse pixel size, metres.
    pixel_m: f64,
    origin: (f64, f64, f64),
}

impl TemplateLocator {
    pub fn new(map: &OccupancyGrid, params: TemplateLocatorParams) -> TemplateLocator {
        let res = map.resolution_m.max(1e-9);
        let f = ((params.resolution_m / res).round() as usize).max(1);
        let (w, h) = (map.width.div_ceil(f), map.height.div_ceil(f));
        // Wall surfaces, per coarse pixel.
        let mut edge = vec![false; w * h];
        for cy in 0..map.height {
            for cx in 0..map.width {
                if !map.is_occupied(cx, cy) {
                    continue;
                }
                let touches_free =
                    [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)]
                        .iter()
                        .any(|&(dx, dy)| {
                            let (nx, ny) = (cx as i64 + dx, cy as i64 + dy);
                            nx >= 0 && ny >= 0 && map.is_free(nx as usize, ny as usize)
                        });
                if touches_free {
                    edge[(cy / f) * w + cx / f] = true;
                }
            }
        }
        let to_edge = distance_transform(w, h, |x, y| edge[y * w + x]);
        let two_sigma_sq = 2.0 * params.blur_px.max(1e-3).powi(2);
        let image = Image {
            width: w,
            height: h,
            data: to_edge
                .iter()
                .map(|&d| (-(d * d) / two_sigma_sq).exp() as f32)
                .collect(),
        };
        // Robot clearance, from the fine grid, sampled at coarse pixel corners
        // (where a candidate puts the robot).
        let clearance = distance_transform(map.width, map.height, |x, y| !map.is_free(x, y));
        let need = params.min_clearance_m / res;
        let free = (0..w * h)
            .map(|i| {
                let (cx, cy) = ((i % w) * f, (i / w) * f);
                cx < map.width && cy < map.height && clearance[cy * map.width + cx] >= need
            })
            .collect();
        TemplateLocator {
            matcher: BinaryTemplateMatcher::new(image),
            free,
            width: w,
            height: h,
            pixel_m: f as f64 * res,
            origin: (map.origin_x_m, map.origin_y_m, map.origin_yaw_rad),
            params,
        }
    }

    pub fn params(&self) -> &TemplateLocatorParams {
        &self.params
    }

    /// The map's wall image the scans are matched against (row 0 at the bottom).
    pub fn map_image(&self) -> &Image {
        self.matcher.image()
    }

    /// The scan `points` (robot frame, metres) seen at heading
    /// `heading_rad` in the grid frame, as a binary template; also the
    /// robot's pixel offset: the robot sits at template pixel corner −offset.
    pub fn scan_template(
        &self,
        points: &[(f64, f64)],
        heading_rad: f64,
    ) -> (BinaryTemplate, (i64, i64)) {
        let (s, c) = heading_rad.sin_cos();
        let mut px: Vec<(i64, i64)> = points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|&(qx, qy)| {
                let (x, y) = (c * qx - s * qy, s * qx + c * qy);
                (
                    (x / self.pixel_m).floor() as i64,
                    (y / self.pixel_m).floor() as i64,
                )
            })
            .collect();
        px.sort_unstable();
        px.dedup();
        // The box holds the robot too, so its placement is inside the map.
        let min_x = px.iter().map(|p| p.0).min().unwrap_or(0).min(0);
        let min_y = px.iter().map(|p| p.1).min().unwrap_or(0).min(0);
        let max_x = px.iter().map(|p| p.0).max().unwrap_or(0).max(0);
        let max_y = px.iter().map(|p| p.1).max().unwrap_or(0).max(0);
        let template = BinaryTemplate {
            width: (max_x - min_x + 1) as usize,
            height: (max_y - min_y + 1) as usize,
            ones: px
                .iter()
                .map(|&(x, y)| ((x - min_x) as usize, (y - min_y) as usize))
                .collect(),
        };
        (template, (min_x, min_y))
    }

    /// The `top_k` best distinct placements of the scan, best first; empty
    /// when the scan has too few hits.
    pub fn candidates(&self, points: &[(f64, f64)]) -> Vec<Candidate> {
        let pr = &self.params;
        let rotations = pr.rotations.max(1);
        // (score, robot pixel x, robot pixel y, rotation)
        let mut all: Vec<(f32, usize, usize, usize)> = Vec::new();
        for k in 0..rotations {
            let heading = k as f64 * TAU / rotations as f64;
            let (t, (ox, oy)) = self.scan_template(points, heading);
            if t.ones.len() < pr.min_hits || t.width > self.width || t.height > self.height {
                continue;
            }
            for v in 0..=(self.height - t.height) {
                let ry = v as i64 - oy;
                if ry < 0 || ry >= self.height as i64 {
                    continue;
                }
                for u in 0..=(self.width - t.width) {
                    let rx = u as i64 - ox;
                    if rx < 0 || rx >= self.width as i64 {
                        continue;
                    }
                    let (rx, ry) = (rx as usize, ry as usize);
                    if !self.free[ry * self.width + rx] {
                        continue;
                    }
                    let score = self.matcher.score(&t, u, v);
                    if score > 0.0 {
                        all.push((score, rx, ry, k));
                    }
                }
            }
        }
        // The best placements, then greedy non-maximum suppression. One
        // peak spans many neighbouring placements (straight walls slide),
        // so keep plenty for the suppression to find distinct ones.
        let keep = CANDIDATE_POOL.min(all.len());
        if keep < all.len() {
            all.select_nth_unstable_by(keep, |a, b| b.0.total_cmp(&a.0));
            all.truncate(keep);
        }
        all.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut out: Vec<Candidate> = Vec::new();
        for (score, rx, ry, k) in all {
            if out.len() >= pr.top_k {
                break;
            }
            let pose = self.to_map(rx, ry, k as f64 * TAU / rotations as f64);
            let close = out.iter().any(|c| {
                (c.pose.x_m - pose.x_m).hypot(c.pose.y_m - pose.y_m) < pr.separation_m
                    && super::odometry::wrap_angle(c.pose.theta_rad - pose.theta_rad).abs()
                        < pr.separation_rad
            });
            if !close {
                out.push(Candidate { pose, score });
            }
        }
        out
    }

    /// A robot at the corner of coarse pixel (rx, ry), heading `heading_rad`
    /// in the grid frame, as a map-frame pose.
    fn to_map(&self, rx: usize, ry: usize, heading_rad: f64) -> Pose2 {
        let (gx, gy) = (rx as f64 * self.pixel_m, ry as f64 * self.pixel_m);
        let (ox, oy, yaw) = self.origin;
        let (s, c) = yaw.sin_cos();
        Pose2 {
            x_m: ox + c * gx - s * gy,
            y_m: oy + s * gx + c * gy,
            theta_rad: super::odometry::wrap_angle(heading_rad + yaw),
        }
    }
}
