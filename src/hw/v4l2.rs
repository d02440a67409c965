//! The real camera over Video4Linux2: a RealSense D435 shows up as
//! several V4L2 nodes under the kernel's `uvcvideo` driver (colour in YUYV,
//! depth in Z16, infrared, metadata), and any UVC webcam gives colour. This
//! is the path where librealsense cannot be installed (it is not packaged
//! for Debian 12): colour from one node, depth from another, the depth
//! registered into the colour pixels ([`crate::vision::register`]) with the
//! profile's nominal calibration, since V4L2 cannot read the camera's.
//!
//! - Colour: YUYV (BT.601, limited range, as UVC cameras send it), MJPEG,
//!   RGB3 or BGR3, at the profile's `width_px` × `height_px`.
//! - Depth: Z16 at `camera.depth`'s size, in `camera.depth.unit_m`.
//! - Each grab drains the driver's queue and keeps the newest frame; the
//!   frame is stamped when it was dequeued (the kernel's own timestamp is
//!   not exposed by the `linuxvideo` crate), which is late by the transfer:
//!   a few tens of milliseconds on USB 3.
//!
//! Built against the V4L2 API only: no camera was attached where this was
//! written, so the streaming path is untested on a device; the conversions
//! and the registration are tested on synthetic frames.

use super::camera::FrameSource;
use crate::profile::CameraProfile;
use crate::robot::CameraFrame;
use crate::vision::register::{Pinhole, register_depth};
use linuxvideo::format::{PixFormat, PixelFormat};
use linuxvideo::stream::ReadStream;
use linuxvideo::{BufType, CapabilityFlags, Device, Fract};
use std::io;
use std::os::fd::AsRawFd;
use std::path::Path;

const Z16: PixelFormat = PixelFormat::from_fourcc(*b"Z16 ");
/// Colour formats, most preferred first: YUYV costs the least to convert.
const COLOUR_FORMATS: [PixelFormat; 4] = [
    PixelFormat::YUYV,
    PixelFormat::MJPG,
    PixelFormat::RGB3,
    PixelFormat::BGR3,
];
/// No frame for this long and the stream counts as stalled.
const FRAME_TIMEOUT_MS: i32 = 1000;

fn err(kind: io::ErrorKind, msg: String) -> io::Error {
    io::Error::new(kind, msg)
}

/// What a failed open means, for a technician.
fn open_error(path: &str, e: io::Error) -> io::Error {
    let msg = match (e.kind(), e.raw_os_error()) {
        (io::ErrorKind::NotFound, _) => {
            format!("no camera at {path} (`rover camera list` shows the V4L2 nodes)")
        }
        (io::ErrorKind::PermissionDenied, _) => {
            format!("cannot open {path}: permission denied (add the user to the `video` group)")
        }
        (_, Some(libc::ENOTTY)) | (_, Some(libc::EINVAL)) => {
            format!("{path} is not a V4L2 device")
        }
        (_, Some(libc::EBUSY)) => format!("{path} is busy: another program streams from it"),
        _ => format!("cannot open {path}: {e}"),
    };
    err(e.kind(), msg)
}

/// One V4L2 capture stream, and the bytes of its newest frame.
struct Stream {
    path: String,
    stream: ReadStream,
    format: PixelFormat,
    width: usize,
    height: usize,
    stride: usize,
    raw: Vec<u8>,
}

