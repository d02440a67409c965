//! Where a pixel lies: the pinhole model of the robot's camera, from its
//! profile (intrinsics from the image size and field of view; extrinsics:
//! `height_m` above the floor, tilted down by `pitch_deg`, on the robot's
//! axis `footprint_radius_m − behind_bumper_m` ahead of its centre). With
//! a depth, any pixel ([`CameraGeometry::to_robot`]); without, a pixel of
//! the floor plane, through the homography the seed never built
//! ([`CameraGeometry::floor_homography`]).

use crate::profile::RobotProfile;
use crate::robot::Pose2;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraGeometry {
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    pub height_m: f64,
    pub forward_m: f64,
    /// Downward tilt of the optical axis.
    pub pitch_rad: f64,
}

impl CameraGeometry {
    pub fn from_profile(profile: &RobotProfile) -> CameraGeometry {
        let c = &profile.camera;
        // Square pixels: the focal length follows from the horizontal field of view.
        let fx_px = f64::from(c.width_px) / 2.0 / (c.field_of_view_deg.to_radians() / 2.0).tan();
        CameraGeometry {
            fx_px,
            fy_px: fx_px,
            cx_px: f64::from(c.width_px) / 2.0,
            cy_px: f64::from(c.height_px) / 2.0,
            height_m: c.height_m,
            forward_m: profile.footprint_radius_m - c.behind_bumper_m,
            pitch_rad: c.pitch_deg.to_radians(),
        }
    }

    /// The point at pixel (`u`, `v`) (continuous; pixel i spans i..i+1)
    /// with Z-depth `z_m`, in the robot frame: forward, left, up from the floor.
    pub fn to_robot(&self, u: f64, v: f64, z_m: f64) -> (f64, f64, f64) {
        self.pixels_to_robot().at(u, v, z_m)
    }

    /// [`CameraGeometry::to_robot`] for a loop over pixels: the pitch's
    /// sine and cosine taken once (per pixel they were a tenth of a
    /// frame's floor view).
    pub fn pixels_to_robot(&self) -> PixelsToRobot {
        let (sin_pitch, cos_pitch) = self.pitch_rad.sin_cos();
        PixelsToRobot {
            geometry: *self,
            sin_pitch,
            cos_pitch,
        }
    }

    /// Where a map point (`x`, `y`, height `z`) seen from `pose` shows in
    /// the image: pixel (`u`, `v`) and its Z-depth; `None` behind the camera.
    pub fn to_pixel(&self, pose: Pose2, x_m: f64, y_m: f64, z_m: f64) -> Option<(f64, f64, f64)> {
        let (s, c) = pose.theta_rad.sin_cos();
        let (dx, dy) = (x_m - pose.x_m, y_m - pose.y_m);
        let (f, l, up) = (
            c * dx + s * dy - self.forward_m,
            -s * dx + c * dy,
            z_m - self.height_m,
        );
        let (sp, cp) = self.pitch_rad.sin_cos();
        let zc = f * cp - up * sp;
        let yc = -(f * sp + up * cp);
        (zc > 1e-9).then(|| {
            (
                self.cx_px - self.fx_px * l / zc,
                self.cy_px + self.fy_px * yc / zc,
                zc,
            )
        })
    }

    /// The homography from pixels to the floor plane, in the robot frame:
    /// `H · (u, v, 1)ᵀ = w · (forward, left, 1)ᵀ`. Only pixels below the
    /// horizon (w > 0) see the floor.
    pub fn floor_homography(&self) -> [[f64; 3]; 3] {
        // The ray meets the floor at t = h / (sin θ + y_c cos θ); with y_c
        // and x_c affine in (u, v), forward, left and the divisor are too.
        let (s, c) = self.pitch_rad.sin_cos();
        let (h, fwd) = (self.height_m, self.forward_m);
        let (ix, iy) = (1.0 / self.fx_px, 1.0 / self.fy_px);
        // y_c = iy·v − iy·cy; x_c = ix·u − ix·cx
        let w = [0.0, c * iy, s - c * iy * self.cy_px];
        let num_f = [
            fwd * w[0],
            -h * s * iy + fwd * w[1],
            h * (c + s * iy * self.cy_px) + fwd * w[2],
        ];
        let num_l = [-h * ix, 0.0, h * ix * self.cx_px];
        [num_f, num_l, w]
    }

    /// Where pixel (`u`, `v`) meets the floor, in the robot frame
    /// (forward, left); `None` at and above the horizon.
    pub fn floor_point(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        let h = self.floor_homography();
        let dot = |r: [f64; 3]| r[0] * u + r[1] * v + r[2];
        let w = dot(h[2]);
        (w > 1e-9).then(|| (dot(h[0]) / w, dot(h[1]) / w))
    }

    /// The pixel (`u`, `v`) that shows the floor point (forward, left) of
    /// the robot frame; `None` behind the camera.
    pub fn floor_pixel(&self, forward_m: f64, left_m: f64) -> Option<(f64, f64)> {
        // The point in camera coordinates: x right, y down, z along the axis.
        let (s, c) = self.pitch_rad.sin_cos();
        let (f, up) = (forward_m - self.forward_m, -self.height_m);
        let z = f * c - up * s;
        let y = -(f * s + up * c);
        (z > 1e-9).then(|| {
            (
                self.cx_px - self.fx_px * left_m / z,
                self.cy_px + self.fy_px * y / z,
            )
        })
    }

