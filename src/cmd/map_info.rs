//! `rover map info`: size, resolution, origin, cell fractions, places and
//! sensors of a map bundle (any ROS map_server map).

use crate::exit::{Outcome, eprint_diags};
use crate::map::Map;
use crate::mission::check;
use crate::places::{Places, places_path};
use std::path::Path;

pub fn run(path: &Path, json: bool) -> Outcome {
    let map = match Map::load(path) {
        Ok(m) => m,
        Err(e) => {
            let io = matches!(e, crate::map::MapError::Io { .. });
            eprint_diags(&[check::map_diagnostic(&e)], None);
            return if io {
                Outcome::IoError
            } else {
                Outcome::Invalid
            };
        }
    };
    let ppath = places_path(path);
    let places = if ppath.is_file() {
        match Places::load(&ppath) {
            Ok(p) => Some(p),
            Err(d) => {
                eprint_diags(&[d], None);
                return Outcome::Invalid;
            }
        }
    } else {
        None
    };
    let info = crate::map::info(&map);
    if json {
        let out = serde_json::json!({ "map": path.display().to_string(), "info": info, "places": places });
        println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
        return Outcome::Ok;
    }
    let f = &info.fractions;
    println!("map {}", path.display());
    println!(
        "  image       {} ({} x {} px)",
        info.image, info.width_px, info.height_px
    );
    println!(
        "  size        {:.2} m x {:.2} m at {} m/px",
        info.width_m, info.height_m, info.resolution_m
    );
    println!(
        "  origin      x {} m, y {} m, yaw {} rad",
        info.origin[0], info.origin[1], info.origin[2]
    );
    println!(
        "  mode        {} (negate {}, occupied > {}, free < {})",
        info.mode.as_str(),
        u8::from(info.negate),
        info.occupied_thresh,
        info.free_thresh
    );
    println!(
        "  cells       {:.1} % free, {:.1} % occupied, {:.1} % unknown",
        100.0 * f.free,
        100.0 * f.occupied,
        100.0 * f.unknown
    );
    for w in &info.warnings {
        println!("  warning     {w}");
    }
    if !info.unknown_keys.is_empty() {
        println!(
            "  ignored     {} (keys Nav2 does not read)",
            info.unknown_keys.join(", ")
        );
    }
    match places {
        None => println!("  places      none ({} does not exist)", ppath.display()),
        Some(p) => {
            let list = |v: Vec<String>| {
                if v.is_empty() {
                    "none".to_string()
                } else {
                    v.join(", ")
                }
            };
            println!(
                "  places      {}",
                list(
                    p.places
                        .iter()
                        .map(|(n, q)| format!("{n} ({:.2}, {:.2})", q.x_m, q.y_m))
                        .collect()
                )
            );
            println!(
                "  sensors     {}",
                list(
                    p.sensors
                        .iter()
                        .map(|s| format!("{} {} ({:.2}, {:.2})", s.id, s.ble_address, s.x_m, s.y_m))
                        .collect()
                )
            );
            println!(
                "  zones       {}",
                list(
                    p.zones
                        .iter()
                        .map(|(n, z)| format!("{n} ({:.1} m²)", z.area_m2()))
                        .collect()
                )
            );
            println!(
                "  keepout     {}",
                list(
                    p.keepout
                        .iter()
                        .map(|(n, z)| format!("{n} ({:.1} m²)", z.area_m2()))
                        .collect()
                )
            );
        }
    }
    Outcome::Ok
}
