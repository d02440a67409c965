//! The run report as one self-contained HTML page: inline CSS, pictures as
//! base64 `data:` URIs, no scripts and nothing fetched, so it opens from a
//! USB stick on a laptop with no network.

use super::run_folder::RunFolder;
use crate::exec::record::{Outcome, StepStatus};
use crate::store::StoredReading;
use crate::units::human_duration;
use std::fmt::Write as _;

/// A picture in the page: its heading and PNG bytes.
pub struct Figure {
    pub title: String,
    pub png: Vec<u8>,
}

/// What the page shows beside the run folder.
pub struct Extras<'a> {
    pub map: Option<Figure>,
    /// The map picture could not be drawn: why (said on the page).
    pub map_missing: Option<String>,
    pub plots: Vec<Figure>,
    pub trends: Vec<Figure>,
    /// This run's readings in the store, by their place in the run.
    pub stored: &'a [StoredReading],
    /// The store read, or why there is none.
    pub store_note: String,
}

const CSS: &str = "body{font-family:sans-serif;margin:24px;max-width:1200px;color:#222}\
h1{font-size:22px}h2{font-size:18px;margin-top:28px;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}\
th{background:#eee}td.n{text-align:right;font-variant-numeric:tabular-nums}\
.s{padding:1px 6px;border-radius:3px;color:#fff;font-size:12px}\
.done,.succeeded{background:#2a8a3e}.failed,.aborted{background:#c0392b}.skipped{background:#888}\
.interrupted{background:#d68910}.not_started{background:#aaa}.running{background:#2e6fd0}\
img{max-width:100%;border:1px solid #ddd}.note{color:#666;font-size:13px}";