impl Stream {
    fn open(
        path: &str,
        wanted: &[PixelFormat],
        width: u32,
        height: u32,
        rate_hz: f64,
    ) -> io::Result<Stream> {
        let dev = Device::open(Path::new(path)).map_err(|e| open_error(path, e))?;
        let caps = dev
            .capabilities()
            .map_err(|e| open_error(path, e))?
            .device_capabilities();
        if !caps.contains(CapabilityFlags::VIDEO_CAPTURE | CapabilityFlags::STREAMING) {
            return Err(err(
                io::ErrorKind::InvalidInput,
                format!("{path} is not a video capture node (a D435's metadata nodes are not)"),
            ));
        }
        let offered: Vec<PixelFormat> = dev
            .formats(BufType::VIDEO_CAPTURE)
            .filter_map(|f| f.ok().map(|f| f.pixel_format()))
            .collect();
        let Some(&format) = wanted.iter().find(|f| offered.contains(f)) else {
            return Err(err(
                io::ErrorKind::InvalidInput,
                format!(
                    "{path} offers {}, none of which rover reads here ({})",
                    fourccs(&offered),
                    fourccs(wanted)
                ),
            ));
        };
        let capture = dev
            .video_capture(PixFormat::new(width, height, format))
            .map_err(|e| {
                err(
                    e.kind(),
                    format!("{path}: cannot set {width}×{height}: {e}"),
                )
            })?;
        let got = capture.format();
        if (got.width(), got.height()) != (width, height) || got.pixel_format() != format {
            return Err(err(
                io::ErrorKind::InvalidInput,
                format!(
                    "{path} gives {}×{} {} where {width}×{height} {} was asked: set the profile's size to one it offers (`rover camera list`)",
                    got.width(),
                    got.height(),
                    fourcc(got.pixel_format()),
                    fourcc(format)
                ),
            ));
        }
        let stride = got.bytes_per_line() as usize;
        // A camera that cannot run at the rate runs at its own; the feed
        // takes frames at the profile's rate either way.
        let _ = capture.set_frame_interval(Fract::new(1, rate_hz.round().max(1.0) as u32));
        let stream = capture
            .into_stream()
            .map_err(|e| err(e.kind(), format!("{path}: cannot start streaming: {e}")))?;
        Ok(Stream {
            path: path.to_string(),
            stream,
            format,
            width: width as usize,
            height: height as usize,
            stride,
            raw: Vec::new(),
        })
    }

    /// Waits up to `timeout_ms` for a frame; true if one is ready.
    fn ready(&self, timeout_ms: i32) -> io::Result<bool> {
        let mut fd = libc::pollfd {
            fd: self.stream.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd, for the length given.
        let n = unsafe { libc::poll(&mut fd, 1, timeout_ms) };
        if n < 0 {
            let e = io::Error::last_os_error();
            if e.kind() == io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(e);
        }
        if fd.revents & (libc::POLLERR | libc::POLLHUP | libc::POLLNVAL) != 0 {
            return Err(err(
                io::ErrorKind::BrokenPipe,
                format!("{} went away (unplugged?)", self.path),
            ));
        }
        Ok(n > 0)
    }

    /// Dequeues every frame waiting, keeping the newest in `raw`; waits up
    /// to `timeout_ms` when none is. False if none came.
    fn newest(&mut self, timeout_ms: i32) -> io::Result<bool> {
        let mut got = false;
        let mut wait = timeout_ms;
        while self.ready(wait)? {
            let raw = &mut self.raw;
            let broken = self.stream.dequeue(|view| {
                raw.clear();
                raw.extend_from_slice(&view);
                Ok(view.is_error())
            })?;
            got |= !broken;
            wait = 0;
        }
        Ok(got)
    }
}

fn fourcc(f: PixelFormat) -> String {
    String::from_utf8_lossy(&f.as_fourcc())
        .trim_end()
        .to_string()
}

fn fourccs(fs: &[PixelFormat]) -> String {
    if fs.is_empty() {
        return "no formats".into();
    }
    fs.iter().map(|f| fourcc(*f)).collect::<Vec<_>>().join(", ")
}

/// Colour (and depth) from V4L2 nodes, as [`CameraFrame`]s.
pub struct V4l2Camera {
    name: String,
    colour: Stream,
    depth: Option<Stream>,
    colour_pinhole: Pinhole,
    depth_pinhole: Pinhole,
    profile: CameraProfile,
}

impl V4l2Camera {
    /// Opens `colour` (and `depth`, a D435's Z16 node) at the profile's sizes.
    pub fn open(
        colour: &str,
        depth: Option<&str>,
        profile: &CameraProfile,
    ) -> io::Result<V4l2Camera> {
        let rate = profile.frame_rate_hz;
        let c = Stream::open(
            colour,
            &COLOUR_FORMATS,
            profile.width_px,
            profile.height_px,
            rate,
        )?;
        let d = match depth {
            Some(p) => Some(Stream::open(
                p,
                &[Z16],
                profile.depth.width_px,
                profile.depth.height_px,
                rate,
            )?),
            None => None,
        };
        let name = match depth {
            Some(d) => format!("v4l2:{colour} + depth {d}"),
            None => format!("v4l2:{colour}"),
        };
        Ok(V4l2Camera {
            name,
            colour: c,
            depth: d,
            colour_pinhole: Pinhole::from_fov(
                profile.width_px as usize,
                profile.height_px as usize,
                profile.field_of_view_deg,
            ),
            depth_pinhole: Pinhole::from_fov(
                profile.depth.width_px as usize,
                profile.depth.height_px as usize,
                profile.depth.field_of_view_deg,
            ),
            profile: profile.clone(),
        })
    }
}

impl FrameSource for V4l2Camera {
    fn name(&self) -> &str {
        &self.name
    }

