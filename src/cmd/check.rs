//! `rover check`: check a mission against its map bundle and robot profile,
//! then print the plan (each step's distance and time) or every error.

use crate::exit::{Outcome, eprint_diags, read_mission};
use crate::mission::{check, summary};
use crate::units::human_duration;
use std::path::Path;

pub fn run(path: &Path, json: bool, png: Option<&Path>) -> Outcome {
    let source = match read_mission(path) {
        Ok(s) => s,
        Err(o) => return o,
    };
    let result = check::check_source(&source);
    match result {
        Ok(checked) => {
            let s = summary::summarize(&checked);
            if json {
                let diags: Vec<_> = checked
                    .warnings
                    .iter()
                    .map(|d| d.to_json(Some(&source)))
                    .collect();
                let out = serde_json::json!({ "valid": true, "plan": checked.plan, "summary": s, "diagnostics": diags });
                println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
            } else {
                eprint_diags(&checked.warnings, Some(&source));
                print!("{}", render_summary(&s, checked.warnings.len()));
            }
            match png {
                Some(out) => super::render::check_png(&checked, out),
                None => Outcome::Ok,
            }
        }
        Err(diags) => {
            if json {
                let d: Vec<_> = diags.iter().map(|d| d.to_json(Some(&source))).collect();
                let out = serde_json::json!({ "valid": false, "diagnostics": d });
                println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
            } else {
                eprint_diags(&diags, Some(&source));
                let n = diags.iter().filter(|d| d.is_error()).count();
                eprintln!(
                    "{}: {n} error{} found; the mission is not valid",
                    path.display(),
                    if n == 1 { "" } else { "s" }
                );
            }
            Outcome::Invalid
        }
    }
}

fn render_summary(s: &summary::Summary, warnings: usize) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: mission \"{}\" is valid{}",
        s.file,
        s.mission,
        match warnings {
            0 => String::new(),
            1 => " (1 warning)".into(),
            n => format!(" ({n} warnings)"),
        }
    );
    let map = s.map.as_deref().unwrap_or("none");
    let _ = writeln!(
        out,
        "  map {map}, robot {}, speed {:.2} m/s, {} known sensors",
        s.robot, s.speed_limit_mps, s.known_sensors
    );
    let modules: Vec<String> = s
        .modules
        .iter()
        .map(|m| format!("{} {}", m.slot.name(), m.module))
        .collect();
    let _ = writeln!(out, "  modules {}", modules.join(", "));
    let _ = writeln!(
        out,
        "  camera  obstacles while driving ({} Hz){}\n",
        s.camera_obstacle_rate_hz,
        if s.steps.iter().any(|r| r.uses_camera) {
            format!(
                "; sensors in the steps marked [camera] ({} Hz)",
                s.camera_detect_rate_hz
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        out,
        "  {:>4}  {:<44} {:>9} {:>9}",
        "line", "step", "distance", "time"
    );
    for r in &s.steps {
        let text = format!("{}{}", "  ".repeat(r.depth), r.text);
        let mut note = r
            .note
            .as_deref()
            .map(|n| format!("  ({n})"))
            .unwrap_or_default();
        if r.uses_camera {
            note += "  [camera]";
        }
        let _ = writeln!(
            out,
            "  {:>4}  {:<44} {:>7.1} m {:>9}{note}",
            r.line,
            text,
            r.distance_m,
            human_duration(r.duration_s)
        );
    }
    let _ = writeln!(
        out,
        "  {:>4}  {:<44} {:>7.1} m {:>9}",
        "",
        "total",
        s.total_distance_m,
        human_duration(s.total_duration_s)
    );
    out
}
