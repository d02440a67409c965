//! The readings store: one SQLite file per robot that keeps every reading,
//! every run and each run's step outcomes, and an outbox of messages for the
//! plant's broker.
//!
//! Durability: WAL journal with `synchronous=FULL`, and each reading is
//! committed in its own transaction as it arrives, so a reading the executor
//! has acknowledged (printed) survives a kill or a power cut. A reading is
//! unique by `(run_id, seq)`, `seq` being its place in its run: a resumed
//! run continues the same run id and numbering, so storing a reading twice
//! is a no-op.
//!
//! The outbox: inserting a reading also queues its JSON on topic
//! `readings/<sensor-or-address>` in the same transaction, so a message
//! exists for every stored reading even while no broker is reachable; the
//! publisher sends [`Store::pending`] and calls [`Store::mark_sent`].
//!
//! Every error names the file; a file that is not a rover store is never
//! written to.

pub mod time;

use crate::exec::record::{Reading, StepRecord};
use crate::robot::{BleReading, Pose2};
use rusqlite::{Connection, ErrorCode, OpenFlags, OptionalExtension, params};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Schema migrations, in order: entry `i` takes a store from version `i`
/// to `i + 1` (`PRAGMA user_version`). Append only; never edit a shipped one.
const MIGRATIONS: &[&str] = &[
    // v1
    "CREATE TABLE runs (
        id TEXT PRIMARY KEY,
        mission TEXT NOT NULL,
        mission_file TEXT NOT NULL,
        run_dir TEXT NOT NULL,
        started_utc TEXT NOT NULL,
        ended_utc TEXT,
        outcome TEXT,
        reason TEXT
    );
    CREATE TABLE steps (
        run_id TEXT NOT NULL REFERENCES runs(id),
        step_id TEXT NOT NULL,
        line INTEGER NOT NULL,
        text TEXT NOT NULL,
        status TEXT NOT NULL,
        reason TEXT,
        runs INTEGER NOT NULL,
        PRIMARY KEY (run_id, step_id)
    );
    CREATE TABLE readings (
        id INTEGER PRIMARY KEY,
        run_id TEXT NOT NULL REFERENCES runs(id),
        seq INTEGER NOT NULL,
        step_id TEXT,
        loop_sensor TEXT,
        sensor_id TEXT,
        ble_address TEXT NOT NULL,
        time_utc TEXT NOT NULL,
        sim_time_s REAL NOT NULL,
        x_m REAL NOT NULL,
        y_m REAL NOT NULL,
        theta_rad REAL NOT NULL,
        rssi_dbm REAL NOT NULL,
        raw_payload BLOB,
        quantity TEXT NOT NULL,
        unit TEXT NOT NULL,
        sample_rate_hz REAL NOT NULL,
        values_json TEXT NOT NULL,
        UNIQUE (run_id, seq)
    );
    CREATE INDEX readings_by_sensor ON readings (sensor_id, time_utc);
    CREATE INDEX readings_by_address ON readings (ble_address, time_utc);
    CREATE TABLE outbox (
        id INTEGER PRIMARY KEY,
        topic TEXT NOT NULL,
        payload TEXT NOT NULL,
        created_utc TEXT NOT NULL,
        sent_utc TEXT
    );
    CREATE INDEX outbox_pending ON outbox (id) WHERE sent_utc IS NULL;",
];

/// The schema version this rover writes.
pub const SCHEMA_VERSION: i64 = MIGRATIONS.len() as i64;

/// How long to wait for another process's write lock before giving up.
const BUSY_TIMEOUT_MS: u64 = 5_000;

pub struct Store {
    conn: Connection,
    path: PathBuf,
}

/// A run as the store keeps it.
#[derive(Debug, Clone, Serialize)]
pub struct RunRow {
    pub id: String,
    pub mission: String,
    pub mission_file: String,
    pub run_dir: String,
    pub started_utc: String,
    pub ended_utc: Option<String>,
    pub outcome: Option<String>,
    pub reason: Option<String>,
}

/// A reading to store: what the executor knows when it arrives.
pub struct NewReading<'a> {
    pub run_id: &'a str,
    /// Its place in the run, from 0; with `run_id`, what makes it unique.
    pub seq: u64,
    /// The step that read it (`2.2`).
    pub step_id: Option<&'a str>,
    /// The `for each sensor` entry it was read for (`detected-1` before pairing named it).
    pub loop_sensor: Option<&'a str>,
    pub time_utc: &'a str,
    /// The robot's estimated pose when it arrived.
    pub pose: Pose2,
    /// The bytes the sensor sent; `None` where there are none (the simulator).
    pub raw_payload: Option<&'a [u8]>,
    pub reading: &'a Reading,
}