    fn grab(&mut self) -> io::Result<Option<(CameraFrame, f64)>> {
        if !self.colour.newest(FRAME_TIMEOUT_MS)? {
            return Err(err(
                io::ErrorKind::TimedOut,
                format!(
                    "no frame from {} for {FRAME_TIMEOUT_MS} ms",
                    self.colour.path
                ),
            ));
        }
        let taken = std::time::Instant::now();
        let c = &self.colour;
        let rgb = to_rgb(c.format, &c.raw, c.width, c.height, c.stride)
            .map_err(|e| err(io::ErrorKind::InvalidData, format!("{}: {e}", c.path)))?;
        let depth_m = match &mut self.depth {
            Some(d) => {
                // Depth runs at the same rate: the newest one, or the next.
                if !d.newest(FRAME_TIMEOUT_MS / 10)? && d.raw.is_empty() {
                    vec![0.0; c.width * c.height]
                } else {
                    let z = z16(&d.raw, d.width, d.height, d.stride)
                        .map_err(|e| err(io::ErrorKind::InvalidData, format!("{}: {e}", d.path)))?;
                    register_depth(
                        &z,
                        &self.depth_pinhole,
                        self.profile.depth.unit_m,
                        self.profile.depth.colour_from_depth_m,
                        &self.colour_pinhole,
                        self.profile.depth_min_m,
                        self.profile.depth_max_m,
                    )
                }
            }
            None => vec![0.0; c.width * c.height],
        };
        Ok(Some((
            CameraFrame {
                stamp_s: 0.0,
                width: c.width,
                height: c.height,
                rgb,
                depth_m,
            },
            taken.elapsed().as_secs_f64(),
        )))
    }
}

/// A frame's bytes as RGB, 3 bytes a pixel; `stride` bytes a row.
pub fn to_rgb(
    format: PixelFormat,
    raw: &[u8],
    width: usize,
    height: usize,
    stride: usize,
) -> Result<Vec<u8>, String> {
    let rows = |bpp: usize| -> Result<(), String> {
        let need = stride.max(width * bpp) * height.saturating_sub(1) + width * bpp;
        if stride < width * bpp || raw.len() < need {
            return Err(format!(
                "a {width}×{height} frame needs {need} bytes at {stride} a row; {} came",
                raw.len()
            ));
        }
        Ok(())
    };
    let mut out = Vec::with_capacity(width * height * 3);
    match format {
        PixelFormat::YUYV => {
            if width % 2 != 0 {
                return Err(format!("YUYV needs an even width, not {width}"));
            }
            rows(2)?;
            for r in 0..height {
                let row = &raw[r * stride..r * stride + width * 2];
                for q in row.chunks_exact(4) {
                    let (u, v) = (q[1], q[3]);
                    out.extend_from_slice(&yuv_to_rgb(q[0], u, v));
                    out.extend_from_slice(&yuv_to_rgb(q[2], u, v));
                }
            }
        }
        PixelFormat::RGB3 | PixelFormat::BGR3 => {
            rows(3)?;
            for r in 0..height {
                let row = &raw[r * stride..r * stride + width * 3];
                if format == PixelFormat::RGB3 {
                    out.extend_from_slice(row);
                } else {
                    for p in row.chunks_exact(3) {
                        out.extend_from_slice(&[p[2], p[1], p[0]]);
                    }
                }
            }
        }
        PixelFormat::MJPG | PixelFormat::JPEG => {
            let jpeg = with_huffman_tables(raw);
            let img = image::load_from_memory_with_format(&jpeg, image::ImageFormat::Jpeg)
                .map_err(|e| format!("a broken MJPEG frame: {e}"))?
                .to_rgb8();
            if (img.width() as usize, img.height() as usize) != (width, height) {
                return Err(format!(
                    "an MJPEG frame of {}×{} in a {width}×{height} stream",
                    img.width(),
                    img.height()
                ));
            }
            out = img.into_raw();
        }
        other => return Err(format!("rover does not read {} frames", fourcc(other))),
    }
    Ok(out)
}

/// The standard Huffman tables (ITU T.81 Annex K.3), which UVC cameras
/// leave out of their MJPEG frames (the USB Video Class MJPEG payload
/// format assumes them), as one DHT segment.
fn standard_dht() -> Vec<u8> {
    const DC_LUMA_BITS: [u8; 16] = [0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0];
    const DC_CHROMA_BITS: [u8; 16] = [0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0];
    const AC_LUMA_BITS: [u8; 16] = [0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7d];
    const AC_CHROMA_BITS: [u8; 16] = [0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77];
    const AC_LUMA: [u8; 162] = [
        0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51, 0x61,
        0x07, 0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xa1, 0x08, 0x23, 0x42, 0xb1, 0xc1, 0x15, 0x52,
        0xd1, 0xf0, 0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0a, 0x16, 0x17, 0x18, 0x19, 0x1a, 0x25,
        0x26, 0x27, 0x28, 0x29, 0x2a, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44, 0x45,
        0x46, 0x47, 0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63, 0x64,
        0x65, 0x66, 0x67, 0x68, 0x69, 0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a, 0x83,
        0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99,
        0x9a, 0xa2, 0xa3, 0xa4, 0xa5, 0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4, 0xb5, 0xb6,
        0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3, 0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca, 0xd2, 0xd3,
        0xd4, 0xd5, 0xd6, 0xd7, 0xd8, 0xd9, 0xda, 0xe1, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7, 0xe8,
        0xe9, 0xea, 0xf1, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8, 0xf9, 0xfa,
    ];
    const AC_CHROMA: [u8; 162] = [
        0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07, 0x61,
        0x71, 0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xa1, 0xb1, 0xc1, 0x09, 0x23, 0x33,
        0x52, 0xf0, 0x15, 0x62, 0x72, 0xd1, 0x0a, 0x16, 0x24, 0x34, 0xe1, 0x25, 0xf1, 0x17, 0x18,
        0x19, 0x1a, 0x26, 0x27, 0x28, 0x29, 0x2a, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44,
        0x45, 0x46, 0x47, 0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63,
        0x64, 0x65, 0x66, 0x67, 0x68, 0x69, 0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a,
        0x82, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97,
        0x98, 0x99, 0x9a, 0xa2, 0xa3, 0xa4, 0xa5, 0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4,
        0xb5, 0xb6, 0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3, 0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca,
        0xd2, 0xd3, 0xd4, 0xd5, 0xd6, 0xd7, 0xd8, 0xd9, 0xda, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7,
        0xe8, 0xe9, 0xea, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8, 0xf9, 0xfa,
    ];
    let dc: Vec<u8> = (0..12).collect();
    let tables: [(u8, &[u8; 16], &[u8]); 4] = [
        (0x00, &DC_LUMA_BITS, &dc),
        (0x10, &AC_LUMA_BITS, &AC_LUMA),
        (0x01, &DC_CHROMA_BITS, &dc),
        (0x11, &AC_CHROMA_BITS, &AC_CHROMA),
    ];
    let mut body = Vec::new();
    for (class_id, bits, values) in tables {
        body.push(class_id);
        body.extend_from_slice(bits);
        body.extend_from_slice(values);
    }
    let mut seg = vec![0xff, 0xc4];
    seg.extend_from_slice(&((body.len() + 2) as u16).to_be_bytes());
    seg.extend_from_slice(&body);
    seg
}

/// The JPEG as it is if it has a DHT segment before its scan; else with
/// the standard tables put in front of the scan.
fn with_huffman_tables(jpeg: &[u8]) -> std::borrow::Cow<'_, [u8]> {
    let mut i = 2;
    while i + 4 <= jpeg.len() && jpeg[i] == 0xff {
        match jpeg[i + 1] {
            0xc4 => break,
            0xda => {
                let mut out = jpeg[..i].to_vec();
                out.extend_from_slice(&standard_dht());
                out.extend_from_slice(&jpeg[i..]);
                return out.into();
            }
            _ => i += 2 + usize::from(u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]])),
        }
    }
    jpeg.into()
}

