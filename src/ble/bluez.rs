//! The real [`BleLink`]: Linux BlueZ through `btleplug`.
//!
//! btleplug is async (tokio); the executor polls synchronously every
//! control period and must never block. So the link owns one thread with a
//! current-thread tokio runtime: the robot side sends it reads over a
//! channel and picks results up with `try_recv`; advertisements land in a
//! shared table the robot side copies. Only opening the link waits (for
//! BlueZ to answer, at most [`OPEN_TIMEOUT`]).
//!
//! A read: find the peripheral among those the scan heard, connect,
//! discover services, read the kind's characteristic (one GATT read, or
//! subscribe and join notifications up to the declared length), then
//! disconnect, whatever happened. Each stage has a timeout; a failed
//! attempt is retried [`READ_ATTEMPTS`] times in all. A bad payload is not
//! retried: it is the sensor's answer.
//!
//! Only addresses of the [`Directory`] are connected to; the check is here,
//! in [`BluezLink::start_read`], not only in the executor.

use super::kind::{Access, Assembly};
use super::{BleLink, Directory, Entry};
use crate::robot::{BleAdvert, BlePoll};
use std::collections::{BTreeSet, HashMap};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

/// How long opening waits for BlueZ and its first adapter.
pub const OPEN_TIMEOUT: Duration = Duration::from_secs(10);
/// Attempts at one read (connection failures only), and the pause between.
pub const READ_ATTEMPTS: u32 = 3;
const RETRY_PAUSE: Duration = Duration::from_millis(500);
/// Per stage of an attempt. Rover's choices: a sensor advertising at 1 Hz
/// is heard within 5 s; BlueZ's own connect gives up after about 20 s.
const FIND_TIMEOUT: Duration = Duration::from_secs(5);
const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);
const DISCOVER_TIMEOUT: Duration = Duration::from_secs(5);
const TRANSFER_TIMEOUT: Duration = Duration::from_secs(5);
const DISCONNECT_TIMEOUT: Duration = Duration::from_secs(3);
/// An advertisement older than this is no longer "heard now".
const ADVERT_FRESH: Duration = Duration::from_secs(3);
/// RSSI when BlueZ has none (HCI's "not available" is 127; a floor that
/// loses every strength comparison is safer here).
const RSSI_UNKNOWN_DBM: f64 = -127.0;

type Heard = Arc<Mutex<HashMap<String, (f64, Instant)>>>;

struct ReadJob {
    id: u64,
    entry: Entry,
}

enum State {
    Idle,
    Waiting(u64),
    Over(BlePoll),
}

pub struct BluezLink {
    directory: Directory,
    jobs: tokio::sync::mpsc::UnboundedSender<ReadJob>,
    results: mpsc::Receiver<(u64, BlePoll)>,
    heard: Heard,
    state: State,
    next_id: u64,
    /// Unlisted devices already logged (once each).
    logged: BTreeSet<String>,
}

impl BluezLink {
    /// Reach BlueZ, take its first adapter and start scanning. `Err` says
    /// why there is no link, starting "no BLE adapter: ".
    pub fn open(directory: Directory) -> Result<BluezLink, String> {
        let (jobs, job_rx) = tokio::sync::mpsc::unbounded_channel();
        let (result_tx, results) = mpsc::channel();
        let (ready_tx, ready_rx) = mpsc::channel();
        let heard: Heard = Arc::default();
        let heard_worker = heard.clone();
        std::thread::Builder::new()
            .name("ble".into())
            .spawn(move || worker(job_rx, result_tx, ready_tx, heard_worker))
            .map_err(|e| format!("no BLE adapter: cannot start the BLE thread: {e}"))?;
        match ready_rx.recv_timeout(OPEN_TIMEOUT) {
            Ok(Ok(())) => Ok(BluezLink {
                directory,
                jobs,
                results,
                heard,
                state: State::Idle,
                next_id: 0,
                logged: BTreeSet::new(),
            }),
            Ok(Err(why)) => Err(why),
            Err(_) => Err(format!(
                "no BLE adapter: BlueZ did not answer within {} s",
                OPEN_TIMEOUT.as_secs()
            )),
        }
    }
}

impl BleLink for BluezLink {
    fn scan(&mut self) -> Vec<BleAdvert> {
        let now = Instant::now();
        let mut heard: Vec<BleAdvert> = match self.heard.lock() {
            Ok(table) => table
                .iter()
                .filter(|(_, (_, at))| now.duration_since(*at) <= ADVERT_FRESH)
                .map(|(address, (rssi_dbm, _))| BleAdvert {
                    address: address.clone(),
                    rssi_dbm: *rssi_dbm,
                })
                .collect(),
            Err(_) => Vec::new(),
        };
        heard.sort_by(|a, b| a.address.cmp(&b.address));
        for a in &heard {
            if self.directory.lookup(&a.address).is_none() && self.logged.insert(a.address.clone())
            {
                eprintln!(
                    "ble: heard {} ({:.0} dBm), which the map bundle does not list: never connected to",
                    a.address, a.rssi_dbm
                );
            }
        }
        heard
    }

