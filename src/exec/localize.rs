//! `localize`: global localization with the particle filter (template
//! matching of a scan panorama proposes poses, the filter converges; DESIGN.md
//! §3.5). The robot spins, and creeps when it sees too little. Once done,
//! the estimate replaces the pose the mission assumed, and the run loop's
//! scan-to-map matching keeps it.

use super::context::ExecContext;
use crate::bt::{Action, Status};
use crate::localize::{GlobalLocalization, LocalizeParams, LocalizeStep};
use crate::mission::plan::NamedPose;

/// The filter's seed: fixed, so a run repeats exactly. Not in the seed robot.
const FILTER_SEED: u64 = 0x5EED_10CA;

type Ctx<'a> = ExecContext<'a>;

pub struct Localize {
    pub near: Option<NamedPose>,
    pub tolerance_m: f64,
    localizer: Option<Box<GlobalLocalization>>,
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
            localizer: None,
            driven_before_m: 0.0,
            started_s: 0.0,
            reason: None,
        }
    }

    fn fail(&mut self, ctx: &mut Ctx, reason: String) -> Status {
        ctx.stop();
        ctx.mapping = false;
        self.localizer = None;
        self.reason = Some(reason);
        Status::Failure
    }
}

impl<'a> Action<Ctx<'a>> for Localize {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.reason = None;
        self.localizer = Some(Box::new(GlobalLocalization::new(
            &ctx.bundle.map.grid,
            ctx.profile,
            LocalizeParams::default(),
            FILTER_SEED,
        )));
        self.driven_before_m = ctx.odometry.distance_m();
        self.started_s = ctx.robot.now_s();
        // The filter takes the scans; the map matcher would pull the
        // not-yet-known pose toward wherever it was assumed to be.
        ctx.mapping = true;
        ctx.latest_scan = None;
        Status::Running
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        let Some(localizer) = self.localizer.as_mut() else {
            return self.fail(ctx, "the localizer was not started".into());
        };
        let scan = ctx.latest_scan.take();
        let now = ctx.robot.now_s();
        match localizer.step(ctx.pose(), scan.as_ref(), now) {
            LocalizeStep::Drive { v_mps, omega_radps } => {
                let half = omega_radps * ctx.profile.wheel_base_m / 2.0;
                ctx.drive(v_mps - half, v_mps + half);
                Status::Running
            }
            LocalizeStep::Failed(f) => self.fail(ctx, format!("localize: {f}")),
            LocalizeStep::Done(est) => {
                ctx.stop();
                ctx.mapping = false;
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
                let moved_m = ctx.odometry.distance_m() - self.driven_before_m;
                ctx.odometry.reset_to(p);
                if self.driven_before_m < 0.1 {
                    ctx.start_pose = p;
                }
                let near = self.near.as_ref().map_or(String::new(), |n| {
                    let d = (n.pose.x_m - p.x_m).hypot(n.pose.y_m - p.y_m);
                    format!(", {d:.2} m from `{}`", n.name)
                });
                let t = now;
                ctx.logs.push(format!(
                    "[{t:.1} s] localized at ({:.2}, {:.2}, {:.1}°), σ {:.3} m / {:.2}°, {:.1} s and {moved_m:.1} m of spinning and creeping{near}",
                    p.x_m,
                    p.y_m,
                    p.theta_rad.to_degrees(),
                    sigma,
                    est.sigma_theta_rad().to_degrees(),
                    now - self.started_s,
                ));
                ctx.run.trace(&serde_json::json!({
                    "t": t, "event": "localized", "pose": p, "covariance": est.covariance,
                    "true": ctx.true_pose(),
                }));
                self.localizer = None;
                Status::Success
            }
        }
    }

    fn on_halted(&mut self, ctx: &mut Ctx<'a>) {
        ctx.stop();
        ctx.mapping = false;
        self.localizer = None;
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