/// BT.601 limited range (Y 16..235, UV 16..240), as UVC cameras send YUYV;
/// fixed point, 8 fractional bits.
fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = (i32::from(y) - 16) * 298;
    let d = i32::from(u) - 128;
    let e = i32::from(v) - 128;
    let clip = |x: i32| ((x + 128) >> 8).clamp(0, 255) as u8;
    [
        clip(c + 409 * e),
        clip(c - 100 * d - 208 * e),
        clip(c + 516 * d),
    ]
}

/// Z16 bytes (little-endian u16, `stride` bytes a row) as depth units.
pub fn z16(raw: &[u8], width: usize, height: usize, stride: usize) -> Result<Vec<u16>, String> {
    let need = stride.max(width * 2) * height.saturating_sub(1) + width * 2;
    if stride < width * 2 || raw.len() < need {
        return Err(format!(
            "a {width}×{height} depth frame needs {need} bytes at {stride} a row; {} came",
            raw.len()
        ));
    }
    let mut out = Vec::with_capacity(width * height);
    for r in 0..height {
        let row = &raw[r * stride..r * stride + width * 2];
        out.extend(
            row.chunks_exact(2)
                .map(|b| u16::from_le_bytes([b[0], b[1]])),
        );
    }
    Ok(out)
}

/// A V4L2 node, for `rover camera list`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct NodeInfo {
    pub path: String,
    pub card: String,
    pub driver: String,
    pub capture: bool,
    /// Each format: its FourCC, and the frame sizes offered.
    pub formats: Vec<(String, Vec<String>)>,
}

