//! The URG-04LX's side of SCIP 2.0, byte for byte, so host code (rover's
//! driver, `hokuyolx`, `urg_node`) can run against the simulator.
//!
//! Its owner drives it and does the I/O: [`UrgEmulator::feed`] with the
//! bytes the host wrote, [`UrgEmulator::on_scan`] at 10 Hz with a fresh
//! scan; both append the sensor's replies to `out`. Time is the caller's
//! `now_ms`; the sensor's 24-bit timer counts from construction or the
//! last RS/RT.
//!
//! What the real sensor does that is kept: the laser starts off (GD/GS
//! answer status 10 until BM), MD/MS switch it on and off again after
//! their last scan, time adjust mode (TM0) turns it off and refuses
//! measuring, a repeated BM answers 02, `SCIP2.0` answers 0E (already in
//! SCIP 2.0), undefined commands 0E. Left out: SCIP 1.1, SS/CR/HS/DB.
//! Added, off by default: `%ST`, for `hokuyolx`
//! ([`UrgEmulator::set_answer_state_command`]).

use super::codec::{self, LF};
use super::scan::{AFRT, AMAX, AMIN, ARES, DMAX_MM, DMIN_MM, ScanRequest};

/// A command line longer than this is refused (the spec's longest command
/// is 15 characters plus `;` and 16 string characters).
const MAX_LINE_BYTES: usize = 64;
/// The error code a step outside AMIN..=AMAX reads: "non-measurable step".
const NOT_MEASURABLE: u32 = 19;
/// The largest value two characters carry (GS/MS).
const TWO_CHAR_MAX: u32 = 4095;
const TIMER_MASK: u32 = 0xFF_FFFF;

/// What VV and PP say about this sensor.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceIdentity {
    pub vendor: String,
    pub product: String,
    pub firmware: String,
    pub serial: String,
}

impl Default for DeviceIdentity {
    /// A URG-04LX-UG01 as it answers VV (the serial of the vendored capture).
    fn default() -> Self {
        DeviceIdentity {
            vendor: "Hokuyo Automatic Co.,Ltd.".into(),
            product: "SOKUIKI Sensor URG-04LX".into(),
            firmware: "3.4.03(17/Dec./2007)".into(),
            serial: "H1620274".into(),
        }
    }
}

/// An MD/MS in progress.
#[derive(Debug, Clone)]
struct Stream {
    request: ScanRequest,
    /// The echo up to the scan count, which data replies replace with the
    /// scans still to come.
    echo_head: Vec<u8>,
    /// `;` and the host's string characters, echoed after the count.
    echo_tail: Vec<u8>,
    /// Scans still to send; `None` = until QT.
    remaining: Option<u32>,
    /// Scans to skip before the next one is sent.
    skip_left: u32,
    /// When the command came (the host's clock, ms): a stream sends scans
    /// taken after it, as the sensor sends the scans that follow the
    /// command. Sent in the same write as the command's reply, the first
    /// scan was lost by a client that reads one reply a `recv` (hokuyolx).
    since_ms: u32,
}

/// The sensor. See the module doc.
#[derive(Debug, Clone)]
pub struct UrgEmulator {
    pub identity: DeviceIdentity,
    line: Vec<u8>,
    line_too_long: bool,
    /// The last byte fed was CR, so an LF right after it ends nothing.
    after_cr: bool,
    timer_zero_ms: u32,
    laser_on: bool,
    time_adjust: bool,
    /// The newest scan, one reading per step AMIN..=AMAX, and its timer.
    last_scan: Vec<u32>,
    last_scan_timer_ms: u32,
    stream: Option<Stream>,
    bad_status: Option<[u8; 2]>,
    answer_state: bool,
}

impl Default for UrgEmulator {
    fn default() -> Self {
        UrgEmulator::new(0)
    }
}

impl UrgEmulator {
    /// A sensor switched on at `now_ms`, laser off, no scan yet (GD before
    /// the first `on_scan` reads error code 0 everywhere).
    pub fn new(now_ms: u32) -> UrgEmulator {
        UrgEmulator {
            identity: DeviceIdentity::default(),
            line: Vec::new(),
            line_too_long: false,
            after_cr: false,
            timer_zero_ms: now_ms,
            laser_on: false,
            time_adjust: false,
            last_scan: vec![0; (AMAX - AMIN + 1) as usize],
            last_scan_timer_ms: 0,
            stream: None,
            bad_status: None,
            answer_state: false,
        }
    }