    fn start_read(&mut self, address: &str) {
        let Some(entry) = self.directory.lookup(address).cloned() else {
            let why = super::refusal(&self.directory, address).unwrap_or_default();
            self.state = State::Over(BlePoll::Failed(why));
            return;
        };
        self.next_id += 1;
        let id = self.next_id;
        self.state = match self.jobs.send(ReadJob { id, entry }) {
            Ok(()) => State::Waiting(id),
            Err(_) => State::Over(BlePoll::Failed("the BLE thread has stopped".into())),
        };
    }

    fn poll(&mut self) -> BlePoll {
        while let Ok((id, result)) = self.results.try_recv() {
            if matches!(self.state, State::Waiting(w) if w == id) {
                self.state = State::Over(result);
            }
        }
        match &self.state {
            State::Idle => BlePoll::Failed("no read started".into()),
            State::Waiting(_) => BlePoll::Pending,
            State::Over(r) => r.clone(),
        }
    }
}

fn worker(
    mut jobs: tokio::sync::mpsc::UnboundedReceiver<ReadJob>,
    results: mpsc::Sender<(u64, BlePoll)>,
    ready: mpsc::Sender<Result<(), String>>,
    heard: Heard,
) {
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            let _ = ready.send(Err(format!("no BLE adapter: cannot start tokio: {e}")));
            return;
        }
    };
    runtime.block_on(async move {
        let adapter = match first_adapter().await {
            Ok(a) => a,
            Err(why) => {
                let _ = ready.send(Err(why));
                return;
            }
        };
        let _ = ready.send(Ok(()));
        tokio::spawn(listen(adapter.clone(), heard.clone()));
        while let Some(job) = jobs.recv().await {
            let result = read_with_retries(&adapter, &job.entry, &heard).await;
            if results.send((job.id, result)).is_err() {
                break;
            }
        }
        use btleplug::api::Central as _;
        let _ = tokio::time::timeout(DISCONNECT_TIMEOUT, adapter.stop_scan()).await;
    });
}

async fn first_adapter() -> Result<btleplug::platform::Adapter, String> {
    use btleplug::api::{Central as _, Manager as _, ScanFilter};
    let within = |what: &str| format!("no BLE adapter: BlueZ did not answer {what} in time");
    let manager = tokio::time::timeout(OPEN_TIMEOUT, btleplug::platform::Manager::new())
        .await
        .map_err(|_| within("D-Bus"))?
        .map_err(|e| {
            format!(
                "no BLE adapter: cannot reach BlueZ on the D-Bus system bus ({e}); is bluetoothd running?"
            )
        })?;
    let adapters = tokio::time::timeout(OPEN_TIMEOUT, manager.adapters())
        .await
        .map_err(|_| within("for its adapters"))?
        .map_err(|e| format!("no BLE adapter: BlueZ cannot list its adapters ({e})"))?;
    let adapter = adapters.into_iter().next().ok_or(
        "no BLE adapter: BlueZ has none (is a Bluetooth adapter plugged in and powered? `bluetoothctl list`)",
    )?;
    tokio::time::timeout(OPEN_TIMEOUT, adapter.start_scan(ScanFilter::default()))
        .await
        .map_err(|_| within("to start a scan"))?
        .map_err(|e| format!("no BLE adapter: cannot start a scan ({e})"))?;
    Ok(adapter)
}

/// Keep the table of what is advertising, from the adapter's events.
async fn listen(adapter: btleplug::platform::Adapter, heard: Heard) {
    use btleplug::api::{Central as _, CentralEvent, Peripheral as _};
    use futures::StreamExt as _;
    let Ok(mut events) = adapter.events().await else {
        return;
    };
    while let Some(event) = events.next().await {
        let id = match event {
            CentralEvent::DeviceDiscovered(id) | CentralEvent::DeviceUpdated(id) => id,
            _ => continue,
        };
        let Ok(p) = adapter.peripheral(&id).await else {
            continue;
        };
        if let Ok(Some(props)) = p.properties().await
            && let Some(rssi) = props.rssi
            && let Ok(mut table) = heard.lock()
        {
            table.insert(props.address.to_string(), (f64::from(rssi), Instant::now()));
        }
    }
}

async fn read_with_retries(
    adapter: &btleplug::platform::Adapter,
    entry: &Entry,
    heard: &Heard,
) -> BlePoll {
    let mut why = String::new();
    for attempt in 1..=READ_ATTEMPTS {
        if attempt > 1 {
            tokio::time::sleep(RETRY_PAUSE).await;
        }
        match read_once(adapter, entry).await {
            Ok(raw) => {
                let rssi_dbm = heard
                    .lock()
                    .ok()
                    .and_then(|t| t.get(&entry.address).map(|(r, _)| *r))
                    .unwrap_or(RSSI_UNKNOWN_DBM);
                return match super::reading(entry, rssi_dbm, raw) {
                    Ok(r) => BlePoll::Done(r),
                    Err(e) => BlePoll::Failed(e),
                };
            }
            Err(Failure::Final(e)) => return BlePoll::Failed(e),
            Err(Failure::Retry(e)) => why = e,
        }
    }
    BlePoll::Failed(format!("{why} ({READ_ATTEMPTS} attempts)"))
}

