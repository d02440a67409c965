//! `NAME.places.yaml`, the sidecar of a map bundle: named poses, known
//! sensors, zones (for `sweep in`) and keepout zones, all in map coordinates.
//!
//! ```yaml
//! places:
//!   dock: { x_m: 0.6, y_m: 0.8, heading_deg: 180 }
//! sensors:
//!   - { id: pump-1, ble_address: "C4:7C:8D:6A:12:01", x_m: 7.95, y_m: 1.4, z_m: 0.6 }
//! inventory:
//!   # Installed somewhere in the hall: the camera must find it.
//!   - { ble_address: "C4:7C:8D:6A:12:05", id: pump-2, zone: hall }
//! zones:
//!   hall: { polygon_m: [[0, 0], [10, 0], [10, 6], [0, 6]] }
//! keepout:
//!   panel: { polygon_m: [[0, 4.5], [1.2, 4.5], [1.2, 6], [0, 6]] }
//! sensor_kinds:           # GATT place and payload layout (docs/ble.md)
//!   acme-a3: { service_uuid: "…", characteristic_uuid: "…", sample: f32le, … }
//! ```
//!
//! A sensor's optional `kind` names one of `sensor_kinds`; without one it is
//! of rover's built-in `rover-vib-v1`.

use crate::ble::kind::{DEFAULT_KIND, SensorKind};
use crate::diagnostic::Diagnostic;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Places {
    pub places: BTreeMap<String, Pose>,
    pub sensors: Vec<KnownSensor>,
    /// Sensors known by their BLE address only (the plant's inventory):
    /// a sensor the camera detects is paired with one of these at its standoff.
    pub inventory: Vec<ListedSensor>,
    pub zones: BTreeMap<String, Zone>,
    pub keepout: BTreeMap<String, Zone>,
    /// Sensor kinds beside the built-in `rover-vib-v1`.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub sensor_kinds: BTreeMap<String, SensorKind>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    pub x_m: f64,
    pub y_m: f64,
    #[serde(default)]
    pub heading_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KnownSensor {
    pub id: String,
    pub ble_address: String,
    pub x_m: f64,
    pub y_m: f64,
    /// Mounting height; the camera needs it, the planner does not.
    #[serde(default)]
    pub z_m: f64,
    #[serde(default)]
    pub description: String,
    /// A `sensor_kinds` name; none: `rover-vib-v1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
}

/// A sensor of the inventory: an address, and where it is only roughly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ListedSensor {
    pub ble_address: String,
    /// The name its readings carry; without one, the name rover gives the
    /// detected sensor it is paired with (`detected-1`, ...).
    #[serde(default)]
    pub id: Option<String>,
    /// The zone it is installed in, for the technician (rover does not
    /// rely on it).
    #[serde(default)]
    pub zone: Option<String>,
    #[serde(default)]
    pub description: String,
    /// A `sensor_kinds` name; none: `rover-vib-v1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Zone {
    pub polygon_m: Vec<[f64; 2]>,
}

