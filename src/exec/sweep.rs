//! `sweep`: drive the coverage path (boustrophedon cells, lawn-mower lanes)
//! of the map or a zone. Obstacles the map lacks (lidar, bumper) make the
//! sweep skip the blocked stretch and rejoin the lanes past it; what was
//! skipped is reported, not hidden.
//!
//! The camera looks all the way (see [`super::looking`]), unless the robot's
//! detector is `none`: then a sweep only drives, and says so in the run log.

use super::actions::path_length;
use super::context::{BACK_OFF_S, ExecContext};
use crate::bt::{Action, Status};
use crate::modules::follower::Follower;
use crate::modules::planner::PATH_STEP_M;
use crate::plan::coverage::{CoverageParams, plan_coverage};
use crate::plan::{Footprint, Traversability, densify, grid_astar, nearest_free, shortcut};

/// No progress along the lanes for this long: skip ahead. Not in the seed.
const STUCK_AFTER_S: f64 = 20.0;
/// Bumper contacts a sweep survives before it gives up. Not in the seed.
const MAX_BUMPS: u32 = 10;
/// When the lanes ahead are blocked, rejoin them at least this far on. Not in the seed.
const SKIP_M: f64 = 0.5;

type Ctx<'a> = ExecContext<'a>;

pub struct Sweep {
    pub spacing_m: f64,
    pub zone: Option<String>,
    /// The lanes and transits, densified to `PATH_STEP_M`, map frame.
    route: Vec<(f64, f64)>,
    /// Route points inside obstacles the map does not show.
    blocked: Vec<bool>,
    /// The route index the current leg rejoins the lanes at.
    rejoin: usize,
    /// Route points driven past, and the furthest one reached.
    reached: usize,
    skipped_m: f64,
    state: State,
    bumps: u32,
    reason: Option<String>,
}

enum State {
    Idle,
    BackingOff {
        until_s: f64,
    },
    Following {
        follower: Box<dyn Follower>,
        /// Points of the follower's path before the route's `rejoin` point.
        approach_len: usize,
        /// The route index the leg ends before: the next blocked point.
        leg_end: usize,
        progress_at_s: f64,
    },
}

impl Sweep {
    pub fn new(spacing_m: f64, zone: Option<String>) -> Sweep {
        Sweep {
            spacing_m,
            zone,
            route: Vec::new(),
            blocked: Vec::new(),
            rejoin: 0,
            reached: 0,
            skipped_m: 0.0,
            state: State::Idle,
            bumps: 0,
            reason: None,
        }
    }

    fn fail(&mut self, ctx: &mut Ctx, reason: String) -> Status {
        ctx.stop();
        ctx.nav.sensors.looking = false;
        self.state = State::Idle;
        self.reason = Some(reason);
        Status::Failure
    }

    /// The map with the footprint and clearance margin, plus what the lidar
    /// and bumper found.
    fn traversable(ctx: &Ctx) -> Traversability {
        let mut t = ctx.nav.bundle.planner().traversable.clone();
        ctx.nav.obstacles.apply(
            &mut t,
            Footprint {
                radius_m: ctx.settings.profile.footprint_radius_m
                    + crate::bundle::CLEARANCE_MARGIN_M,
            },
        );
        t
    }

    fn plan_route(&mut self, ctx: &mut Ctx) -> Result<(), String> {
        let grid = &ctx.nav.bundle.map.grid;
        let zone = match &self.zone {
            Some(name) => Some(
                ctx.nav
                    .bundle
                    .places
                    .zones
                    .get(name)
                    .ok_or_else(|| format!("zone `{name}` is not in the places file"))?,
            ),
            None => None,
        };
        let here = ctx.pose();
        let params = CoverageParams {
            start_m: Some((here.x_m, here.y_m)),
            ..CoverageParams::new(self.spacing_m)
        };
        let coverage = plan_coverage(grid, &ctx.nav.bundle.planner().traversable, zone, &params)
            .map_err(|e| format!("no sweep path: {e}"))?;
        self.route = densify(&coverage.points_m, PATH_STEP_M);
        self.blocked = vec![false; self.route.len()];
        self.rejoin = 0;
        self.reached = 0;
        self.skipped_m = 0.0;
        let t = ctx.link.robot.now_s();
        ctx.record.run.trace(&serde_json::json!({
            "t": t, "event": "sweep_plan", "length_m": coverage.length_m,
            "area_covered_fraction": coverage.area.region_fraction(),
            "wall_seen_driving_fraction": coverage.walls.driving_of_visible(),
        }));
        Ok(())
    }

