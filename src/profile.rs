//! Robot profiles. The defaults are the seed robot (DESIGN.md §2, thesis §2
//! and §4–5); a profile file (`robots/NAME.yaml`) overrides only what differs.

use crate::diagnostic::Diagnostic;
use crate::modules::ModuleSet;
use serde::{Deserialize, Serialize};
use serde_saphyr::Spanned;
use std::path::Path;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotProfile {
    pub name: String,
    /// Nexus 2WD kit wheel (DESIGN.md §2).
    pub wheel_diameter_m: f64,
    /// Wheel-to-wheel distance D (thesis eq. 4.x: "robottens bredde er på 0.29 m").
    pub wheel_base_m: f64,
    pub gear_ratio: f64,
    /// 12 counts per motor revolution on the encoder disc (thesis §4).
    pub encoder_cpr: u32,
    /// Both edges counted: 24 per motor rev × 64 = 1536 per wheel rev.
    pub encoder_ticks_per_wheel_rev: u32,
    /// Single-channel encoders: the direction is not sensed (aliasing).
    pub encoder_senses_direction: bool,
    /// Mechanical slack per wheel (DESIGN.md §2).
    pub wheel_slack_deg: f64,
    /// Arduino wheel speed PIDs (DESIGN.md §2); the motors differ.
    pub pid_left: PidGains,
    pub pid_right: PidGains,
    pub pwm_frequency_hz: f64,
    /// LQR output is scaled so a wheel reaches at most 3 km/h (thesis §5).
    pub max_wheel_speed_kmh: f64,
    /// Below 0.5 km/h the wheel PIDs struggle (thesis §9).
    pub min_reliable_speed_kmh: f64,
    /// Radius of a circle that holds the robot. Not in the seed: the 0.29 m
    /// track plus wheels and bumper; rover's assumption.
    pub footprint_radius_m: f64,
    pub lidar: LidarProfile,
    pub camera: CameraProfile,
    pub control: ControlProfile,
    pub ble: BleProfile,
    /// Rotation rate used for time estimates of spins. Not in the seed.
    pub estimate_turn_rate_deg_s: f64,
    /// Which implementation fills each algorithm slot; what is left out is
    /// the seed's method (`rover modules` lists them all).
    pub modules: ModulesSection,
}

/// The `modules:` section as written, with where each name stands in the
/// file, so a wrong name is reported at its line and column.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModulesSection {
    pub planner: Option<Spanned<String>>,
    pub follower: Option<Spanned<String>>,
    pub localizer: Option<Spanned<String>>,
    pub mapper: Option<Spanned<String>>,
    pub detector: Option<Spanned<String>>,
}

impl ModulesSection {
    /// Each slot's choice, or a diagnostic at the first wrong one.
    pub fn resolve(&self, path: &Path) -> Result<ModuleSet, Diagnostic> {
        use crate::modules::{
            DetectorKind, FollowerKind, LocalizerKind, MapperKind, PlannerKind, Slot,
        };
        let pick = |slot: Slot,
                    name: &Option<Spanned<String>>|
         -> Result<Option<&'static str>, Diagnostic> {
            let Some(n) = name else { return Ok(None) };
            crate::modules::choose(slot, n.value.trim())
                .map(Some)
                .map_err(|e| {
                    let d = Diagnostic::file_error(path, e.message).with_help(e.help);
                    let loc = &n.referenced;
                    if loc.line() > 0 {
                        d.at_line_col(loc.line() as usize, loc.column() as usize)
                    } else {
                        d
                    }
                })
        };
        let mut set = ModuleSet::default();
        if let Some(n) = pick(Slot::Planner, &self.planner)? {
            set.planner = PlannerKind::from_name(n).unwrap_or_default();
        }
        if let Some(n) = pick(Slot::Follower, &self.follower)? {
            set.follower = FollowerKind::from_name(n).unwrap_or_default();
        }
        if let Some(n) = pick(Slot::Localizer, &self.localizer)? {
            set.localizer = LocalizerKind::from_name(n).unwrap_or_default();
        }
        if let Some(n) = pick(Slot::Mapper, &self.mapper)? {
            set.mapper = MapperKind::from_name(n).unwrap_or_default();
        }
        if let Some(n) = pick(Slot::Detector, &self.detector)? {
            set.detector = DetectorKind::from_name(n).unwrap_or_default();
        }
        Ok(set)
    }
}