pub fn page(run: &RunFolder, x: &Extras) -> String {
    let r = &run.report;
    let mut h = String::new();
    let outcome = status_class(&serde_json::to_value(r.outcome).unwrap_or_default());
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>{} — run report</title><style>{CSS}</style></head><body>\n",
        esc(&r.mission)
    );
    let _ = writeln!(
        h,
        "<h1>{}</h1><p><span class=\"s {outcome}\" id=\"outcome\">{outcome}</span> {}</p>",
        esc(&r.mission),
        esc(r.reason.as_deref().unwrap_or(""))
    );
    let _ = writeln!(
        h,
        "<p class=\"note\">mission file {} · run folder {}{}</p>",
        esc(&r.mission_file),
        esc(&run.path.display().to_string()),
        r.resumed_from
            .as_deref()
            .map(|f| format!(" · resumed from {}", esc(f)))
            .unwrap_or_default()
    );
    if r.outcome == Outcome::Interrupted {
        let _ = writeln!(
            h,
            "<p>Resume with <code>rover exec --resume {}</code></p>",
            esc(&run.path.display().to_string())
        );
    }

    h.push_str("<h2>Timing</h2><table id=\"timing\">");
    let speedup = if r.wall_time_s > 0.0 {
        r.sim_time_s / r.wall_time_s
    } else {
        0.0
    };
    let rows = [
        ("robot time", human_duration(r.sim_time_s)),
        (
            "wall time",
            format!(
                "{:.1} s (robot time ran {speedup:.1}× as fast)",
                r.wall_time_s
            ),
        ),
        ("distance", format!("{:.1} m", r.distance_m)),
        (
            "max cross-track error",
            format!("{:.3} m", r.max_cross_track_error_m),
        ),
        (
            "max pose error",
            r.max_position_error_m
                .map_or("no ground truth".into(), |e| format!("{e:.3} m")),
        ),
        ("collisions", r.collisions.to_string()),
        ("readings", r.readings.len().to_string()),
    ];
    for (k, v) in rows {
        let _ = write!(h, "<tr><th>{k}</th><td>{}</td></tr>", esc(&v));
    }
    h.push_str("</table>\n");

    h.push_str(
        "<h2>Steps</h2><table id=\"steps\"><tr><th>step</th><th>line</th><th>what</th>\
         <th>status</th><th>runs</th><th>started</th><th>ended</th><th>done in the step</th><th>reason</th></tr>\n",
    );
    for s in &r.steps {
        // `3.else.1` is one level in, as `3.1`.
        let depth = s.id.matches('.').count() - s.id.matches(".else").count();
        let status = status_class(&serde_json::to_value(s.status).unwrap_or_default());
        let mut times = run.step_times.get(&s.id).copied().unwrap_or_default();
        // A halted step has no status event for its end; its progress says when.
        if let (None, Some(start), Some(p)) = (times.ended_s, times.started_s, s.progress) {
            times.ended_s = Some(start + p.time_s);
        }
        let at = |t: Option<f64>| t.map(|t| format!("{t:.1} s")).unwrap_or_default();
        let progress = match (s.status, s.progress) {
            (StepStatus::Interrupted, Some(p)) => {
                format!("{:.1} m in {}", p.distance_m, human_duration(p.time_s))
            }
            _ => String::new(),
        };
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td class=\"n\">{}</td><td style=\"padding-left:{}px\">{}</td>\
             <td><span class=\"s {status}\">{}</span></td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td>{progress}</td><td>{}</td></tr>",
            esc(&s.id),
            s.line,
            8 + 16 * depth,
            esc(&s.text),
            status.replace('_', " "),
            s.runs,
            at(times.started_s),
            at(times.ended_s),
            esc(s.reason.as_deref().unwrap_or(""))
        );
    }
    h.push_str("</table>\n");

    h.push_str("<h2>Map</h2>\n");
    match (&x.map, &x.map_missing) {
        (Some(f), _) => figure(&mut h, f, "map"),
        (None, Some(why)) => {
            let _ = writeln!(h, "<p class=\"note\">No map picture: {}</p>", esc(why));
        }
        (None, None) => {}
    }

    h.push_str(
        "<h2>Readings</h2><table id=\"readings\"><tr><th>#</th><th>sensor</th><th>BLE address</th>\
         <th>robot time</th><th>time (UTC)</th><th>quantity</th><th>values</th><th>mean</th><th>RMS</th><th>RSSI</th></tr>\n",
    );
    for (i, rd) in r.readings.iter().enumerate() {
        let b = &rd.reading;
        let n = b.values.len().max(1) as f64;
        let mean = b.values.iter().sum::<f64>() / n;
        let rms = (b.values.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
        let utc = x
            .stored
            .iter()
            .find(|s| s.seq == i as u64)
            .map(|s| s.time_utc.as_str())
            .unwrap_or("");
        let _ = writeln!(
            h,
            "<tr class=\"reading\"><td class=\"n\">{i}</td><td>{}</td><td>{}</td><td class=\"n\">{:.1} s</td>\
             <td>{}</td><td>{}</td><td class=\"n\">{}</td><td class=\"n\">{mean:.3} {}</td>\
             <td class=\"n\">{rms:.3} {}</td><td class=\"n\">{:.0} dBm</td></tr>",
            esc(rd.sensor.as_deref().unwrap_or("")),
            esc(&b.address),
            rd.sim_time_s,
            esc(utc),
            esc(&b.quantity),
            b.values.len(),
            esc(&b.unit),
            esc(&b.unit),
            b.rssi_dbm
        );
    }
    h.push_str("</table>\n");
    let _ = writeln!(h, "<p class=\"note\">{}</p>", esc(&x.store_note));

    if !x.trends.is_empty() {
        h.push_str("<h2>Sensor trends (readings store)</h2>\n");
        for f in &x.trends {
            figure(&mut h, f, "trend");
        }
    }
    if !x.plots.is_empty() {
        h.push_str("<h2>Tracking</h2>\n");
        for f in &x.plots {
            figure(&mut h, f, "plot");
        }
    }
    if !r.log.is_empty() {
        h.push_str("<h2>Log</h2><ul>");
        for l in &r.log {
            let _ = write!(h, "<li>{}</li>", esc(l));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("</body></html>\n");
    h
}

fn figure(h: &mut String, f: &Figure, class: &str) {
    let _ = writeln!(
        h,
        "<figure class=\"{class}\"><img alt=\"{}\" src=\"data:image/png;base64,{}\"><figcaption>{}</figcaption></figure>",
        esc(&f.title),
        crate::recording::foxglove::base64(&f.png),
        esc(&f.title)
    );
}

/// A serialized status (`"not_started"`) as a CSS class.
fn status_class(v: &serde_json::Value) -> String {
    v.as_str().unwrap_or("unknown").to_string()
}

/// Text for HTML content and attribute values.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}