/// A stored reading.
#[derive(Debug, Clone, Serialize)]
pub struct StoredReading {
    pub id: i64,
    pub run_id: String,
    pub seq: u64,
    pub step_id: Option<String>,
    pub loop_sensor: Option<String>,
    pub sensor_id: Option<String>,
    pub ble_address: String,
    pub time_utc: String,
    pub sim_time_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub rssi_dbm: f64,
    /// Hex in JSON.
    #[serde(serialize_with = "hex_opt")]
    pub raw_payload: Option<Vec<u8>>,
    pub quantity: String,
    pub unit: String,
    pub sample_rate_hz: f64,
    pub values: Vec<f64>,
}

impl StoredReading {
    /// As the executor's record of it.
    pub fn to_reading(&self) -> Reading {
        Reading {
            sensor: self.sensor_id.clone(),
            sim_time_s: self.sim_time_s,
            reading: BleReading {
                address: self.ble_address.clone(),
                rssi_dbm: self.rssi_dbm,
                quantity: self.quantity.clone(),
                unit: self.unit.clone(),
                sample_rate_hz: self.sample_rate_hz,
                values: self.values.clone(),
                raw: self.raw_payload.clone(),
            },
        }
    }

    /// The root mean square of the values (`NaN` for none).
    pub fn rms(&self) -> f64 {
        if self.values.is_empty() {
            return f64::NAN;
        }
        (self.values.iter().map(|v| v * v).sum::<f64>() / self.values.len() as f64).sqrt()
    }
}

fn hex_opt<S: serde::Serializer>(v: &Option<Vec<u8>>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        None => s.serialize_none(),
        Some(b) => s.serialize_str(&b.iter().map(|x| format!("{x:02x}")).collect::<String>()),
    }
}

/// Which readings `rover readings` lists; `None` is any.
#[derive(Debug, Default, Clone)]
pub struct Filter {
    /// A sensor id or a BLE address (any case).
    pub sensor: Option<String>,
    /// RFC 3339 UTC as the store writes it (`time::format_ms`).
    pub since_utc: Option<String>,
    pub run: Option<String>,
}

/// A message waiting for the broker.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutboxEntry {
    pub id: i64,
    pub topic: String,
    pub payload: String,
    pub created_utc: String,
}

/// The store's file when `--store` is not given:
/// `$XDG_DATA_HOME/rover/readings.sqlite`, else
/// `~/.local/share/rover/readings.sqlite`.
pub fn default_path() -> Result<PathBuf, String> {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(d) = var("XDG_DATA_HOME").filter(|p| p.is_absolute()) {
        return Ok(d.join("rover/readings.sqlite"));
    }
    match var("HOME") {
        Some(h) => Ok(h.join(".local/share/rover/readings.sqlite")),
        None => Err(
            "neither XDG_DATA_HOME nor HOME is set: give the readings store with --store PATH"
                .into(),
        ),
    }
}

/// The outbox topic of a reading, below the publisher's prefix: MQTT's
/// wildcards and level separator in a name become `_`.
pub fn reading_topic(sensor: Option<&str>, address: &str) -> String {
    format!("readings/{}", topic_level(sensor.unwrap_or(address)))
}

/// A name as one MQTT topic level: the wildcards and the level separator
/// become `_`, so no sensor, run or step name can reach another topic.
pub fn topic_level(name: &str) -> String {
    name.chars()
        .map(|c| {
            if matches!(c, '/' | '+' | '#') || c.is_control() {
                '_'
            } else {
                c
            }
        })
        .collect()
}

