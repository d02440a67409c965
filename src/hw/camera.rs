//! Camera links, each a [`FrameSource`] behind one [`CameraFeed`]:
//! - the real camera over V4L2 ([`super::v4l2`]): a RealSense D435's
//!   colour and depth nodes, or any UVC webcam for colour alone;
//! - the simulator's camera over TCP (`rover sim-device --camera-tcp`), so
//!   that missions that look for sensors run through the serial drivers
//!   in the loop too.
//!
//! The simulator's link, request and reply (all little-endian):
//! - the host writes `F` (one byte): "the newest frame";
//! - the device answers `RGBD`, `width: u32`, `height: u32`, `age_s: f64`
//!   (how long ago it was taken), then `width·height·3` RGB bytes and
//!   `width·height` depths (`f32`, metres, 0 = none); `width` 0 means no
//!   new frame since the last request.

use crate::robot::CameraFrame;
use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const MAGIC: &[u8; 4] = b"RGBD";
/// Far above the D435's 1280×720: anything bigger is a broken stream.
const MAX_PIXELS: usize = 4096 * 4096;

/// The reply to one request, for the device's side.
pub fn encode_frame(frame: Option<&CameraFrame>, age_s: f64, out: &mut Vec<u8>) {
    out.extend_from_slice(MAGIC);
    let (w, h) = frame.map_or((0, 0), |f| (f.width as u32, f.height as u32));
    out.extend_from_slice(&w.to_le_bytes());
    out.extend_from_slice(&h.to_le_bytes());
    out.extend_from_slice(&age_s.to_le_bytes());
    if let Some(f) = frame {
        out.extend_from_slice(&f.rgb);
        for d in &f.depth_m {
            out.extend_from_slice(&d.to_le_bytes());
        }
    }
}

/// The host's side of the simulator's camera link.
pub struct SimCameraLink {
    stream: TcpStream,
    name: String,
}

impl SimCameraLink {
    pub fn connect(host: &str, port: u16) -> io::Result<SimCameraLink> {
        let name = format!("{host}:{port}");
        let stream = TcpStream::connect((host, port))
            .map_err(|e| io::Error::new(e.kind(), format!("camera at {name}: {e}")))?;
        stream.set_nodelay(true)?;
        stream.set_read_timeout(Some(Duration::from_secs(2)))?;
        let mut link = SimCameraLink { stream, name };
        // A first request proves it is a camera link.
        link.request()?;
        Ok(link)
    }

    /// The newest frame and how old it is, or `None` if none is new.
    pub fn request(&mut self) -> io::Result<Option<(CameraFrame, f64)>> {
        self.stream.write_all(b"F")?;
        let mut head = [0u8; 20];
        self.stream.read_exact(&mut head)?;
        if &head[..4] != MAGIC {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("camera at {}: not a rover camera link", self.name),
            ));
        }
        let w = u32::from_le_bytes([head[4], head[5], head[6], head[7]]) as usize;
        let h = u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as usize;
        let mut age = [0u8; 8];
        age.copy_from_slice(&head[12..20]);
        let age_s = f64::from_le_bytes(age);
        if w == 0 || h == 0 {
            return Ok(None);
        }
        if w.saturating_mul(h) > MAX_PIXELS {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("camera at {}: a {w}×{h} frame is not plausible", self.name),
            ));
        }
        let mut rgb = vec![0u8; w * h * 3];
        self.stream.read_exact(&mut rgb)?;
        let mut raw = vec![0u8; w * h * 4];
        self.stream.read_exact(&mut raw)?;
        let depth_m = raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        Ok(Some((
            CameraFrame {
                stamp_s: 0.0,
                width: w,
                height: h,
                rgb,
                depth_m,
            },
            age_s,
        )))
    }
}

/// Where frames come from.
pub trait FrameSource {
    fn name(&self) -> &str;
    /// The newest frame and how long ago it was taken, or `None` if none
    /// is new since the last call.
    fn grab(&mut self) -> io::Result<Option<(CameraFrame, f64)>>;
}