pub use crate::control::PidGains;

/// Hokuyo URG-04LX (DESIGN.md §2, thesis §2.2 and §6.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LidarProfile {
    pub model: String,
    pub field_of_view_deg: f64,
    pub step_deg: f64,
    pub beam_count: u32,
    pub first_step: u32,
    pub last_step: u32,
    pub min_range_m: f64,
    pub max_range_m: f64,
    /// Readings beyond this are unreliable (too short) and dropped.
    pub reliable_range_m: f64,
    /// While mapping, readings from `reliable_range_m` up to
    /// `match_range_m` can still be matched (never mapped) at
    /// `beyond_reliable_weight` against a nearer point's 1. The seed drops
    /// 3.5-4.0 m (§6.2: its URG read short there, walls curved inward), so
    /// the weight is 0 here. For a lidar accurate that far, 0.25 had
    /// every simulated survey within 0.3 m; with readings 3 % short at
    /// 4.095 m it made them worse (ARCHITECTURE.md, "Heading drift in the
    /// plant").
    pub match_range_m: f64,
    pub beyond_reliable_weight: f64,
    pub range_noise_fraction: f64,
    pub scan_rate_hz: f64,
    pub mount_forward_m: f64,
    pub scan_height_m: f64,
}

/// Intel RealSense D435 (DESIGN.md §2, thesis §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraProfile {
    pub model: String,
    pub width_px: u32,
    pub height_px: u32,
    pub frame_rate_hz: f64,
    pub field_of_view_deg: f64,
    pub depth_min_m: f64,
    pub depth_max_m: f64,
    pub height_m: f64,
    pub behind_bumper_m: f64,
    /// The floor is visible only from this far ahead.
    pub floor_visible_from_m: f64,
    /// The seed's detection requirement: sensors up to 4 m away.
    pub detection_range_m: f64,
    /// The sensor blue in OpenCV's 8-bit HSV (H 0..180). The seed tuned
    /// its range in OpenCV but does not give it; rover's choice: the
    /// common "blue" band round the sensors' hue 112, any brightness the
    /// camera's exposure leaves.
    pub sensor_hsv: crate::vision::HsvRange,
    /// Blue regions smaller than this are noise, not a sensor (the seed
    /// drops small contours; rover's value: a 6 cm sensor at 4 m is about
    /// 8 × 8 px at 640 px over 90°).
    pub min_blob_area_px: f64,
    /// How often a looking step runs the detector (≤ `frame_rate_hz`).
    /// Rover's choice: at 2.5 km/h the robot moves 0.14 m between frames,
    /// and a sensor stays in view for many of them, so 5 Hz loses nothing
    /// the fusion needs and costs a third of 15 Hz.
    pub detect_rate_hz: f64,
    /// Downward tilt of the optical axis. The seed's camera is level: at
    /// 15 cm it sees the floor from 45 cm ahead (thesis §8.2).
    pub pitch_deg: f64,
    /// How often the free-floor pipeline runs while the robot drives
    /// (≤ `frame_rate_hz`). Rover's choice: at 2.5 km/h the robot moves
    /// 0.35 m between frames, less than the 2 m the camera layer covers.
    pub obstacle_rate_hz: f64,
    /// The camera layer marks obstacles only this near: beyond, a pixel
    /// row spans many centimetres of floor and the pose error grows.
    /// Rover's choice, the lidar layer's `max_mark_range_m`.
    pub obstacle_range_m: f64,
    /// Something whose face rises this far above the floor, per the
    /// depth image, is an obstacle; lower edges are floor markings.
    /// Rover's choice: five times the depth noise's height error at 2 m.
    pub obstacle_min_height_m: f64,
    /// The seed's free-floor pipeline.
    pub free_floor: crate::vision::free_floor::FreeFloorParams,
    /// The real camera's depth stream, registered into the colour pixels
    /// (`rover exec --depth v4l2:…`; the simulator renders depth aligned).
    pub depth: DepthStreamProfile,
    /// The depth image as a second range sensor for tracking.
    pub wall_tracking: WallTrackingProfile,
}

