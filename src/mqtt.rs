//! Fleet publishing: the store's outbox to the plant's MQTT broker.
//!
//! The store queues every message (a reading, a run's or a step's status)
//! in its `outbox` table in the same transaction as the data, so nothing
//! depends on the broker being up. A [`Publisher`] runs on a thread of its
//! own with a second SQLite connection to the same WAL file: it sends the
//! unsent rows at QoS 1 and marks a row sent only when the broker's PUBACK
//! for it arrives. A dropped connection loses nothing: the next session
//! (after a back-off) sends again every row still unmarked, so the broker
//! may see a message twice (QoS 1 is at-least-once) but never zero times.
//! Subscribers dedupe by the payload's `reading_id`.
//!
//! `mqtts://` is TLS through `native-tls`, that is the system's OpenSSL
//! (ARCHITECTURE.md says why not rustls): the broker's certificate is
//! checked against the system's roots or the plant's own CA, and its name
//! against the URL's host; a client certificate is sent when configured.

use crate::store::Store;
use rumqttc::{
    Client, ConnectionError, Event, MqttOptions, Outgoing, Packet, QoS, RecvTimeoutError,
    TlsConfiguration, Transport,
};
use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Messages sent and not yet acknowledged, at most: bounds what a dropped
/// connection has to send again.
const WINDOW: usize = 64;
/// Sent messages stay in the outbox this long (what went to the broker,
/// and when, for a look afterwards), then each publisher start drops them.
/// Rover's choice.
pub const SENT_KEPT_DAYS: i64 = 30;
const BACKOFF_MIN: Duration = Duration::from_millis(250);
const BACKOFF_MAX: Duration = Duration::from_secs(5);

/// Where to publish: `mqtt://HOST[:PORT][/PREFIX]`, or `mqtts://` for TLS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Broker {
    pub host: String,
    pub port: u16,
    /// Topic prefix without a trailing `/`; empty for none.
    pub prefix: String,
    pub credentials: Option<Credentials>,
    /// `Some` for `mqtts://`.
    pub tls: Option<Tls>,
}

/// What TLS trusts and presents beyond the defaults, as read from the
/// files the config names (read once, before anything moves).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Tls {
    /// PEM CA certificates trusted in place of the system's roots.
    pub ca: Option<PemFile>,
    /// A PEM certificate (chain) and its PKCS#8 PEM key, for brokers that
    /// ask for client certificates.
    pub client: Option<(PemFile, PemFile)>,
}

#[derive(Clone, PartialEq, Eq)]
pub struct PemFile {
    pub path: PathBuf,
    pub pem: Vec<u8>,
}

// A key's bytes are never printed.
impl std::fmt::Debug for PemFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PemFile")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

/// PEM files larger than this are not certificates or keys.
const MAX_PEM_BYTES: u64 = 1 << 20;

impl PemFile {
    fn read(path: &Path, what: &str) -> Result<PemFile, String> {
        use std::io::Read;
        let file = std::fs::File::open(path)
            .map_err(|e| format!("{}: cannot read the {what}: {e}", path.display()))?;
        let mut pem = Vec::new();
        file.take(MAX_PEM_BYTES + 1)
            .read_to_end(&mut pem)
            .map_err(|e| format!("{}: cannot read the {what}: {e}", path.display()))?;
        if pem.len() as u64 > MAX_PEM_BYTES {
            return Err(format!(
                "{}: the {what} is over {MAX_PEM_BYTES} bytes; not a PEM file",
                path.display()
            ));
        }
        Ok(PemFile {
            path: path.to_path_buf(),
            pem,
        })
    }

