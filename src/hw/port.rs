//! Byte links to devices: serial ports (`serialport`), TCP (Hokuyo's
//! Ethernet models speak SCIP 2.0 over it), and, for `rover sim-device`,
//! pseudo-terminals that behave like a USB serial device's port.

use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A device link the drivers read and write: bytes in, bytes out, reads
/// that give up after a timeout (returning 0 bytes).
pub trait Link: Send {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Up to `buf.len()` bytes; 0 when nothing came within `timeout`.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// What to call it in messages: the port's path, or host:port.
    fn name(&self) -> &str;
}

/// Where a device is, as the command line names it.
#[derive(Debug, Clone, PartialEq)]
pub enum Address {
    Serial { path: PathBuf, baud: u32 },
    Tcp { host: String, port: u16 },
}

impl std::fmt::Display for Address {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Address::Serial { path, baud } => write!(f, "{} at {baud} baud", path.display()),
            Address::Tcp { host, port } => write!(f, "{host}:{port}"),
        }
    }
}

/// Opens `address`: a serial port exclusively (a busy one is refused), in
/// raw mode, 8N1; or a TCP connection.
pub fn open(address: &Address) -> io::Result<Box<dyn Link>> {
    match address {
        Address::Serial { path, baud } => Ok(Box::new(Serial::open(path, *baud)?)),
        Address::Tcp { host, port } => {
            let stream = TcpStream::connect((host.as_str(), *port))?;
            stream.set_nodelay(true)?;
            Ok(Box::new(Tcp {
                stream,
                name: format!("{host}:{port}"),
            }))
        }
    }
}

pub struct Serial {
    port: serialport::TTYPort,
    name: String,
}

impl Serial {
    pub fn open(path: &Path, baud: u32) -> io::Result<Serial> {
        if !path.exists() {
            return Err(io::Error::new(
                io::ErrorKind::NotFound,
                format!("{}: no such port", path.display()),
            ));
        }
        let name = path.display().to_string();
        let port = serialport::new(name.clone(), baud)
            .timeout(Duration::from_millis(10))
            .open_native()
            .map_err(|e| {
                let text = e.to_string();
                let busy = ["busy", "exclusive lock", "temporarily unavailable"]
                    .iter()
                    .any(|w| text.contains(w));
                if busy {
                    io::Error::new(
                        io::ErrorKind::ResourceBusy,
                        format!("{name}: busy (another program has it open)"),
                    )
                } else {
                    io::Error::other(format!("{name}: {e}"))
                }
            })?;
        Ok(Serial { port, name })
    }
}

impl Link for Serial {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)?;
        self.port.flush()
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        use serialport::SerialPort as _;
        self.port
            .set_timeout(timeout.max(Duration::from_millis(1)))
            .map_err(io::Error::other)?;
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            // A signal (Ctrl-C) cuts a wait short: that is not a lost port.
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }

    fn name(&self) -> &str {
        &self.name
    }
}

pub struct Tcp {
    stream: TcpStream,
    name: String,
}

impl Link for Tcp {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.stream.write_all(bytes)
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.stream
            .set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        match self.stream.read(buf) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::ConnectionAborted,
                format!("{}: the device closed the connection", self.name),
            )),
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }

    fn name(&self) -> &str {
        &self.name
    }
}

/// The device's end of a pseudo-terminal. The emulator keeps the client's
/// end open too, so the device side never reads EIO while no client is
/// there, and so it can read the baud rate the client set.
pub struct Pty {
    master: std::fs::File,
    slave: OwnedFd,
    path: PathBuf,
}

fn last_error(what: &str) -> io::Error {
    let e = io::Error::last_os_error();
    io::Error::new(e.kind(), format!("{what}: {e}"))
}

