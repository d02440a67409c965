//! The recording of a log's mapping (`rover slam LOG --mcap OUT`): each
//! scan at the mapper's pose, the map as it grows (throttled: rebuilding it
//! ray-casts every scan so far), and the final map and trajectory.

use super::foxglove::{self as fx, Entity};
use super::mcap_file::{LogClock, McapFile};
use crate::map::OccupancyGrid;
use crate::robot::{LaserScan, Pose2};
use crate::slam::mapper::Mapper;
use std::path::Path;

/// The growing map is sent at most this many times over the log.
pub const GROWING_MAPS: f64 = 20.0;
/// …and at most every this many seconds of log time.
pub const GROWING_MAP_MIN_PERIOD_S: f64 = 10.0;

pub struct MappingRecorder {
    file: McapFile,
    clock: LogClock,
    map_period_s: f64,
    next_map_s: f64,
    mount: Pose2,
}

impl MappingRecorder {
    /// Log time `first_stamp_s` is the recording's start; `duration_s`
    /// spreads the growing maps over the log; `mount` is the lidar on the robot.
    pub fn create(
        path: &Path,
        first_stamp_s: f64,
        duration_s: f64,
        mount: Pose2,
    ) -> Result<MappingRecorder, String> {
        let period = (duration_s / GROWING_MAPS).max(GROWING_MAP_MIN_PERIOD_S);
        let mut r = MappingRecorder {
            file: McapFile::create(path)?,
            clock: LogClock::starting_now(first_stamp_s),
            map_period_s: period,
            next_map_s: first_stamp_s + period,
            mount,
        };
        let ns = r.clock.ns(first_stamp_s);
        let identity = Pose2::default();
        r.file.write(
            &fx::TF,
            ns,
            &fx::frame_transform(ns, fx::MAP_FRAME, fx::ODOM_FRAME, identity, 0.0),
        );
        r.file.write(
            &fx::TF,
            ns,
            &fx::frame_transform(ns, fx::BASE_FRAME, fx::LASER_FRAME, r.mount, 0.0),
        );
        Ok(r)
    }

    /// A scan the mapper took in, at the pose it gave.
    pub fn scan(&mut self, stamp_s: f64, scan: &LaserScan, mapper: &Mapper) {
        if !self.file.is_open() {
            return;
        }
        let ns = self.clock.ns(stamp_s);
        let pose = mapper.pose();
        self.file
            .write(&fx::SCAN, ns, &fx::laser_scan(ns, fx::LASER_FRAME, scan));
        self.file.write(
            &fx::TF,
            ns,
            &fx::frame_transform(ns, fx::ODOM_FRAME, fx::BASE_FRAME, pose, 0.0),
        );
        self.file.write(
            &fx::POSE_ESTIMATE,
            ns,
            &fx::pose_in_frame(ns, fx::MAP_FRAME, pose),
        );
        if stamp_s >= self.next_map_s {
            self.next_map_s = stamp_s + self.map_period_s;
            let grid = mapper.build_map();
            self.file
                .write(&fx::MAP, ns, &fx::grid(ns, fx::MAP_FRAME, &grid));
        }
    }

    /// The final map and the optimised trajectory, then the file is closed.
    pub fn finish(
        &mut self,
        stamp_s: f64,
        grid: &OccupancyGrid,
        trajectory: &[Pose2],
    ) -> Result<(), String> {
        let ns = self.clock.ns(stamp_s);
        self.file
            .write(&fx::MAP, ns, &fx::grid(ns, fx::MAP_FRAME, grid));
        let line: Vec<[f64; 3]> = trajectory.iter().map(|p| [p.x_m, p.y_m, 0.05]).collect();
        let entity = Entity {
            id: "trajectory",
            line: Some((line, 0.05, [0.2, 0.4, 0.9, 0.9])),
            ..Default::default()
        };
        self.file.write(
            &fx::SCENE,
            ns,
            &fx::scene_update(vec![fx::scene_entity(ns, &entity)]),
        );
        self.file.finish()
    }
}