    /// The image row of the horizon (continuous): rows below it see the floor.
    pub fn horizon_row(&self) -> f64 {
        self.cy_px - self.fy_px * self.pitch_rad.tan()
    }

    /// The same point in the map frame, seen from `pose`: x, y, height.
    pub fn to_map(&self, pose: Pose2, u: f64, v: f64, z_m: f64) -> (f64, f64, f64) {
        let (f, l, up) = self.to_robot(u, v, z_m);
        let (s, c) = pose.theta_rad.sin_cos();
        (pose.x_m + c * f - s * l, pose.y_m + s * f + c * l, up)
    }
}

/// Pixels with a depth to robot-frame points ([`CameraGeometry::pixels_to_robot`]).
#[derive(Debug, Clone, Copy)]
pub struct PixelsToRobot {
    geometry: CameraGeometry,
    sin_pitch: f64,
    cos_pitch: f64,
}

impl PixelsToRobot {
    /// The ray through pixel (`u`, `v`) in the robot frame (forward, left,
    /// up), scaled so that its component along the optical axis is 1.
    fn ray(&self, u: f64, v: f64) -> (f64, f64, f64) {
        let g = &self.geometry;
        let (xc, yc) = ((u - g.cx_px) / g.fx_px, (v - g.cy_px) / g.fy_px);
        let (s, c) = (self.sin_pitch, self.cos_pitch);
        (c - yc * s, -xc, -s - yc * c)
    }

    /// [`CameraGeometry::to_robot`].
    pub fn at(&self, u: f64, v: f64, z_m: f64) -> (f64, f64, f64) {
        let (f, l, up) = self.ray(u, v);
        let g = &self.geometry;
        (g.forward_m + z_m * f, z_m * l, g.height_m + z_m * up)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_image_centre_lies_on_the_axis_at_the_camera_height() {
        let g = pitched(0.0);
        let pose = Pose2 {
            x_m: 1.0,
            y_m: 2.0,
            theta_rad: std::f64::consts::FRAC_PI_2,
        };
        let (x, y, z) = g.to_map(pose, 320.0, 240.0, 2.0);
        assert!((x - 1.0).abs() < 1e-12 && (y - 4.1).abs() < 1e-12 && (z - 0.15).abs() < 1e-12);
        // A pixel to the left of the centre is left of the axis, and one above it higher.
        let (_, l, up) = g.to_robot(160.0, 80.0, 2.0);
        assert!((l - 1.0).abs() < 1e-12 && (up - 1.15).abs() < 1e-12);
    }

    fn pitched(pitch_deg: f64) -> CameraGeometry {
        CameraGeometry {
            fx_px: 320.0,
            fy_px: 320.0,
            cx_px: 320.0,
            cy_px: 240.0,
            height_m: 0.15,
            forward_m: 0.1,
            pitch_rad: pitch_deg.to_radians(),
        }
    }

    #[test]
    fn the_homography_puts_floor_pixels_where_their_depth_does() {
        for pitch in [0.0, 10.0, -5.0] {
            let g = pitched(pitch);
            for (u, v) in [(320.0, 400.0), (10.0, 470.0), (600.0, 300.0)] {
                let (f, l) = g.floor_point(u, v).expect("below the horizon");
                // The same pixel with the depth at which its ray meets the floor.
                let (_, _, up_per_z) = g.pixels_to_robot().ray(u, v);
                let z = -g.height_m / up_per_z;
                let (f2, l2, up) = g.to_robot(u, v, z);
                assert!((f - f2).abs() < 1e-9 && (l - l2).abs() < 1e-9 && up.abs() < 1e-9);
                let (u2, v2) = g.floor_pixel(f, l).expect("ahead");
                assert!(
                    (u - u2).abs() < 1e-6 && (v - v2).abs() < 1e-6,
                    "pitch {pitch}"
                );
            }
            // Any point through to_map and back.
            let pose = Pose2 {
                x_m: 1.0,
                y_m: -2.0,
                theta_rad: 0.7,
            };
            let (x, y, z) = g.to_map(pose, 100.0, 300.0, 1.7);
            let (u, v, zc) = g.to_pixel(pose, x, y, z).expect("ahead");
            assert!(
                (u - 100.0).abs() < 1e-6 && (v - 300.0).abs() < 1e-6 && (zc - 1.7).abs() < 1e-9
            );
            let horizon = g.horizon_row();
            assert!(g.floor_point(320.0, horizon - 1.0).is_none());
            assert!(g.floor_point(320.0, horizon + 1.0).is_some());
        }
        // Level, 15 cm up, 90°: the bottom row's centre sees the floor 0.2 m
        // ahead of the camera (h · fy / 240 px).
        let (f, _) = pitched(0.0).floor_point(320.0, 480.0).expect("floor");
        assert!((f - 0.3).abs() < 1e-9);
    }
}
