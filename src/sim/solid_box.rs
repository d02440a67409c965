//! A solid box of the simulated world: a rectangle in the floor plan, turned
//! by a yaw, spanning heights `bottom_m..top_m`. The world's obstacles,
//! distractors, sensor boxes and closed doors are all `SolidBox`es.
//!
//! Two queries, both in the map frame: where a ray in the floor plane enters
//! and leaves the box (a slab test in the box's own frame), and the box's
//! point nearest to a given point (for circle contacts).

/// What a box stands for: decides who sees it and who can hit it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BoxKind {
    /// `world.obstacles`: hit by the body, seen by lidar (if tall enough) and camera.
    Obstacle,
    /// `world.distractors`: blue things that are not sensors; solid like obstacles.
    Distractor,
    /// `world.sensors`: the small blue box on a machine face; seen by the camera only.
    Sensor,
    /// `world.doors[i]` while closed: a solid leaf.
    Door(usize),
}

/// How the camera draws a box: what it looks like, decided from its kind
/// and (for distractors) from words in its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BoxStyle {
    /// Obstacles and doors: painted panels with seams and grime.
    Machine,
    /// The sensor housing: rounded, labelled, with a cable and a stud.
    Sensor,
    /// A bin: ribs, a rim, a dark opening.
    Bin,
    /// A hose reel: a round drum of coils.
    HoseReel,
    /// A patch of blue paint on a wall: a blotchy outline.
    Paint,
    /// A hanging jacket: folds and a zip.
    Jacket,
    /// A pipe: shaded as a cylinder along its long side, with flanges.
    Pipe,
    /// Anything else: plain with a little wear.
    Plain,
}

impl BoxStyle {
    /// A distractor's look from its name (`blue bin`, `hose reel`, …).
    pub fn of_distractor(name: &str) -> BoxStyle {
        let name = name.to_ascii_lowercase();
        let has = |w: &str| name.contains(w);
        if has("bin") || has("bucket") || has("crate") {
            BoxStyle::Bin
        } else if has("reel") {
            BoxStyle::HoseReel
        } else if has("paint") || has("patch") {
            BoxStyle::Paint
        } else if has("jacket") || has("coat") {
            BoxStyle::Jacket
        } else if has("pipe") || has("duct") {
            BoxStyle::Pipe
        } else {
            BoxStyle::Plain
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SolidBox {
    pub kind: BoxKind,
    pub style: BoxStyle,
    pub centre_x_m: f64,
    pub centre_y_m: f64,
    cos_yaw: f64,
    sin_yaw: f64,
    /// Half extents along the box's own x (width) and y (depth) axes.
    half_x_m: f64,
    half_y_m: f64,
    pub bottom_m: f64,
    pub top_m: f64,
    pub rgb: [u8; 3],
}

/// Where a ray crosses a box: entry and exit distances along the ray (entry
/// clamped to 0 when the ray starts inside) and the outward normal of the
/// entry face, in the map frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BoxCrossing {
    pub t_in_m: f64,
    pub t_out_m: f64,
    pub normal: (f64, f64),
}

impl SolidBox {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        kind: BoxKind,
        centre: (f64, f64),
        size_xy_m: (f64, f64),
        yaw_rad: f64,
        bottom_m: f64,
        height_m: f64,
        rgb: [u8; 3],
    ) -> SolidBox {
        let (sin_yaw, cos_yaw) = yaw_rad.sin_cos();
        SolidBox {
            kind,
            style: match kind {
                BoxKind::Sensor => BoxStyle::Sensor,
                BoxKind::Distractor => BoxStyle::Plain,
                _ => BoxStyle::Machine,
            },
            centre_x_m: centre.0,
            centre_y_m: centre.1,
            cos_yaw,
            sin_yaw,
            half_x_m: size_xy_m.0 / 2.0,
            half_y_m: size_xy_m.1 / 2.0,
            bottom_m,
            top_m: bottom_m + height_m,
            rgb,
        }
    }

    pub fn with_style(self, style: BoxStyle) -> SolidBox {
        SolidBox { style, ..self }
    }

    /// Where the point `(x, y)` on the face with outward `normal` lies
    /// across it, seen from outside (right positive), and the face's half
    /// width.
    pub fn across_face(&self, x: f64, y: f64, normal: (f64, f64)) -> (f64, f64) {
        let (dx, dy) = (x - self.centre_x_m, y - self.centre_y_m);
        let across = -normal.1 * dx + normal.0 * dy;
        let local_nx = self.cos_yaw * normal.0 + self.sin_yaw * normal.1;
        let half = if local_nx.abs() > 0.5 {
            self.half_y_m
        } else {
            self.half_x_m
        };
        (across, half)
    }

    /// The outward normal of the box's own +x face (a sensor's front).
    pub fn front_normal(&self) -> (f64, f64) {
        (self.cos_yaw, self.sin_yaw)
    }

    /// Half the box's extent along its own x axis (a sensor's depth).
    pub fn half_x_m(&self) -> f64 {
        self.half_x_m
    }

    /// The ray crossing of the box grown by `margin_m` on every side.
    pub fn cross_grown(
        &self,
        origin: (f64, f64),
        dir: (f64, f64),
        max_t_m: f64,
        margin_m: f64,
    ) -> Option<BoxCrossing> {
        SolidBox {
            half_x_m: self.half_x_m + margin_m,
            half_y_m: self.half_y_m + margin_m,
            ..self.clone()
        }
        .cross(origin, dir, max_t_m)
    }

    /// Into the box frame.
    fn local(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.centre_x_m, y - self.centre_y_m);
        (
            self.cos_yaw * dx + self.sin_yaw * dy,
            -self.sin_yaw * dx + self.cos_yaw * dy,
        )
    }

