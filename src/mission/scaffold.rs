//! The text of a starting mission for `rover new mission`: the bundle's
//! places, zones and known sensors as comments, then a sweep and a
//! `for each sensor` to edit. Pure: the caller loads the bundle and writes
//! the file.

use crate::places::Places;
use std::fmt::Write as _;

/// Lane spacing of the scaffold's sweep: what the shipped plant missions use.
const SCAFFOLD_SWEEP_SPACING_M: f64 = 1.5;

/// `name` as a mission name can hold it: a string without quotes or line breaks.
pub fn mission_name(name: &str) -> String {
    name.chars()
        .filter(|c| *c != '"' && *c != '\n' && *c != '\r')
        .collect()
}

/// A starting mission named `title` on the map at `map_rel` (as the mission
/// will write it, relative to the mission file), for the bundle's `places`.
/// Not yet in `rover fmt` form; the caller formats it.
pub fn starting_mission(title: &str, map_rel: &str, places_file: &str, places: &Places) -> String {
    let title = mission_name(title);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# A starting mission on {map_rel}, from `rover new mission`."
    );
    let _ = writeln!(
        out,
        "# Edit the steps, then `rover check` it; names come from {places_file}."
    );
    let _ = writeln!(out, "#");
    if places.places.is_empty() {
        let _ = writeln!(out, "# Places: none yet (add them to {places_file}).");
    } else {
        let _ = writeln!(
            out,
            "# Places (map frame, x and y in metres, heading in degrees):"
        );
        for (name, p) in &places.places {
            let _ = writeln!(
                out,
                "#   {name:<16} {:>7.2} {:>7.2}  {:>4.0} deg",
                p.x_m, p.y_m, p.heading_deg
            );
        }
    }
    let zones: Vec<&str> = places.zones.keys().map(String::as_str).collect();
    if zones.is_empty() {
        let _ = writeln!(out, "# Zones: none (the sweep covers the whole map).");
    } else {
        let _ = writeln!(out, "# Zones: {}", zones.join(", "));
    }
    if places.sensors.is_empty() {
        let _ = writeln!(out, "# Known sensors: none (`detect sensors` finds them).");
    } else {
        let _ = writeln!(out, "# Known sensors (id, BLE address, description):");
        for s in &places.sensors {
            let _ = writeln!(out, "#   {:<16} {}  {}", s.id, s.ble_address, s.description);
        }
    }
    let _ = writeln!(out, "mission \"{title}\" {{");
    let _ = writeln!(out, "  map \"{map_rel}\"");
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "  # Search in lanes for sensors the bundle does not know yet."
    );
    match zones.first() {
        Some(zone) => {
            let _ = writeln!(
                out,
                "  sweep spacing {SCAFFOLD_SWEEP_SPACING_M} m in \"{zone}\""
            );
        }
        None => {
            let _ = writeln!(out, "  sweep spacing {SCAFFOLD_SWEEP_SPACING_M} m");
        }
    }
    let _ = writeln!(out);
    let _ = writeln!(
        out,
        "  # Read every sensor: the known ones, then those the sweep found."
    );
    let _ = writeln!(out, "  for each sensor {{");
    let _ = writeln!(out, "    goto sensor standoff 0.8 m");
    let _ = writeln!(out, "    read ble timeout 15 s on failure retry 2");
    let _ = writeln!(out, "  }} on failure skip");
    let _ = writeln!(out);
    if places.places.contains_key("dock") {
        let _ = writeln!(out, "  goto \"dock\"");
    } else {
        let _ = writeln!(out, "  goto start");
    }
    let _ = writeln!(out, "  log \"{title} complete\"");
    let _ = writeln!(out, "}}");
    out
}