impl FrameSource for SimCameraLink {
    fn name(&self) -> &str {
        &self.name
    }

    fn grab(&mut self) -> io::Result<Option<(CameraFrame, f64)>> {
        self.request()
    }
}

/// Opens a camera, again after it was lost.
pub type OpenCamera = Box<dyn Fn() -> io::Result<Box<dyn FrameSource>> + Send>;

/// The newest frame, fetched on a thread of its own at the camera's rate,
/// so that the control loop never waits for a render or a transfer. The
/// source lives on that thread (a V4L2 stream's mapped buffers are not
/// `Send`); a camera that fails is reopened every second.
pub struct CameraFeed {
    newest: Arc<Mutex<Feed>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    pub name: String,
}

#[derive(Default)]
struct Feed {
    frame: Option<CameraFrame>,
    frames: u64,
    error: Option<String>,
}

impl CameraFeed {
    /// Opens the camera on the feed's thread; an error there is this
    /// call's. Frames are stamped on the clock that started at `start`.
    pub fn start(open: OpenCamera, rate_hz: f64, start: Instant) -> io::Result<CameraFeed> {
        let newest = Arc::new(Mutex::new(Feed::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let period = Duration::from_secs_f64(1.0 / rate_hz.max(0.1));
        let (opened_tx, opened_rx) = std::sync::mpsc::channel();
        let thread = {
            let (newest, stop) = (Arc::clone(&newest), Arc::clone(&stop));
            std::thread::spawn(move || {
                let mut source = match open() {
                    Ok(s) => {
                        let _ = opened_tx.send(Ok(s.name().to_string()));
                        Some(s)
                    }
                    Err(e) => {
                        let _ = opened_tx.send(Err(e));
                        return;
                    }
                };
                while !stop.load(Ordering::SeqCst) {
                    let asked = Instant::now();
                    let Some(link) = source.as_mut() else {
                        match open() {
                            Ok(s) => source = Some(s),
                            Err(e) => {
                                lock(&newest).error = Some(e.to_string());
                                sleep_unless(&stop, Duration::from_secs(1));
                            }
                        }
                        continue;
                    };
                    match link.grab() {
                        Ok(Some((mut frame, age_s))) => {
                            frame.stamp_s = asked.duration_since(start).as_secs_f64() - age_s;
                            let mut feed = lock(&newest);
                            feed.frame = Some(frame);
                            feed.frames += 1;
                            feed.error = None;
                        }
                        Ok(None) => {}
                        Err(e) => {
                            lock(&newest).error = Some(e.to_string());
                            // A camera that went away: open it again, slowly.
                            source = None;
                            sleep_unless(&stop, Duration::from_secs(1));
                            continue;
                        }
                    }
                    std::thread::sleep(period.saturating_sub(asked.elapsed()));
                }
            })
        };
        let name = match opened_rx.recv() {
            Ok(Ok(name)) => name,
            Ok(Err(e)) => {
                let _ = thread.join();
                return Err(e);
            }
            Err(_) => {
                let _ = thread.join();
                return Err(io::Error::other(
                    "the camera's thread ended before it opened",
                ));
            }
        };
        Ok(CameraFeed {
            newest,
            stop,
            thread: Some(thread),
            name,
        })
    }

    /// The newest frame, once.
    pub fn take(&self) -> Option<CameraFrame> {
        self.newest
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .frame
            .take()
    }

    pub fn frames(&self) -> u64 {
        self.newest.lock().map(|f| f.frames).unwrap_or(0)
    }

    pub fn error(&self) -> Option<String> {
        self.newest.lock().ok().and_then(|f| f.error.clone())
    }
}

fn lock(feed: &Mutex<Feed>) -> std::sync::MutexGuard<'_, Feed> {
    feed.lock().unwrap_or_else(|e| e.into_inner())
}

/// Sleeps `d`, waking early when `stop` is set (so that a drop never waits long).
fn sleep_unless(stop: &AtomicBool, d: Duration) {
    let until = Instant::now() + d;
    while !stop.load(Ordering::SeqCst) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
}

impl Drop for CameraFeed {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
