//! The host's side of SCIP 2.0: [`Urg`] asks a URG-04LX for scans over
//! any [`Transport`].
//!
//! Replies are found by their echo: bytes before it (line noise, the tail
//! of a stream a previous session left running) are skipped and counted
//! in [`LinkStats::garbage_bytes`]. A reply with a bad checksum or status
//! is consumed and reported; the link goes on with the next command.

use super::codec::{self, Response};
use super::error::ScipError;
use super::scan::{self, AMAX, AMIN, ARES, UrgScan};
use super::transport::Transport;
use std::io;
use std::time::{Duration, Instant};

/// Counters of what went wrong on the link, and of scans received.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    pub checksum_errors: u64,
    pub bad_status: u64,
    pub timeouts: u64,
    pub garbage_bytes: u64,
    pub scans: u64,
}

/// What VV and PP said at `connect`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct UrgInfo {
    pub vendor: String,
    pub product: String,
    pub firmware: String,
    pub protocol: String,
    pub serial: String,
    pub model: String,
    pub dmin_mm: u32,
    pub dmax_mm: u32,
    pub ares: u32,
    pub amin: u32,
    pub amax: u32,
    pub afrt: u32,
    pub scan_rpm: u32,
    /// II's LASR at connect.
    pub laser_on: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum UrgError {
    #[error("lidar I/O: {0}")]
    Io(#[from] io::Error),
    #[error("no reply to `{command}` within {timeout_ms} ms")]
    Timeout { command: String, timeout_ms: u128 },
    #[error("lidar reply: {0}")]
    Scip(#[from] ScipError),
    #[error("not a URG-04LX: {0}")]
    NotAUrg(String),
    #[error("no MD/MS is running (call start_continuous first)")]
    NotStreaming,
}

/// An MD/MS the driver started.
#[derive(Debug, Clone)]
struct Stream {
    /// Data replies' echo up to the remaining-scans count.
    echo_prefix: Vec<u8>,
}

/// A URG-04LX on the other end of `T`.
pub struct Urg<T: Transport> {
    transport: T,
    rx: Vec<u8>,
    stats: LinkStats,
    /// How long one reply may take.
    pub timeout: Duration,
    info: Option<UrgInfo>,
    stream: Option<Stream>,
    /// The last raw 24-bit timestamp and how often the timer wrapped.
    last_raw_ms: Option<u32>,
    wraps: u32,
}

const TIMER_BITS: u32 = 24;

impl<T: Transport> Urg<T> {
    /// Nothing is sent until [`Urg::connect`].
    pub fn new(transport: T) -> Urg<T> {
        Urg {
            transport,
            rx: Vec::new(),
            stats: LinkStats::default(),
            timeout: Duration::from_millis(1000),
            info: None,
            stream: None,
            last_raw_ms: None,
            wraps: 0,
        }
    }

    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    pub fn info(&self) -> Option<&UrgInfo> {
        self.info.as_ref()
    }

    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    pub fn into_transport(self) -> T {
        self.transport
    }

    /// Stop whatever the sensor was doing (QT, tried three times: a stream
    /// left running may bury the first answer), then read VV, PP and II
    /// and check that this is a URG-04LX.
    pub fn connect(&mut self) -> Result<&UrgInfo, UrgError> {
        self.stream = None;
        let mut last = None;
        for _ in 0..3 {
            match self.request(b"QT", &[b"00"]) {
                Ok(_) => {
                    last = None;
                    break;
                }
                Err(e) => last = Some(e),
            }
        }
        if let Some(e) = last {
            return Err(e);
        }
        let vv = self.request(b"VV", &[b"00"])?.info()?;
        let pp = self.request(b"PP", &[b"00"])?.info()?;
        let ii = self.request(b"II", &[b"00"])?.info()?;
        let get = |list: &[(String, String)], key: &str| {
            list.iter()
                .find(|(k, _)| k == key)
                .map(|(_, v)| v.clone())
                .unwrap_or_default()
        };
        let num = |key: &str| get(&pp, key).trim().parse::<u32>().unwrap_or(0);
        let info = UrgInfo {
            vendor: get(&vv, "VEND"),
            product: get(&vv, "PROD"),
            firmware: get(&vv, "FIRM"),
            protocol: get(&vv, "PROT"),
            serial: get(&vv, "SERI"),
            model: get(&pp, "MODL"),
            dmin_mm: num("DMIN"),
            dmax_mm: num("DMAX"),
            ares: num("ARES"),
            amin: num("AMIN"),
            amax: num("AMAX"),
            afrt: num("AFRT"),
            scan_rpm: num("SCAN"),
            laser_on: get(&ii, "LASR").starts_with("ON"),
        };
        if !info.product.contains("URG-04LX") {
            return Err(UrgError::NotAUrg(format!(
                "VV says PROD:{} (vendor {:?})",
                info.product, info.vendor
            )));
        }
        if (info.ares, info.amin, info.amax) != (ARES, AMIN, AMAX) {
            return Err(UrgError::NotAUrg(format!(
                "PP says ARES {}, AMIN {}, AMAX {}; a URG-04LX has {ARES}, {AMIN}, {AMAX}",
                info.ares, info.amin, info.amax
            )));
        }
        Ok(self.info.insert(info))
    }

    /// BM; a laser already on (status 02) is fine.
    pub fn laser_on(&mut self) -> Result<(), UrgError> {
        self.request(b"BM", &[b"00", b"02"]).map(drop)
    }

    /// QT: laser off, and any MD/MS stopped.
    pub fn laser_off(&mut self) -> Result<(), UrgError> {
        self.stop()
    }

    /// The newest scan, steps AMIN..=AMAX: GS (2 characters, ranges capped
    /// at 4095 mm) or GD (3). The laser must be on.
    pub fn single_scan(&mut self, two_char: bool) -> Result<UrgScan, UrgError> {
        let cmd = format!("G{}{AMIN:04}{AMAX:04}01", if two_char { 'S' } else { 'D' });
        let reply = self.request(cmd.as_bytes(), &[b"00"])?;
        self.scan_from(&reply)
    }

    /// MS/MD until [`Urg::stop`] (scan count 0); read with [`Urg::next_scan`].
    pub fn start_continuous(&mut self, two_char: bool) -> Result<(), UrgError> {
        let cmd = format!(
            "M{}{AMIN:04}{AMAX:04}01000",
            if two_char { 'S' } else { 'D' }
        );
        self.request(cmd.as_bytes(), &[b"00"])?;
        self.stream = Some(Stream {
            echo_prefix: cmd.as_bytes()[..13].to_vec(),
        });
        Ok(())
    }

    /// The next scan of the running MD/MS.
    pub fn next_scan(&mut self) -> Result<UrgScan, UrgError> {
        let prefix = match &self.stream {
            Some(s) => s.echo_prefix.clone(),
            None => return Err(UrgError::NotStreaming),
        };
        let reply = self.read_reply(&prefix)?;
        if &reply.status != b"99" {
            self.stats.bad_status += 1;
            return Err(ScipError::Status {
                command: reply.echo_str(),
                code: reply.status_str(),
            }
            .into());
        }
        self.scan_from(&reply)
    }

    /// QT. Scans still on their way are skipped up to QT's echo.
    pub fn stop(&mut self) -> Result<(), UrgError> {
        self.stream = None;
        self.request(b"QT", &[b"00"]).map(drop)
    }

    /// The sensor's 24-bit timer, ms, by TM0 / TM1 / TM2 (which leave the
    /// laser off, as time adjust mode does).
    pub fn sensor_time_ms(&mut self) -> Result<u32, UrgError> {
        self.stream = None;
        self.request(b"TM0", &[b"00", b"02"])?;
        let reply = self.request(b"TM1", &[b"00"]);
        let time = reply.and_then(|r| match r.lines.first() {
            Some(line) => Ok(codec::decode_timestamp(line)?),
            None => Err(ScipError::Malformed {
                line: 3,
                offset: 0,
                what: "TM1's reply has no time line".into(),
            }
            .into()),
        });
        self.request(b"TM2", &[b"00", b"03"])?;
        time
    }

    fn scan_from(&mut self, reply: &Response) -> Result<UrgScan, UrgError> {
        let mut scan = match scan::decode_scan(reply) {
            Ok(Some(s)) => s,
            Ok(None) => {
                return Err(ScipError::Malformed {
                    line: 2,
                    offset: 0,
                    what: "an MD/MS acknowledgement where a scan was due".into(),
                }
                .into());
            }
            Err(e) => return Err(self.count(e).into()),
        };
        scan.timestamp_ms = self.unwrap_timer(scan.timestamp_ms);
        self.stats.scans += 1;
        Ok(scan)
    }

    /// The 24-bit timer as a count that goes on past 2²⁴ ms (4.7 h).
    fn unwrap_timer(&mut self, raw_ms: u32) -> u32 {
        let went_back = self
            .last_raw_ms
            .is_some_and(|last| raw_ms < last && last - raw_ms > 1 << (TIMER_BITS - 1));
        if went_back {
            self.wraps += 1;
        }
        self.last_raw_ms = Some(raw_ms);
        raw_ms.wrapping_add(self.wraps << TIMER_BITS)
    }

    fn count(&mut self, e: ScipError) -> ScipError {
        match &e {
            ScipError::Checksum { .. } => self.stats.checksum_errors += 1,
            ScipError::Status { .. } => self.stats.bad_status += 1,
            _ => {}
        }
        e
    }

    /// Send `cmd` LF, read the reply with its exact echo, and accept it
    /// only with one of the `ok` statuses.
    fn request(&mut self, cmd: &[u8], ok: &[&[u8; 2]]) -> Result<Response, UrgError> {
        let mut line = cmd.to_vec();
        line.push(codec::LF);
        self.transport.write_all(&line)?;
        let reply = self.read_reply(cmd)?;
        reply.check_echo(cmd)?;
        if !ok.contains(&&reply.status) {
            let e = ScipError::Status {
                command: reply.echo_str(),
                code: reply.status_str(),
            };
            return Err(self.count(e).into());
        }
        Ok(reply)
    }

    /// The next whole reply whose echo starts with `prefix`.
    fn read_reply(&mut self, prefix: &[u8]) -> Result<Response, UrgError> {
        let started = Instant::now();
        let mut buf = [0u8; 1024];
        loop {
            if let Some(reply) = self.take_reply(prefix) {
                return reply.map_err(|e| self.count(e).into());
            }
            let n = self.transport.read_some(&mut buf, self.timeout)?;
            if n == 0 || started.elapsed() > self.timeout {
                // What is buffered is a reply cut short: drop it, or its
                // echo would be taken for the next reply's.
                self.stats.timeouts += 1;
                self.stats.garbage_bytes += self.rx.len() as u64;
                self.rx.clear();
                return Err(UrgError::Timeout {
                    command: String::from_utf8_lossy(prefix).into_owned(),
                    timeout_ms: self.timeout.as_millis(),
                });
            }
            self.rx.extend_from_slice(&buf[..n]);
        }
    }

    /// Skip to the reply whose echo starts with `prefix`; `None` until a
    /// whole reply is in.
    fn take_reply(&mut self, prefix: &[u8]) -> Option<Result<Response, ScipError>> {
        let first = (0..self.rx.len()).find_map(|i| match echo_at(&self.rx, i, prefix) {
            Some(false) => None,
            Some(true) => Some((i, true)),
            None => Some((i, false)),
        });
        let Some((start, confirmed)) = first else {
            self.skip(self.rx.len());
            return None;
        };
        self.skip(start);
        if !confirmed || self.rx.len() < prefix.len() {
            return None;
        }
        let len = codec::complete_len(&self.rx)?;
        let bytes: Vec<u8> = self.rx.drain(..len).collect();
        Some(codec::parse_response(&bytes))
    }

    fn skip(&mut self, n: usize) {
        self.stats.garbage_bytes += n as u64;
        self.rx.drain(..n);
    }
}

/// Whether the reply `prefix` names begins at `rx[i]`: `None` while too
/// few bytes are in to tell. At a line start (or after a byte no reply
/// holds) the echo is enough; in mid-line — noise with no LF before the
/// reply — the echo must be followed by a status line with a good sum.
fn echo_at(rx: &[u8], i: usize, prefix: &[u8]) -> Option<bool> {
    let rest = &rx[i..];
    if !starts_like(rest, prefix) {
        return Some(false);
    }
    if i == 0 || !(0x20..=0x7E).contains(&rx[i - 1]) {
        return Some(true);
    }
    let lf = rest.iter().position(|&b| b == codec::LF)?;
    let status = rest.get(lf + 1..lf + 5)?;
    Some(status[3] == codec::LF && status[2] == codec::checksum(&status[..2]))
}

/// `bytes` starts with `prefix`, or is a beginning of it.
fn starts_like(bytes: &[u8], prefix: &[u8]) -> bool {
    let n = bytes.len().min(prefix.len());
    bytes[..n] == prefix[..n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hw::scip::emulator::UrgEmulator;
    use crate::hw::scip::transport::Loopback;

    fn urg() -> Urg<Loopback> {
        let scene: Vec<u32> = (0..682).map(|i| 300 + i * 7).collect();
        Urg::new(Loopback::new(UrgEmulator::new(0), scene))
    }

    #[test]
    fn connect_reads_vv_pp_ii() {
        let mut u = urg();
        let info = u.connect().unwrap().clone();
        assert_eq!(info.product, "SOKUIKI Sensor URG-04LX");
        assert_eq!(info.protocol, "SCIP 2.0");
        assert_eq!(
            (info.ares, info.amin, info.amax, info.afrt),
            (1024, 44, 725, 384)
        );
        assert_eq!((info.dmin_mm, info.dmax_mm, info.scan_rpm), (20, 5600, 600));
        assert!(!info.laser_on);
        assert_eq!(u.stats(), LinkStats::default());
    }

    #[test]
    fn a_sensor_that_is_not_a_urg_is_refused_with_what_it_said() {
        let mut emu = UrgEmulator::new(0);
        emu.identity.product = "SOKUIKI Sensor UTM-30LX".into();
        let mut u = Urg::new(Loopback::new(emu, vec![1000; 682]));
        let e = u.connect().unwrap_err();
        assert!(matches!(e, UrgError::NotAUrg(_)), "{e}");
        assert!(e.to_string().contains("UTM-30LX"), "{e}");
    }

    #[test]
    fn gd_and_gs_after_bm() {
        let mut u = urg();
        u.connect().unwrap();
        let e = u.single_scan(false).unwrap_err();
        assert!(e.to_string().contains("status 10"), "{e}");
        u.laser_on().unwrap();
        u.laser_on().unwrap();
        let gd = u.single_scan(false).unwrap();
        assert_eq!(gd.ranges_mm.len(), 682);
        assert_eq!(gd.ranges_mm[681], 300 + 681 * 7);
        let gs = u.single_scan(true).unwrap();
        assert_eq!(gs.ranges_mm[681], 4095, "2 characters cap at 4095 mm");
        let s = u.stats();
        assert_eq!((s.scans, s.bad_status), (2, 1));
    }

    #[test]
    fn md_and_ms_stream_until_stopped() {
        for two_char in [false, true] {
            let mut u = urg();
            u.connect().unwrap();
            u.start_continuous(two_char).unwrap();
            let a = u.next_scan().unwrap();
            let b = u.next_scan().unwrap();
            assert_eq!(b.timestamp_ms - a.timestamp_ms, 100);
            assert_eq!(a.ranges_mm[0], 300);
            u.stop().unwrap();
            assert!(!u.transport_mut().emulator.streaming());
            assert!(matches!(u.next_scan(), Err(UrgError::NotStreaming)));
            assert_eq!(u.stats().scans, 2);
        }
    }

    #[test]
    fn tm_reads_the_sensor_timer() {
        let mut u = urg();
        u.connect().unwrap();
        u.transport_mut().now_ms = 12_345;
        assert_eq!(u.sensor_time_ms().unwrap(), 12_345);
    }

    #[test]
    fn garbage_before_a_reply_is_skipped_and_counted() {
        let mut u = urg();
        u.transport_mut().inject(b"\x00\xffnoise\nGD00\n\x13");
        u.connect().unwrap();
        u.laser_on().unwrap();
        u.transport_mut().inject(b"junk");
        u.single_scan(false).unwrap();
        assert_eq!(u.stats().garbage_bytes, 18);
    }

    #[test]
    fn a_bad_status_is_reported_and_counted() {
        let mut u = urg();
        u.connect().unwrap();
        u.start_continuous(false).unwrap();
        u.next_scan().unwrap();
        u.transport_mut().emulator.set_bad_status(Some(*b"50"));
        let e = u.next_scan().unwrap_err();
        assert!(e.to_string().contains("hardware trouble"), "{e}");
        u.transport_mut().emulator.set_bad_status(None);
        u.next_scan().unwrap();
        assert_eq!(u.stats().bad_status, 1);
    }

    #[test]
    fn a_flipped_byte_is_a_checksum_error_and_the_link_recovers() {
        let mut u = urg();
        u.connect().unwrap();
        u.laser_on().unwrap();
        let mut first = true;
        u.transport_mut()
            .set_tamper(Some(Box::new(move |b: &mut Vec<u8>| {
                if std::mem::take(&mut first) {
                    b[40] ^= 0x01;
                }
            })));
        let e = u.single_scan(false).unwrap_err();
        assert!(
            matches!(e, UrgError::Scip(ScipError::Checksum { line: 4, .. })),
            "{e}"
        );
        u.single_scan(false).unwrap();
        assert_eq!(u.stats().checksum_errors, 1);
    }

    #[test]
    fn a_truncated_reply_is_a_timeout_and_the_link_recovers() {
        let mut u = urg();
        u.connect().unwrap();
        u.laser_on().unwrap();
        let mut first = true;
        u.transport_mut()
            .set_tamper(Some(Box::new(move |b: &mut Vec<u8>| {
                if std::mem::take(&mut first) {
                    b.truncate(100);
                }
            })));
        let e = u.single_scan(false).unwrap_err();
        assert!(matches!(e, UrgError::Timeout { .. }), "{e}");
        u.single_scan(false).unwrap();
        let s = u.stats();
        assert_eq!((s.timeouts, s.garbage_bytes, s.scans), (1, 100, 1));
    }

    #[test]
    fn connect_stops_a_stream_left_running() {
        let mut u = urg();
        u.connect().unwrap();
        u.start_continuous(false).unwrap();
        u.next_scan().unwrap();
        // A new session on the same sensor: stream bytes are on the wire.
        let mut lb = u.into_transport();
        let mut out = Vec::new();
        lb.emulator.on_scan(&[1000; 682], 5000, &mut out);
        lb.inject(&out[..500]);
        let mut u = Urg::new(lb);
        u.connect().unwrap();
        assert!(!u.transport_mut().emulator.streaming());
        assert_eq!(u.stats().garbage_bytes, 500);
        assert_eq!(u.stats().timeouts, 0);
    }

    #[test]
    fn timestamps_unwrap_past_24_bits() {
        let mut u = urg();
        assert_eq!(u.unwrap_timer(16_777_000), 16_777_000);
        assert_eq!(u.unwrap_timer(100), 16_777_316);
    }
}