    /// A fault for tests: GD/GS/MD/MS and streamed scans answer `status`
    /// (e.g. `*b"50"`, hardware trouble) with no data, until `None`.
    pub fn set_bad_status(&mut self, status: Option<[u8; 2]>) {
        self.bad_status = status;
    }

    /// Also answer `%ST` (sensor state), which the URG-04LX does not know
    /// (it answers 0E) but the UST series does, and which the Python
    /// client `hokuyolx` sends before TM0 and BM: "000" standby, "002"
    /// time adjust, "003" laser on, "004" streaming.
    pub fn set_answer_state_command(&mut self, on: bool) {
        self.answer_state = on;
    }

    pub fn laser_on(&self) -> bool {
        self.laser_on
    }

    /// An MD/MS is sending scans.
    pub fn streaming(&self) -> bool {
        self.stream.is_some()
    }

    /// The sensor's 24-bit millisecond timer at `now_ms`.
    pub fn timer_ms(&self, now_ms: u32) -> u32 {
        now_ms.wrapping_sub(self.timer_zero_ms) & TIMER_MASK
    }

    /// Bytes from the host: each complete command line (ended by LF, CR
    /// or CR LF) is answered in `out`; a partial line waits for more.
    pub fn feed(&mut self, bytes: &[u8], now_ms: u32, out: &mut Vec<u8>) {
        for &b in bytes {
            let after_cr = std::mem::replace(&mut self.after_cr, b == b'\r');
            match b {
                LF if after_cr => {}
                LF | b'\r' => {
                    let line = std::mem::take(&mut self.line);
                    let too_long = std::mem::replace(&mut self.line_too_long, false);
                    if too_long {
                        reply_status(out, &line, *b"0G");
                    } else if !line.is_empty() {
                        self.command(&line, now_ms, out);
                    }
                }
                _ if self.line.len() >= MAX_LINE_BYTES => self.line_too_long = true,
                _ => self.line.push(b),
            }
        }
    }

    /// A fresh scan (one reading per step AMIN..=AMAX, mm) taken at
    /// `now_ms`: kept for GD/GS, and sent if an MD/MS is due one.
    pub fn on_scan(&mut self, ranges_mm: &[u32], now_ms: u32, out: &mut Vec<u8>) {
        let n = (AMAX - AMIN + 1) as usize;
        self.last_scan.clear();
        self.last_scan.extend(
            ranges_mm
                .iter()
                .copied()
                .chain(std::iter::repeat(0))
                .take(n),
        );
        self.last_scan_timer_ms = self.timer_ms(now_ms);
        let Some(stream) = self.stream.as_mut() else {
            return;
        };
        // Taken at or before the command (wrapping clock).
        if (now_ms.wrapping_sub(stream.since_ms) as i32) <= 0 {
            return;
        }
        if stream.skip_left > 0 {
            stream.skip_left -= 1;
            return;
        }
        stream.skip_left = stream.request.interval;
        let left = match &mut stream.remaining {
            Some(r) => {
                *r = r.saturating_sub(1);
                *r
            }
            None => 0,
        };
        let mut echo = stream.echo_head.clone();
        echo.extend_from_slice(format!("{:02}", left.min(99)).as_bytes());
        echo.extend_from_slice(&stream.echo_tail);
        let request = stream.request.clone();
        let finished = stream.remaining == Some(0);
        if let Some(bad) = self.bad_status {
            reply_status(out, &echo, bad);
        } else {
            out.extend_from_slice(&echo);
            out.push(LF);
            codec::push_line(out, b"99");
            self.push_scan_data(&request, out);
            out.push(LF);
        }
        if finished {
            // The spec: MD/MS switch the laser off after their last scan.
            self.stream = None;
            self.laser_on = false;
        }
    }

