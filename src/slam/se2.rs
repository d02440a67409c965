//! SE(2) helpers on [`Pose2`]: composition, inverse, relative pose.
//!
//! A pose `a` maps points from its own frame to the parent frame:
//! `p_parent = R(a.theta) p_a + t(a)`. So `compose(a, b)` is "b expressed in
//! a's frame, taken to the parent", and `relative(a, b)` is b seen from a.
//! Angles are always wrapped to (-π, π].

use crate::localize::odometry::wrap_angle;
use crate::robot::Pose2;

/// `a ∘ b`: the pose `b` (given in `a`'s frame) in `a`'s parent frame.
pub fn compose(a: Pose2, b: Pose2) -> Pose2 {
    let (s, c) = a.theta_rad.sin_cos();
    Pose2 {
        x_m: a.x_m + c * b.x_m - s * b.y_m,
        y_m: a.y_m + s * b.x_m + c * b.y_m,
        theta_rad: wrap_angle(a.theta_rad + b.theta_rad),
    }
}

/// `a⁻¹`: the parent frame's origin seen from `a`.
pub fn inverse(a: Pose2) -> Pose2 {
    let (s, c) = a.theta_rad.sin_cos();
    Pose2 {
        x_m: -c * a.x_m - s * a.y_m,
        y_m: s * a.x_m - c * a.y_m,
        theta_rad: wrap_angle(-a.theta_rad),
    }
}

/// `a⁻¹ ∘ b`: `b` in `a`'s frame. Computed directly rather than via
/// `compose(inverse(a), b)` to save a rotation and keep rounding low.
pub fn relative(a: Pose2, b: Pose2) -> Pose2 {
    relative_trig(a, a.theta_rad.sin_cos(), b)
}

/// [`relative`] with `a.theta_rad.sin_cos()` given (the optimiser takes
/// each pose's once per pass over its edges).
pub fn relative_trig(a: Pose2, (s, c): (f64, f64), b: Pose2) -> Pose2 {
    let dx_m = b.x_m - a.x_m;
    let dy_m = b.y_m - a.y_m;
    Pose2 {
        x_m: c * dx_m + s * dy_m,
        y_m: -s * dx_m + c * dy_m,
        theta_rad: wrap_angle(b.theta_rad - a.theta_rad),
    }
}

/// The angle wrapped to (-π, π].
pub fn wrap(angle_rad: f64) -> f64 {
    wrap_angle(angle_rad)
}

/// g2o's `t2v`: the pose as a vector `[x, y, θ]` (θ wrapped).
pub fn to_vector(p: Pose2) -> [f64; 3] {
    [p.x_m, p.y_m, wrap_angle(p.theta_rad)]
}

/// g2o's `v2t`.
pub fn from_vector(v: [f64; 3]) -> Pose2 {
    Pose2 {
        x_m: v[0],
        y_m: v[1],
        theta_rad: wrap_angle(v[2]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Pose2, b: Pose2) -> bool {
        (a.x_m - b.x_m).abs() < 1e-12
            && (a.y_m - b.y_m).abs() < 1e-12
            && wrap(a.theta_rad - b.theta_rad).abs() < 1e-12
    }

    #[test]
    fn compose_with_inverse_is_identity() {
        let a = Pose2::new(1.5, -2.0, 2.8);
        assert!(close(compose(a, inverse(a)), Pose2::default()));
        assert!(close(compose(inverse(a), a), Pose2::default()));
    }

    #[test]
    fn relative_undoes_compose() {
        let a = Pose2::new(1.0, 2.0, 3.0);
        let b = Pose2::new(-0.5, 0.25, -2.9);
        assert!(close(relative(a, compose(a, b)), b));
        assert!(close(relative(a, b), compose(inverse(a), b)));
    }

    #[test]
    fn quarter_turn_moves_x_to_y() {
        let a = Pose2::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
        let p = compose(a, Pose2::new(2.0, 0.0, 0.0));
        assert!(close(p, Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2)));
    }

    #[test]
    fn angles_wrap_across_pi() {
        let p = compose(Pose2::new(0.0, 0.0, 3.0), Pose2::new(0.0, 0.0, 3.0));
        assert!((p.theta_rad - (6.0 - std::f64::consts::TAU)).abs() < 1e-12);
    }
}
