//! `rover ble scan` and `rover ble read ADDRESS`: for technicians on the
//! robot (BlueZ), or on the simulator's radio with `--sim WORLD`.
//!
//! The bundle (`--map`, or with `--sim` the world's own) says which
//! addresses may be connected to and their kinds; `read` refuses any
//! other before touching the radio.

use crate::ble::{self, BleLink, Directory};
use crate::exit::{Outcome, eprint_diags};
use crate::places::{Places, is_ble_address, places_path};
use crate::robot::{BlePoll, BleReading, Pose2, Robot};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Where the radio is: the robot's BlueZ, or a simulated world at a pose.
pub struct Radio {
    pub map: Option<PathBuf>,
    pub sim: Option<PathBuf>,
    /// `X,Y` in metres, with `sim`.
    pub pose: Option<String>,
}

/// How long `read` waits for the link's bounded retries to end.
const READ_WAIT: Duration = Duration::from_secs(90);
/// The simulated read's limit (robot time).
const SIM_READ_WAIT_S: f64 = 60.0;

fn fail(code: Outcome, msg: impl std::fmt::Display) -> Outcome {
    eprintln!("error: {msg}");
    code
}

enum Link {
    Real(Box<ble::bluez::BluezLink>),
    Sim(Box<crate::sim::Sim>),
}

impl Link {
    fn scan(&mut self) -> Vec<crate::robot::BleAdvert> {
        match self {
            Link::Real(l) => l.scan(),
            Link::Sim(s) => s.ble_scan(),
        }
    }
}

/// The directory and the link, or the outcome to end with.
fn open(radio: &Radio) -> Result<(Directory, Option<PathBuf>, Link), Outcome> {
    let mut places_file = radio.map.as_deref().map(places_path);
    let sim = match &radio.sim {
        None => None,
        Some(world_file) => {
            let world = crate::world::World::load(world_file).map_err(|d| {
                eprint_diags(&[d], None);
                Outcome::Invalid
            })?;
            let layout_file = world.layout_path(world_file);
            if places_file.is_none() {
                places_file = Some(places_path(&layout_file));
            }
            let layout = crate::map::Map::load(&layout_file).map_err(|e| {
                eprint_diags(&[crate::mission::check::map_diagnostic(&e)], None);
                Outcome::Invalid
            })?;
            let start_pose = match &radio.pose {
                None => None,
                Some(p) => Some(parse_pose(p).ok_or_else(|| {
                    fail(
                        Outcome::IoError,
                        format!("--pose `{p}`: give X,Y in metres, e.g. 6.5,1.4"),
                    )
                })?),
            };
            let options = crate::sim::SimOptions {
                start_pose,
                camera_enabled: false,
                ..Default::default()
            };
            let profile = crate::profile::RobotProfile::default();
            let sim = crate::sim::Sim::new(&world, &layout, &profile, options)
                .map_err(|e| fail(Outcome::Invalid, format!("{}: {e}", world_file.display())))?;
            Some(Box::new(sim))
        }
    };
    if radio.pose.is_some() && radio.sim.is_none() {
        return Err(fail(Outcome::IoError, "--pose needs --sim WORLD"));
    }
    let directory = match &places_file {
        Some(f) if f.is_file() => Directory::from_places(&Places::load(f).map_err(|d| {
            eprint_diags(&[d], None);
            Outcome::Invalid
        })?),
        Some(f) if radio.map.is_some() => {
            return Err(fail(
                Outcome::IoError,
                format!("{} is missing: the bundle lists no sensors", f.display()),
            ));
        }
        _ => Directory::default(),
    };
    let link = match sim {
        Some(mut s) => {
            s.set_ble_directory(directory.clone());
            Link::Sim(s)
        }
        None => Link::Real(Box::new(
            ble::bluez::BluezLink::open(directory.clone())
                .map_err(|why| fail(Outcome::IoError, format!("{why} (`rover ble` needs BlueZ and a Bluetooth adapter; --sim WORLD uses the simulator's radio)")))?,
        )),
    };
    Ok((directory, places_file, link))
}

fn parse_pose(s: &str) -> Option<Pose2> {
    let (x, y) = s.split_once(',')?;
    let (x_m, y_m): (f64, f64) = (x.trim().parse().ok()?, y.trim().parse().ok()?);
    (x_m.is_finite() && y_m.is_finite()).then_some(Pose2 {
        x_m,
        y_m,
        theta_rad: 0.0,
    })
}

