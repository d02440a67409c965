//! `rover lidar decode FILE [--csv]`: the SCIP 2.0 replies in a raw
//! URG-04LX capture (GD/GS/MD/MS, one after another), as a summary or as
//! CSV rows `index,step,angle_rad,range_mm`, CRLF-ended (index counts
//! within a scan; ranges as sent, error codes below 20 mm included).

use crate::exit::Outcome;
use crate::hw::scip::codec::{self, Response};
use crate::hw::scip::error::{ScipError, status_meaning};
use crate::hw::scip::scan::{self, UrgScan};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// Captures bigger than this are refused rather than read into memory.
const MAX_CAPTURE_BYTES: u64 = 64 << 20;

/// One reply of the capture, where it starts, and its scan if it has one.
struct Entry {
    offset: usize,
    response: Response,
    scan: Option<UrgScan>,
}

pub fn decode(path: &Path, csv: bool) -> Outcome {
    let bytes = match read(path) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {}: {e}", path.display());
            return Outcome::IoError;
        }
    };
    let entries = match parse_capture(&bytes) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: {}: {e}", path.display());
            return Outcome::Invalid;
        }
    };
    let text = if csv {
        to_csv(&entries)
    } else {
        summary(path, &entries)
    };
    // A closed pipe (`| head`) is not an error worth a message.
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
    Outcome::Ok
}

fn read(path: &Path) -> std::io::Result<Vec<u8>> {
    let len = std::fs::metadata(path)?.len();
    if len > MAX_CAPTURE_BYTES {
        return Err(std::io::Error::other(format!(
            "{len} bytes; the limit is {MAX_CAPTURE_BYTES}"
        )));
    }
    std::fs::read(path)
}

/// Every reply in `bytes`; errors name the byte offset and line in the file.
fn parse_capture(bytes: &[u8]) -> Result<Vec<Entry>, ScipError> {
    let mut entries = Vec::new();
    let (mut offset, mut line) = (0, 0);
    while bytes[offset..].iter().any(|&b| b != b'\n' && b != b'\r') {
        let rest = &bytes[offset..];
        let shift = |e: ScipError| e.shifted(offset, line);
        let response = codec::parse_response(rest).map_err(shift)?;
        let scan = if scan::ScanCommand::from_echo(&response.echo).is_some() && response.status_ok()
        {
            scan::decode_scan(&response).map_err(shift)?
        } else {
            None
        };
        let len = response.len;
        let lines = response.line_count;
        entries.push(Entry {
            offset,
            response,
            scan,
        });
        offset += len;
        line += lines;
    }
    if entries.is_empty() {
        return Err(ScipError::Truncated {
            line: 1,
            offset: 0,
            what: "no SCIP reply in the file",
        });
    }
    Ok(entries)
}

fn to_csv(entries: &[Entry]) -> String {
    // CRLF, as RFC 4180 and Python's csv module (which wrote the
    // reference decodes) end rows.
    let mut out = String::from("index,step,angle_rad,range_mm\r\n");
    for scan in entries.iter().filter_map(|e| e.scan.as_ref()) {
        for (i, range) in scan.ranges_mm.iter().enumerate() {
            let _ = write!(
                out,
                "{i},{},{:.6},{range}\r\n",
                scan.step(i),
                scan.angle_rad(i)
            );
        }
    }
    out
}

fn summary(path: &Path, entries: &[Entry]) -> String {
    let scans = entries.iter().filter(|e| e.scan.is_some()).count();
    let mut out = format!(
        "{}: {} repl{}, {scans} scan{}\n",
        path.display(),
        entries.len(),
        if entries.len() == 1 { "y" } else { "ies" },
        if scans == 1 { "" } else { "s" }
    );
    for e in entries {
        let r = &e.response;
        let echo = r.echo_str();
        let status = r.status_str();
        let _ = write!(
            out,
            "byte {}: {echo}  status {status} ({})",
            e.offset,
            status_meaning(&echo, &status)
        );
        match &e.scan {
            Some(s) => {
                let valid: Vec<u32> = s.valid_ranges_mm().collect();
                let _ = write!(
                    out,
                    "\n  timestamp {} ms, steps {}..={} in clusters of {}, {} readings, {} valid",
                    s.timestamp_ms,
                    s.first_step,
                    s.last_step,
                    s.cluster,
                    s.ranges_mm.len(),
                    valid.len()
                );
                if let (Some(min), Some(max)) = (valid.iter().min(), valid.iter().max()) {
                    let _ = write!(out, ", range {min}..={max} mm");
                }
            }
            None if !r.lines.is_empty() => {
                let _ = write!(out, ", {} data lines", r.lines.len());
            }
            None => {}
        }
        out.push('\n');
    }
    out
}

