//! Where a pixel with a depth lies: the pinhole model of the robot's
//! camera, from its profile (intrinsics from the image size and field of
//! view; extrinsics: level, `height_m` above the floor, on the robot's
//! axis `footprint_radius_m − behind_bumper_m` ahead of its centre).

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
        }
    }

    /// The point at pixel (`u`, `v`) (continuous; pixel i spans i..i+1)
    /// with Z-depth `z_m`, in the robot frame: forward, left, up from the floor.
    pub fn to_robot(&self, u: f64, v: f64, z_m: f64) -> (f64, f64, f64) {
        (
            self.forward_m + z_m,
            z_m * (self.cx_px - u) / self.fx_px,
            self.height_m + z_m * (self.cy_px - v) / self.fy_px,
        )
    }

    /// The same point in the map frame, seen from `pose`: x, y, height.
    pub fn to_map(&self, pose: Pose2, u: f64, v: f64, z_m: f64) -> (f64, f64, f64) {
        let (f, l, up) = self.to_robot(u, v, z_m);
        let (s, c) = pose.theta_rad.sin_cos();
        (pose.x_m + c * f - s * l, pose.y_m + s * f + c * l, up)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_image_centre_lies_on_the_axis_at_the_camera_height() {
        let g = CameraGeometry {
            fx_px: 320.0,
            fy_px: 320.0,
            cx_px: 320.0,
            cy_px: 240.0,
            height_m: 0.15,
            forward_m: 0.1,
        };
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
}