impl Store {
    /// Open the store at `path`, creating it (and its folder) if missing,
    /// and bring its schema up to date.
    pub fn open(path: &Path) -> Result<Store, String> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                format!(
                    "{}: cannot create the store's folder: {}",
                    path.display(),
                    crate::yaml::io_reason(&e)
                )
            })?;
        }
        Store::open_with(
            path,
            OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_CREATE,
        )
    }

    /// Open an existing store (`rover readings`): a missing file is an error.
    pub fn open_existing(path: &Path) -> Result<Store, String> {
        if !path.is_file() {
            return Err(format!(
                "{}: no readings store there (runs create it; --store PATH names another)",
                path.display()
            ));
        }
        Store::open_with(path, OpenFlags::SQLITE_OPEN_READ_WRITE)
    }

    fn open_with(path: &Path, flags: OpenFlags) -> Result<Store, String> {
        let fail = |e: rusqlite::Error| describe(path, "cannot open", &e);
        let conn = Connection::open_with_flags(path, flags | OpenFlags::SQLITE_OPEN_NO_MUTEX)
            .map_err(fail)?;
        conn.busy_timeout(std::time::Duration::from_millis(BUSY_TIMEOUT_MS))
            .map_err(fail)?;
        let mut store = Store {
            conn,
            path: path.to_path_buf(),
        };
        // Refuse a foreign or newer file before anything writes to it
        // (switching to WAL writes the header).
        store.check_version()?;
        let mode = store.set_wal()?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(format!(
                "{}: SQLite refused WAL mode (journal mode `{mode}`): is the file on a network file system?",
                path.display()
            ));
        }
        store
            .conn
            .execute_batch("PRAGMA synchronous=FULL; PRAGMA foreign_keys=ON;")
            .map_err(|e| store.err("cannot set the pragmas", &e))?;
        store.migrate()?;
        Ok(store)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Switch to WAL. SQLite answers busy at once, without its busy handler,
    /// when rovers opening a fresh store together switch it at the same
    /// moment, so retry here up to the same timeout.
    fn set_wal(&self) -> Result<String, String> {
        let deadline =
            std::time::Instant::now() + std::time::Duration::from_millis(BUSY_TIMEOUT_MS);
        loop {
            match self
                .conn
                .query_row("PRAGMA journal_mode=WAL", [], |r| r.get::<_, String>(0))
            {
                Ok(mode) => return Ok(mode),
                Err(e)
                    if matches!(
                        e.sqlite_error_code(),
                        Some(ErrorCode::DatabaseBusy | ErrorCode::DatabaseLocked)
                    ) && std::time::Instant::now() < deadline =>
                {
                    std::thread::sleep(std::time::Duration::from_millis(10));
                }
                Err(e) => return Err(self.err("cannot set WAL mode", &e)),
            }
        }
    }

    fn err(&self, what: &str, e: &rusqlite::Error) -> String {
        describe(&self.path, what, e)
    }

    #[cfg(test)]
    fn user_version(&self) -> Result<i64, String> {
        self.conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(|e| self.err("cannot read the schema version", &e))
    }

    fn check_version(&self) -> Result<i64, String> {
        // One statement, so one snapshot: read apart, another rover's
        // migration could commit between the version and the table count.
        let (v, tables): (i64, i64) = self
            .conn
            .query_row(
                "SELECT (SELECT user_version FROM pragma_user_version), \
                        (SELECT count(*) FROM sqlite_master WHERE name NOT LIKE 'sqlite_%')",
                [],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .map_err(|e| self.err("cannot read the schema version", &e))?;
        if v > SCHEMA_VERSION {
            return Err(format!(
                "{}: the store's schema is version {v}, newer than this rover's ({SCHEMA_VERSION}); use a newer rover, or another --store",
                self.path.display()
            ));
        }
        if v == 0 && tables > 0 {
            return Err(format!(
                "{}: a SQLite database, but not a rover readings store (it has tables and no schema version); rover leaves it alone: give another --store",
                self.path.display()
            ));
        }
        Ok(v)
    }

    /// Apply the migrations the file lacks, all in one transaction.
    fn migrate(&mut self) -> Result<(), String> {
        let path = self.path.clone();
        let tx = self
            .conn
            .transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)
            .map_err(|e| describe(&path, "cannot migrate", &e))?;
        // Read again under the write lock: another rover may have migrated it.
        let v: i64 = tx
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(|e| describe(&path, "cannot read the schema version", &e))?;
        if v >= SCHEMA_VERSION {
            return Ok(());
        }
        for (i, sql) in MIGRATIONS.iter().enumerate().skip(v as usize) {
            tx.execute_batch(sql).map_err(|e| {
                describe(&path, &format!("migration to schema v{} failed", i + 1), &e)
            })?;
        }
        tx.pragma_update(None, "user_version", SCHEMA_VERSION)
            .map_err(|e| describe(&path, "cannot set the schema version", &e))?;
        tx.commit()
            .map_err(|e| describe(&path, "cannot commit the migration", &e))
    }

    pub fn run(&self, id: &str) -> Result<Option<RunRow>, String> {
        self.conn
            .query_row(
                "SELECT id, mission, mission_file, run_dir, started_utc, ended_utc, outcome, reason FROM runs WHERE id = ?1",
                [id],
                |r| {
                    Ok(RunRow {
                        id: r.get(0)?,
                        mission: r.get(1)?,
                        mission_file: r.get(2)?,
                        run_dir: r.get(3)?,
                        started_utc: r.get(4)?,
                        ended_utc: r.get(5)?,
                        outcome: r.get(6)?,
                        reason: r.get(7)?,
                    })
                },
            )
            .optional()
            .map_err(|e| self.err("cannot read the runs", &e))
    }

    /// A new run: under `run.id`, or with a suffix (`~2`, `~3`, …) when the
    /// store has a run by that name (another `--out`, the same second).
    /// Atomic, so two rovers sharing a store never share a run. Its id.
    pub fn create_run(&self, run: &RunRow) -> Result<String, String> {
        for n in 1..1000 {
            let id = if n == 1 {
                run.id.clone()
            } else {
                format!("{}~{n}", run.id)
            };
            let r = self.conn.execute(
                "INSERT INTO runs (id, mission, mission_file, run_dir, started_utc) VALUES (?1, ?2, ?3, ?4, ?5)",
                params![id, run.mission, run.mission_file, run.run_dir, run.started_utc],
            );
            match r {
                Ok(_) => return Ok(id),
                Err(e) if e.sqlite_error_code() == Some(ErrorCode::ConstraintViolation) => continue,
                Err(e) => return Err(self.err("cannot record the run", &e)),
            }
        }
        Err(format!(
            "{}: a thousand runs are named {}",
            self.path.display(),
            run.id
        ))
    }

    /// A run begins, or a resumed one goes on (its end is cleared).
    pub fn start_run(&self, run: &RunRow) -> Result<(), String> {
        self.conn
            .execute(
                "INSERT INTO runs (id, mission, mission_file, run_dir, started_utc)
                 VALUES (?1, ?2, ?3, ?4, ?5)
                 ON CONFLICT (id) DO UPDATE SET ended_utc = NULL, outcome = NULL, reason = NULL",
                params![
                    run.id,
                    run.mission,
                    run.mission_file,
                    run.run_dir,
                    run.started_utc
                ],
            )
            .map(|_| ())
            .map_err(|e| self.err("cannot record the run", &e))
    }

    /// A run ended: its outcome and every step's, in one transaction.
    pub fn finish_run(
        &mut self,
        id: &str,
        outcome: &str,
        reason: Option<&str>,
        steps: &[StepRecord],
    ) -> Result<(), String> {
        let path = self.path.clone();
        let fail = |e: rusqlite::Error| describe(&path, "cannot record the run's end", &e);
        let tx = self.conn.transaction().map_err(fail)?;
        tx.execute(
            "UPDATE runs SET ended_utc = ?2, outcome = ?3, reason = ?4 WHERE id = ?1",
            params![id, time::now_rfc3339(), outcome, reason],
        )
        .map_err(fail)?;
        tx.execute("DELETE FROM steps WHERE run_id = ?1", [id])
            .map_err(fail)?;
        for s in steps {
            let status = serde_json::to_value(s.status)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default();
            tx.execute(
                "INSERT INTO steps (run_id, step_id, line, text, status, reason, runs) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                params![id, s.id, s.line as i64, s.text, status, s.reason, s.runs],
            )
            .map_err(fail)?;
        }
        tx.commit().map_err(fail)
    }

    /// Store a reading and queue its message, in one durable transaction.
    /// `Ok(false)`: the run already has a reading at this `seq` (nothing changes).
    pub fn insert_reading(&mut self, r: &NewReading) -> Result<bool, String> {
        let path = self.path.clone();
        let fail = |e: rusqlite::Error| describe(&path, "cannot store the reading", &e);
        let b = &r.reading.reading;
        let values =
            serde_json::to_string(&b.values).map_err(|e| format!("{}: {e}", path.display()))?;
        let tx = self.conn.transaction().map_err(fail)?;
        let added = tx
            .execute(
                "INSERT INTO readings (run_id, seq, step_id, loop_sensor, sensor_id, ble_address, time_utc,
                    sim_time_s, x_m, y_m, theta_rad, rssi_dbm, raw_payload, quantity, unit, sample_rate_hz, values_json)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17)
                 ON CONFLICT (run_id, seq) DO NOTHING",
                params![
                    r.run_id,
                    r.seq as i64,
                    r.step_id,
                    r.loop_sensor,
                    r.reading.sensor,
                    b.address,
                    r.time_utc,
                    r.reading.sim_time_s,
                    r.pose.x_m,
                    r.pose.y_m,
                    r.pose.theta_rad,
                    b.rssi_dbm,
                    r.raw_payload,
                    b.quantity,
                    b.unit,
                    b.sample_rate_hz,
                    values,
                ],
            )
            .map_err(fail)?;
        if added == 0 {
            return Ok(false);
        }
        let payload = serde_json::json!({
            // Subscribers drop repeats by this id (QoS 1 may deliver twice).
            "reading_id": format!("{}/{}", r.run_id, r.seq),
            "run_id": r.run_id,
            "seq": r.seq,
            "sensor_id": r.reading.sensor,
            "ble_address": b.address,
            "time_utc": r.time_utc,
            "sim_time_s": r.reading.sim_time_s,
            "pose": { "x_m": r.pose.x_m, "y_m": r.pose.y_m, "theta_rad": r.pose.theta_rad },
            "rssi_dbm": b.rssi_dbm,
            "quantity": b.quantity,
            "unit": b.unit,
            "sample_rate_hz": b.sample_rate_hz,
            "values": b.values,
        });
        enqueue_in(
            &tx,
            &reading_topic(r.reading.sensor.as_deref(), &b.address),
            &payload,
        )
        .map_err(fail)?;
        tx.commit().map_err(fail)?;
        Ok(true)
    }

    /// Readings that match, oldest first.
    pub fn readings(&self, f: &Filter) -> Result<Vec<StoredReading>, String> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT id, run_id, seq, step_id, loop_sensor, sensor_id, ble_address, time_utc, sim_time_s,
                        x_m, y_m, theta_rad, rssi_dbm, raw_payload, quantity, unit, sample_rate_hz, values_json
                 FROM readings
                 WHERE (?1 IS NULL OR sensor_id = ?1 COLLATE NOCASE OR ble_address = ?1 COLLATE NOCASE)
                   AND (?2 IS NULL OR time_utc >= ?2)
                   AND (?3 IS NULL OR run_id = ?3)
                 ORDER BY time_utc, run_id, seq",
            )
            .map_err(|e| self.err("cannot read the readings", &e))?;
        let rows = stmt
            .query_map(params![f.sensor, f.since_utc, f.run], |r| {
                let values: String = r.get(17)?;
                Ok((
                    StoredReading {
                        id: r.get(0)?,
                        run_id: r.get(1)?,
                        seq: r.get::<_, i64>(2)? as u64,
                        step_id: r.get(3)?,
                        loop_sensor: r.get(4)?,
                        sensor_id: r.get(5)?,
                        ble_address: r.get(6)?,
                        time_utc: r.get(7)?,
                        sim_time_s: r.get(8)?,
                        x_m: r.get(9)?,
                        y_m: r.get(10)?,
                        theta_rad: r.get(11)?,
                        rssi_dbm: r.get(12)?,
                        raw_payload: r.get(13)?,
                        quantity: r.get(14)?,
                        unit: r.get(15)?,
                        sample_rate_hz: r.get(16)?,
                        values: Vec::new(),
                    },
                    values,
                ))
            })
            .map_err(|e| self.err("cannot read the readings", &e))?;
        let mut out = Vec::new();
        for row in rows {
            let (mut reading, values) =
                row.map_err(|e| self.err("cannot read the readings", &e))?;
            reading.values = serde_json::from_str(&values).map_err(|e| {
                format!(
                    "{}: reading {} has values that are not a JSON list of numbers: {e}",
                    self.path.display(),
                    reading.id
                )
            })?;
            out.push(reading);
        }
        Ok(out)
    }

    /// A run's readings, in order.
    pub fn run_readings(&self, run_id: &str) -> Result<Vec<StoredReading>, String> {
        let mut r = self.readings(&Filter {
            run: Some(run_id.to_string()),
            ..Filter::default()
        })?;
        r.sort_by_key(|r| r.seq);
        Ok(r)
    }

    /// Queue a message for the broker; its id.
    pub fn enqueue(&self, topic: &str, payload: &serde_json::Value) -> Result<i64, String> {
        enqueue_in(&self.conn, topic, payload).map_err(|e| self.err("cannot queue the message", &e))
    }

    /// Messages not yet sent, oldest first.
    pub fn pending(&self, limit: usize) -> Result<Vec<OutboxEntry>, String> {
        self.pending_after(i64::MIN, limit)
    }

    /// Up to `limit` unsent messages with ids above `after`, oldest first:
    /// the publisher's next batch while earlier ones await their PUBACK.
    pub fn pending_after(&self, after: i64, limit: usize) -> Result<Vec<OutboxEntry>, String> {
        let fail = |e: rusqlite::Error| self.err("cannot read the outbox", &e);
        let mut stmt = self
            .conn
            .prepare("SELECT id, topic, payload, created_utc FROM outbox WHERE sent_utc IS NULL AND id > ?1 ORDER BY id LIMIT ?2")
            .map_err(fail)?;
        let rows = stmt
            .query_map(params![after, limit.min(i64::MAX as usize) as i64], |r| {
                Ok(OutboxEntry {
                    id: r.get(0)?,
                    topic: r.get(1)?,
                    payload: r.get(2)?,
                    created_utc: r.get(3)?,
                })
            })
            .map_err(fail)?;
        rows.collect::<Result<_, _>>().map_err(fail)
    }

    /// How many messages await the broker.
    pub fn pending_count(&self) -> Result<u64, String> {
        self.conn
            .query_row(
                "SELECT COUNT(*) FROM outbox WHERE sent_utc IS NULL",
                [],
                |r| r.get::<_, i64>(0),
            )
            .map(|n| n.max(0) as u64)
            .map_err(|e| self.err("cannot read the outbox", &e))
    }

    /// Forget messages the broker acknowledged before `before_ms` (Unix
    /// ms): the outbox would otherwise grow by every message ever sent.
    /// Unsent ones are never touched. Returns how many went.
    pub fn prune_sent(&self, before_ms: i64) -> Result<usize, String> {
        // RFC 3339 UTC stamps of one width compare as text.
        self.conn
            .execute(
                "DELETE FROM outbox WHERE sent_utc IS NOT NULL AND sent_utc < ?1",
                params![time::format_ms(before_ms)],
            )
            .map_err(|e| self.err("cannot prune the outbox", &e))
    }

    /// The broker has the message; `false` when it was already marked (or no such id).
    pub fn mark_sent(&self, id: i64) -> Result<bool, String> {
        self.conn
            .execute(
                "UPDATE outbox SET sent_utc = ?2 WHERE id = ?1 AND sent_utc IS NULL",
                params![id, time::now_rfc3339()],
            )
            .map(|n| n > 0)
            .map_err(|e| self.err("cannot mark the message sent", &e))
    }
}