    fn command(&mut self, line: &[u8], now_ms: u32, out: &mut Vec<u8>) {
        let (body, string) = match line.iter().position(|&b| b == b';') {
            Some(i) => (&line[..i], &line[i + 1..]),
            None => (line, &[][..]),
        };
        if string.len() > 16 {
            return reply_status(out, line, *b"0G");
        }
        if !string
            .iter()
            .all(|b| b.is_ascii_alphanumeric() || b" ._+@".contains(b))
        {
            return reply_status(out, line, *b"0H");
        }
        if body == b"SCIP2.0" {
            // Already in SCIP 2.0, where this is not a command.
            return reply_status(out, line, *b"0E");
        }
        let name = body.get(..2).unwrap_or(body);
        let params = body.get(2..).unwrap_or_default();
        let no_params = params.is_empty();
        match name {
            b"VV" | b"PP" | b"II" if !no_params => reply_status(out, line, *b"0D"),
            b"VV" => self.info_reply(out, line, &self.version_lines()),
            b"PP" => self.info_reply(out, line, &parameter_lines()),
            b"II" => {
                let lines = self.status_lines(now_ms);
                self.info_reply(out, line, &lines)
            }
            b"BM" if !no_params => reply_status(out, line, *b"0D"),
            b"BM" if self.time_adjust => reply_status(out, line, *b"01"),
            b"BM" if self.laser_on => reply_status(out, line, *b"02"),
            b"BM" => {
                self.laser_on = true;
                reply_status(out, line, *b"00");
            }
            b"QT" => {
                self.stream = None;
                self.laser_on = false;
                self.time_adjust = false;
                reply_status(out, line, *b"00");
            }
            b"RS" | b"RT" => {
                // RS also resets the motor speed and bit rate, which this
                // sensor does not model; both zero the timer.
                self.stream = None;
                self.laser_on = false;
                self.time_adjust = false;
                self.timer_zero_ms = now_ms;
                reply_status(out, line, *b"00");
            }
            b"TM" => self.time_command(params, line, now_ms, out),
            b"%S" if params == b"T" && self.answer_state => {
                let state: &[u8] = match () {
                    _ if self.time_adjust => b"002",
                    _ if self.stream.is_some() => b"004",
                    _ if self.laser_on => b"003",
                    _ => b"000",
                };
                out.extend_from_slice(line);
                out.push(LF);
                codec::push_line(out, b"00");
                codec::push_line(out, state);
                out.push(LF);
            }
            b"GD" | b"GS" => self.single_scan(body, line, out),
            b"MD" | b"MS" => self.start_stream(body, line, string, now_ms, out),
            _ => reply_status(out, line, *b"0E"),
        }
    }

    fn time_command(&mut self, params: &[u8], line: &[u8], now_ms: u32, out: &mut Vec<u8>) {
        match (params, self.time_adjust) {
            (b"0", true) => reply_status(out, line, *b"02"),
            (b"0", false) => {
                // Adjust mode: laser off, no measuring until TM2.
                self.time_adjust = true;
                self.laser_on = false;
                self.stream = None;
                reply_status(out, line, *b"00");
            }
            (b"1", false) => reply_status(out, line, *b"04"),
            (b"1", true) => {
                out.extend_from_slice(line);
                out.push(LF);
                codec::push_line(out, b"00");
                let mut stamp = Vec::with_capacity(4);
                codec::encode(self.timer_ms(now_ms), 4, &mut stamp);
                codec::push_line(out, &stamp);
                out.push(LF);
            }
            (b"2", false) => reply_status(out, line, *b"03"),
            (b"2", true) => {
                self.time_adjust = false;
                reply_status(out, line, *b"00");
            }
            _ => reply_status(out, line, *b"01"),
        }
    }

    fn single_scan(&mut self, body: &[u8], line: &[u8], out: &mut Vec<u8>) {
        let request = match ScanRequest::parse(body) {
            Ok(r) => r,
            Err(status) => return reply_status(out, line, status),
        };
        if !self.laser_on || self.time_adjust {
            return reply_status(out, line, *b"10");
        }
        if let Some(bad) = self.bad_status {
            return reply_status(out, line, bad);
        }
        out.extend_from_slice(line);
        out.push(LF);
        codec::push_line(out, b"00");
        self.push_scan_data(&request, out);
        out.push(LF);
    }