    /// Out of the box frame (a direction: no translation).
    fn global_dir(&self, lx: f64, ly: f64) -> (f64, f64) {
        (
            self.cos_yaw * lx - self.sin_yaw * ly,
            self.sin_yaw * lx + self.cos_yaw * ly,
        )
    }

    /// Radius of the circle around the centre that holds the box's plan.
    pub fn bounding_radius_m(&self) -> f64 {
        self.half_x_m.hypot(self.half_y_m)
    }

    /// The ray `origin + t·dir` (`dir` a unit vector), `t` in `0..max_t_m`.
    pub fn cross(&self, origin: (f64, f64), dir: (f64, f64), max_t_m: f64) -> Option<BoxCrossing> {
        let (ox, oy) = self.local(origin.0, origin.1);
        let dx = self.cos_yaw * dir.0 + self.sin_yaw * dir.1;
        let dy = -self.sin_yaw * dir.0 + self.cos_yaw * dir.1;
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut normal = (0.0, 0.0);
        for (o, d, h, axis) in [(ox, dx, self.half_x_m, 0), (oy, dy, self.half_y_m, 1)] {
            if d.abs() < 1e-12 {
                if o.abs() > h {
                    return None;
                }
                continue;
            }
            let (a, b) = ((-h - o) / d, (h - o) / d);
            let (near, far) = if a < b { (a, b) } else { (b, a) };
            if near > t0 {
                t0 = near;
                // The entry face faces against the ray.
                let n = -d.signum();
                normal = if axis == 0 { (n, 0.0) } else { (0.0, n) };
            }
            t1 = t1.min(far);
        }
        if t0 > t1 || t1 < 0.0 || t0 > max_t_m {
            return None;
        }
        Some(BoxCrossing {
            t_in_m: t0.max(0.0),
            t_out_m: t1,
            normal: self.global_dir(normal.0, normal.1),
        })
    }

    /// The point of the box's plan nearest to `(x, y)` (the point itself
    /// when it lies inside).
    pub fn nearest_point(&self, x: f64, y: f64) -> (f64, f64) {
        let (lx, ly) = self.local(x, y);
        let (cx, cy) = (
            lx.clamp(-self.half_x_m, self.half_x_m),
            ly.clamp(-self.half_y_m, self.half_y_m),
        );
        let (gx, gy) = self.global_dir(cx, cy);
        (self.centre_x_m + gx, self.centre_y_m + gy)
    }

    /// `(x, y)` lies inside the box's plan.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (lx, ly) = self.local(x, y);
        lx.abs() <= self.half_x_m && ly.abs() <= self.half_y_m
    }

    /// The box's plan overlaps the circle (touching counts).
    pub fn overlaps_circle(&self, x: f64, y: f64, radius_m: f64) -> bool {
        let (px, py) = self.nearest_point(x, y);
        (px - x).hypot(py - y) <= radius_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box(yaw: f64) -> SolidBox {
        SolidBox::new(
            BoxKind::Obstacle,
            (2.0, 0.0),
            (1.0, 0.5),
            yaw,
            0.0,
            1.0,
            [0, 0, 0],
        )
    }

    #[test]
    fn a_ray_along_x_enters_the_near_face() {
        let c = unit_box(0.0).cross((0.0, 0.0), (1.0, 0.0), 10.0).unwrap();
        assert!((c.t_in_m - 1.5).abs() < 1e-12 && (c.t_out_m - 2.5).abs() < 1e-12);
        assert_eq!(c.normal, (-1.0, 0.0));
        assert!(unit_box(0.0).cross((0.0, 0.0), (1.0, 0.0), 1.0).is_none());
        assert!(unit_box(0.0).cross((0.0, 1.0), (1.0, 0.0), 10.0).is_none());
    }

    #[test]
    fn a_turned_box_is_entered_at_its_turned_face() {
        // Turned by 90°, its 0.5 m depth lies along x.
        let c = unit_box(std::f64::consts::FRAC_PI_2)
            .cross((0.0, 0.0), (1.0, 0.0), 10.0)
            .unwrap();
        assert!((c.t_in_m - 1.75).abs() < 1e-9, "{c:?}");
        assert!((c.normal.0 + 1.0).abs() < 1e-9 && c.normal.1.abs() < 1e-9);
    }

    #[test]
    fn nearest_point_clamps_to_the_plan() {
        let b = unit_box(0.0);
        assert_eq!(b.nearest_point(0.0, 0.0), (1.5, 0.0));
        assert!(b.overlaps_circle(1.3, 0.0, 0.2));
        assert!(!b.overlaps_circle(1.2, 0.0, 0.2));
    }
}