    /// Each `-----BEGIN {label}-----` block, with its armour.
    fn blocks(&self, label: &str) -> Vec<&[u8]> {
        let begin = format!("-----BEGIN {label}-----");
        let end = format!("-----END {label}-----");
        let text = &self.pem;
        let mut out = Vec::new();
        let mut at = 0;
        while let Some(b) = find(&text[at..], begin.as_bytes()) {
            let start = at + b;
            let Some(e) = find(&text[start..], end.as_bytes()) else {
                break;
            };
            let stop = start + e + end.len();
            out.push(&text[start..stop]);
            at = stop;
        }
        out
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

impl Tls {
    /// The connector for one session: OpenSSL's defaults (TLS 1.2 or
    /// newer, the broker's name checked) with these roots and identity.
    pub fn connector(&self) -> Result<native_tls::TlsConnector, String> {
        let mut b = native_tls::TlsConnector::builder();
        b.min_protocol_version(Some(native_tls::Protocol::Tlsv12));
        if let Some(ca) = &self.ca {
            let certs = ca.blocks("CERTIFICATE");
            if certs.is_empty() {
                return Err(format!(
                    "{}: no PEM certificate (-----BEGIN CERTIFICATE-----) in the CA file",
                    ca.path.display()
                ));
            }
            // Only the plant's CA: a broker certificate from any public CA
            // is not the plant's broker.
            b.disable_built_in_roots(true);
            for (i, pem) in certs.iter().enumerate() {
                let cert = native_tls::Certificate::from_pem(pem).map_err(|e| {
                    format!(
                        "{}: certificate {} of the CA file is not valid: {e}",
                        ca.path.display(),
                        i + 1
                    )
                })?;
                b.add_root_certificate(cert);
            }
        }
        if let Some((cert, key)) = &self.client {
            if cert.blocks("CERTIFICATE").is_empty() {
                return Err(format!(
                    "{}: no PEM certificate (-----BEGIN CERTIFICATE-----) in the client certificate",
                    cert.path.display()
                ));
            }
            let Some(pkcs8) = key.blocks("PRIVATE KEY").first().copied() else {
                let other = ["RSA PRIVATE KEY", "EC PRIVATE KEY", "ENCRYPTED PRIVATE KEY"]
                    .into_iter()
                    .find(|l| !key.blocks(l).is_empty());
                return Err(match other {
                    Some(l) => format!(
                        "{}: the client key is a {l}; rover reads unencrypted PKCS#8 (-----BEGIN PRIVATE KEY-----): convert it with `openssl pkcs8 -topk8 -nocrypt -in KEY -out KEY.pk8`",
                        key.path.display()
                    ),
                    None => format!(
                        "{}: no PEM private key (-----BEGIN PRIVATE KEY-----) in the client key",
                        key.path.display()
                    ),
                });
            };
            let id = native_tls::Identity::from_pkcs8(&cert.pem, pkcs8).map_err(|e| {
                format!(
                    "{} with {}: not a certificate and its key: {e}",
                    cert.path.display(),
                    key.path.display()
                )
            })?;
            b.identity(id);
        }
        b.build().map_err(|e| format!("TLS set-up failed: {e}"))
    }
}

#[derive(Clone, PartialEq, Eq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Credentials {
    pub username: String,
    pub password: Option<String>,
}

// Never print a password, not even in a debug line.
impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Credentials")
            .field("username", &self.username)
            .finish_non_exhaustive()
    }
}

impl Broker {
    pub fn url(&self) -> String {
        let scheme = if self.tls.is_some() { "mqtts" } else { "mqtt" };
        if self.prefix.is_empty() {
            format!("{scheme}://{}:{}", self.host, self.port)
        } else {
            format!("{scheme}://{}:{}/{}", self.host, self.port, self.prefix)
        }
    }

    fn topic(&self, suffix: &str) -> String {
        if self.prefix.is_empty() {
            suffix.to_string()
        } else {
            format!("{}/{suffix}", self.prefix)
        }
    }
}

/// Parse `mqtt://HOST[:PORT][/PREFIX]` (port 1883 by default) or
/// `mqtts://…` (TLS, port 8883). Credentials in the URL are refused: URLs
/// end up in shell histories and logs.
pub fn parse_url(url: &str) -> Result<Broker, String> {
    let bad = |why: &str| {
        format!(
            "--publish `{url}`: {why}; give mqtt://HOST:PORT/PREFIX or mqtts://HOST:PORT/PREFIX"
        )
    };
    let (rest, tls, default_port) = if let Some(r) = url.strip_prefix("mqtts://") {
        (r, Some(Tls::default()), 8883)
    } else if let Some(r) = url.strip_prefix("mqtt://") {
        (r, None, 1883)
    } else {
        return Err(bad("not an mqtt:// or mqtts:// URL"));
    };
    if rest.contains('?') || rest.contains('#') {
        return Err(bad(
            "no query or fragment (credentials come from the environment or --mqtt-config)",
        ));
    }
    let (authority, prefix) = rest.split_once('/').unwrap_or((rest, ""));
    if authority.contains('@') {
        return Err(bad(
            "no user or password in the URL (use ROVER_MQTT_USERNAME / ROVER_MQTT_PASSWORD or --mqtt-config)",
        ));
    }
    let (host, port) = match authority.rsplit_once(':') {
        Some((h, p)) => match p.parse::<u16>() {
            Ok(p) if p > 0 => (h, p),
            _ => return Err(bad(&format!("port `{p}` is not 1 to 65535"))),
        },
        None => (authority, default_port),
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() || host.chars().any(|c| c.is_whitespace() || c.is_control()) {
        return Err(bad("no host"));
    }
    let prefix = prefix.trim_end_matches('/');
    if prefix
        .chars()
        .any(|c| matches!(c, '+' | '#') || c.is_control())
        || prefix.split('/').any(str::is_empty) && !prefix.is_empty()
    {
        return Err(bad(&format!(
            "topic prefix `{prefix}` has a wildcard or an empty level"
        )));
    }
    Ok(Broker {
        host: host.to_string(),
        port,
        prefix: prefix.to_string(),
        credentials: None,
        tls,
    })
}

/// The `--mqtt-config` file: every key optional. Paths are relative to
/// the file.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    username: Option<String>,
    password: Option<String>,
    ca_file: Option<PathBuf>,
    client_cert: Option<PathBuf>,
    client_key: Option<PathBuf>,
}