    fn start_stream(
        &mut self,
        body: &[u8],
        line: &[u8],
        string: &[u8],
        now_ms: u32,
        out: &mut Vec<u8>,
    ) {
        let request = match ScanRequest::parse(body) {
            Ok(r) => r,
            Err(status) => return reply_status(out, line, status),
        };
        if self.time_adjust {
            return reply_status(out, line, *b"10");
        }
        if let Some(bad) = self.bad_status {
            return reply_status(out, line, bad);
        }
        reply_status(out, line, *b"00");
        let mut echo_tail = Vec::new();
        if line.contains(&b';') {
            echo_tail.push(b';');
            echo_tail.extend_from_slice(string);
        }
        self.laser_on = true;
        self.stream = Some(Stream {
            remaining: (request.scans > 0).then_some(request.scans),
            echo_head: body[..13].to_vec(),
            echo_tail,
            skip_left: 0,
            since_ms: now_ms,
            request,
        });
    }

    /// Timestamp line, then the readings of `request` from the last scan
    /// in 64-byte blocks; a cluster reads its smallest distance, error
    /// codes counting only when the whole cluster is errors (the spec).
    fn push_scan_data(&self, request: &ScanRequest, out: &mut Vec<u8>) {
        let mut stamp = Vec::with_capacity(4);
        codec::encode(self.last_scan_timer_ms, 4, &mut stamp);
        codec::push_line(out, &stamp);
        let width = request.command.width();
        let cluster = request.cluster.max(1);
        let reading = |step: u32| -> u32 {
            if (AMIN..=AMAX).contains(&step) {
                self.last_scan[(step - AMIN) as usize]
            } else {
                NOT_MEASURABLE
            }
        };
        let mut data = Vec::with_capacity(request.readings() * width);
        let mut step = request.start_step;
        while step <= request.end_step {
            let last = (step + cluster - 1).min(request.end_step);
            let values = (step..=last).map(reading);
            let distance = values.clone().filter(|&r| r >= DMIN_MM).min();
            let mut value = distance.unwrap_or_else(|| values.min().unwrap_or(0));
            if width == 2 {
                value = value.min(TWO_CHAR_MAX);
            }
            codec::encode(value, width, &mut data);
            step = last + 1;
        }
        codec::push_blocks(out, &data);
    }

    fn info_reply(&self, out: &mut Vec<u8>, line: &[u8], lines: &[(&str, String)]) {
        out.extend_from_slice(line);
        out.push(LF);
        codec::push_line(out, b"00");
        for (key, value) in lines {
            codec::push_info_line(out, key, value);
        }
        out.push(LF);
    }

    fn version_lines(&self) -> Vec<(&'static str, String)> {
        let id = &self.identity;
        vec![
            ("VEND", id.vendor.clone()),
            ("PROD", id.product.clone()),
            ("FIRM", id.firmware.clone()),
            ("PROT", "SCIP 2.0".into()),
            ("SERI", id.serial.clone()),
        ]
    }

    fn status_lines(&self, now_ms: u32) -> Vec<(&'static str, String)> {
        let laser = if self.laser_on { "ON" } else { "OFF" };
        let stat = if self.time_adjust {
            "Time adjust mode"
        } else {
            "Sensor works well."
        };
        vec![
            ("MODL", MODEL.into()),
            ("LASR", laser.into()),
            ("SCSP", "Initial(600[rpm])".into()),
            ("MESM", "Measuring by Normal Mode".into()),
            ("SBPS", "USB only".into()),
            // The URG-04LX gives its timer as 6 hex digits.
            ("TIME", format!("{:06X}", self.timer_ms(now_ms))),
            ("STAT", stat.into()),
        ]
    }
}

const MODEL: &str = "URG-04LX(Hokuyo Automatic Co.,Ltd.)";

fn parameter_lines() -> Vec<(&'static str, String)> {
    vec![
        ("MODL", MODEL.into()),
        ("DMIN", DMIN_MM.to_string()),
        ("DMAX", DMAX_MM.to_string()),
        ("ARES", ARES.to_string()),
        ("AMIN", AMIN.to_string()),
        ("AMAX", AMAX.to_string()),
        ("AFRT", AFRT.to_string()),
        ("SCAN", "600".into()),
    ]
}

