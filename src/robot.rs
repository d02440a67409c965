//! The `Robot` seam: everything the executor knows of the world goes through
//! this trait. Implementations: the simulator (`sim`), and later the serial
//! hardware (Arduino + Hokuyo) and log replay.
//!
//! **Architecture Invariant:** the executor reaches the world only through
//! `Robot`. Time, too: `advance` is how the executor's clock moves, so a
//! simulator can run faster than real time and hardware at wall-clock pace.

use serde::{Deserialize, Serialize};

/// A planar pose in the map frame: metres and radians (counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

impl Pose2 {
    pub const fn new(x_m: f64, y_m: f64, theta_rad: f64) -> Pose2 {
        Pose2 {
            x_m,
            y_m,
            theta_rad,
        }
    }
}

/// Cumulative encoder counts since start. The seed's encoders are
/// single-channel: counts only go up, whichever way the wheel turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct EncoderTicks {
    pub left: u64,
    pub right: u64,
}

/// One lidar sweep, beams from `angle_min_rad` in steps of `angle_step_rad`,
/// in the sensor frame. `NaN` or 0 means no return (URG error codes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaserScan {
    pub stamp_s: f64,
    pub angle_min_rad: f64,
    pub angle_step_rad: f64,
    pub ranges_m: Vec<f32>,
}

/// One RGB-D frame: row-major, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    pub stamp_s: f64,
    pub width: usize,
    pub height: usize,
    /// RGB, 3 bytes a pixel.
    pub rgb: Vec<u8>,
    /// Metres; 0 where the depth sensor sees nothing in range.
    pub depth_m: Vec<f32>,
}

/// A BLE advertisement heard during a scan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BleAdvert {
    pub address: String,
    pub rssi_dbm: f64,
}

/// What a sensor returned when read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BleReading {
    pub address: String,
    pub rssi_dbm: f64,
    pub quantity: String,
    pub unit: String,
    pub sample_rate_hz: f64,
    pub values: Vec<f64>,
    /// The payload as the sensor sent it (hex in JSON), for the store.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "hex_bytes")]
    pub raw: Option<Vec<u8>>,
}

/// `Option<Vec<u8>>` as a hex string.
mod hex_bytes {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<Vec<u8>>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(b) => s.serialize_str(&crate::ble::kind::hex(b)),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<u8>>, D::Error> {
        match Option::<String>::deserialize(d)? {
            None => Ok(None),
            Some(h) => crate::ble::kind::decode_hex(&h)
                .map(Some)
                .ok_or_else(|| serde::de::Error::custom("`raw` is not hex bytes")),
        }
    }
}

/// The state of a BLE read started with [`Robot::ble_start_read`].
#[derive(Debug, Clone, PartialEq)]
pub enum BlePoll {
    Pending,
    Done(BleReading),
    Failed(String),
}

/// Whether the robot's devices can carry on (hardware links; the
/// simulator is always `Ok`).
#[derive(Debug, Clone, PartialEq)]
pub enum Health {
    Ok,
    /// A device is gone for now and may come back (a lidar reconnecting):
    /// the executor holds the robot still and waits.
    Holding(String),
    /// A device is gone for too long, or one the robot cannot move without
    /// (the motor board): every step fails with this reason until it clears.
    Failed(String),
}

pub trait Robot {
    /// Command the wheel rim speeds (m/s, forward positive); held until the
    /// next command. The wheel controllers below track them.
    fn set_wheel_speeds(&mut self, left_mps: f64, right_mps: f64);

    /// Stop the wheels at once. Called before anything else on halt, abort
    /// and Ctrl-C.
    fn stop(&mut self);

    /// Let `dt_s` seconds pass: the simulator steps its physics, hardware
    /// waits. Returns the robot's time afterwards.
    fn advance(&mut self, dt_s: f64) -> f64;

    /// The robot's clock, seconds since start.
    fn now_s(&self) -> f64;

    fn encoders(&self) -> EncoderTicks;

    /// How old the counts of [`Robot::encoders`] may be: the reversal
    /// interlock waits this long without a count before it calls a wheel
    /// stopped. The simulator's counts are of the instant (0); a board's
    /// come over a link whose replies can be late.
    fn encoder_lag_s(&self) -> f64 {
        0.0
    }

    /// The newest lidar scan, once: `None` until a new one arrives.
    fn take_scan(&mut self) -> Option<LaserScan>;

    /// The newest camera frame, once.
    fn take_frame(&mut self) -> Option<CameraFrame>;

    /// A bumper is pressed (the motors are already cut).
    fn bumper_pressed(&self) -> bool;

    /// BLE advertisements heard now.
    fn ble_scan(&mut self) -> Vec<BleAdvert>;

    /// Start connecting to `address` and reading its data.
    fn ble_start_read(&mut self, address: &str);

    /// How the read started last is going.
    fn ble_poll(&mut self) -> BlePoll;

    /// Ground truth, where there is one (the simulator), for run traces only.
    fn true_pose(&self) -> Option<Pose2> {
        None
    }

    /// How many times the robot has touched something since start.
    fn collisions(&self) -> u32 {
        0
    }

    /// Checked every control period, before the tree is ticked.
    fn health(&mut self) -> Health {
        Health::Ok
    }

    /// Link quality of the device links, for the run report (`links`).
    fn links(&self) -> Option<serde_json::Value> {
        None
    }
}