    /// Which route points lie in obstacles the map does not show.
    fn mark_blocked(&mut self, ctx: &Ctx, t: &Traversability) {
        let grid = &ctx.nav.bundle.map.grid;
        let base = &ctx.nav.bundle.planner().traversable;
        for (b, &(x, y)) in self.blocked.iter_mut().zip(&self.route) {
            *b = grid
                .world_to_cell(x, y)
                .is_some_and(|(cx, cy)| !t.is_free(cx, cy) && base.is_free(cx, cy));
        }
    }

    /// Start a leg: from here to the first unblocked route point at or past
    /// `rejoin` that grid A* reaches, then along the route up to the next
    /// blocked point.
    fn start_leg(&mut self, ctx: &mut Ctx) -> Status {
        let grid = &ctx.nav.bundle.map.grid;
        let here = ctx.pose();
        let t = Self::traversable(ctx);
        let mut tight = ctx.nav.bundle.traversable.clone();
        ctx.nav.obstacles.apply(
            &mut tight,
            Footprint {
                radius_m: ctx.settings.profile.footprint_radius_m,
            },
        );
        ctx.nav.obstacles_changed = false;
        self.mark_blocked(ctx, &t);
        let Some(from) = grid
            .world_to_cell(here.x_m, here.y_m)
            .filter(|&c| nearest_free(&t, c).is_some() || nearest_free(&tight, c).is_some())
        else {
            return self.fail(
                ctx,
                format!(
                    "the robot ({:.2}, {:.2}) is boxed in: no free cell near it",
                    here.x_m, here.y_m
                ),
            );
        };
        let skip_points = (SKIP_M / PATH_STEP_M).ceil() as usize;
        let mut i = self.rejoin;
        let approach = loop {
            while i < self.route.len() && self.blocked[i] {
                i += 1;
            }
            if i >= self.route.len() {
                self.skipped_m += path_length(&self.route[self.rejoin.min(i)..]);
                return self.finish(ctx);
            }
            let (x, y) = self.route[i];
            // With the clearance margin where there is room, else (a gap
            // between obstacles it found) with the bare footprint, as goto.
            let reachable = grid.world_to_cell(x, y).and_then(|to| {
                [&t, &tight].into_iter().find_map(|t| {
                    let start = nearest_free(t, from)?;
                    let p = t.is_free(to.0, to.1).then(|| grid_astar(t, start, to))??;
                    Some(shortcut(t, &p.cells))
                })
            });
            if let Some(cells) = reachable {
                let turns: Vec<(f64, f64)> = cells
                    .iter()
                    .map(|&(cx, cy)| grid.cell_to_world(cx, cy))
                    .collect();
                break turns;
            }
            i += skip_points;
        };
        if i > self.rejoin {
            let skipped = path_length(&self.route[self.rejoin..=i]);
            self.skipped_m += skipped;
            let t = ctx.link.robot.now_s();
            ctx.record.run.trace(&serde_json::json!({
                "t": t, "event": "sweep_skip", "from": self.route[self.rejoin],
                "to": self.route[i], "length_m": skipped,
                "obstacle_cells": ctx.nav.obstacles.count(),
            }));
        }
        self.rejoin = i;
        let leg_end = (i..self.route.len())
            .find(|&k| self.blocked[k])
            .unwrap_or(self.route.len());
        let mut path = densify(&approach, PATH_STEP_M);
        if let Some(first) = path.first_mut() {
            *first = (here.x_m, here.y_m);
        }
        path.pop(); // the rejoin point itself comes with the route
        let approach_len = path.len();
        path.extend_from_slice(&self.route[i..leg_end]);
        if path.len() < 2 {
            // Nothing to drive on this run of free points: go past it.
            self.rejoin = leg_end;
            return self.start_leg(ctx);
        }
        match ctx.follower(path) {
            Ok(f) => {
                self.state = State::Following {
                    follower: f,
                    approach_len,
                    leg_end,
                    progress_at_s: ctx.link.robot.now_s(),
                };
                Status::Running
            }
            Err(e) => self.fail(ctx, format!("cannot follow the sweep path: {e}")),
        }
    }

