use super::*;
use crate::exec::record::{StepRecord, StepStatus};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rover-store-unit-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("readings.sqlite")
}

fn run_row(id: &str) -> RunRow {
    RunRow {
        id: id.into(),
        mission: "m".into(),
        mission_file: "missions/m.mis".into(),
        run_dir: "runs/x".into(),
        started_utc: time::now_rfc3339(),
        ended_utc: None,
        outcome: None,
        reason: None,
    }
}

fn reading(sensor: &str) -> Reading {
    Reading {
        sensor: Some(sensor.into()),
        sim_time_s: 12.5,
        reading: BleReading {
            address: "AA:BB:CC:00:00:01".into(),
            rssi_dbm: -55.0,
            quantity: "acceleration".into(),
            unit: "m/s^2".into(),
            sample_rate_hz: 1000.0,
            values: vec![3.0, -4.0],
            raw: None,
        },
    }
}

fn insert(s: &mut Store, run: &str, seq: u64, r: &Reading) -> bool {
    s.insert_reading(&NewReading {
        run_id: run,
        seq,
        step_id: Some("1.2"),
        loop_sensor: r.sensor.as_deref(),
        time_utc: &time::now_rfc3339(),
        pose: Pose2 {
            x_m: 1.0,
            y_m: 2.0,
            theta_rad: 0.5,
        },
        raw_payload: None,
        reading: r,
    })
    .unwrap()
}

#[test]
fn a_new_store_is_at_the_latest_version_in_wal_mode() {
    let path = temp("new");
    let s = Store::open(&path).unwrap();
    assert_eq!(s.user_version().unwrap(), SCHEMA_VERSION);
    let mode: String = s
        .conn
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
    let sync: i64 = s
        .conn
        .query_row("PRAGMA synchronous", [], |r| r.get(0))
        .unwrap();
    assert_eq!(sync, 2, "FULL");
    drop(s);
    // Opening again migrates nothing and keeps the version.
    assert_eq!(
        Store::open(&path).unwrap().user_version().unwrap(),
        SCHEMA_VERSION
    );
}

#[test]
fn an_empty_v0_file_is_migrated() {
    let path = temp("v0");
    std::fs::write(&path, b"").unwrap();
    let s = Store::open_existing(&path).unwrap();
    assert_eq!(s.user_version().unwrap(), SCHEMA_VERSION);
    // A v0 database SQLite wrote (header, no tables) too.
    let path = temp("v0-sqlite");
    Connection::open(&path)
        .unwrap()
        .execute_batch("PRAGMA user_version=0; VACUUM;")
        .unwrap();
    assert_eq!(
        Store::open(&path).unwrap().user_version().unwrap(),
        SCHEMA_VERSION
    );
}

#[test]
fn a_store_newer_than_this_rover_is_refused_naming_the_file() {
    let path = temp("future");
    Connection::open(&path)
        .unwrap()
        .execute_batch(&format!("PRAGMA user_version={}", SCHEMA_VERSION + 1))
        .unwrap();
    let e = Store::open(&path).err().unwrap();
    assert!(
        e.contains(&path.display().to_string()) && e.contains("newer"),
        "{e}"
    );
    let v: i64 = Connection::open(&path)
        .unwrap()
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .unwrap();
    assert_eq!(v, SCHEMA_VERSION + 1, "untouched");
}

#[test]
fn a_foreign_database_and_a_non_database_are_left_alone() {
    let path = temp("foreign");
    Connection::open(&path)
        .unwrap()
        .execute_batch("CREATE TABLE t (x)")
        .unwrap();
    let e = Store::open(&path).err().unwrap();
    assert!(e.contains("not a rover readings store"), "{e}");
    let path = temp("garbage");
    let junk = b"this is not sqlite, just some text that is long enough to have a header.......\n"
        .repeat(20);
    std::fs::write(&path, &junk).unwrap();
    let e = Store::open(&path).err().unwrap();
    assert!(
        e.contains(&path.display().to_string()) && e.contains("corrupt"),
        "{e}"
    );
    assert_eq!(std::fs::read(&path).unwrap(), junk, "never overwritten");
}

