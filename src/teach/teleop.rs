//! Keyboard teleoperation: each key press steps the body speeds, which
//! hold until the next key (terminals send no key releases), and space
//! stops. The speeds become wheel speeds for the robot's wheel base.

/// One press changes forward speed by this, or the turn rate by
/// [`TURN_STEP_RADPS`] (rover's choice: ten presses to teach speed).
pub const SPEED_STEP_MPS: f64 = 0.05;
pub const TURN_STEP_RADPS: f64 = 0.1;
/// Teach drives at walking pace beside a person, below the seed's 3 km/h
/// (DESIGN.md §2) top speed: rover's choice.
pub const TEACH_MAX_SPEED_MPS: f64 = 0.5;
pub const TEACH_MAX_TURN_RADPS: f64 = 1.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drive {
    Faster,
    Slower,
    Left,
    Right,
    Stop,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Teleop {
    pub v_mps: f64,
    pub omega_radps: f64,
    /// The robot's own top wheel speed, which also caps the body speed.
    pub max_wheel_mps: f64,
}

impl Teleop {
    pub fn new(max_wheel_mps: f64) -> Teleop {
        Teleop {
            v_mps: 0.0,
            omega_radps: 0.0,
            max_wheel_mps,
        }
    }

    pub fn apply(&mut self, d: Drive) {
        let max_v = TEACH_MAX_SPEED_MPS.min(self.max_wheel_mps);
        // Snapping to the step grid keeps "stop" reachable by presses.
        let step =
            |x: f64, by: f64, max: f64| (((x + by) / by.abs()).round() * by.abs()).clamp(-max, max);
        match d {
            Drive::Faster => self.v_mps = step(self.v_mps, SPEED_STEP_MPS, max_v),
            Drive::Slower => self.v_mps = step(self.v_mps, -SPEED_STEP_MPS, max_v),
            Drive::Left => {
                self.omega_radps = step(self.omega_radps, TURN_STEP_RADPS, TEACH_MAX_TURN_RADPS)
            }
            Drive::Right => {
                self.omega_radps = step(self.omega_radps, -TURN_STEP_RADPS, TEACH_MAX_TURN_RADPS)
            }
            Drive::Stop => {
                self.v_mps = 0.0;
                self.omega_radps = 0.0;
            }
        }
    }

    /// Left and right rim speeds for `wheel_base_m`, scaled down together
    /// when one would pass the wheels' top speed, so the curve keeps its shape.
    pub fn wheel_speeds(&self, wheel_base_m: f64) -> (f64, f64) {
        let half = self.omega_radps * wheel_base_m / 2.0;
        let (l, r) = (self.v_mps - half, self.v_mps + half);
        let worst = l.abs().max(r.abs());
        if worst > self.max_wheel_mps && worst > 0.0 {
            let k = self.max_wheel_mps / worst;
            (l * k, r * k)
        } else {
            (l, r)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presses_step_the_speeds_and_space_stops() {
        let mut t = Teleop::new(0.83);
        for _ in 0..3 {
            t.apply(Drive::Faster);
        }
        assert!((t.v_mps - 0.15).abs() < 1e-12);
        t.apply(Drive::Left);
        assert!((t.omega_radps - 0.1).abs() < 1e-12);
        for _ in 0..3 {
            t.apply(Drive::Slower);
        }
        assert_eq!(t.v_mps, 0.0);
        for _ in 0..40 {
            t.apply(Drive::Faster);
        }
        assert_eq!(t.v_mps, TEACH_MAX_SPEED_MPS);
        t.apply(Drive::Stop);
        assert_eq!((t.v_mps, t.omega_radps), (0.0, 0.0));
    }

    #[test]
    fn wheel_speeds_keep_the_curve_within_the_top_speed() {
        let t = Teleop {
            v_mps: 0.5,
            omega_radps: 1.0,
            max_wheel_mps: 0.5,
        };
        let (l, r) = t.wheel_speeds(0.4);
        assert!(r <= 0.5 + 1e-12 && l > 0.0);
        // The same ratio as unscaled: (0.5 - 0.2) / (0.5 + 0.2).
        assert!((l / r - 0.3 / 0.7).abs() < 1e-12);
        let spin = Teleop {
            v_mps: 0.0,
            omega_radps: 1.0,
            max_wheel_mps: 0.5,
        };
        assert_eq!(spin.wheel_speeds(0.4), (-0.2, 0.2));
    }
}