/// `rover lidar scan PORT [--count N] [--png OUT]`: for technicians, a
/// URG-04LX's identity and a few scans, through the driver `exec` uses.
/// `PORT` is a serial port, or `HOST:PORT` with `tcp`.
pub fn scan_cmd(port: &str, tcp: bool, count: u32, png: Option<&Path>) -> Outcome {
    let address = match crate::hw::port::parse_address(port, tcp, 19_200) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            return Outcome::IoError;
        }
    };
    let (mut urg, info) = match crate::hw::robot::start_lidar(&address) {
        Ok(u) => u,
        Err(e) => {
            eprintln!("error: {e}");
            return Outcome::IoError;
        }
    };
    println!(
        "{} {} (serial {}, firmware {}), {}: steps {}..{} of {}, front {}, {}..{} mm",
        info.vendor,
        info.product,
        info.serial,
        info.firmware,
        info.protocol,
        info.amin,
        info.amax,
        info.ares,
        info.afrt,
        info.dmin_mm,
        info.dmax_mm
    );
    let mut last = None;
    for i in 0..count.max(1) {
        match urg.next_scan() {
            Ok(s) => {
                let valid: Vec<(usize, u32)> = s
                    .ranges_mm
                    .iter()
                    .enumerate()
                    .filter(|&(_, &r)| r >= scan::DMIN_MM)
                    .map(|(j, &r)| (j, r))
                    .collect();
                let nearest = valid.iter().min_by_key(|&&(_, r)| r);
                let near = nearest.map_or(String::from("no return"), |&(j, r)| {
                    format!(
                        "nearest {:.3} m at {:+.1}°",
                        f64::from(r) / 1000.0,
                        s.angle_rad(j).to_degrees()
                    )
                });
                println!(
                    "scan {}: t {} ms, {} of {} beams returned, {near}",
                    i + 1,
                    s.timestamp_ms,
                    valid.len(),
                    s.ranges_mm.len()
                );
                last = Some(s);
            }
            Err(e) => {
                eprintln!("error: {address}: {e}");
                return Outcome::IoError;
            }
        }
    }
    let stats = urg.stats();
    println!(
        "link: {} scans, {} checksum errors, {} bad statuses, {} timeouts, {} garbage bytes",
        stats.scans, stats.checksum_errors, stats.bad_status, stats.timeouts, stats.garbage_bytes
    );
    let _ = urg.stop();
    let _ = urg.laser_off();
    if let (Some(out), Some(s)) = (png, last) {
        let bytes = scan_png(&s);
        if let Err(e) = crate::files::write_atomically(out, &bytes) {
            eprintln!("error: {}: {e}", out.display());
            return Outcome::IoError;
        }
        println!("wrote {}", out.display());
    }
    Outcome::Ok
}

/// A top-down picture of one scan: the sensor at the centre looking up,
/// 1 m rings, returns as dots; 4.5 m to each edge.
fn scan_png(s: &UrgScan) -> Vec<u8> {
    const SIZE: u32 = 600;
    const RANGE_M: f64 = 4.5;
    let mut img = image::RgbImage::from_pixel(SIZE, SIZE, image::Rgb([255, 255, 255]));
    let c = f64::from(SIZE) / 2.0;
    let px_per_m = c / RANGE_M;
    let mut put = |x: f64, y: f64, colour: [u8; 3]| {
        let (u, v) = (c - y * px_per_m, c - x * px_per_m);
        if u >= 0.0 && v >= 0.0 && u < f64::from(SIZE) && v < f64::from(SIZE) {
            img.put_pixel(u as u32, v as u32, image::Rgb(colour));
        }
    };
    for ring in 1..=4 {
        for k in 0..720 {
            let a = f64::from(k) * std::f64::consts::TAU / 720.0;
            let r = f64::from(ring);
            put(r * a.cos(), r * a.sin(), [210, 210, 210]);
        }
    }
    for (j, &r) in s.ranges_mm.iter().enumerate() {
        if r < scan::DMIN_MM {
            continue;
        }
        let (r_m, a) = (f64::from(r) / 1000.0, s.angle_rad(j));
        for (dx, dy) in [(0.0, 0.0), (0.01, 0.0), (0.0, 0.01), (0.01, 0.01)] {
            put(r_m * a.cos() + dx, r_m * a.sin() + dy, [200, 30, 30]);
        }
    }
    for d in -3..=3 {
        put(f64::from(d) * 0.01, 0.0, [0, 0, 0]);
        put(0.0, f64::from(d) * 0.01, [0, 0, 0]);
    }
    let mut out = Vec::new();
    let _ = image::DynamicImage::ImageRgb8(img)
        .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png);
    out
}
