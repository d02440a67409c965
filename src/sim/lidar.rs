//! The Hokuyo URG-04LX (DESIGN.md §2; URG-04LX SCIP 2.0 specification):
//! steps `first_step..=last_step` (44..725, 682 beams) of a 1024-step
//! revolution, step 384 straight ahead, so beam `s` looks at
//! (s − 384)·2π/1024 counter-clockwise from the robot's forward axis
//! (0.3516° steps, −119.5°..+120°). Ranges 20 mm..4.095 m, 10 scans a
//! second, scan plane 0.125 m above the floor, mounted 0.15 m ahead of the
//! robot's centre.
//!
//! - Each beam is a ray in the scan plane: grid DDA through the layout,
//!   then a slab test against every box that spans the plane's height.
//! - Noise: a Gaussian error with σ = `noise.lidar_range_fraction` ×
//!   max(range, 1 m). The datasheet's accuracy is ±10 mm below 1 m and ±1 %
//!   above; rover takes the ± as one σ.
//! - No return (nothing within 4.095 m, or a reading under 20 mm) is **0**,
//!   as the URG's error codes below 20 mm are (`LaserScan` allows NaN or 0;
//!   0 survives JSON, NaN does not).
//! - A scan is taken in an instant, at the pose of the physics step that
//!   reaches its time (the real sensor sweeps for 100 ms; rover does not
//!   model the skew). It is ray-cast only when taken, with noise from its
//!   own RNG (seeded from the lidar's stream and the scan's number), so what
//!   a scan holds does not depend on which scans were read.
//! - Not modelled: readings beyond 3.5 m coming back too short, glass and
//!   shiny metal (the world schema has no materials).

use super::scene::Scene;
use super::snapshot::{Schedule, Snapshot};
use crate::profile::RobotProfile;
use crate::robot::{LaserScan, Pose2};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::TAU;

/// What the SCIP protocol fixes for the URG-04LX (its `PP` reply).
#[derive(Debug, Clone, PartialEq)]
pub struct LidarParams {
    /// `ARES`: steps per revolution.
    pub steps_per_rev: u32,
    /// `AFRT`: the step looking straight ahead.
    pub front_step: u32,
}

impl Default for LidarParams {
    fn default() -> Self {
        LidarParams {
            steps_per_rev: 1024,
            front_step: 384,
        }
    }
}

#[derive(Debug, Clone)]
pub(crate) struct Lidar {
    /// Beam directions in the robot frame.
    beams: Vec<(f64, f64)>,
    angle_min_rad: f64,
    angle_step_rad: f64,
    min_range_m: f64,
    max_range_m: f64,
    noise_fraction: f64,
    mount_forward_m: f64,
    height_m: f64,
    schedule: Schedule,
    seed: u64,
    latest: Option<Snapshot>,
}

impl Lidar {
    pub fn new(
        profile: &RobotProfile,
        params: &LidarParams,
        noise_fraction: f64,
        seed: u64,
    ) -> Lidar {
        let l = &profile.lidar;
        let angle_step_rad = TAU / f64::from(params.steps_per_rev);
        let angle = |s: u32| (f64::from(s) - f64::from(params.front_step)) * angle_step_rad;
        Lidar {
            beams: (l.first_step..=l.last_step)
                .map(|s| (angle(s).cos(), angle(s).sin()))
                .collect(),
            angle_min_rad: angle(l.first_step),
            angle_step_rad,
            min_range_m: l.min_range_m,
            max_range_m: l.max_range_m,
            noise_fraction,
            mount_forward_m: l.mount_forward_m,
            height_m: l.scan_height_m,
            schedule: Schedule::new(l.scan_rate_hz),
            seed,
            latest: None,
        }
    }

    /// The scan plane's height above the floor.
    pub fn height_m(&self) -> f64 {
        self.height_m
    }

    /// At every physics step: capture a scan if one falls due.
    pub fn tick(&mut self, now_s: f64, pose: Pose2) {
        if self.schedule.due(now_s) {
            self.latest = Some(self.schedule.capture(now_s, pose));
        }
    }

    /// The newest scan, once.
    pub fn take(&mut self, scene: &Scene) -> Option<LaserScan> {
        let snap = self.latest.take()?;
        Some(self.cast(scene, &snap))
    }

    /// Scan number `index` as it would be taken from `pose` at `stamp_s`
    /// (the schedule is left alone).
    pub fn scan_at(&self, scene: &Scene, index: u64, stamp_s: f64, pose: Pose2) -> LaserScan {
        self.cast(
            scene,
            &Snapshot {
                index,
                stamp_s,
                pose,
            },
        )
    }

    fn cast(&self, scene: &Scene, snap: &Snapshot) -> LaserScan {
        let pose = snap.pose;
        let (sin, cos) = pose.theta_rad.sin_cos();
        let origin = (
            pose.x_m + self.mount_forward_m * cos,
            pose.y_m + self.mount_forward_m * sin,
        );
        let mut rng = StdRng::seed_from_u64(snap.stream_seed(self.seed));
        let mut boxes = Vec::new();
        let (max, height) = (self.max_range_m, Some(self.height_m));
        scene.visible_boxes(origin, None, max, height, snap.stamp_s, &mut boxes);
        let ranges_m = self
            .beams
            .iter()
            .map(|&(bc, bs)| {
                let dir = (cos * bc - sin * bs, sin * bc + cos * bs);
                let normal: f64 = StandardNormal.sample(&mut rng);
                let Some(t) = scene.range(origin, dir, max, &boxes) else {
                    return 0.0;
                };
                let r = t + normal * self.noise_fraction * t.max(1.0);
                if (self.min_range_m..=self.max_range_m).contains(&r) {
                    r as f32
                } else {
                    0.0
                }
            })
            .collect();
        LaserScan {
            stamp_s: snap.stamp_s,
            angle_min_rad: self.angle_min_rad,
            angle_step_rad: self.angle_step_rad,
            ranges_m,
        }
    }
}
