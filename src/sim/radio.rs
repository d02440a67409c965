//! The BLE side of the world: every world sensor advertises, and can be
//! connected to and read while the robot is within its `radio_range_m`
//! (horizontal distance from the robot's centre; walls do not attenuate).
//!
//! - **Scan**: the sensors in range, in world order, with
//!   RSSI = `rssi_at_1m_dbm` − 10·`path_loss_exponent`·log10(d / 1 m) +
//!   N(0, `rssi_noise_db`²) (log-distance path loss; rover's assumption:
//!   −59 dBm at 1 m, exponent 2.2 indoors, σ 2 dB).
//! - **Read**: [`BleLink::start_read`] checks the address and the range at
//!   once; otherwise the connection attempt takes U(`connect_min_s`,
//!   `connect_max_s`) and fails with `noise.ble_connect_failure_probability`;
//!   a connected read then takes U(`read_min_s`, `read_max_s`) and returns
//!   the sensor's data series, unless the robot has left the range by then.
//!   The series travels as a real sensor's would: encoded in its kind's
//!   payload layout (the default `rover-vib-v1` unless the directory says
//!   otherwise) and decoded by the same decoder as on the robot, so every
//!   simulated read exercises it. The reading keeps the world's quantity
//!   and unit: the world says what the simulated sensor measures.
//! - With a [`Directory`] (the bundle's sensors) set, an address it does
//!   not list is refused before any connection, as on the robot.
//! - Failure reasons: `… is not a sensor the map bundle lists …`,
//!   `unknown address …`, `out of range (7.9 m > 5 m)`,
//!   `connection failed`, `connection lost: out of range (…)`, `bad
//!   payload …`, and `no read started`.

use crate::ble::{self, BleLink, Directory, Entry};
use crate::robot::{BleAdvert, BlePoll};
use crate::world::{SensorData, World};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// The radio's tuning: rover's assumptions.
#[derive(Debug, Clone, PartialEq)]
pub struct RadioParams {
    pub rssi_at_1m_dbm: f64,
    pub path_loss_exponent: f64,
    pub rssi_noise_db: f64,
    pub connect_min_s: f64,
    pub connect_max_s: f64,
    pub read_min_s: f64,
    pub read_max_s: f64,
}

impl Default for RadioParams {
    fn default() -> Self {
        RadioParams {
            rssi_at_1m_dbm: -59.0,
            path_loss_exponent: 2.2,
            rssi_noise_db: 2.0,
            connect_min_s: 0.2,
            connect_max_s: 0.5,
            read_min_s: 0.5,
            read_max_s: 2.0,
        }
    }
}

