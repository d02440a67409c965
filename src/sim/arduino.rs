//! The seed robot's Arduino: two parallel speed PIDs (one per wheel, the
//! seed's gains, [`crate::control::Pid`]) at their own loop rate, each
//! turning a rim speed setpoint into a PWM duty in −1..1.
//!
//! - **Speed estimate**: encoder edges counted over the last loop period ×
//!   0.297 mm per tick ÷ the period. The encoders cannot tell direction, so
//!   the estimate takes the sign of the wheel's setpoint (the last non-zero
//!   one while the setpoint is 0). A wheel still rolling the other way after
//!   a reversal is therefore measured with the wrong sign, as on the robot.
//! - **Units**: the PIDs work in km/h (`pid_speed_unit_per_mps` = 3.6), the
//!   unit the thesis quotes every wheel speed in (3 km/h top, 0.5 km/h
//!   floor). Rover's assumption: the thesis does not say.
//! - **Zero setpoint**: a wheel commanded to 0 has its motor cut (duty 0,
//!   PID reset) rather than held at zero speed: with a direction-blind
//!   encoder a PID holding zero would read a wheel rolling back as rolling
//!   forward and drive it away backwards (rover's firmware model).
//! - [`Arduino::stop`] zeroes the setpoints and cuts the duty at once; the
//!   PIDs stay off (duty 0, integrals reset) until the next setpoint.

use crate::control::Pid;
use crate::profile::RobotProfile;

const MAX_SETPOINT_MPS: f64 = 100.0;

#[derive(Debug, Clone)]
pub(crate) struct Arduino {
    pids: [Pid; 2],
    setpoints_mps: [f64; 2],
    /// Sign the speed estimate takes: the last non-zero setpoint's.
    signs: [f64; 2],
    duty: [f64; 2],
    halted: bool,
    period_s: f64,
    unit_per_mps: f64,
    tick_m: f64,
    since_s: f64,
    last_ticks: [u64; 2],
    measured_mps: [f64; 2],
}

impl Arduino {
    /// The PIDs run at `pid_rate_hz` and work in `pid_speed_unit_per_mps`
    /// units of speed per m/s (3.6 = km/h).
    pub fn new(profile: &RobotProfile, pid_rate_hz: f64, pid_speed_unit_per_mps: f64) -> Arduino {
        let pid = |g| Pid::new(g, -1.0, 1.0);
        Arduino {
            pids: [pid(profile.pid_left), pid(profile.pid_right)],
            setpoints_mps: [0.0; 2],
            signs: [1.0; 2],
            duty: [0.0; 2],
            halted: true,
            period_s: 1.0 / pid_rate_hz,
            unit_per_mps: pid_speed_unit_per_mps,
            tick_m: std::f64::consts::PI * profile.wheel_diameter_m
                / f64::from(profile.encoder_ticks_per_wheel_rev),
            since_s: 0.0,
            last_ticks: [0; 2],
            measured_mps: [0.0; 2],
        }
    }

    /// Setpoints are held within ±`MAX_SETPOINT_MPS` (the motors saturate
    /// far below it; this only keeps the arithmetic finite).
    pub fn set_setpoints(&mut self, left_mps: f64, right_mps: f64) {
        let hold = |v: f64| v.clamp(-MAX_SETPOINT_MPS, MAX_SETPOINT_MPS);
        self.setpoints_mps = [hold(left_mps), hold(right_mps)];
        for (sign, &s) in self.signs.iter_mut().zip(&self.setpoints_mps) {
            if s != 0.0 {
                *sign = s.signum();
            }
        }
        self.halted = false;
    }

    pub fn stop(&mut self) {
        self.setpoints_mps = [0.0; 2];
        self.duty = [0.0; 2];
        self.halted = true;
        for pid in &mut self.pids {
            pid.reset();
        }
    }

    pub fn setpoints_mps(&self) -> [f64; 2] {
        self.setpoints_mps
    }

    /// Let one physics step of `step_s` pass, the encoders now reading
    /// `ticks`; runs the PIDs when a loop period is over. Returns the duty.
    pub fn step(&mut self, step_s: f64, ticks: [u64; 2]) -> [f64; 2] {
        self.since_s += step_s;
        if self.since_s + 1e-9 < self.period_s {
            return self.duty;
        }
        let elapsed = self.since_s;
        self.since_s = (self.since_s - self.period_s).max(0.0);
        for (i, &now) in ticks.iter().enumerate() {
            let counted = now.saturating_sub(self.last_ticks[i]);
            self.measured_mps[i] = self.signs[i] * counted as f64 * self.tick_m / elapsed;
            if self.halted || self.setpoints_mps[i] == 0.0 {
                // A zero setpoint cuts the motor instead of holding zero speed:
                // with a direction-blind encoder the measured speed takes the
                // command's sign, so a PID holding zero runs away backwards
                // the moment the wheel overshoots (rover's firmware model).
                self.duty[i] = 0.0;
                self.pids[i].reset();
            } else {
                self.duty[i] = self.pids[i].update(
                    self.setpoints_mps[i] * self.unit_per_mps,
                    self.measured_mps[i] * self.unit_per_mps,
                    self.period_s,
                );
            }
        }
        self.last_ticks = ticks;
        self.duty
    }
}
