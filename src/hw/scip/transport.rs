//! How the driver reaches a sensor: [`Transport`], and [`Loopback`], an
//! in-memory transport straight into a [`UrgEmulator`], so the driver is
//! tested with no OS port and no wall clock.

use super::emulator::UrgEmulator;
use super::scan::{AMAX, AMIN};
use std::collections::VecDeque;
use std::io;
use std::time::Duration;

/// A byte pipe to the sensor. A serial port or TCP socket implements it by
/// setting its read timeout before each read.
pub trait Transport {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Wait up to `timeout` for bytes; `Ok(0)` means none came in time.
    fn read_some(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
}

/// The URG-04LX scans at 10 Hz.
pub const SCAN_PERIOD_MS: u32 = 100;

/// Alters the sensor's bytes on their way to the host (tests' faults).
pub type Tamper = Box<dyn FnMut(&mut Vec<u8>) + Send>;

/// A [`Transport`] that is an emulated URG-04LX on virtual time: a read
/// that finds nothing waiting lets scan periods pass (each one an
/// `on_scan` of `scene_mm`) until the sensor says something or `timeout`
/// has passed.
pub struct Loopback {
    pub emulator: UrgEmulator,
    /// Virtual time, ms.
    pub now_ms: u32,
    /// What every scan reads, one range per step AMIN..=AMAX.
    pub scene_mm: Vec<u32>,
    pending: VecDeque<u8>,
    tamper: Option<Tamper>,
}

impl Loopback {
    /// The emulator after one scan of `scene_mm` at time 0.
    pub fn new(mut emulator: UrgEmulator, scene_mm: Vec<u32>) -> Loopback {
        emulator.on_scan(&scene_mm, 0, &mut Vec::new());
        Loopback {
            emulator,
            now_ms: 0,
            scene_mm,
            pending: VecDeque::new(),
            tamper: None,
        }
    }

    /// A sensor 2 m from everything.
    pub fn with_flat_scene() -> Loopback {
        Loopback::new(UrgEmulator::new(0), vec![2000; (AMAX - AMIN + 1) as usize])
    }

    /// Bytes the host will read before the sensor's next ones (noise).
    pub fn inject(&mut self, bytes: &[u8]) {
        self.pending.extend(bytes);
    }

    /// Pass each batch of the sensor's bytes through `f` (flip, cut, add).
    pub fn set_tamper(&mut self, f: Option<Tamper>) {
        self.tamper = f;
    }

    fn deliver(&mut self, mut out: Vec<u8>) {
        if out.is_empty() {
            return;
        }
        if let Some(f) = self.tamper.as_mut() {
            f(&mut out);
        }
        self.pending.extend(out);
    }
}

impl Transport for Loopback {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        let mut out = Vec::new();
        self.emulator.feed(bytes, self.now_ms, &mut out);
        self.deliver(out);
        Ok(())
    }

    fn read_some(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let mut waited_ms = 0u128;
        while self.pending.is_empty() && waited_ms < timeout.as_millis() {
            self.now_ms = self.now_ms.wrapping_add(SCAN_PERIOD_MS);
            waited_ms += u128::from(SCAN_PERIOD_MS);
            let mut out = Vec::new();
            let scene = std::mem::take(&mut self.scene_mm);
            self.emulator.on_scan(&scene, self.now_ms, &mut out);
            self.scene_mm = scene;
            self.deliver(out);
        }
        let n = buf.len().min(self.pending.len());
        for (slot, b) in buf.iter_mut().zip(self.pending.drain(..n)) {
            *slot = b;
        }
        Ok(n)
    }
}