#[test]
fn a_reading_is_stored_once_per_run_and_seq_with_its_outbox_message() {
    let mut s = Store::open(&temp("once")).unwrap();
    s.start_run(&run_row("r1")).unwrap();
    let r = reading("pump-1");
    assert!(insert(&mut s, "r1", 0, &r));
    assert!(
        !insert(&mut s, "r1", 0, &r),
        "the same (run, seq) again is a no-op"
    );
    assert!(insert(&mut s, "r1", 1, &reading("pump-2")));
    let stored = s.run_readings("r1").unwrap();
    assert_eq!(stored.len(), 2);
    assert_eq!(stored[0].sensor_id.as_deref(), Some("pump-1"));
    assert_eq!(stored[0].values, vec![3.0, -4.0]);
    assert!((stored[0].rms() - 12.5f64.sqrt()).abs() < 1e-12);
    assert_eq!(stored[0].raw_payload, None);
    assert_eq!((stored[0].x_m, stored[0].y_m), (1.0, 2.0));
    let pending = s.pending(10).unwrap();
    assert_eq!(pending.len(), 2, "one message per stored reading");
    assert_eq!(pending[0].topic, "readings/pump-1");
    let msg: serde_json::Value = serde_json::from_str(&pending[0].payload).unwrap();
    assert_eq!(msg["reading_id"], "r1/0");
    assert!(s.mark_sent(pending[0].id).unwrap());
    assert!(!s.mark_sent(pending[0].id).unwrap());
    assert_eq!(s.pending(10).unwrap().len(), 1);
    let id = s
        .enqueue("runs/r1", &serde_json::json!({"outcome": "succeeded"}))
        .unwrap();
    assert_eq!(s.pending(1).unwrap()[0].id, pending[1].id, "oldest first");
    assert_eq!(s.pending(10).unwrap().last().unwrap().id, id);
}

#[test]
fn a_reading_needs_its_run() {
    let mut s = Store::open(&temp("fk")).unwrap();
    let e = s
        .insert_reading(&NewReading {
            run_id: "nope",
            seq: 0,
            step_id: None,
            loop_sensor: None,
            time_utc: "2026-01-01T00:00:00.000Z",
            pose: Pose2::default(),
            raw_payload: None,
            reading: &reading("x"),
        })
        .err()
        .unwrap();
    assert!(e.contains("cannot store the reading"), "{e}");
    assert!(
        s.pending(10).unwrap().is_empty(),
        "the transaction rolled back"
    );
}

#[test]
fn filters_and_run_end() {
    let mut s = Store::open(&temp("filter")).unwrap();
    s.start_run(&run_row("r1")).unwrap();
    s.start_run(&run_row("r2")).unwrap();
    insert(&mut s, "r1", 0, &reading("pump-1"));
    insert(&mut s, "r2", 0, &reading("pump-2"));
    let by = |f: Filter| s.readings(&f).unwrap().len();
    assert_eq!(by(Filter::default()), 2);
    assert_eq!(
        by(Filter {
            sensor: Some("PUMP-1".into()),
            ..Default::default()
        }),
        1
    );
    assert_eq!(
        by(Filter {
            sensor: Some("aa:bb:cc:00:00:01".into()),
            ..Default::default()
        }),
        2
    );
    assert_eq!(
        by(Filter {
            run: Some("r2".into()),
            ..Default::default()
        }),
        1
    );
    assert_eq!(
        by(Filter {
            since_utc: Some("2999-01-01T00:00:00.000Z".into()),
            ..Default::default()
        }),
        0
    );
    let steps = vec![StepRecord {
        id: "1".into(),
        line: 8,
        text: "read ble".into(),
        status: StepStatus::Done,
        reason: None,
        runs: 1,
        progress: None,
        started_at: None,
    }];
    s.finish_run("r1", "succeeded", None, &steps).unwrap();
    s.finish_run("r1", "succeeded", None, &steps).unwrap();
    let run = s.run("r1").unwrap().unwrap();
    assert_eq!(run.outcome.as_deref(), Some("succeeded"));
    let n: i64 = s
        .conn
        .query_row("SELECT count(*) FROM steps WHERE run_id='r1'", [], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(n, 1);
    // Resuming clears the end.
    s.start_run(&run_row("r1")).unwrap();
    assert_eq!(s.run("r1").unwrap().unwrap().outcome, None);
}

#[test]
fn topics_have_no_wildcards() {
    assert_eq!(reading_topic(Some("a/b+#"), "x"), "readings/a_b__");
    assert_eq!(reading_topic(None, "AA:BB"), "readings/AA:BB");
}

#[test]
fn rovers_creating_one_store_at_once_all_open_it() {
    // The race CI met: one rover's migration committed between another's
    // reading of the version and of the tables, which then called the
    // fresh store foreign.
    for round in 0..20 {
        let path = temp(&format!("race-{round}"));
        let barrier = std::sync::Arc::new(std::sync::Barrier::new(6));
        let handles: Vec<_> = (0..6)
            .map(|_| {
                let (path, barrier) = (path.clone(), barrier.clone());
                std::thread::spawn(move || {
                    barrier.wait();
                    Store::open(&path).map(|_| ())
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap().unwrap();
        }
    }
}