/// `rover ble scan`: what advertises, and what the bundle makes of it.
pub fn scan(radio: &Radio, seconds: f64) -> Outcome {
    if !(seconds.is_finite() && (0.0..=600.0).contains(&seconds)) {
        return fail(Outcome::IoError, "--seconds must be between 0 and 600");
    }
    let (directory, _, mut link) = match open(radio) {
        Ok(l) => l,
        Err(o) => return o,
    };
    // The real radio gathers advertisements while we wait; the simulated
    // one answers at once.
    if let Link::Real(_) = link {
        std::thread::sleep(Duration::from_secs_f64(seconds));
    }
    let heard = link.scan();
    if heard.is_empty() {
        println!("nothing advertising");
        return Outcome::Ok;
    }
    let (listed, unlisted) = ble::split_listed(heard, &directory);
    for a in &listed {
        let e = directory
            .lookup(&a.address)
            .expect("split_listed keeps listed addresses");
        println!(
            "{}  {:>4.0} dBm  {} (kind {})",
            a.address,
            a.rssi_dbm,
            e.id.as_deref().unwrap_or("inventory, no id"),
            e.kind_name
        );
    }
    for a in &unlisted {
        println!(
            "{}  {:>4.0} dBm  not in the map bundle: never connected to",
            a.address, a.rssi_dbm
        );
    }
    Outcome::Ok
}

/// `rover ble read ADDRESS`: connect, read, decode, print.
pub fn read(radio: &Radio, address: &str, json: bool) -> Outcome {
    if !is_ble_address(address.trim()) {
        return fail(
            Outcome::IoError,
            format!("`{address}` is not a BLE address like C4:7C:8D:6A:12:01"),
        );
    }
    if radio.map.is_none() && radio.sim.is_none() {
        return fail(
            Outcome::Invalid,
            format!(
                "{address}: without --map BUNDLE no address is listed, and rover connects only to listed sensors"
            ),
        );
    }
    // The policy first: an unlisted address is refused before any radio
    // is opened. `open` loads the same directory again with the link.
    if let Some(bundle) = &radio.map
        && let Ok(places) = Places::load(&places_path(bundle))
        && let Some(why) = ble::refusal(&Directory::from_places(&places), address)
    {
        return fail(Outcome::Invalid, format!("{why} ({})", bundle.display()));
    }
    let (directory, places_file, mut link) = match open(radio) {
        Ok(l) => l,
        Err(o) => return o,
    };
    if let Some(why) = ble::refusal(&directory, address) {
        let from = places_file.map_or_else(|| "no places file".into(), |f| f.display().to_string());
        return fail(Outcome::Invalid, format!("{why} ({from})"));
    }
    let result = match &mut link {
        Link::Real(l) => {
            l.start_read(address);
            let until = Instant::now() + READ_WAIT;
            loop {
                match l.poll() {
                    BlePoll::Pending if Instant::now() < until => {
                        std::thread::sleep(Duration::from_millis(50));
                    }
                    BlePoll::Pending => break BlePoll::Failed("no reply in time".into()),
                    done => break done,
                }
            }
        }
        // Connection failures are tried again, as the robot's link does.
        Link::Sim(s) => {
            let mut attempt = 1;
            s.ble_start_read(address);
            let until_s = s.now_s() + SIM_READ_WAIT_S;
            loop {
                match s.ble_poll() {
                    BlePoll::Pending if s.now_s() < until_s => {
                        s.advance(0.05);
                    }
                    BlePoll::Pending => break BlePoll::Failed("no reply in time".into()),
                    BlePoll::Failed(why)
                        if why.starts_with("connection failed")
                            && attempt < ble::bluez::READ_ATTEMPTS =>
                    {
                        attempt += 1;
                        s.ble_start_read(address);
                    }
                    done => break done,
                }
            }
        }
    };
    match result {
        BlePoll::Done(r) => {
            print_reading(&r, &directory, json);
            Outcome::Ok
        }
        BlePoll::Failed(why) => fail(
            Outcome::Invalid,
            format!("BLE read of {address} failed: {why}"),
        ),
        BlePoll::Pending => fail(Outcome::Invalid, "no reply in time"),
    }
}

fn print_reading(r: &BleReading, directory: &Directory, json: bool) {
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(r).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
        );
        return;
    }
    let e = directory.lookup(&r.address);
    println!(
        "{} {} (kind {}): {:.0} dBm",
        r.address,
        e.and_then(|e| e.id.as_deref()).unwrap_or(""),
        e.map_or("?", |e| e.kind_name.as_str()),
        r.rssi_dbm
    );
    let values: Vec<String> = r.values.iter().map(|v| format!("{v}")).collect();
    println!(
        "  {} in {}, {} samples at {} Hz: {}",
        r.quantity,
        r.unit,
        r.values.len(),
        r.sample_rate_hz,
        values.join(" ")
    );
    if let Some(raw) = &r.raw {
        println!(
            "  raw payload ({} bytes): {}",
            raw.len(),
            ble::kind::hex(raw)
        );
    }
}

/// Used by `cli.rs` to keep the path type in one place.
pub fn radio(map: Option<&Path>, sim: Option<&Path>, pose: Option<String>) -> Radio {
    Radio {
        map: map.map(Path::to_path_buf),
        sim: sim.map(Path::to_path_buf),
        pose,
    }
}
