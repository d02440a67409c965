//! Readings stored per second, each committed durably in its own
//! transaction (WAL, `synchronous=FULL`: an fsync per commit), as
//! `rover exec` stores them; the outbox message is in the same transaction:
//!
//!     cargo bench --bench store
//!
//! The figure depends on the disk's fsync far more than on rover: the
//! store's folder is the system temp dir (`TMPDIR` chooses another).

use criterion::{Criterion, criterion_group, criterion_main};
use rover::exec::record::Reading;
use rover::robot::{BleReading, Pose2};
use rover::store::{NewReading, RunRow, Store, time};

fn store_readings(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("rover-bench-store-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut store = Store::open(&dir.join("readings.sqlite")).expect("a store in the temp dir");
    store
        .start_run(&RunRow {
            id: "bench".into(),
            mission: "bench".into(),
            mission_file: "bench.mis".into(),
            run_dir: "runs/bench".into(),
            started_utc: time::now_rfc3339(),
            ended_utc: None,
            outcome: None,
            reason: None,
        })
        .expect("the run");
    let reading = Reading {
        sensor: Some("pump-1".into()),
        sim_time_s: 1.0,
        reading: BleReading {
            address: "C4:7C:8D:6A:12:01".into(),
            rssi_dbm: -60.0,
            quantity: "velocity_rms".into(),
            unit: "mm/s".into(),
            sample_rate_hz: 1.0,
            // A 1 s block at 1 kHz: a raw vibration reading's size.
            values: (0..1000).map(|i| f64::from(i).sin()).collect(),
            raw: None,
        },
    };
    let mut seq = 0;
    c.bench_function("store one reading (1000 values), committed", |b| {
        b.iter(|| {
            seq += 1;
            store
                .insert_reading(&NewReading {
                    run_id: "bench",
                    seq,
                    step_id: Some("1.2"),
                    loop_sensor: Some("pump-1"),
                    time_utc: &time::now_rfc3339(),
                    pose: Pose2::default(),
                    raw_payload: None,
                    reading: &reading,
                })
                .expect("stored")
        })
    });
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, store_readings);
criterion_main!(benches);