impl RadioParams {
    pub(crate) fn check(&self) -> Result<(), String> {
        let all = [
            self.rssi_at_1m_dbm,
            self.path_loss_exponent,
            self.rssi_noise_db,
            self.connect_min_s,
            self.connect_max_s,
            self.read_min_s,
            self.read_max_s,
        ];
        if !all.iter().all(|v| v.is_finite()) {
            return Err("every radio number must be finite".into());
        }
        if self.rssi_noise_db < 0.0 {
            return Err("`rssi_noise_db` must not be negative".into());
        }
        let ordered = |lo: f64, hi: f64| 0.0 <= lo && lo <= hi;
        if !ordered(self.connect_min_s, self.connect_max_s)
            || !ordered(self.read_min_s, self.read_max_s)
        {
            return Err("radio times need 0 <= min <= max".into());
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
struct Beacon {
    address: String,
    x_m: f64,
    y_m: f64,
    range_m: f64,
    data: SensorData,
}

#[derive(Debug, Clone)]
enum Read {
    Idle,
    Connecting {
        beacon: usize,
        until_s: f64,
        fails: bool,
    },
    Reading {
        beacon: usize,
        until_s: f64,
        entry: Box<Entry>,
    },
    Over(BlePoll),
}

#[derive(Debug, Clone)]
pub(crate) struct Radio {
    params: RadioParams,
    beacons: Vec<Beacon>,
    failure_probability: f64,
    rng: StdRng,
    read: Read,
    /// The robot's time and position, as of the last tick.
    at: (f64, f64, f64),
    /// The addresses it may connect to; `None`: every world sensor.
    directory: Option<Directory>,
}

impl Radio {
    /// The radio of `world`, the robot at `(now_s, x_m, y_m)`.
    pub fn new(world: &World, params: &RadioParams, seed: u64, at: (f64, f64, f64)) -> Radio {
        Radio {
            params: params.clone(),
            beacons: world
                .sensors
                .iter()
                .map(|s| Beacon {
                    address: s.ble_address.clone(),
                    x_m: s.x_m,
                    y_m: s.y_m,
                    range_m: s.radio_range_m,
                    data: s.data.clone(),
                })
                .collect(),
            failure_probability: world.noise.ble_connect_failure_probability,
            rng: StdRng::seed_from_u64(seed),
            read: Read::Idle,
            at,
            directory: None,
        }
    }

    /// Connect only to the addresses `directory` lists, read in their kinds.
    pub fn set_directory(&mut self, directory: Directory) {
        self.directory = Some(directory);
    }

    /// The directory entry of a world sensor: its kind, or the default.
    fn entry(&self, beacon: usize) -> Entry {
        let address = &self.beacons[beacon].address;
        self.directory
            .as_ref()
            .and_then(|d| d.lookup(address).cloned())
            .unwrap_or_else(|| Directory::of_addresses([address.as_str()]).entries()[0].clone())
    }

    fn distance(&self, i: usize, x: f64, y: f64) -> f64 {
        let b = &self.beacons[i];
        (b.x_m - x).hypot(b.y_m - y)
    }

    fn rssi(&mut self, d: f64) -> f64 {
        let noise: f64 = StandardNormal.sample(&mut self.rng);
        let p = &self.params;
        p.rssi_at_1m_dbm - 10.0 * p.path_loss_exponent * d.max(0.1).log10()
            + p.rssi_noise_db * noise
    }

    fn out_of_range(d: f64, range_m: f64) -> String {
        format!("out of range ({d:.1} m > {range_m} m)")
    }

    fn scan_at(&mut self, x: f64, y: f64) -> Vec<BleAdvert> {
        let mut heard = Vec::new();
        for i in 0..self.beacons.len() {
            let d = self.distance(i, x, y);
            if d <= self.beacons[i].range_m {
                let rssi_dbm = self.rssi(d);
                heard.push(BleAdvert {
                    address: self.beacons[i].address.clone(),
                    rssi_dbm,
                });
            }
        }
        heard
    }

    fn start_read_at(&mut self, address: &str, now_s: f64, x: f64, y: f64) {
        if let Some(d) = &self.directory
            && let Some(why) = ble::refusal(d, address)
        {
            self.read = Read::Over(BlePoll::Failed(why));
            return;
        }
        let Some(beacon) = self
            .beacons
            .iter()
            .position(|b| b.address.eq_ignore_ascii_case(address.trim()))
        else {
            self.read = Read::Over(BlePoll::Failed(format!("unknown address {address}")));
            return;
        };
        let d = self.distance(beacon, x, y);
        if d > self.beacons[beacon].range_m {
            let reason = Self::out_of_range(d, self.beacons[beacon].range_m);
            self.read = Read::Over(BlePoll::Failed(reason));
            return;
        }
        let p = &self.params;
        let took = self.rng.random_range(p.connect_min_s..=p.connect_max_s);
        let fails = self.rng.random_bool(self.failure_probability);
        self.read = Read::Connecting {
            beacon,
            until_s: now_s + took,
            fails,
        };
    }

    /// Move the radio on to `now_s`, the robot at `(x, y)`.
    pub fn tick(&mut self, now_s: f64, x: f64, y: f64) {
        self.at = (now_s, x, y);
        if !self.pending() {
            return;
        }
        match self.read {
            Read::Connecting {
                beacon,
                until_s,
                fails,
            } if now_s >= until_s => {
                self.read = if fails {
                    Read::Over(BlePoll::Failed("connection failed".into()))
                } else {
                    let p = &self.params;
                    let took = self.rng.random_range(p.read_min_s..=p.read_max_s);
                    Read::Reading {
                        beacon,
                        until_s: until_s + took,
                        entry: Box::new(self.entry(beacon)),
                    }
                };
            }
            Read::Reading {
                beacon,
                until_s,
                ref entry,
            } if now_s >= until_s => {
                let d = self.distance(beacon, x, y);
                let b = &self.beacons[beacon];
                self.read = if d > b.range_m {
                    let reason = Self::out_of_range(d, b.range_m);
                    Read::Over(BlePoll::Failed(format!("connection lost: {reason}")))
                } else {
                    let data = b.data.clone();
                    let mut entry = (**entry).clone();
                    entry.kind.quantity = data.quantity;
                    entry.kind.unit = data.unit;
                    let rssi_dbm = self.rssi(d);
                    let result = ble::kind::encode(&entry.kind, data.sample_rate_hz, &data.values)
                        .map_err(|e| format!("the simulated sensor cannot send its data: {e}"))
                        .and_then(|raw| ble::reading(&entry, rssi_dbm, raw));
                    Read::Over(match result {
                        Ok(reading) => BlePoll::Done(reading),
                        Err(e) => BlePoll::Failed(e),
                    })
                };
            }
            _ => {}
        }
    }

    pub fn pending(&self) -> bool {
        matches!(self.read, Read::Connecting { .. } | Read::Reading { .. })
    }
}

impl BleLink for Radio {
    fn scan(&mut self) -> Vec<BleAdvert> {
        let (_, x, y) = self.at;
        self.scan_at(x, y)
    }

    fn start_read(&mut self, address: &str) {
        let (now_s, x, y) = self.at;
        self.start_read_at(address, now_s, x, y);
    }

    fn poll(&mut self) -> BlePoll {
        match &self.read {
            Read::Idle => BlePoll::Failed("no read started".into()),
            Read::Connecting { .. } | Read::Reading { .. } => BlePoll::Pending,
            Read::Over(result) => result.clone(),
        }
    }
}