/// Tracking with the depth image ([`crate::vision::depth_walls`]): while
/// the robot drives, a frame at `rate_hz` (and every frame taken for the
/// floor or a looking step) gives one wall point a column, cast through
/// the map beside the lidar's scans. The D435 reaches 10 m; the URG 4.095 m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WallTrackingProfile {
    pub enabled: bool,
    /// Rover's choice: on the test course 5 Hz kept every one of seeds
    /// 1-20 within 5 cm, the floor's 2 Hz frames alone 16 of them.
    pub rate_hz: f64,
    /// Frames at `rate_hz` only while the newest scan has returns from
    /// fewer than this share of the lidar's beams (the floor's frames
    /// count always). Rover's choice.
    pub below_lidar_share: f64,
    /// Heights (m above the floor) whose pixels count: round the lidar's
    /// 12.5 cm scan plane, where the map's walls were drawn. Rover's
    /// choice: from 10 cm, above where the depth noise puts the far
    /// floor, to 60 cm.
    pub band_m: [f64; 2],
    pub column_step_px: u32,
    /// A column needs this many agreeing pixels for a point.
    pub min_pixels: u32,
    /// The depth noise the fit assumes, σ_z / z = this × z², at most
    /// `noise_max_fraction` (the seed: 0.4 % at 0.5 m, 5 % at 2 m; the
    /// simulator renders the same fit).
    pub noise_fraction_per_m2: f64,
    pub noise_max_fraction: f64,
}

impl Default for WallTrackingProfile {
    fn default() -> Self {
        WallTrackingProfile {
            enabled: true,
            rate_hz: 5.0,
            below_lidar_share: 0.5,
            band_m: [0.10, 0.60],
            column_step_px: 4,
            min_pixels: 3,
            noise_fraction_per_m2: 0.0125,
            noise_max_fraction: 0.25,
        }
    }
}

impl WallTrackingProfile {
    /// The fit's σ of one pixel's depth at `z_m`.
    pub fn sigma_m(&self, z_m: f64) -> f64 {
        z_m * (self.noise_fraction_per_m2 * z_m * z_m).min(self.noise_max_fraction)
    }

    pub fn band(&self) -> crate::vision::depth_walls::WallBand {
        crate::vision::depth_walls::WallBand {
            low_m: self.band_m[0],
            high_m: self.band_m[1],
            column_step: self.column_step_px as usize,
            min_pixels: self.min_pixels as usize,
        }
    }
}

/// A D435's depth stream as the V4L2 path reads it (src/hw/v4l2.rs).
/// librealsense reads the calibration from the camera; V4L2 cannot, so
/// these are the datasheet's nominal values: set yours from
/// `rs-enumerate-devices -c` where librealsense runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthStreamProfile {
    /// Intel's recommended depth resolution for the D435 (D400 tuning guide).
    pub width_px: u32,
    pub height_px: u32,
    /// The D435's depth field of view, 87° × 58° (D400 datasheet).
    pub field_of_view_deg: f64,
    /// Z16 units: the D400 default of 1 mm.
    pub unit_m: f64,
    /// p_colour = p_depth + this: the colour camera sits about 15 mm left
    /// of the depth origin (the left imager) on a D435.
    pub colour_from_depth_m: [f64; 3],
}

impl Default for DepthStreamProfile {
    fn default() -> Self {
        DepthStreamProfile {
            width_px: 848,
            height_px: 480,
            field_of_view_deg: 87.0,
            unit_m: 0.001,
            colour_from_depth_m: [0.015, 0.0, 0.0],
        }
    }
}

/// LQR path follower (DESIGN.md §3.2, thesis §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlProfile {
    pub lqr_q_diag: [f64; 3],
    pub lqr_q_diag_sim: [f64; 3],
    pub lqr_r_diag: [f64; 2],
    pub waypoint_threshold_m: f64,
    /// Requirement 2 of the thesis: max deviation from the route.
    pub max_cross_track_error_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BleProfile {
    /// BLE sensors are readable within 5–10 m (DESIGN.md §1); the low end is the safe one.
    pub range_m: f64,
}