/// Every `/dev/video*` node the kernel lists, opened and asked.
pub fn list() -> Vec<Result<NodeInfo, String>> {
    let mut paths: Vec<_> = std::fs::read_dir("/dev")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("video"))
                })
                .collect()
        })
        .unwrap_or_default();
    paths.sort();
    paths.iter().map(|p| info(&p.to_string_lossy())).collect()
}

/// One node's identity and formats.
pub fn info(path: &str) -> Result<NodeInfo, String> {
    let dev = Device::open(Path::new(path)).map_err(|e| open_error(path, e).to_string())?;
    let caps = dev
        .capabilities()
        .map_err(|e| open_error(path, e).to_string())?;
    let capture = caps
        .device_capabilities()
        .contains(CapabilityFlags::VIDEO_CAPTURE | CapabilityFlags::STREAMING);
    let mut formats = Vec::new();
    if capture {
        for f in dev.formats(BufType::VIDEO_CAPTURE).flatten() {
            let pf = f.pixel_format();
            let sizes = match dev.frame_sizes(pf) {
                Ok(linuxvideo::format::FrameSizes::Discrete(d)) => d
                    .iter()
                    .map(|s| format!("{}×{}", s.width(), s.height()))
                    .collect(),
                Ok(linuxvideo::format::FrameSizes::Stepwise(s))
                | Ok(linuxvideo::format::FrameSizes::Continuous(s)) => vec![format!(
                    "{}×{} .. {}×{}",
                    s.min_width(),
                    s.min_height(),
                    s.max_width(),
                    s.max_height()
                )],
                Err(_) => Vec::new(),
            };
            formats.push((fourcc(pf), sizes));
        }
    }
    Ok(NodeInfo {
        path: path.to_string(),
        card: caps.card().to_string(),
        driver: caps.driver().to_string(),
        capture,
        formats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yuyv_greys_and_colours_convert_as_bt601() {
        // Black, white, and the limited range's mid grey.
        assert_eq!(yuv_to_rgb(16, 128, 128), [0, 0, 0]);
        assert_eq!(yuv_to_rgb(235, 128, 128), [255, 255, 255]);
        assert_eq!(yuv_to_rgb(126, 128, 128), [128, 128, 128]);
        // BT.601's 75 % colour bars: red (Y 81, U 90, V 240) and blue (41, 240, 110).
        let red = yuv_to_rgb(81, 90, 240);
        assert!(red[0] > 185 && red[1] < 10 && red[2] < 10, "{red:?}");
        let blue = yuv_to_rgb(41, 240, 110);
        assert!(blue[2] > 185 && blue[0] < 10 && blue[1] < 10, "{blue:?}");
    }

    #[test]
    fn a_yuyv_frame_with_padded_rows_keeps_its_pixels() {
        // 2×2, rows padded to 8 bytes: black-white, then white-black.
        let raw = [
            16, 128, 235, 128, 9, 9, 9, 9, //
            235, 128, 16, 128, 9, 9, 9, 9,
        ];
        let rgb = to_rgb(PixelFormat::YUYV, &raw, 2, 2, 8).unwrap();
        assert_eq!(rgb, [0, 0, 0, 255, 255, 255, 255, 255, 255, 0, 0, 0]);
    }

    #[test]
    fn short_or_odd_frames_are_errors_not_panics() {
        assert!(to_rgb(PixelFormat::YUYV, &[0; 10], 4, 2, 8).is_err());
        assert!(to_rgb(PixelFormat::YUYV, &[0; 64], 3, 2, 8).is_err());
        assert!(to_rgb(PixelFormat::RGB3, &[0; 64], 4, 4, 2).is_err());
        assert!(to_rgb(PixelFormat::MJPG, &[0xff, 0xd8, 0, 1, 2], 4, 4, 0).is_err());
        assert!(to_rgb(Z16, &[0; 64], 4, 4, 8).is_err());
        assert!(z16(&[0; 7], 2, 2, 4).is_err());
    }

    #[test]
    fn bgr_is_swapped_and_z16_is_little_endian() {
        let rgb = to_rgb(PixelFormat::BGR3, &[1, 2, 3, 4, 5, 6], 2, 1, 6).unwrap();
        assert_eq!(rgb, [3, 2, 1, 6, 5, 4]);
        let z = z16(&[0xe8, 0x03, 0x10, 0x27, 0xff, 0xff], 2, 1, 6).unwrap();
        assert_eq!(z, [1000, 10000]);
    }

    #[test]
    fn mjpeg_frames_without_huffman_tables_decode() {
        // UVC cameras leave the standard Huffman tables out of MJPEG frames
        // (USB Video Class MJPEG payload spec); the decoder must supply them.
        let img = image::RgbImage::from_fn(16, 8, |x, _| image::Rgb([x as u8 * 16, 60, 200]));
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
            .encode_image(&img)
            .unwrap();
        let stripped = strip_dht(&jpeg);
        assert!(
            stripped.len() < jpeg.len(),
            "the encoder wrote no DHT to strip"
        );
        assert!(
            image::load_from_memory(&stripped).is_err(),
            "decodes without tables"
        );
        let rgb = to_rgb(PixelFormat::MJPG, &stripped, 16, 8, 0).unwrap();
        let whole = image::load_from_memory(&jpeg).unwrap().to_rgb8().into_raw();
        assert_eq!(rgb, whole);
    }

    /// The JPEG without its DHT segments.
    fn strip_dht(jpeg: &[u8]) -> Vec<u8> {
        let mut out = jpeg[..2].to_vec();
        let mut i = 2;
        while i + 4 <= jpeg.len() && jpeg[i] == 0xff {
            let marker = jpeg[i + 1];
            let len = usize::from(u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]));
            if marker == 0xda {
                out.extend_from_slice(&jpeg[i..]);
                return out;
            }
            if marker != 0xc4 {
                out.extend_from_slice(&jpeg[i..i + 2 + len]);
            }
            i += 2 + len;
        }
        out
    }

    #[test]
    fn opening_what_is_not_a_camera_says_so() {
        let e = Stream::open("/dev/video-none", &COLOUR_FORMATS, 640, 480, 15.0)
            .err()
            .unwrap();
        assert!(
            e.to_string().contains("no camera at /dev/video-none"),
            "{e}"
        );
        let e = Stream::open("/dev/null", &COLOUR_FORMATS, 640, 480, 15.0)
            .err()
            .unwrap();
        assert!(
            e.to_string().contains("/dev/null is not a V4L2 device"),
            "{e}"
        );
    }
}