impl Zone {
    /// Even-odd rule point-in-polygon test.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let pts = &self.polygon_m;
        let mut inside = false;
        let mut j = pts.len().wrapping_sub(1);
        for i in 0..pts.len() {
            let ([xi, yi], [xj, yj]) = (pts[i], pts[j]);
            if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
                inside = !inside;
            }
            j = i;
        }
        inside
    }

    /// Distance from a point to the polygon's boundary, metres.
    pub fn boundary_distance_m(&self, x: f64, y: f64) -> f64 {
        let pts = &self.polygon_m;
        let n = pts.len();
        (0..n)
            .map(|i| {
                let ([x0, y0], [x1, y1]) = (pts[i], pts[(i + 1) % n]);
                let (dx, dy) = (x1 - x0, y1 - y0);
                let len2 = dx * dx + dy * dy;
                let t = if len2 > 0.0 {
                    (((x - x0) * dx + (y - y0) * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                ((x - x0 - t * dx).powi(2) + (y - y0 - t * dy).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether a disc of `radius_m` around the point touches the zone.
    pub fn touches_disc(&self, x: f64, y: f64, radius_m: f64) -> bool {
        self.contains(x, y) || self.boundary_distance_m(x, y) <= radius_m
    }

    /// Shoelace area, m².
    pub fn area_m2(&self) -> f64 {
        let pts = &self.polygon_m;
        let n = pts.len();
        (0..n)
            .map(|i| {
                let ([x0, y0], [x1, y1]) = (pts[i], pts[(i + 1) % n]);
                x0 * y1 - x1 * y0
            })
            .sum::<f64>()
            .abs()
            / 2.0
    }
}

/// `maps/plant.yaml` → `maps/plant.places.yaml`.
pub fn places_path(map_yaml: &Path) -> PathBuf {
    sidecar(map_yaml, "places")
}

pub(crate) fn sidecar(map_yaml: &Path, kind: &str) -> PathBuf {
    let stem = map_yaml
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    map_yaml.with_file_name(format!("{stem}.{kind}.yaml"))
}

/// `C4:7C:8D:6A:12:01`: six hex pairs separated by colons.
pub fn is_ble_address(s: &str) -> bool {
    let parts: Vec<&str> = s.split(':').collect();
    parts.len() == 6
        && parts
            .iter()
            .all(|p| p.len() == 2 && p.chars().all(|c| c.is_ascii_hexdigit()))
}

impl Places {
    /// Load and validate a places file.
    pub fn load(path: &Path) -> Result<Places, Diagnostic> {
        let places: Places = crate::yaml::load(path, "places file")?;
        places.validate(path)?;
        Ok(places)
    }

    /// Parse and validate a places file's text (`path` names it in messages).
    pub fn parse(path: &Path, text: &str) -> Result<Places, Diagnostic> {
        let places: Places = crate::yaml::parse(path, text)?;
        places.validate(path)?;
        Ok(places)
    }

    pub fn sensor(&self, id: &str) -> Option<&KnownSensor> {
        self.sensors.iter().find(|s| s.id == id)
    }

    pub fn sensor_by_address(&self, address: &str) -> Option<&KnownSensor> {
        self.sensors
            .iter()
            .find(|s| s.ble_address.eq_ignore_ascii_case(address))
    }

    /// Whether the bundle lists this address, placed or in the inventory:
    /// rover connects to no other.
    pub fn lists_address(&self, address: &str) -> bool {
        self.sensor_by_address(address).is_some()
            || self
                .inventory
                .iter()
                .any(|s| s.ble_address.eq_ignore_ascii_case(address))
    }

    /// The kind called `name`: the built-in one or a `sensor_kinds` entry.
    pub fn sensor_kind(&self, name: &str) -> Option<SensorKind> {
        if name == DEFAULT_KIND {
            return Some(SensorKind::default_kind());
        }
        self.sensor_kinds.get(name).cloned()
    }

    fn validate(&self, path: &Path) -> Result<(), Diagnostic> {
        let bad = |m: String| Err(Diagnostic::file_error(path, m));
        for (name, k) in &self.sensor_kinds {
            if name == DEFAULT_KIND {
                return bad(format!(
                    "sensor kind `{name}` is rover's built-in kind; give yours another name"
                ));
            }
            if let Err(e) = k.check() {
                return bad(format!("sensor kind `{name}`: {e}"));
            }
        }
        let kinds = self
            .sensors
            .iter()
            .map(|s| (format!("sensor `{}`", s.id), &s.kind))
            .chain(self.inventory.iter().enumerate().map(|(i, s)| {
                let name = match &s.id {
                    Some(id) => format!("inventory sensor `{id}`"),
                    None => format!("inventory entry #{}", i + 1),
                };
                (name, &s.kind)
            }));
        for (who, kind) in kinds {
            if let Some(k) = kind
                && self.sensor_kind(k).is_none()
            {
                let mut known: Vec<&str> = self.sensor_kinds.keys().map(String::as_str).collect();
                known.insert(0, DEFAULT_KIND);
                return bad(format!(
                    "{who} is of kind `{k}`, which `sensor_kinds` does not define (known: {})",
                    known.join(", ")
                ));
            }
        }
        for (name, p) in &self.places {
            if !(p.x_m.is_finite() && p.y_m.is_finite() && p.heading_deg.is_finite()) {
                return bad(format!(
                    "place `{name}` has a coordinate that is not a finite number"
                ));
            }
        }
        for (i, s) in self.sensors.iter().enumerate() {
            if s.id.trim().is_empty() {
                return bad(format!("sensor #{} has an empty `id`", i + 1));
            }
            if !is_ble_address(&s.ble_address) {
                return bad(format!(
                    "sensor `{}` has BLE address `{}`; expected six hex pairs like C4:7C:8D:6A:12:01",
                    s.id, s.ble_address
                ));
            }
            if !(s.x_m.is_finite() && s.y_m.is_finite() && s.z_m.is_finite()) {
                return bad(format!(
                    "sensor `{}` has a coordinate that is not a finite number",
                    s.id
                ));
            }
            if let Some(other) = self.sensors[..i].iter().find(|o| o.id == s.id) {
                return bad(format!("sensor id `{}` is used twice", other.id));
            }
            if let Some(other) = self.sensors[..i]
                .iter()
                .find(|o| o.ble_address.eq_ignore_ascii_case(&s.ble_address))
            {
                return bad(format!(
                    "sensors `{}` and `{}` share BLE address {}",
                    other.id, s.id, s.ble_address
                ));
            }
        }
        for (i, s) in self.inventory.iter().enumerate() {
            let name = match &s.id {
                Some(id) => format!("inventory sensor `{id}`"),
                None => format!("inventory entry #{}", i + 1),
            };
            if !is_ble_address(&s.ble_address) {
                return bad(format!(
                    "{name} has BLE address `{}`; expected six hex pairs like C4:7C:8D:6A:12:01",
                    s.ble_address
                ));
            }
            if let Some(id) = &s.id {
                if id.trim().is_empty() {
                    return bad(format!("inventory entry #{} has an empty `id`", i + 1));
                }
                if self.sensor(id).is_some()
                    || self.inventory[..i]
                        .iter()
                        .any(|o| o.id.as_ref() == Some(id))
                {
                    return bad(format!("sensor id `{id}` is used twice"));
                }
            }
            if self.sensor_by_address(&s.ble_address).is_some()
                || self.inventory[..i]
                    .iter()
                    .any(|o| o.ble_address.eq_ignore_ascii_case(&s.ble_address))
            {
                return bad(format!(
                    "BLE address {} is listed twice ({name})",
                    s.ble_address
                ));
            }
            if let Some(z) = &s.zone
                && !self.zones.contains_key(z)
            {
                return bad(format!(
                    "{name} is in zone `{z}`, which the file does not define"
                ));
            }
        }
        for (kind, zones) in [("zone", &self.zones), ("keepout zone", &self.keepout)] {
            for (name, z) in zones {
                if z.polygon_m.len() < 3 {
                    return bad(format!(
                        "{kind} `{name}` needs at least 3 corners, it has {}",
                        z.polygon_m.len()
                    ));
                }
                if z.polygon_m.iter().flatten().any(|v| !v.is_finite()) {
                    return bad(format!(
                        "{kind} `{name}` has a corner that is not a finite number"
                    ));
                }
            }
        }
        Ok(())
    }
}