impl Default for RobotProfile {
    fn default() -> Self {
        RobotProfile {
            name: "nexus-2wd".into(),
            wheel_diameter_m: 0.145,
            wheel_base_m: 0.29,
            gear_ratio: 64.0,
            encoder_cpr: 12,
            encoder_ticks_per_wheel_rev: 1536,
            encoder_senses_direction: false,
            wheel_slack_deg: 1.7,
            pid_left: PidGains {
                kp: 0.5,
                ki: 1.5,
                kd: 0.01,
            },
            pid_right: PidGains {
                kp: 0.55,
                ki: 1.695,
                kd: 0.011,
            },
            pwm_frequency_hz: 31250.0,
            max_wheel_speed_kmh: 3.0,
            min_reliable_speed_kmh: 0.5,
            footprint_radius_m: 0.2,
            lidar: LidarProfile::default(),
            camera: CameraProfile::default(),
            control: ControlProfile::default(),
            ble: BleProfile::default(),
            estimate_turn_rate_deg_s: 45.0,
            modules: ModulesSection::default(),
        }
    }
}

impl Default for LidarProfile {
    fn default() -> Self {
        LidarProfile {
            model: "Hokuyo URG-04LX".into(),
            field_of_view_deg: 240.0,
            step_deg: 0.36,
            beam_count: 682,
            first_step: 44,
            last_step: 725,
            min_range_m: 0.02,
            max_range_m: 4.095,
            reliable_range_m: 3.5,
            match_range_m: 4.0,
            beyond_reliable_weight: 0.0,
            range_noise_fraction: 0.01,
            scan_rate_hz: 10.0,
            mount_forward_m: 0.15,
            scan_height_m: 0.125,
        }
    }
}

impl Default for CameraProfile {
    fn default() -> Self {
        CameraProfile {
            model: "Intel RealSense D435".into(),
            width_px: 640,
            height_px: 480,
            frame_rate_hz: 15.0,
            field_of_view_deg: 90.0,
            depth_min_m: 0.2,
            depth_max_m: 10.0,
            height_m: 0.15,
            behind_bumper_m: 0.055,
            floor_visible_from_m: 0.45,
            detection_range_m: 4.0,
            sensor_hsv: crate::vision::HsvRange {
                low: [100, 120, 50],
                high: [130, 255, 255],
            },
            min_blob_area_px: 30.0,
            detect_rate_hz: 5.0,
            pitch_deg: 0.0,
            obstacle_rate_hz: 2.0,
            obstacle_range_m: 2.0,
            obstacle_min_height_m: 0.025,
            free_floor: Default::default(),
            depth: Default::default(),
            wall_tracking: Default::default(),
        }
    }
}

impl Default for ControlProfile {
    fn default() -> Self {
        ControlProfile {
            lqr_q_diag: [0.5, 0.5, 1.0],
            lqr_q_diag_sim: [0.3, 0.3, 1.0],
            lqr_r_diag: [0.1, 0.2],
            waypoint_threshold_m: 0.05,
            max_cross_track_error_m: 0.2,
        }
    }
}

impl Default for BleProfile {
    fn default() -> Self {
        BleProfile { range_m: 5.0 }
    }
}

impl RobotProfile {
    pub fn max_speed_mps(&self) -> f64 {
        self.max_wheel_speed_kmh / 3.6
    }

    /// The modules this robot runs. A loaded profile's names were checked
    /// by [`RobotProfile::load`]; the defaults are the seed's methods.
    pub fn module_set(&self) -> ModuleSet {
        self.modules
            .resolve(Path::new(&self.name))
            .unwrap_or_default()
    }

    /// Load a profile file; fields it leaves out keep the seed's values.
    pub fn load(path: &Path) -> Result<RobotProfile, Diagnostic> {
        let profile: RobotProfile = crate::yaml::load(path, "robot profile")?;
        profile.validate(path)?;
        Ok(profile)
    }

