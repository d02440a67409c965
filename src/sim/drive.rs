//! The differential-drive base: the Arduino's wheel controllers, two
//! wheels, and the kinematics that turn wheel travel into a pose change
//! (thesis §4, eq. 4.10, integrated at the mid-step heading):
//! Δs = (Δl + Δr)/2, Δθ = (Δr − Δl)/D, x += Δs·cos(θ + Δθ/2), y likewise.

use super::arduino::Arduino;
use super::motor::MotorParams;
use super::wheel::{SlipProcess, Wheel};
use crate::profile::RobotProfile;
use crate::robot::Pose2;

/// The drive's tuning. The wheel controllers' gains, the wheel size, the
/// track and the encoders come from the [`RobotProfile`]; these are what
/// the seed does not give.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveParams {
    pub left: MotorParams,
    pub right: MotorParams,
    /// The Arduino's PID loop rate. Rover's assumption: 50 Hz.
    pub pid_rate_hz: f64,
    /// The PIDs' speed unit per m/s: 3.6 = km/h (see `arduino.rs`).
    pub pid_speed_unit_per_mps: f64,
    /// Correlation time of wheel slip. Rover's assumption.
    pub slip_correlation_s: f64,
}

impl Default for DriveParams {
    fn default() -> Self {
        DriveParams {
            left: MotorParams::seed_left(),
            right: MotorParams::seed_right(),
            pid_rate_hz: 50.0,
            pid_speed_unit_per_mps: 3.6,
            slip_correlation_s: 0.2,
        }
    }
}

#[derive(Debug, Clone)]
pub(crate) struct Drive {
    arduino: Arduino,
    wheels: [Wheel; 2],
    track_m: f64,
    slip: SlipProcess,
}

/// Start-up draws: where each wheel sits in its slack gap (−1..1), where
/// each encoder sits in its sector (0..1), and each wheel's first slip.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DriveStart {
    pub slack_offset: [f64; 2],
    pub encoder_phase: [f64; 2],
    pub slip: [f64; 2],
}

impl Drive {
    pub fn new(
        profile: &RobotProfile,
        params: &DriveParams,
        slack_deg: f64,
        slip_fraction: f64,
        step_s: f64,
        start: DriveStart,
    ) -> Drive {
        let keep = (-step_s / params.slip_correlation_s).exp();
        let wheel = |i: usize, motor: MotorParams| {
            Wheel::new(
                motor,
                step_s,
                profile.wheel_diameter_m,
                profile.encoder_ticks_per_wheel_rev,
                slack_deg,
                start.slack_offset[i],
                start.encoder_phase[i],
                start.slip[i] * slip_fraction,
            )
        };
        Drive {
            arduino: Arduino::new(profile, params.pid_rate_hz, params.pid_speed_unit_per_mps),
            wheels: [wheel(0, params.left), wheel(1, params.right)],
            track_m: profile.wheel_base_m,
            slip: SlipProcess {
                keep,
                kick: slip_fraction * (1.0 - keep * keep).sqrt(),
            },
        }
    }

    pub fn arduino(&mut self) -> &mut Arduino {
        &mut self.arduino
    }

    pub fn setpoints_mps(&self) -> [f64; 2] {
        self.arduino.setpoints_mps()
    }

    pub fn ticks(&self) -> [u64; 2] {
        [self.wheels[0].ticks(), self.wheels[1].ticks()]
    }

    /// One physics step; `normals` are standard normal draws for slip.
    /// Returns the pose after it.
    pub fn step(&mut self, pose: Pose2, step_s: f64, normals: [f64; 2]) -> Pose2 {
        let duty = self.arduino.step(step_s, self.ticks());
        let dl = self.wheels[0].step(duty[0], step_s, self.slip, normals[0]);
        let dr = self.wheels[1].step(duty[1], step_s, self.slip, normals[1]);
        let ds = (dl + dr) / 2.0;
        let dtheta = (dr - dl) / self.track_m;
        let mid = pose.theta_rad + dtheta / 2.0;
        Pose2 {
            x_m: pose.x_m + ds * mid.cos(),
            y_m: pose.y_m + ds * mid.sin(),
            theta_rad: wrap_angle(pose.theta_rad + dtheta),
        }
    }

    /// A bumper or a wall: the controllers stop and the wheels stand.
    pub fn emergency_stop(&mut self) {
        self.arduino.stop();
        for w in &mut self.wheels {
            w.halt();
        }
    }
}

/// Into −π..π.
pub(crate) fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if (-PI..PI).contains(&a) {
        a
    } else {
        (a + PI).rem_euclid(TAU) - PI
    }
}
