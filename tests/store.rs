//! The readings store end to end: `rover exec` killed with SIGKILL keeps
//! every reading it acknowledged, `--resume` reads no sensor twice and
//! stores no reading twice; `rover readings` as a table, CSV and JSON;
//! `rover readings plot`; bad store files.

mod common;
use common::*;
use rover::exec::record::Reading;
use rover::robot::{BleReading, Pose2};
use rover::store::{NewReading, RunRow, Store};
use std::collections::BTreeSet;
use std::io::BufRead;
use std::path::{Path, PathBuf};

fn readings_json(store: &Path) -> Vec<serde_json::Value> {
    let r = rover(&["readings", "--json", "--store", store.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    serde_json::from_str::<serde_json::Value>(&r.stdout)
        .unwrap()
        .as_array()
        .unwrap()
        .clone()
}

/// `stored reading N: SENSOR ADDRESS: …` → (N, SENSOR).
fn acknowledged(line: &str) -> Option<(u64, String)> {
    let rest = line.trim().strip_prefix("stored reading ")?;
    let (n, rest) = rest.split_once(": ")?;
    Some((n.parse().ok()?, rest.split_whitespace().next()?.to_string()))
}

/// `rover exec --resume RUN --store STORE`.
fn resume(run: &std::path::Path, store: &std::path::Path) -> Run {
    rover(&[
        "exec",
        "--resume",
        run.to_str().unwrap(),
        "--store",
        store.to_str().unwrap(),
    ])
}

/// `rover exec missions/known-sensors.mis` into `out`, with `store`; stdout piped.
fn spawn_known_sensors(out: &std::path::Path, store: &std::path::Path) -> std::process::Child {
    use std::process::{Command, Stdio};
    Command::new(env!("CARGO_BIN_EXE_rover"))
        .args(["exec", "missions/known-sensors.mis", "--out"])
        .arg(out.join("runs"))
        .arg("--store")
        .arg(store)
        .env("XDG_DATA_HOME", data_home())
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Run known-sensors.mis, SIGKILL it right after its `kill_after`-th
/// acknowledged reading, resume it; check the store at each stage.
/// Returns (acknowledged, stored at the kill).
fn kill_and_resume(name: &str, kill_after: usize) -> (usize, usize) {
    let out = temp_dir(name);
    let store = out.join("readings.sqlite");
    let mut child = spawn_known_sensors(&out, &store);
    let mut acked = Vec::new();
    let stdout = child.stdout.take().unwrap();
    for line in std::io::BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if let Some(a) = acknowledged(&line) {
            acked.push(a);
            if acked.len() == kill_after {
                child.kill().unwrap(); // SIGKILL: no handler, no checkpoint, no report
                break;
            }
        }
    }
    let status = child.wait().unwrap();
    assert_eq!(
        acked.len(),
        kill_after,
        "the mission ended before {kill_after} readings"
    );
    assert!(!status.success(), "killed");
    let dir = run_dir(&out.join("runs"));
    assert!(
        !dir.join("report.json").exists(),
        "it died before writing its report"
    );

    let stored = readings_json(&store);
    let stored_keys: BTreeSet<(u64, String)> = stored
        .iter()
        .map(|r| {
            (
                r["seq"].as_u64().unwrap(),
                r["sensor_id"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    for a in &acked {
        assert!(
            stored_keys.contains(a),
            "acknowledged {a:?} is not stored: {stored_keys:?}"
        );
    }
    let at_kill = stored.len();

    let r = resume(&dir, &store);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let again: Vec<(u64, String)> = r.stdout.lines().filter_map(acknowledged).collect();
    for (_, sensor) in &again {
        assert!(
            !stored_keys.iter().any(|(_, s)| s == sensor),
            "{sensor} was read again after the resume\n{}",
            r.stdout
        );
    }
    let all = readings_json(&store);
    let run_ids: BTreeSet<&str> = all.iter().map(|r| r["run_id"].as_str().unwrap()).collect();
    assert_eq!(
        run_ids.len(),
        1,
        "the resumed run continues the same run id"
    );
    let seqs: Vec<u64> = all.iter().map(|r| r["seq"].as_u64().unwrap()).collect();
    assert_eq!(
        seqs,
        (0..all.len() as u64).collect::<Vec<_>>(),
        "each reading once, in order"
    );
    let sensors: BTreeSet<&str> = all
        .iter()
        .map(|r| r["sensor_id"].as_str().unwrap())
        .collect();
    assert_eq!(
        sensors.len(),
        all.len(),
        "no sensor stored twice: {sensors:?}"
    );
    let rep = report(&dir);
    assert_eq!(rep["outcome"], "succeeded");
    assert_eq!(
        rep["readings"].as_array().unwrap().len(),
        all.len(),
        "the report has them all"
    );
    assert!(all.len() >= 4, "every known sensor: {sensors:?}");
    let id = run_ids.iter().next().unwrap();
    let run = Store::open(&store).unwrap().run(id).unwrap().unwrap();
    assert_eq!(run.outcome.as_deref(), Some("succeeded"), "{run:?}");
    assert_eq!(run.run_dir, dir.display().to_string());
    (acked.len(), at_kill)
}

#[cfg(unix)]
#[test]
fn sigkill_loses_no_acknowledged_reading_and_resume_reads_each_sensor_once() {
    // Killed after the first, the second and the third reading.
    for k in 1..=3 {
        let (acked, stored) = kill_and_resume(&format!("kill{k}"), k);
        eprintln!("SIGKILL after reading {k}: {acked} acknowledged, {stored} stored");
        assert!(stored >= acked);
    }
}

fn reading(sensor: &str, scale: f64) -> Reading {
    Reading {
        sensor: Some(sensor.into()),
        sim_time_s: 10.0 * scale,
        reading: BleReading {
            address: format!("AA:BB:CC:00:00:{:02X}", sensor.len()),
            rssi_dbm: -50.0 - scale,
            quantity: "acceleration".into(),
            unit: "m/s^2".into(),
            sample_rate_hz: 1000.0,
            values: vec![scale, -scale, scale],
            raw: None,
        },
    }
}

/// A store with two runs: pump-1 read on 14 and 15 December, fan,"x" once.
fn sample_store(name: &str) -> PathBuf {
    let path = temp_dir(name).join("s.sqlite");
    let mut s = Store::open(&path).unwrap();
    let times = [
        "2026-12-14T08:00:00.000Z",
        "2026-12-15T08:00:00.000Z",
        "2026-12-15T09:30:00.000Z",
    ];
    for (i, run) in ["run-a", "run-b"].iter().enumerate() {
        s.start_run(&RunRow {
            id: run.to_string(),
            mission: "round".into(),
            mission_file: "missions/round.mis".into(),
            run_dir: format!("runs/{run}"),
            started_utc: times[i].into(),
            ended_utc: None,
            outcome: None,
            reason: None,
        })
        .unwrap();
    }
    let rows = [
        ("run-a", 0, "pump-1", times[0], 1.0),
        ("run-b", 0, "pump-1", times[1], 2.0),
        ("run-b", 1, "fan,\"x\"", times[2], 3.0),
    ];
    for (run, seq, sensor, t, scale) in rows {
        let r = reading(sensor, scale);
        s.insert_reading(&NewReading {
            run_id: run,
            seq,
            step_id: Some("1.2"),
            loop_sensor: Some(sensor),
            time_utc: t,
            pose: Pose2 {
                x_m: 1.5,
                y_m: 2.5,
                theta_rad: 0.0,
            },
            raw_payload: None,
            reading: &r,
        })
        .unwrap();
    }
    path
}

#[test]
fn readings_as_table_csv_and_json_with_filters() {
    let store = sample_store("list");
    let st = store.to_str().unwrap();
    let r = rover(&["readings", "--store", st]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(
        r.stdout.lines().count(),
        4,
        "a header and three rows:\n{}",
        r.stdout
    );
    assert!(
        r.stdout.contains("pump-1") && r.stdout.contains("m/s^2"),
        "{}",
        r.stdout
    );

    let r = rover(&["readings", "--csv", "--sensor", "pump-1", "--store", st]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let lines: Vec<&str> = r.stdout.lines().collect();
    assert_eq!(lines.len(), 3, "{}", r.stdout);
    assert!(lines[0].starts_with("id,run_id,seq,"));
    assert!(
        lines[1].contains(",run-a,0,1.2,pump-1,") && lines[1].ends_with(",1 -1 1"),
        "{}",
        lines[1]
    );

    let r = rover(&[
        "readings",
        "--csv",
        "--run",
        "run-b",
        "--since",
        "2026-12-15T09:00:00+00:00",
        "--store",
        st,
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(r.stdout.lines().count(), 2, "{}", r.stdout);
    assert!(
        r.stdout.contains(",\"fan,\"\"x\"\"\","),
        "quoted: {}",
        r.stdout
    );

    let r = rover(&["readings", "--json", "--since", "2026-12-15", "--store", st]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let v = v.as_array().unwrap();
    assert_eq!(v.len(), 2);
    assert_eq!(v[0]["sensor_id"], "pump-1");
    assert_eq!(v[0]["unit"], "m/s^2");
    assert_eq!(v[0]["values"], serde_json::json!([2.0, -2.0, 2.0]));
    assert_eq!(v[0]["raw_payload"], serde_json::Value::Null);
    assert_eq!(v[0]["x_m"], 1.5);
}

#[test]
fn bad_arguments_are_usage_errors() {
    let store = sample_store("badargs");
    let st = store.to_str().unwrap();
    let r = rover(&["readings", "--since", "yesterday", "--store", st]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("`yesterday` is not a time"),
        "{}",
        r.stderr
    );
    let r = rover(&["readings", "--csv", "--json", "--store", st]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    let missing = store.with_file_name("none.sqlite");
    let r = rover(&["readings", "--store", missing.to_str().unwrap()]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("none.sqlite") && r.stderr.contains("no readings store"),
        "{}",
        r.stderr
    );
    assert!(!missing.exists(), "listing creates no store");
}

#[test]
fn plot_writes_a_png_of_the_expected_size() {
    let store = sample_store("plot");
    let png = store.with_file_name("pump-1.png");
    let r = rover(&[
        "readings",
        "plot",
        "pump-1",
        "--png",
        png.to_str().unwrap(),
        "--store",
        store.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width and height, big-endian, right after the chunk header.
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((w, h), (1000, 600));
    assert!(
        bytes.len() > 10_000,
        "axes, labels and a line: {} bytes",
        bytes.len()
    );

    let r = rover(&[
        "readings",
        "plot",
        "pump-9",
        "--png",
        png.to_str().unwrap(),
        "--store",
        store.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 1);
    assert!(
        r.stderr.contains("no readings of sensor `pump-9`"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_corrupt_or_newer_store_is_named_and_left_alone() {
    let dir = temp_dir("badstore");
    let bad = dir.join("bad.sqlite");
    let junk =
        b"not a database at all, but long enough to be mistaken for one........\n".repeat(30);
    std::fs::write(&bad, &junk).unwrap();
    let r = rover(&["readings", "--store", bad.to_str().unwrap()]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("bad.sqlite") && r.stderr.contains("corrupt"),
        "{}",
        r.stderr
    );
    let runs = dir.join("runs");
    let r = rover(&[
        "exec",
        "missions/route.mis",
        "--out",
        runs.to_str().unwrap(),
        "--store",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("bad.sqlite"), "{}", r.stderr);
    assert!(!runs.exists(), "nothing ran");
    assert_eq!(std::fs::read(&bad).unwrap(), junk, "never overwritten");

    let newer = dir.join("newer.sqlite");
    drop(Store::open(&newer).unwrap());
    let c = rusqlite::Connection::open(&newer).unwrap();
    c.execute_batch(&format!(
        "PRAGMA user_version = {}",
        rover::store::SCHEMA_VERSION + 1
    ))
    .unwrap();
    drop(c);
    let r = rover(&["readings", "--store", newer.to_str().unwrap()]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("newer.sqlite") && r.stderr.contains("newer than this rover"),
        "{}",
        r.stderr
    );
}

/// Another process holds the store's write lock when a reading arrives:
/// the run fails saying so (no panic), and resuming once the lock is gone
/// reads every sensor.
#[cfg(unix)]
#[test]
fn a_locked_store_fails_the_run_clearly_and_resume_recovers() {
    let out = temp_dir("locked");
    let store = out.join("readings.sqlite");
    let mut child = spawn_known_sensors(&out, &store);
    // Once the run is recorded (before the robot moves), take the write lock.
    let started = std::time::Instant::now();
    let conn = loop {
        assert!(
            started.elapsed().as_secs() < 30,
            "the run was never recorded"
        );
        if let Ok(c) = rusqlite::Connection::open(&store) {
            let n: rusqlite::Result<i64> =
                c.query_row("SELECT count(*) FROM runs", [], |r| r.get(0));
            if n == Ok(1) {
                c.execute_batch("BEGIN IMMEDIATE").unwrap();
                break c;
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let mut stdout = String::new();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    for line in lines.by_ref() {
        let line = line.unwrap();
        stdout.push_str(&line);
        stdout.push('\n');
        if line.starts_with("mission ") {
            break;
        }
    }
    // The summary is out; let the run record its end.
    conn.execute_batch("ROLLBACK").unwrap();
    drop(conn);
    for line in lines {
        stdout.push_str(&line.unwrap());
        stdout.push('\n');
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(1), "{stdout}");
    assert!(
        !stdout.contains("stored reading"),
        "nothing was stored: {stdout}"
    );
    let dir = run_dir(&out.join("runs"));
    let rep = report(&dir);
    assert_eq!(rep["outcome"], "failed");
    let reason = rep["reason"].as_str().unwrap();
    assert!(
        reason.contains("could not be stored")
            && reason.contains("locked by another process")
            && reason.contains("readings.sqlite"),
        "{reason}"
    );
    assert_eq!(
        rep["readings"].as_array().unwrap().len(),
        0,
        "an unstored reading is not counted"
    );

    let r = resume(&dir, &store);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let all = readings_json(&store);
    assert!(all.len() >= 4, "{all:?}");
}

#[test]
fn pruning_drops_only_messages_sent_before_the_cutoff() {
    let dir = temp_dir("store-prune");
    let store = Store::open(&dir.join("r.sqlite")).unwrap();
    let a = store
        .enqueue("readings/a", &serde_json::json!({ "n": 1 }))
        .unwrap();
    store
        .enqueue("readings/b", &serde_json::json!({ "n": 2 }))
        .unwrap();
    assert!(store.mark_sent(a).unwrap());
    let now = rover::store::time::now_ms();
    // Sent just now: kept by a cutoff in the past.
    assert_eq!(store.prune_sent(now - 60_000).unwrap(), 0);
    // A cutoff past it drops it, and never the unsent one.
    assert_eq!(store.prune_sent(now + 60_000).unwrap(), 1);
    assert_eq!(store.prune_sent(now + 60_000).unwrap(), 0);
    assert_eq!(store.pending_count().unwrap(), 1);
    assert_eq!(store.pending(10).unwrap()[0].topic, "readings/b");
}