/// The broker's username and password, and the TLS files, from `config` (a
/// YAML file with `username`, `password`, `ca_file`, `client_cert`,
/// `client_key`) when given, else from ROVER_MQTT_USERNAME,
/// ROVER_MQTT_PASSWORD, ROVER_MQTT_CA_FILE, ROVER_MQTT_CLIENT_CERT and
/// ROVER_MQTT_CLIENT_KEY. Fills `broker`; TLS files for an `mqtt://` URL
/// are refused: they would go unused without a word.
pub fn configure(broker: &mut Broker, config: Option<&Path>) -> Result<(), String> {
    let file = match config {
        Some(path) => {
            let text = crate::yaml::read_text(path, "MQTT config", 64 * 1024)
                .map_err(|d| format!("{}: {}", d.file.display(), d.message))?;
            let c: ConfigFile = serde_saphyr::from_str(&text).map_err(|e| {
                format!(
                    "{}: not an MQTT config (keys: username, password, ca_file, client_cert, client_key): {e}",
                    path.display()
                )
            })?;
            let dir = path.parent().unwrap_or(Path::new("."));
            let rel = |p: Option<PathBuf>| p.map(|p| dir.join(p));
            ConfigFile {
                ca_file: rel(c.ca_file),
                client_cert: rel(c.client_cert),
                client_key: rel(c.client_key),
                ..c
            }
        }
        None => {
            let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
            ConfigFile {
                username: var("ROVER_MQTT_USERNAME"),
                password: var("ROVER_MQTT_PASSWORD"),
                ca_file: var("ROVER_MQTT_CA_FILE").map(PathBuf::from),
                client_cert: var("ROVER_MQTT_CLIENT_CERT").map(PathBuf::from),
                client_key: var("ROVER_MQTT_CLIENT_KEY").map(PathBuf::from),
            }
        }
    };
    let from = config.map_or_else(
        || "the environment".to_string(),
        |p| p.display().to_string(),
    );
    broker.credentials = match (file.username, file.password) {
        (Some(username), password) => Some(Credentials { username, password }),
        (None, Some(_)) => return Err(format!("{from}: a password without a username")),
        (None, None) => None,
    };
    let wants_tls =
        file.ca_file.is_some() || file.client_cert.is_some() || file.client_key.is_some();
    let Some(tls) = broker.tls.as_mut() else {
        if wants_tls {
            return Err(format!(
                "{from} names TLS files, but {} is plain TCP: use mqtts://",
                broker.url()
            ));
        }
        return Ok(());
    };
    if let Some(ca) = &file.ca_file {
        tls.ca = Some(PemFile::read(ca, "CA file")?);
    }
    tls.client = match (&file.client_cert, &file.client_key) {
        (Some(c), Some(k)) => Some((
            PemFile::read(c, "client certificate")?,
            PemFile::read(k, "client key")?,
        )),
        (None, None) => None,
        _ => {
            return Err(format!(
                "{from}: a client certificate needs both client_cert and client_key"
            ));
        }
    };
    // Build it once now: a bad file is an error before anything moves.
    tls.connector().map(|_| ())
}

/// What a publisher did.
#[derive(Debug, Default, Clone)]
pub struct Stats {
    /// Messages the broker acknowledged.
    pub sent: u64,
    /// Messages still in the outbox when it stopped (None: unknown).
    pub pending: Option<u64>,
    /// The last connection error, if the broker was unreachable at the end.
    pub last_error: Option<String>,
}