fn enqueue_in(
    conn: &Connection,
    topic: &str,
    payload: &serde_json::Value,
) -> rusqlite::Result<i64> {
    conn.execute(
        "INSERT INTO outbox (topic, payload, created_utc) VALUES (?1, ?2, ?3)",
        params![topic, payload.to_string(), time::now_rfc3339()],
    )?;
    Ok(conn.last_insert_rowid())
}

/// An SQLite error as a technician reads it: the file, what failed, and
/// for the failures with a remedy, the remedy.
fn describe(path: &Path, what: &str, e: &rusqlite::Error) -> String {
    let p = path.display();
    match e.sqlite_error_code() {
        Some(ErrorCode::NotADatabase | ErrorCode::DatabaseCorrupt) => format!(
            "{p}: not a readings store, or corrupt ({e}); rover leaves the file as it is: move it aside (`sqlite3 FILE .recover` may save its rows) or give another --store"
        ),
        Some(ErrorCode::DatabaseBusy | ErrorCode::DatabaseLocked) => format!(
            "{p}: {what}: the store is locked by another process (another rover?) for over {} s; let it finish or stop it, then run again",
            BUSY_TIMEOUT_MS / 1000
        ),
        Some(ErrorCode::DiskFull) => format!(
            "{p}: {what}: the disk is full; free space and run again (what is stored is kept)"
        ),
        Some(ErrorCode::ReadOnly) => format!("{p}: {what}: the file is read-only"),
        Some(ErrorCode::CannotOpen) => format!("{p}: {what}: cannot open the file ({e})"),
        _ => format!("{p}: {what}: {e}"),
    }
}

#[cfg(test)]
mod tests;