    fn tick(&mut self, ctx: &mut Ctx) -> Status {
        let pose = ctx.pose();
        let now = ctx.link.robot.now_s();
        if ctx.link.robot.bumper_pressed() && !matches!(self.state, State::BackingOff { .. }) {
            self.bumps += 1;
            if self.bumps > MAX_BUMPS {
                return self.fail(
                    ctx,
                    format!(
                        "bumped into something {} times during the sweep; last at ({:.2}, {:.2})",
                        self.bumps, pose.x_m, pose.y_m
                    ),
                );
            }
            ctx.mark_bump();
            self.state = State::BackingOff {
                until_s: now + BACK_OFF_S,
            };
            return Status::Running;
        }
        match &mut self.state {
            State::Idle => self.start_leg(ctx),
            State::BackingOff { until_s } => {
                if now >= *until_s {
                    ctx.stop();
                    self.start_leg(ctx)
                } else {
                    ctx.back_off();
                    Status::Running
                }
            }
            State::Following {
                follower,
                approach_len,
                leg_end,
                progress_at_s,
            } => {
                let cmd = follower.update(pose, ctx.settings.control_dt_s);
                ctx.record_cross_track(follower.path(), cmd.cross_track_error_m);
                let at = follower.target_index();
                let on_route = at.saturating_sub(*approach_len) + self.rejoin;
                if at >= *approach_len && on_route > self.reached {
                    self.reached = on_route;
                    *progress_at_s = now;
                }
                let leg_end = *leg_end;
                if cmd.done {
                    self.reached = self.reached.max(leg_end);
                    if leg_end >= self.route.len() {
                        return self.finish(ctx);
                    }
                    // A blocked run of lanes: detour past it.
                    self.rejoin = leg_end;
                    ctx.stop();
                    return self.start_leg(ctx);
                }
                let stuck = now - *progress_at_s > STUCK_AFTER_S;
                if ctx.nav.obstacles_changed || stuck {
                    ctx.nav.obstacles_changed = false;
                    let t = Self::traversable(ctx);
                    self.mark_blocked(ctx, &t);
                    let from = self.reached.max(self.rejoin);
                    let newly_blocked = self.blocked[from.min(leg_end)..leg_end].iter().any(|&b| b);
                    if newly_blocked || stuck {
                        let skip = if stuck {
                            (SKIP_M / PATH_STEP_M).ceil() as usize
                        } else {
                            0
                        };
                        self.rejoin = (from + skip).min(self.route.len());
                        ctx.stop();
                        return self.start_leg(ctx);
                    }
                }
                ctx.drive(cmd.left_mps, cmd.right_mps);
                Status::Running
            }
        }
    }

    fn finish(&mut self, ctx: &mut Ctx) -> Status {
        ctx.stop();
        self.state = State::Idle;
        let total = path_length(&self.route);
        let t = ctx.link.robot.now_s();
        let driven = if self.skipped_m > 0.0 {
            format!(
                "{:.1} m of the {total:.1} m coverage path ({:.1} m skipped: blocked by obstacles the map does not show)",
                (total - self.skipped_m).max(0.0),
                self.skipped_m
            )
        } else {
            format!("the whole {total:.1} m coverage path")
        };
        let message = if ctx.nav.sensors.looking {
            ctx.nav.sensors.looking = false;
            let seen = super::looking::conclude(ctx, "sweep");
            format!(
                "sweep: drove {driven}; {}",
                seen.trim_start_matches("sweep: ")
            )
        } else {
            format!(
                "sweep: drove {driven}; the robot's detector is `none`, so the sensors are the places file's"
            )
        };
        ctx.record.logs.push(format!("[{t:.1} s] {message}"));
        ctx.record.run.trace(&serde_json::json!({
            "t": t, "event": "sweep_done", "length_m": total, "skipped_m": self.skipped_m,
        }));
        Status::Success
    }
}

impl<'a> Action<Ctx<'a>> for Sweep {
    fn on_start(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.reason = None;
        self.bumps = 0;
        if let Err(e) = self.plan_route(ctx) {
            return self.fail(ctx, e);
        }
        ctx.nav.sensors.looking =
            ctx.nav.modules.set.detector != crate::modules::DetectorKind::None;
        self.start_leg(ctx)
    }

    fn on_running(&mut self, ctx: &mut Ctx<'a>) -> Status {
        self.tick(ctx)
    }

    fn on_halted(&mut self, ctx: &mut Ctx<'a>) {
        ctx.stop();
        ctx.nav.sensors.looking = false;
        self.state = State::Idle;
    }

    fn name(&self) -> String {
        match &self.zone {
            Some(z) => format!("sweep {} m in {z}", self.spacing_m),
            None => format!("sweep {} m", self.spacing_m),
        }
    }

    fn failure_reason(&self) -> Option<String> {
        self.reason.clone()
    }
}