enum Failure {
    Retry(String),
    Final(String),
}

async fn read_once(
    adapter: &btleplug::platform::Adapter,
    entry: &Entry,
) -> Result<Vec<u8>, Failure> {
    use btleplug::api::{Central as _, Peripheral as _};
    let deadline = tokio::time::Instant::now() + FIND_TIMEOUT;
    let peripheral = loop {
        let found = adapter.peripherals().await.ok().and_then(|ps| {
            ps.into_iter()
                .find(|p| p.address().to_string().eq_ignore_ascii_case(&entry.address))
        });
        if let Some(p) = found {
            break p;
        }
        if tokio::time::Instant::now() >= deadline {
            return Err(Failure::Retry(format!(
                "{} was not heard within {} s",
                entry.address,
                FIND_TIMEOUT.as_secs()
            )));
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    match tokio::time::timeout(CONNECT_TIMEOUT, peripheral.connect()).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(Failure::Retry(format!("connection failed: {e}"))),
        Err(_) => {
            let _ = tokio::time::timeout(DISCONNECT_TIMEOUT, peripheral.disconnect()).await;
            return Err(Failure::Retry(format!(
                "connection failed: no answer within {} s",
                CONNECT_TIMEOUT.as_secs()
            )));
        }
    }
    let result = transfer(&peripheral, entry).await;
    let _ = tokio::time::timeout(DISCONNECT_TIMEOUT, peripheral.disconnect()).await;
    result
}

/// Connected: find the characteristic and fetch the payload.
async fn transfer(
    peripheral: &btleplug::platform::Peripheral,
    entry: &Entry,
) -> Result<Vec<u8>, Failure> {
    use btleplug::api::Peripheral as _;
    use futures::StreamExt as _;
    let timed_out = |what: &str| {
        Failure::Retry(format!(
            "connection lost or silent: {what} took over its timeout"
        ))
    };
    let lost = |e: btleplug::Error| Failure::Retry(format!("connection lost: {e}"));
    tokio::time::timeout(DISCOVER_TIMEOUT, peripheral.discover_services())
        .await
        .map_err(|_| timed_out("service discovery"))?
        .map_err(lost)?;
    let kind = &entry.kind;
    let (service, characteristic) = match (
        uuid::Uuid::try_parse(&kind.service_uuid),
        uuid::Uuid::try_parse(&kind.characteristic_uuid),
    ) {
        (Ok(s), Ok(c)) => (s, c),
        _ => return Err(Failure::Final("the kind's UUIDs do not parse".into())),
    };
    let Some(c) = peripheral
        .characteristics()
        .into_iter()
        .find(|c| c.uuid == characteristic && c.service_uuid == service)
    else {
        return Err(Failure::Final(format!(
            "{} has no characteristic {characteristic} in service {service} (kind {}): is it of another kind?",
            entry.address, entry.kind_name
        )));
    };
    match kind.access {
        Access::Read => {
            let raw = tokio::time::timeout(TRANSFER_TIMEOUT, peripheral.read(&c))
                .await
                .map_err(|_| timed_out("the read"))?
                .map_err(lost)?;
            Ok(raw)
        }
        Access::Notify => {
            let mut stream = tokio::time::timeout(TRANSFER_TIMEOUT, peripheral.notifications())
                .await
                .map_err(|_| timed_out("opening notifications"))?
                .map_err(lost)?;
            tokio::time::timeout(TRANSFER_TIMEOUT, peripheral.subscribe(&c))
                .await
                .map_err(|_| timed_out("subscribing"))?
                .map_err(lost)?;
            let deadline = tokio::time::Instant::now() + TRANSFER_TIMEOUT;
            let mut assembly = Assembly::default();
            let result = loop {
                match tokio::time::timeout_at(deadline, stream.next()).await {
                    Err(_) => break Err(timed_out("the notifications")),
                    Ok(None) => break Err(Failure::Retry("connection lost mid-read".into())),
                    Ok(Some(n)) if n.uuid != characteristic => {}
                    Ok(Some(n)) => match assembly.push(kind, &n.value) {
                        Ok(Some(raw)) => break Ok(raw),
                        Ok(None) => {}
                        Err(e) => {
                            break Err(Failure::Final(format!(
                                "bad payload from {} (kind {}): {e}",
                                entry.address, entry.kind_name
                            )));
                        }
                    },
                }
            };
            let _ = tokio::time::timeout(DISCONNECT_TIMEOUT, peripheral.unsubscribe(&c)).await;
            result
        }
    }
}