    fn validate(&self, path: &Path) -> Result<(), Diagnostic> {
        let positive = [
            ("wheel_diameter_m", self.wheel_diameter_m),
            ("wheel_base_m", self.wheel_base_m),
            ("gear_ratio", self.gear_ratio),
            ("max_wheel_speed_kmh", self.max_wheel_speed_kmh),
            ("footprint_radius_m", self.footprint_radius_m),
            ("lidar.max_range_m", self.lidar.max_range_m),
            ("lidar.match_range_m", self.lidar.match_range_m),
            ("lidar.scan_rate_hz", self.lidar.scan_rate_hz),
            ("camera.frame_rate_hz", self.camera.frame_rate_hz),
            ("ble.range_m", self.ble.range_m),
            ("estimate_turn_rate_deg_s", self.estimate_turn_rate_deg_s),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Diagnostic::file_error(
                    path,
                    format!("`{field}` must be a positive number, not {v}"),
                ));
            }
        }
        let w = self.lidar.beyond_reliable_weight;
        if !(w.is_finite() && (0.0..=1.0).contains(&w)) {
            return Err(Diagnostic::file_error(
                path,
                format!("`lidar.beyond_reliable_weight` must be between 0 and 1, not {w}"),
            ));
        }
        self.modules.resolve(path)?;
        let hsv = &self.camera.sensor_hsv;
        if (0..3).any(|c| hsv.low[c] > hsv.high[c]) || hsv.high[0] > 180 {
            return Err(Diagnostic::file_error(
                path,
                format!(
                    "`camera.sensor_hsv` must have low <= high in each channel and H at most 180, not {:?} .. {:?}",
                    hsv.low, hsv.high
                ),
            ));
        }
        if !(self.camera.min_blob_area_px.is_finite() && self.camera.min_blob_area_px >= 0.0) {
            return Err(Diagnostic::file_error(
                path,
                "`camera.min_blob_area_px` must be a number of at least 0",
            ));
        }
        for (name, rate) in [
            ("detect_rate_hz", self.camera.detect_rate_hz),
            ("obstacle_rate_hz", self.camera.obstacle_rate_hz),
            ("wall_tracking.rate_hz", self.camera.wall_tracking.rate_hz),
        ] {
            if !(rate.is_finite() && rate > 0.0 && rate <= self.camera.frame_rate_hz) {
                return Err(Diagnostic::file_error(
                    path,
                    format!(
                        "`camera.{name}` must be above 0 and at most `camera.frame_rate_hz` ({} Hz), not {rate}",
                        self.camera.frame_rate_hz
                    ),
                ));
            }
        }
        let c = &self.camera;
        if !(c.pitch_deg.is_finite() && c.pitch_deg.abs() < 60.0) {
            return Err(Diagnostic::file_error(
                path,
                format!(
                    "`camera.pitch_deg` must lie between -60 and 60, not {}",
                    c.pitch_deg
                ),
            ));
        }
        if !(c.obstacle_range_m.is_finite() && c.obstacle_range_m > 0.0) {
            return Err(Diagnostic::file_error(
                path,
                "`camera.obstacle_range_m` must be a positive number of metres",
            ));
        }
        if !(c.obstacle_min_height_m.is_finite() && c.obstacle_min_height_m > 0.0) {
            return Err(Diagnostic::file_error(
                path,
                "`camera.obstacle_min_height_m` must be a positive number of metres",
            ));
        }
        let d = &c.depth;
        if d.width_px == 0
            || d.height_px == 0
            || !(d.field_of_view_deg > 0.0 && d.field_of_view_deg < 180.0)
            || !(d.unit_m.is_finite() && d.unit_m > 0.0)
            || !d.colour_from_depth_m.iter().all(|v| v.is_finite())
        {
            return Err(Diagnostic::file_error(
                path,
                "`camera.depth` needs a size of at least 1×1 px, a field of view between 0 and 180°, a positive `unit_m` and a finite `colour_from_depth_m`",
            ));
        }
        let t = &c.wall_tracking;
        let band_ok = t.band_m.iter().all(|h| h.is_finite()) && t.band_m[0] < t.band_m[1];
        if !band_ok
            || !(0.0..=1.0).contains(&t.below_lidar_share)
            || t.column_step_px == 0
            || t.min_pixels == 0
            || !(t.noise_fraction_per_m2.is_finite() && t.noise_fraction_per_m2 > 0.0)
            || !(t.noise_max_fraction.is_finite() && t.noise_max_fraction > 0.0)
        {
            return Err(Diagnostic::file_error(
                path,
                format!(
                    "`camera.wall_tracking` needs `band_m` [low, high] with low < high, a `below_lidar_share` between 0 and 1, a `column_step_px` and `min_pixels` of at least 1, and positive noise fractions, not {:?}",
                    t
                ),
            ));
        }
        if let Err(e) = c.free_floor.check() {
            return Err(Diagnostic::file_error(
                path,
                format!("`camera.free_floor`: {e}"),
            ));
        }
        if self.encoder_ticks_per_wheel_rev == 0 {
            return Err(Diagnostic::file_error(
                path,
                "`encoder_ticks_per_wheel_rev` must be at least 1",
            ));
        }
        Ok(())
    }
}
