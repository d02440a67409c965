//! What a world, a robot profile and the options must satisfy before a
//! simulator is built from them. `World::load` and `RobotProfile::load`
//! check their files already; these checks also cover values built in code,
//! and everything the simulator divides by, loops over or draws from.

use super::error::SimError;
use super::options::SimOptions;
use crate::profile::RobotProfile;
use crate::world::World;

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

fn option(field: &str, message: &str) -> SimError {
    SimError::Option {
        field: field.into(),
        message: message.into(),
    }
}

fn profile_error(field: &str, message: &str) -> SimError {
    SimError::Profile {
        field: field.into(),
        message: message.into(),
    }
}

fn world_error(message: String) -> SimError {
    SimError::World { message }
}

pub(crate) fn options(o: &SimOptions) -> Result<(), SimError> {
    if !(o.physics_rate_hz.is_finite() && (100.0..=100_000.0).contains(&o.physics_rate_hz)) {
        return Err(option(
            "physics_rate_hz",
            "must lie between 100 and 100000 Hz; 200 is the default",
        ));
    }
    if !(o.start_time_s.is_finite() && o.start_time_s >= 0.0) {
        return Err(option(
            "start_time_s",
            "must be a non-negative number of seconds",
        ));
    }
    if let Some(p) = o.start_pose
        && ![p.x_m, p.y_m, p.theta_rad].iter().all(|v| v.is_finite())
    {
        return Err(option("start_pose", "must have finite coordinates"));
    }
    if !positive(o.max_advance_s) {
        return Err(option(
            "max_advance_s",
            "must be a positive number of seconds",
        ));
    }
    let d = &o.drive;
    if !(positive(d.pid_rate_hz) && d.pid_rate_hz <= o.physics_rate_hz) {
        return Err(option(
            "drive.pid_rate_hz",
            "must be positive and no faster than the physics rate",
        ));
    }
    if !positive(d.pid_speed_unit_per_mps) {
        return Err(option("drive.pid_speed_unit_per_mps", "must be positive"));
    }
    if !positive(d.slip_correlation_s) {
        return Err(option("drive.slip_correlation_s", "must be positive"));
    }
    for (field, m) in [("drive.left", &d.left), ("drive.right", &d.right)] {
        m.check().map_err(|message| option(field, &message))?;
    }
    let s = &o.scene;
    for (field, v) in [
        ("scene.body_height_m", s.body_height_m),
        ("scene.wall_height_m", s.wall_height_m),
        ("scene.door_height_m", s.door_height_m),
        ("scene.sensor_box_width_m", s.sensor_box_width_m),
        ("scene.sensor_box_depth_m", s.sensor_box_depth_m),
        ("scene.sensor_box_height_m", s.sensor_box_height_m),
    ] {
        if !positive(v) {
            return Err(option(field, "must be a positive number of metres"));
        }
    }
    if o.lidar.steps_per_rev == 0 || o.lidar.front_step >= o.lidar.steps_per_rev {
        return Err(option(
            "lidar",
            "needs steps_per_rev >= 1 and front_step below it (URG-04LX: 1024, 384)",
        ));
    }
    let c = &o.camera;
    if !(positive(c.render_max_m) && c.render_max_m <= 10_000.0) {
        return Err(option("camera.render_max_m", "must lie in 0..10000 m"));
    }
    for (field, v) in [
        ("camera.pixel_noise_levels", c.pixel_noise_levels),
        (
            "camera.depth_noise_fraction_per_m2",
            c.depth_noise_fraction_per_m2,
        ),
        (
            "camera.depth_noise_max_fraction",
            c.depth_noise_max_fraction,
        ),
        ("camera.distance_dimming_per_m", c.distance_dimming_per_m),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(option(field, "must be a non-negative number"));
        }
    }
    if c.pixel_noise_levels > 50.0 {
        return Err(option(
            "camera.pixel_noise_levels",
            "must not exceed 50 levels",
        ));
    }
    if !positive(c.light_pattern_period_m) {
        return Err(option("camera.light_pattern_period_m", "must be positive"));
    }
    o.radio.check().map_err(|message| option("radio", &message))
}

pub(crate) fn profile(p: &RobotProfile, o: &SimOptions) -> Result<(), SimError> {
    for (field, v) in [
        ("wheel_diameter_m", p.wheel_diameter_m),
        ("wheel_base_m", p.wheel_base_m),
        ("lidar.max_range_m", p.lidar.max_range_m),
        ("lidar.scan_rate_hz", p.lidar.scan_rate_hz),
        ("camera.frame_rate_hz", p.camera.frame_rate_hz),
        ("camera.depth_max_m", p.camera.depth_max_m),
    ] {
        if !positive(v) {
            return Err(profile_error(field, "must be a positive number"));
        }
    }
    if p.camera.pitch_deg != 0.0 {
        return Err(profile_error(
            "camera.pitch_deg",
            "must be 0: the simulator renders a level camera only",
        ));
    }
    if !(positive(p.footprint_radius_m) && p.footprint_radius_m <= 5.0) {
        return Err(profile_error("footprint_radius_m", "must lie in 0..5 m"));
    }
    if p.encoder_ticks_per_wheel_rev == 0 {
        return Err(profile_error(
            "encoder_ticks_per_wheel_rev",
            "must be at least 1",
        ));
    }
    for (field, g) in [("pid_left", &p.pid_left), ("pid_right", &p.pid_right)] {
        if ![g.kp, g.ki, g.kd].iter().all(|v| v.is_finite()) {
            return Err(profile_error(field, "needs finite gains"));
        }
    }
    let l = &p.lidar;
    if !(l.first_step <= l.last_step && l.last_step < o.lidar.steps_per_rev) {
        return Err(profile_error(
            "lidar.first_step",
            "must not exceed `lidar.last_step`, which must lie below the steps per revolution (1024)",
        ));
    }
    if !(l.min_range_m.is_finite() && 0.0 <= l.min_range_m && l.min_range_m < l.max_range_m) {
        return Err(profile_error(
            "lidar.min_range_m",
            "must be non-negative and below `lidar.max_range_m`",
        ));
    }
    if !(l.mount_forward_m.is_finite() && l.scan_height_m.is_finite()) {
        return Err(profile_error(
            "lidar.mount_forward_m",
            "and `scan_height_m` must be finite",
        ));
    }
    let c = &p.camera;
    if !(1..=8192).contains(&c.width_px) || !(1..=8192).contains(&c.height_px) {
        return Err(profile_error(
            "camera.width_px",
            "and `height_px` must lie in 1..8192",
        ));
    }
    if !(c.field_of_view_deg.is_finite()
        && c.field_of_view_deg > 0.0
        && c.field_of_view_deg < 180.0)
    {
        return Err(profile_error(
            "camera.field_of_view_deg",
            "must lie strictly between 0 and 180",
        ));
    }
    if !(c.depth_min_m.is_finite() && 0.0 <= c.depth_min_m && c.depth_min_m < c.depth_max_m) {
        return Err(profile_error(
            "camera.depth_min_m",
            "must be non-negative and below `camera.depth_max_m`",
        ));
    }
    if !(c.height_m.is_finite() && c.behind_bumper_m.is_finite()) {
        return Err(profile_error(
            "camera.height_m",
            "and `behind_bumper_m` must be finite",
        ));
    }
    Ok(())
}

pub(crate) fn world(w: &World) -> Result<(), SimError> {
    w.validate().map_err(world_error)
}
