//! `localize`: global localization with the chosen localizer (by default
//! the particle filter: template matching of a scan panorama proposes
//! poses, the filter converges; DESIGN.md §3.5). The localizer says how to
//! drive (spin, creep, stand still) until it has a fix. Once done, the fix
//! replaces the pose the mission assumed, and the run loop's tracking
//! keeps it.

use super::context::ExecContext;
use crate::bt::{Action, Status};
use crate::mission::plan::NamedPose;
use crate::modules::localizer::{GlobalStep, Hint};

type Ctx<'a> = ExecContext<'a>;

pub struct Localize {
    pub near: Option<NamedPose>,
    pub tolerance_m: f64,
    started: bool,
    /// Distance driven before localizing: with none, the localized pose is
    /// also where the mission started (`goto start`).
    driven_before_m: f64,
    started_s: f64,
    reason: Option<String>,
}

impl Localize {
    pub fn new(near: Option<NamedPose>, tolerance_m: f64) -> Localize {
        Localize {
            near,
            tolerance_m,
            started: false,
            driven_before_m: 0.0,
            started_s: 0.0,
            reason: None,
        }
    }

    fn fail(&mut self, ctx: &mut Ctx, reason: String) -> Status {
        ctx.stop();
        ctx.nav.mapping = false;
        self.started = false;
        self.reason = Some(reason);
        Status::Failure
    }
}

impl<'a> Action<Ctx<'a>> for Localize {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.reason = None;
        let hint = self.near.as_ref().map(|n| Hint {
            x_m: n.pose.x_m,
            y_m: n.pose.y_m,
            heading_rad: n.pose.heading_rad,
        });
        let nav = &mut ctx.nav;
        if let Err(e) = nav
            .modules
            .localizer
            .start_global(&nav.bundle.map.grid, hint)
        {
            return self.fail(ctx, format!("localize: {e}"));
        }
        self.started = true;
        self.driven_before_m = ctx.nav.odometry.distance_m();
        self.started_s = ctx.link.robot.now_s();
        // The filter takes the scans; the map matcher would pull the
        // not-yet-known pose toward wherever it was assumed to be.
        ctx.nav.mapping = true;
        ctx.nav.latest_scan = None;
        Status::Running
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        if !self.started {
            return self.fail(ctx, "the localizer was not started".into());
        }
        let scan = ctx.nav.latest_scan.take();
        let now = ctx.link.robot.now_s();
        let pose = ctx.pose();
        match ctx
            .nav
            .modules
            .localizer
            .global_step(pose, scan.as_ref(), now)
        {
            GlobalStep::Drive { v_mps, omega_radps } => {
                let half = omega_radps * ctx.settings.profile.wheel_base_m / 2.0;
                ctx.drive(v_mps - half, v_mps + half);
                Status::Running
            }
            GlobalStep::Failed(f) => self.fail(ctx, format!("localize: {f}")),
            GlobalStep::Done(est) => {
                ctx.stop();
                ctx.nav.mapping = false;
                let sigma = est.sigma_xy_m();
                if sigma > self.tolerance_m {
                    return self.fail(
                        ctx,
                        format!(
                            "localize: the estimate's spread {sigma:.3} m is above the {} m asked for",
                            self.tolerance_m
                        ),
                    );
                }
                let p = est.pose;
                let moved_m = ctx.nav.odometry.distance_m() - self.driven_before_m;
                ctx.nav.set_pose(p);
                if self.driven_before_m < 0.1 {
                    ctx.nav.start_pose = p;
                }
                let near = self.near.as_ref().map_or(String::new(), |n| {
                    let d = (n.pose.x_m - p.x_m).hypot(n.pose.y_m - p.y_m);
                    format!(", {d:.2} m from `{}`", n.name)
                });
                let t = now;
                ctx.record.log(t, format!(
                    "localized at ({:.2}, {:.2}, {:.1}°), σ {:.3} m / {:.2}°, {:.1} s and {moved_m:.1} m of spinning and creeping{near}",
                    p.x_m,
                    p.y_m,
                    p.theta_rad.to_degrees(),
                    sigma,
                    est.sigma_theta_rad().to_degrees(),
                    now - self.started_s,
                ));
                ctx.record.run.trace(&serde_json::json!({
                    "t": t, "event": "localized", "pose": p, "covariance": est.covariance,
                    "true": ctx.true_pose(),
                }));
                self.started = false;
                Status::Success
            }
        }
    }

    fn on_halted(&mut self, ctx: &mut Ctx<'a>) {
        ctx.stop();
        ctx.nav.mapping = false;
        self.started = false;
    }

    fn name(&self) -> String {
        match &self.near {
            Some(n) => format!("localize near {}", n.name),
            None => "localize".into(),
        }
    }

    fn failure_reason(&self) -> Option<String> {
        self.reason.clone()
    }
}
