//! BLE: the [`BleLink`] seam between the robot and its radio, the sensor
//! kinds and their payload decoder (`kind`), and the real link on Linux
//! BlueZ (`bluez`). The simulator's radio (`sim::radio`) is the other link.
//!
//! **Policy, enforced by every link:** only addresses the map bundle lists
//! ([`Directory`]) are ever connected to; a device it does not list is
//! heard, logged, and never connected to or paired.

pub mod bluez;
pub mod kind;

use crate::places::Places;
use crate::robot::{BleAdvert, BlePoll, BleReading};
pub use kind::{DEFAULT_KIND, SensorKind};

/// A BLE radio as the executor uses it: every call returns at once (the
/// executor polls each control period and must never block).
pub trait BleLink {
    /// Advertisements heard lately.
    fn scan(&mut self) -> Vec<BleAdvert>;
    /// Start connecting to `address` and reading its data; an address the
    /// link's directory does not list fails without a connection.
    fn start_read(&mut self, address: &str);
    /// How the read started last is going.
    fn poll(&mut self) -> BlePoll;
}

/// A sensor the bundle lists: its id (if any) and its kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub address: String,
    pub id: Option<String>,
    pub kind_name: String,
    pub kind: SensorKind,
}

/// The addresses a link may connect to, and the kind of each: built from
/// the map bundle's places file (placed sensors and the inventory).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Directory {
    entries: Vec<Entry>,
}

impl Directory {
    /// The bundle's sensors. `Places::load` has checked every kind exists.
    pub fn from_places(places: &Places) -> Directory {
        let placed = places
            .sensors
            .iter()
            .map(|s| (&s.ble_address, Some(s.id.clone()), &s.kind));
        let listed = places
            .inventory
            .iter()
            .map(|s| (&s.ble_address, s.id.clone(), &s.kind));
        let entries = placed
            .chain(listed)
            .map(|(address, id, kind)| {
                let kind_name = kind.clone().unwrap_or_else(|| DEFAULT_KIND.into());
                Entry {
                    address: address.to_ascii_uppercase(),
                    kind: places
                        .sensor_kind(&kind_name)
                        .unwrap_or_else(SensorKind::default_kind),
                    id,
                    kind_name,
                }
            })
            .collect();
        Directory { entries }
    }

    /// These addresses, all of the default kind (the simulator without a
    /// bundle, and tests).
    pub fn of_addresses<'a>(addresses: impl IntoIterator<Item = &'a str>) -> Directory {
        Directory {
            entries: addresses
                .into_iter()
                .map(|a| Entry {
                    address: a.to_ascii_uppercase(),
                    id: None,
                    kind_name: DEFAULT_KIND.into(),
                    kind: SensorKind::default_kind(),
                })
                .collect(),
        }
    }

    /// The entry of a listed address (case-insensitive, surrounding
    /// blanks ignored); `None`: never connect to it.
    pub fn lookup(&self, address: &str) -> Option<&Entry> {
        let address = address.trim();
        self.entries
            .iter()
            .find(|e| e.address.eq_ignore_ascii_case(address))
    }

    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }
}

/// Adverts split into those the directory lists and those it does not
/// (to be logged, never connected to), each in the order heard.
pub fn split_listed(
    adverts: Vec<BleAdvert>,
    directory: &Directory,
) -> (Vec<BleAdvert>, Vec<BleAdvert>) {
    adverts
        .into_iter()
        .partition(|a| directory.lookup(&a.address).is_some())
}

/// Why a read of `address` is refused before any connection, if it is.
pub fn refusal(directory: &Directory, address: &str) -> Option<String> {
    directory.lookup(address).is_none().then(|| {
        format!(
            "{} is not a sensor the map bundle lists: never connected to",
            address.trim()
        )
    })
}

/// A decoded payload of `entry`'s kind as a reading (the raw bytes kept).
pub fn reading(entry: &Entry, rssi_dbm: f64, raw: Vec<u8>) -> Result<BleReading, String> {
    let d = kind::decode(&entry.kind, &raw).map_err(|e| {
        format!(
            "bad payload from {} (kind {}): {e}",
            entry.address, entry.kind_name
        )
    })?;
    Ok(BleReading {
        address: entry.address.clone(),
        rssi_dbm,
        quantity: entry.kind.quantity.clone(),
        unit: entry.kind.unit.clone(),
        sample_rate_hz: d.sample_rate_hz,
        values: d.values,
        raw: Some(raw),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn advert(a: &str, rssi_dbm: f64) -> BleAdvert {
        BleAdvert {
            address: a.into(),
            rssi_dbm,
        }
    }

    #[test]
    fn only_listed_addresses_pass_the_filter() {
        let dir = Directory::of_addresses(["C4:7C:8D:6A:12:01", "c4:7c:8d:6a:12:05"]);
        let heard = vec![
            advert("c4:7c:8d:6a:12:01", -60.0),
            advert("AA:BB:CC:DD:EE:FF", -40.0),
            advert(" C4:7C:8D:6A:12:05 ", -70.0),
            advert("C4:7C:8D:6A:12:0", -50.0),
            advert("", -50.0),
        ];
        let (listed, unlisted) = split_listed(heard, &dir);
        let names = |v: &[BleAdvert]| v.iter().map(|a| a.address.clone()).collect::<Vec<_>>();
        assert_eq!(names(&listed), ["c4:7c:8d:6a:12:01", " C4:7C:8D:6A:12:05 "]);
        assert_eq!(
            names(&unlisted),
            ["AA:BB:CC:DD:EE:FF", "C4:7C:8D:6A:12:0", ""]
        );
        assert!(refusal(&dir, "C4:7C:8D:6A:12:01").is_none());
        assert!(
            refusal(&dir, "AA:BB:CC:DD:EE:FF")
                .unwrap()
                .contains("never connected")
        );
        assert!(refusal(&Directory::default(), "C4:7C:8D:6A:12:01").is_some());
    }
}
