//! `rover readings`: the readings store as a table, CSV or JSON, and
//! `rover readings plot SENSOR --png OUT`, a sensor's trend (the RMS of each
//! reading against its time) drawn with plotters.

use crate::exit::Outcome;
use crate::store::{Filter, Store, StoredReading, time};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Table,
    Csv,
    Json,
}

pub struct ListArgs {
    pub sensor: Option<String>,
    pub since: Option<String>,
    pub run: Option<String>,
    pub format: Format,
    pub store: Option<PathBuf>,
}

/// The plot's size in pixels.
pub const PLOT_SIZE_PX: (u32, u32) = (1000, 600);

/// Shipped in the repository (DejaVu Sans, its licence beside it), so the
/// plot needs no system fonts, fontconfig or FreeType.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn open(store: Option<&Path>) -> Result<Store, Outcome> {
    let path = match store.map_or_else(crate::store::default_path, |p| Ok(p.to_path_buf())) {
        Ok(p) => p,
        Err(e) => return Err(super::exec::usage(e)),
    };
    Store::open_existing(&path).map_err(|e| super::exec::usage(format!("readings store: {e}")))
}

pub fn list(args: ListArgs) -> Outcome {
    let since_utc = match args.since.as_deref().map(time::parse).transpose() {
        Ok(t) => t.map(time::format_ms),
        Err(e) => return super::exec::usage(format!("--since {e}")),
    };
    let store = match open(args.store.as_deref()) {
        Ok(s) => s,
        Err(o) => return o,
    };
    let filter = Filter {
        sensor: args.sensor,
        since_utc,
        run: args.run,
    };
    let readings = match store.readings(&filter) {
        Ok(r) => r,
        Err(e) => return super::exec::usage(format!("readings store: {e}")),
    };
    let text = match args.format {
        Format::Table => table(&readings),
        Format::Csv => csv(&readings),
        Format::Json => match serde_json::to_string_pretty(&readings) {
            Ok(t) => format!("{t}\n"),
            Err(e) => return super::exec::usage(e),
        },
    };
    if readings.is_empty() && args.format == Format::Table {
        eprintln!("no readings match in {}", store.path().display());
    }
    // A closed pipe (`| head`) is not an error worth a message.
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
    Outcome::Ok
}

fn table(readings: &[StoredReading]) -> String {
    let mut out = String::new();
    if readings.is_empty() {
        return out;
    }
    let _ = writeln!(
        out,
        "{:<24} {:<32} {:>4} {:<12} {:<17} {:>5} {:>7} {:>7}  {:>6} {:>10} unit",
        "time (UTC)", "run", "seq", "sensor", "address", "dBm", "x_m", "y_m", "values", "RMS"
    );
    for r in readings {
        let _ = writeln!(
            out,
            "{:<24} {:<32} {:>4} {:<12} {:<17} {:>5.0} {:>7.2} {:>7.2}  {:>6} {:>10.4} {} ({})",
            r.time_utc,
            r.run_id,
            r.seq,
            r.sensor_id.as_deref().unwrap_or("-"),
            r.ble_address,
            r.rssi_dbm,
            r.x_m,
            r.y_m,
            r.values.len(),
            r.rms(),
            r.unit,
            r.quantity
        );
    }
    out
}

/// RFC 4180: a field with a comma, quote or line break is quoted.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn csv(readings: &[StoredReading]) -> String {
    let mut out = String::from(
        "id,run_id,seq,step_id,sensor_id,ble_address,time_utc,sim_time_s,x_m,y_m,theta_rad,rssi_dbm,quantity,unit,sample_rate_hz,n_values,rms,raw_payload_bytes,values\n",
    );
    for r in readings {
        let values: Vec<String> = r.values.iter().map(f64::to_string).collect();
        let fields = [
            r.id.to_string(),
            csv_field(&r.run_id),
            r.seq.to_string(),
            csv_field(r.step_id.as_deref().unwrap_or("")),
            csv_field(r.sensor_id.as_deref().unwrap_or("")),
            csv_field(&r.ble_address),
            r.time_utc.clone(),
            r.sim_time_s.to_string(),
            r.x_m.to_string(),
            r.y_m.to_string(),
            r.theta_rad.to_string(),
            r.rssi_dbm.to_string(),
            csv_field(&r.quantity),
            csv_field(&r.unit),
            r.sample_rate_hz.to_string(),
            r.values.len().to_string(),
            r.rms().to_string(),
            r.raw_payload
                .as_ref()
                .map_or(String::new(), |b| b.len().to_string()),
            // One field: the values separated by spaces.
            values.join(" "),
        ];
        let _ = writeln!(out, "{}", fields.join(","));
    }
    out
}