/// The publishing thread.
pub struct Publisher {
    handle: JoinHandle<Stats>,
    /// Set when the owner is done: drain until this instant, then stop.
    deadline: Arc<Mutex<Option<Instant>>>,
}

impl Publisher {
    /// Start publishing the outbox of the store at `store` to `broker`.
    /// Never fails: an unreachable broker is retried, with warnings on
    /// stderr, and the messages wait in the outbox.
    pub fn start(store: &Path, broker: Broker) -> Publisher {
        let deadline = Arc::new(Mutex::new(None));
        let d = Arc::clone(&deadline);
        let path = store.to_path_buf();
        let handle = std::thread::spawn(move || publish_loop(&path, &broker, &d));
        Publisher { handle, deadline }
    }

    /// Send what remains for up to `wait`, then stop: what is not
    /// acknowledged by then stays pending in the outbox.
    pub fn finish(self, wait: Duration) -> Stats {
        if let Ok(mut d) = self.deadline.lock() {
            *d = Some(Instant::now() + wait);
        }
        self.handle.join().unwrap_or_else(|_| Stats {
            last_error: Some("the publisher thread panicked".into()),
            ..Stats::default()
        })
    }
}

fn deadline_of(d: &Mutex<Option<Instant>>) -> Option<Instant> {
    d.lock().ok().and_then(|d| *d)
}

fn publish_loop(path: &Path, broker: &Broker, deadline: &Mutex<Option<Instant>>) -> Stats {
    let mut stats = Stats::default();
    let store = match Store::open_existing(path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("warning: MQTT publisher: {e}; nothing is published");
            stats.last_error = Some(e);
            return stats;
        }
    };
    let keep_ms = SENT_KEPT_DAYS * 24 * 3600 * 1000;
    if let Err(e) = store.prune_sent(crate::store::time::now_ms() - keep_ms) {
        eprintln!("warning: MQTT publisher: {e}");
    }
    let mut backoff = BACKOFF_MIN;
    let mut warned = false;
    loop {
        match session(&store, broker, deadline, &mut stats) {
            Ok(()) => {
                stats.last_error = None;
                break;
            }
            Err(Failure::Store(e)) => {
                eprintln!("warning: MQTT publisher: {e}; publishing stops");
                stats.last_error = Some(e);
                break;
            }
            Err(Failure::Broker { error, connected }) => {
                if connected {
                    backoff = BACKOFF_MIN;
                }
                if !warned || connected {
                    eprintln!(
                        "warning: MQTT broker {}: {error}; messages wait in the store's outbox, retrying",
                        broker.url()
                    );
                    warned = true;
                }
                stats.last_error = Some(error);
            }
        }
        // Back off, but wake up for the owner's deadline.
        let until = Instant::now() + backoff;
        while Instant::now() < until {
            if deadline_of(deadline).is_some_and(|d| Instant::now() >= d) {
                stats.pending = store.pending_count().ok();
                return stats;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        backoff = (backoff * 2).min(BACKOFF_MAX);
        if deadline_of(deadline).is_some_and(|d| Instant::now() >= d) {
            break;
        }
    }
    stats.pending = store.pending_count().ok();
    stats
}

enum Failure {
    Store(String),
    Broker { error: String, connected: bool },
}

/// One connection: publish and collect PUBACKs until the deadline or the
/// outbox is empty after the owner finished (Ok), or the connection fails.
fn session(
    store: &Store,
    broker: &Broker,
    deadline: &Mutex<Option<Instant>>,
    stats: &mut Stats,
) -> Result<(), Failure> {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let client_id = format!("rover-{}-{nanos:x}", std::process::id());
    let mut options = MqttOptions::new(client_id, broker.host.clone(), broker.port);
    options.set_keep_alive(Duration::from_secs(5));
    // A fresh session each time: what the last one left unacknowledged is
    // still unmarked in the outbox and is sent again from there.
    options.set_clean_session(true);
    options.set_inflight(WINDOW as u16);
    if let Some(c) = &broker.credentials {
        options.set_credentials(c.username.clone(), c.password.clone().unwrap_or_default());
    }
    if let Some(tls) = &broker.tls {
        let connector = tls.connector().map_err(|error| Failure::Broker {
            error,
            connected: false,
        })?;
        options.set_transport(Transport::tls_with_config(
            TlsConfiguration::NativeConnector(connector),
        ));
    }
    let (client, mut conn) = Client::new(options, WINDOW * 2);
    let mut connected = false;
    // Requested, not yet written (FIFO: rumqttc writes in request order).
    let mut queued: VecDeque<i64> = VecDeque::new();
    // Written, awaiting PUBACK: packet id to outbox id.
    let mut inflight: HashMap<u16, i64> = HashMap::new();
    let mut last_requested = 0i64;
    let broken = |error: String, connected: bool| Failure::Broker { error, connected };
    loop {
        let finishing = deadline_of(deadline);
        if finishing.is_some_and(|d| Instant::now() >= d) {
            if !connected {
                return Err(broken("not connected".into(), false));
            }
            let _ = client.try_disconnect();
            return Ok(());
        }
        if connected && queued.len() + inflight.len() < WINDOW {
            let room = WINDOW - queued.len() - inflight.len();
            let rows = store
                .pending_after(last_requested, room)
                .map_err(Failure::Store)?;
            if rows.is_empty() && queued.is_empty() && inflight.is_empty() && finishing.is_some() {
                let _ = client.try_disconnect();
                // Let the DISCONNECT go out; the broker would otherwise
                // see a dropped client.
                let _ = conn.recv_timeout(Duration::from_millis(100));
                return Ok(());
            }
            for row in rows {
                client
                    .try_publish(
                        broker.topic(&row.topic),
                        QoS::AtLeastOnce,
                        false,
                        row.payload.into_bytes(),
                    )
                    .map_err(|e| broken(e.to_string(), connected))?;
                queued.push_back(row.id);
                last_requested = row.id;
            }
        }
        // Long enough for a connect handshake to finish (a cancelled one
        // starts over), short enough to pick up new rows promptly.
        let mut wait = Duration::from_millis(if connected { 100 } else { 2000 });
        if let Some(d) = finishing {
            wait = wait.min(d.saturating_duration_since(Instant::now()));
        }
        match conn.recv_timeout(wait) {
            Ok(Ok(Event::Incoming(Packet::ConnAck(_)))) => connected = true,
            Ok(Ok(Event::Outgoing(Outgoing::Publish(pkid)))) => {
                if let Some(id) = queued.pop_front() {
                    inflight.insert(pkid, id);
                }
            }
            Ok(Ok(Event::Incoming(Packet::PubAck(ack)))) => {
                if let Some(id) = inflight.remove(&ack.pkid) {
                    if store.mark_sent(id).map_err(Failure::Store)? {
                        stats.sent += 1;
                    }
                }
            }
            Ok(Ok(_)) => {}
            Ok(Err(e)) => return Err(broken(describe(&e), connected)),
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                return Err(broken("the connection closed".into(), connected));
            }
        }
    }
}