impl Pty {
    pub fn open() -> io::Result<Pty> {
        // SAFETY: plain libc calls on fds this function owns; ptsname_r
        // writes at most buf.len() bytes.
        unsafe {
            let fd = libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY);
            if fd < 0 {
                return Err(last_error("posix_openpt"));
            }
            let master = std::fs::File::from_raw_fd(fd);
            if libc::grantpt(fd) != 0 || libc::unlockpt(fd) != 0 {
                return Err(last_error("grantpt/unlockpt"));
            }
            let mut buf = [0 as libc::c_char; 128];
            if libc::ptsname_r(fd, buf.as_mut_ptr(), buf.len()) != 0 {
                return Err(last_error("ptsname_r"));
            }
            let path = PathBuf::from(
                std::ffi::CStr::from_ptr(buf.as_ptr())
                    .to_string_lossy()
                    .into_owned(),
            );
            let c_path = std::ffi::CString::new(path.as_os_str().as_encoded_bytes())
                .map_err(io::Error::other)?;
            let s = libc::open(c_path.as_ptr(), libc::O_RDWR | libc::O_NOCTTY);
            if s < 0 {
                return Err(last_error("open pty slave"));
            }
            let slave = OwnedFd::from_raw_fd(s);
            // Raw until a client sets it up: no echo, no line discipline.
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(s, &mut t) == 0 {
                libc::cfmakeraw(&mut t);
                libc::cfsetspeed(&mut t, libc::B115200);
                libc::tcsetattr(s, libc::TCSANOW, &t);
            }
            let flags = libc::fcntl(fd, libc::F_GETFL);
            libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK);
            Ok(Pty {
                master,
                slave,
                path,
            })
        }
    }

    /// The client's end, e.g. `/dev/pts/4`.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The baud rate the client set on its end. Read through `termios2`,
    /// which carries any rate as a number (`serialport` sets it so).
    pub fn client_baud(&self) -> Option<u32> {
        // SAFETY: TCGETS2 fills a termios2 on an fd this struct owns.
        unsafe {
            let mut t: libc::termios2 = std::mem::zeroed();
            if libc::ioctl(self.slave.as_raw_fd(), libc::TCGETS2, &mut t) == 0 {
                if t.c_cflag & libc::CBAUD == libc::BOTHER {
                    return Some(t.c_ospeed);
                }
                return baud_of(t.c_cflag & libc::CBAUD);
            }
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(self.slave.as_raw_fd(), &mut t) != 0 {
                return None;
            }
            baud_of(libc::cfgetospeed(&t))
        }
    }

    /// What the client wrote since the last call (never blocks).
    pub fn read_available(&mut self, out: &mut Vec<u8>) -> io::Result<()> {
        let mut buf = [0u8; 4096];
        loop {
            match self.master.read(&mut buf) {
                Ok(0) => return Ok(()),
                Ok(n) => out.extend_from_slice(&buf[..n]),
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// Writes all of `bytes`, waiting while the client's buffer is full
    /// (up to 1 s; a client that reads nothing loses the rest).
    pub fn write(&mut self, mut bytes: &[u8]) -> io::Result<()> {
        let deadline = std::time::Instant::now() + Duration::from_secs(1);
        while !bytes.is_empty() {
            match self.master.write(bytes) {
                Ok(n) => bytes = &bytes[n..],
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    if std::time::Instant::now() > deadline {
                        return Ok(());
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}

fn baud_of(speed: libc::speed_t) -> Option<u32> {
    let table = [
        (libc::B9600, 9600),
        (libc::B19200, 19200),
        (libc::B38400, 38400),
        (libc::B57600, 57600),
        (libc::B115200, 115_200),
        (libc::B230400, 230_400),
        (libc::B460800, 460_800),
        (libc::B500000, 500_000),
        (libc::B921600, 921_600),
        (libc::B1000000, 1_000_000),
    ];
    table.iter().find(|(s, _)| *s == speed).map(|&(_, b)| b)
}

/// Parses the command line's device address: `PATH[@BAUD]` for a serial
/// port, `HOST:PORT` for TCP (`tcp` true).
pub fn parse_address(s: &str, tcp: bool, default_baud: u32) -> Result<Address, String> {
    if tcp {
        let (host, port) = s
            .rsplit_once(':')
            .ok_or_else(|| format!("`{s}`: give HOST:PORT, e.g. 127.0.0.1:10940"))?;
        let port = port
            .parse()
            .map_err(|_| format!("`{s}`: `{port}` is not a TCP port number"))?;
        return Ok(Address::Tcp {
            host: host.to_string(),
            port,
        });
    }
    let (path, baud) = match s.rsplit_once('@') {
        Some((p, b)) => (
            p,
            b.parse::<u32>()
                .ok()
                .filter(|&b| b > 0)
                .ok_or_else(|| format!("`{s}`: `{b}` is not a baud rate"))?,
        ),
        None => (s, default_baud),
    };
    if path.is_empty() {
        return Err(format!("`{s}`: name the serial port, e.g. /dev/ttyACM0"));
    }
    Ok(Address::Serial {
        path: PathBuf::from(path),
        baud,
    })
}