pub fn plot(sensor: &str, png: &Path, store: Option<&Path>) -> Outcome {
    let store = match open(store) {
        Ok(s) => s,
        Err(o) => return o,
    };
    let readings = match store.readings(&Filter {
        sensor: Some(sensor.to_string()),
        ..Filter::default()
    }) {
        Ok(r) => r,
        Err(e) => return super::exec::usage(format!("readings store: {e}")),
    };
    let Some(first) = readings.first() else {
        eprintln!(
            "error: {}: no readings of sensor `{sensor}` (give its id or BLE address; `rover readings` lists them)",
            store.path().display()
        );
        return Outcome::Invalid;
    };
    // One unit per axis: readings in another unit are left out, and said so.
    let (quantity, unit) = (first.quantity.clone(), first.unit.clone());
    let mut points = Vec::new();
    let mut other = 0;
    for r in &readings {
        let rms = r.rms();
        if r.unit != unit || r.quantity != quantity || !rms.is_finite() {
            other += 1;
            continue;
        }
        match time::parse(&r.time_utc) {
            Ok(ms) => points.push((ms, rms)),
            Err(_) => other += 1,
        }
    }
    if other > 0 {
        eprintln!(
            "note: {other} reading(s) of `{sensor}` in another unit or without values are not plotted"
        );
    }
    let title = format!("{sensor}: the RMS of each reading");
    match draw(&points, &title, &format!("{quantity} ({unit}), RMS")) {
        Ok(bytes) => match crate::files::write_atomically(png, &bytes) {
            Ok(()) => {
                println!("{}: {} readings of {sensor}", png.display(), points.len());
                Outcome::Ok
            }
            Err(e) => {
                super::exec::usage(format!("{}: {}", png.display(), crate::yaml::io_reason(&e)))
            }
        },
        Err(e) => super::exec::usage(format!("cannot draw the plot: {e}")),
    }
}

/// The trend as PNG bytes: `points` are (ms since the epoch, value).
pub(crate) fn draw(points: &[(i64, f64)], title: &str, y_desc: &str) -> Result<Vec<u8>, String> {
    use plotters::prelude::*;
    // Registering again replaces the same font; an error means the shipped one is broken.
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| "the built-in font does not load".to_string())?;
    let (w, h) = PLOT_SIZE_PX;
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    let (t0, t1) = points
        .iter()
        .fold((i64::MAX, i64::MIN), |(a, b), &(t, _)| (a.min(t), b.max(t)));
    // A single reading (or all at one instant) gets a minute either side.
    let (t0, t1) = if t1 - t0 < 1000 {
        (t0 - 60_000, t1 + 60_000)
    } else {
        (t0, t1)
    };
    let pad_t = (t1 - t0) / 20;
    let (v0, v1) = points
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &(_, v)| (a.min(v), b.max(v)));
    let pad_v = ((v1 - v0) * 0.1).max(v1.abs() * 0.05).max(1e-9);
    let span_ms = t1 - t0;
    let date = time::format_ms(t0)[..10].to_string();
    let x_desc = if span_ms < 86_400_000 {
        format!("time (UTC, from {date})")
    } else {
        "time (UTC)".to_string()
    };
    let label = move |ms: &i64| {
        let s = time::format_ms(*ms);
        if span_ms < 86_400_000 {
            s[11..19].to_string()
        } else {
            format!("{} {}", &s[5..10], &s[11..16])
        }
    };
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| e.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (t0 - pad_t)..(t1 + pad_t),
                (v0 - pad_v).max(0.0_f64.min(v0))..(v1 + pad_v),
            )
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .x_labels(6)
            .x_label_formatter(&label)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(|x| e(&x))?;
        let blue = RGBColor(30, 90, 200);
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                blue.stroke_width(2),
            ))
            .map_err(|x| e(&x))?;
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 4, blue.filled())))
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    let out = crate::cmd::picture::rgb_png(&rgb, w, h)?;
    Ok(out)
}