fn describe(e: &ConnectionError) -> String {
    match e {
        ConnectionError::ConnectionRefused(code) => {
            format!("the broker refused the connection ({code:?}): check the username and password")
        }
        ConnectionError::Io(io) => format!("cannot reach it ({io})"),
        // "TLS: I/O: …" is what OpenSSL's refusal comes through as.
        ConnectionError::Tls(t) => format!(
            "TLS failed ({t}); check the broker's name, the CA file and the client certificate"
        ),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls() {
        let b = parse_url("mqtt://broker.plant:1884/site/a/").unwrap();
        assert_eq!(
            (b.host.as_str(), b.port, b.prefix.as_str()),
            ("broker.plant", 1884, "site/a")
        );
        assert_eq!(b.topic("readings/x"), "site/a/readings/x");
        let b = parse_url("mqtt://10.0.0.2").unwrap();
        assert_eq!((b.port, b.prefix.as_str()), (1883, ""));
        assert_eq!(b.topic("readings/x"), "readings/x");
        for bad in [
            "http://x",
            "mqtt://",
            "mqtt://x:0",
            "mqtt://x:99999",
            "mqtt://user:pw@x",
            "mqtt://x/p?password=1",
            "mqtt://x/a/+/b",
            "mqtt://x/a//b",
        ] {
            assert!(parse_url(bad).is_err(), "{bad}");
        }
        let b = parse_url("mqtts://broker.plant/site").unwrap();
        assert_eq!((b.port, b.tls.is_some()), (8883, true));
        assert_eq!(b.url(), "mqtts://broker.plant:8883/site");
        assert!(parse_url("ssl://x").is_err());
    }
}