/// `echo LF status sum LF LF`: the whole reply of most commands.
fn reply_status(out: &mut Vec<u8>, echo: &[u8], status: [u8; 2]) {
    out.extend_from_slice(echo);
    out.push(LF);
    codec::push_line(out, &status);
    out.push(LF);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hw::scip::codec::parse_response;
    use crate::hw::scip::scan::decode_scan;

    fn scene() -> Vec<u32> {
        (0..682).map(|i| 500 + i * 5).collect()
    }

    fn talk(emu: &mut UrgEmulator, cmd: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        emu.feed(cmd, 0, &mut out);
        out
    }

    #[test]
    fn pp_answers_the_urg_04lx_parameters_with_checksums() {
        let mut emu = UrgEmulator::default();
        let out = talk(&mut emu, b"PP\n");
        assert!(out.starts_with(b"PP\n00P\nMODL:URG-04LX"));
        assert!(out.windows(10).any(|w| w == b"DMIN:20;4\n"));
        let info = parse_response(&out).unwrap().info().unwrap();
        assert_eq!(info[3], ("ARES".to_string(), "1024".to_string()));
        assert_eq!(info.len(), 8);
    }

    #[test]
    fn gd_needs_the_laser_on() {
        let mut emu = UrgEmulator::default();
        assert_eq!(talk(&mut emu, b"GD0044072501\n"), b"GD0044072501\n10Q\n\n");
        assert_eq!(talk(&mut emu, b"BM\r\n"), b"BM\n00P\n\n");
        assert_eq!(talk(&mut emu, b"BM\r"), b"BM\n02R\n\n");
        let mut out = Vec::new();
        emu.on_scan(&scene(), 100, &mut out);
        assert!(out.is_empty(), "no stream, nothing sent");
        let out = talk(&mut emu, b"GD0044072501\n");
        let scan = decode_scan(&parse_response(&out).unwrap())
            .unwrap()
            .unwrap();
        assert_eq!(scan.ranges_mm, scene());
        assert_eq!(scan.timestamp_ms, 100);
    }

    #[test]
    fn clusters_read_their_nearest_distance_not_an_error_code() {
        let mut emu = UrgEmulator::default();
        let mut ranges = scene();
        ranges[0] = 7;
        emu.on_scan(&ranges, 0, &mut Vec::new());
        talk(&mut emu, b"BM\n");
        let out = talk(&mut emu, b"GS0044072503\n");
        let scan = decode_scan(&parse_response(&out).unwrap())
            .unwrap()
            .unwrap();
        assert_eq!(scan.ranges_mm.len(), 228);
        assert_eq!(scan.ranges_mm[0], 505);
        assert_eq!(scan.ranges_mm[1], 515);
    }

    #[test]
    fn md_counts_down_skips_and_stops_with_the_laser_off() {
        let mut emu = UrgEmulator::default();
        let out = talk(&mut emu, b"MD0044072501103;hi\n");
        assert_eq!(out, b"MD0044072501103;hi\n00P\n\n");
        let mut echoes = Vec::new();
        for t in 0..8 {
            let mut out = Vec::new();
            emu.on_scan(&scene(), t * 100, &mut out);
            if !out.is_empty() {
                let r = parse_response(&out).unwrap();
                assert_eq!(&r.status, b"99");
                assert!(decode_scan(&r).unwrap().is_some());
                echoes.push((t, r.echo_str()));
            }
        }
        // The scan taken with the command (t = 0) is not sent.
        let want = [
            (1, "MD0044072501102;hi"),
            (3, "MD0044072501101;hi"),
            (5, "MD0044072501100;hi"),
        ];
        let want: Vec<_> = want.iter().map(|&(t, e)| (t, e.to_string())).collect();
        assert_eq!(echoes, want);
        assert!(!emu.streaming() && !emu.laser_on());
    }

    /// The command's reply and a scan taken in the same moment used to go
    /// out in one write; hokuyolx then lost the first scan.
    #[test]
    fn a_stream_starts_with_the_scan_after_its_command() {
        let mut emu = UrgEmulator::default();
        let mut out = Vec::new();
        emu.feed(b"MD0044072501101\n", 500, &mut out);
        emu.on_scan(&scene(), 500, &mut out);
        assert_eq!(out, b"MD0044072501101\n00P\n\n");
        let mut out = Vec::new();
        emu.on_scan(&scene(), 600, &mut out);
        let r = parse_response(&out).unwrap();
        assert_eq!(
            (&r.status, r.echo_str()),
            (b"99", "MD0044072501100".to_string())
        );
    }

    #[test]
    fn time_adjust_mode_follows_the_spec() {
        let mut emu = UrgEmulator::new(1000);
        assert_eq!(talk(&mut emu, b"TM1\n"), b"TM1\n04T\n\n");
        assert_eq!(talk(&mut emu, b"TM2\n"), b"TM2\n03S\n\n");
        assert_eq!(talk(&mut emu, b"TM0\n"), b"TM0\n00P\n\n");
        assert_eq!(talk(&mut emu, b"TM0\n"), b"TM0\n02R\n\n");
        let mut out = Vec::new();
        emu.feed(b"TM1\n", 1000 + 4660, &mut out);
        let r = parse_response(&out).unwrap();
        let t = crate::hw::scip::codec::decode_timestamp(&r.lines[0]).unwrap();
        assert_eq!(t, 4660);
        assert_eq!(talk(&mut emu, b"TM3\n"), b"TM3\n01Q\n\n");
        assert_eq!(talk(&mut emu, b"TM2\n"), b"TM2\n00P\n\n");
    }

    #[test]
    fn unknown_commands_and_scip2_answer_0e() {
        let mut emu = UrgEmulator::default();
        assert_eq!(talk(&mut emu, b"XX\n"), b"XX\n0Ee\n\n");
        assert_eq!(talk(&mut emu, b"SCIP2.0\n"), b"SCIP2.0\n0Ee\n\n");
        assert_eq!(talk(&mut emu, b"\n\r\n"), b"", "empty lines are ignored");
        let long = [b'V'; 100];
        let mut cmd = long.to_vec();
        cmd.push(LF);
        let out = talk(&mut emu, &cmd);
        assert!(
            out.ends_with(b"\n0Gg\n\n"),
            "{}",
            String::from_utf8_lossy(&out)
        );
    }

    #[test]
    fn st_is_undefined_unless_asked_for_as_hokuyolx_needs_it() {
        let mut emu = UrgEmulator::default();
        assert_eq!(talk(&mut emu, b"%ST\n"), b"%ST\n0Ee\n\n");
        emu.set_answer_state_command(true);
        let out = talk(&mut emu, b"%ST\n");
        let r = parse_response(&out).unwrap();
        assert_eq!(r.lines[0].data().unwrap(), b"000");
        talk(&mut emu, b"BM\n");
        let out = talk(&mut emu, b"%ST\n");
        assert_eq!(
            parse_response(&out).unwrap().lines[0].data().unwrap(),
            b"003"
        );
    }

    #[test]
    fn random_bytes_get_replies_that_parse_never_a_panic() {
        let mut emu = UrgEmulator::default();
        let mut x = 12345u32;
        let mut out = Vec::new();
        for round in 0..2000 {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            // Printable noise and command letters: the sensor echoes what
            // it got, so only printable commands make parseable replies.
            let noise = 0x20 + ((x >> 16) % 95) as u8;
            let b = [noise, b"GDMSBQTV0123\n;"[(x >> 8) as usize % 14]];
            emu.feed(&b, round, &mut out);
            emu.on_scan(&scene(), round, &mut out);
        }
        let mut pos = 0;
        while pos < out.len() {
            let r = parse_response(&out[pos..]).unwrap();
            pos += r.len;
        }
    }

    #[test]
    fn a_bad_status_fault_answers_scans_with_it() {
        let mut emu = UrgEmulator::default();
        talk(&mut emu, b"BM\n");
        emu.set_bad_status(Some(*b"50"));
        let out = talk(&mut emu, b"GD0044072501\n");
        assert_eq!(out, b"GD0044072501\n50U\n\n");
    }
}
