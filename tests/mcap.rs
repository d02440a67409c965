//! `run.mcap` read back by a reader nobody here wrote: Foxglove's Python
//! `mcap` package (PyPI, installed into `.pydeps/` by scripts/setup). Each
//! topic, its schema and its message count are checked against the run's
//! report and trace; then `rover replay` and its bad inputs, an
//! interrupted run, `--no-record` and `rover slam --mcap`.

mod common;
use common::*;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Reads an MCAP with `mcap.reader` and prints, as JSON, per topic: the
/// schema name and encoding, the message encoding and the count; the
/// summary's message count; and every `/steps` message. Every message must
/// parse as JSON with a `timestamp` (or be a SceneUpdate) within the
/// file's time range.
const READ_BACK: &str = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    stats = summary.statistics
    topics, steps = {}, []
    for schema, channel, message in reader.iter_messages(log_time_order=True):
        t = topics.setdefault(channel.topic, {
            "schema": schema.name, "schema_encoding": schema.encoding,
            "message_encoding": channel.message_encoding, "count": 0})
        t["count"] += 1
        body = json.loads(message.data)
        json.loads(schema.data)
        assert stats.message_start_time <= message.log_time <= stats.message_end_time
        if "timestamp" in body:
            ns = body["timestamp"]["sec"] * 10**9 + body["timestamp"]["nsec"]
            assert ns == message.log_time, (channel.topic, ns, message.log_time)
        if channel.topic == "/steps":
            steps.append(body)
print(json.dumps({"topics": topics, "message_count": stats.message_count,
                  "channel_count": stats.channel_count, "steps": steps}))
"#;

fn read_back(mcap: &Path) -> Value {
    let out = std::process::Command::new("python3")
        .arg("-c")
        .arg(READ_BACK)
        .arg(mcap)
        .env("PYTHONPATH", root().join(".pydeps"))
        .output()
        .expect("python3 runs (scripts/setup installs mcap into .pydeps/)");
    assert!(
        out.status.success(),
        "the Python mcap reader refused {}:\n{}",
        mcap.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the reader prints JSON")
}

/// The schema each topic must carry.
const SCHEMAS: [(&str, &str); 10] = [
    ("/scan", "foxglove.LaserScan"),
    ("/pose/true", "foxglove.PoseInFrame"),
    ("/pose/estimate", "foxglove.PoseInFrame"),
    ("/map", "foxglove.Grid"),
    ("/obstacles", "foxglove.Grid"),
    ("/camera/image", "foxglove.CompressedImage"),
    ("/tf", "foxglove.FrameTransform"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/bt/status", "rover.NodeStatus"),
    ("/steps", "rover.StepOutcome"),
];

struct Recorded {
    dir: PathBuf,
    report: Value,
    trace: Vec<Value>,
    read: Value,
}

/// One run of the known-sensors round, shared by the tests here.
fn recorded() -> &'static Recorded {
    static RUN: OnceLock<Recorded> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = temp_dir("mcap-known-sensors");
        let r = rover(&[
            "exec",
            "missions/known-sensors.mis",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
        let dir = run_dir(&out);
        let trace = std::fs::read_to_string(dir.join("trace.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert!(!dir.join("run.mcap.part").exists());
        let read = read_back(&dir.join("run.mcap"));
        Recorded {
            report: report(&dir),
            dir,
            trace,
            read,
        }
    })
}

fn count(read: &Value, topic: &str) -> u64 {
    read["topics"][topic]["count"].as_u64().unwrap_or(0)
}

fn events<'a>(trace: &'a [Value], kind: &str) -> impl Iterator<Item = &'a Value> {
    trace.iter().filter(move |e| e["event"] == kind)
}

#[test]
fn every_topic_has_its_schema_and_the_run_s_message_counts() {
    let Recorded {
        report,
        trace,
        read,
        ..
    } = recorded();
    let schemas: BTreeMap<_, _> = SCHEMAS.into_iter().collect();
    let topics = read["topics"].as_object().unwrap();
    for (topic, t) in topics {
        let want = schemas
            .get(topic.as_str())
            .unwrap_or_else(|| panic!("unexpected topic {topic}"));
        assert_eq!(t["schema"], *want, "{topic}");
        assert_eq!(t["schema_encoding"], "jsonschema", "{topic}");
        assert_eq!(t["message_encoding"], "json", "{topic}");
    }
    // A simulated round without `map room`: everything but the obstacle
    // layer (only if the lidar saw something unmapped) is there.
    for (topic, _) in SCHEMAS.iter().filter(|(t, _)| *t != "/obstacles") {
        assert!(count(read, topic) > 0, "no {topic}: {read}");
    }
    let total: u64 = topics.values().map(|t| t["count"].as_u64().unwrap()).sum();
    assert_eq!(read["message_count"].as_u64(), Some(total));
    assert_eq!(read["channel_count"].as_u64(), Some(topics.len() as u64));

    // The map once (no `map room` replaced it).
    assert_eq!(count(read, "/map"), 1);
    // One step outcome per step end in the trace, and every ended step of
    // the report among them.
    let step_names: Vec<String> = report["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            format!(
                "[{}] {}",
                s["id"].as_str().unwrap(),
                s["text"].as_str().unwrap()
            )
        })
        .collect();
    let ends = events(trace, "status")
        .filter(|e| e["to"] != "running")
        .filter(|e| step_names.iter().any(|n| e["name"] == n.as_str()))
        .count() as u64;
    assert_eq!(count(read, "/steps"), ends);
    let ended: Vec<&Value> = report["steps"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| ["done", "skipped", "failed"].contains(&s["status"].as_str().unwrap()))
        .collect();
    assert!(!ended.is_empty());
    for s in &ended {
        let last = read["steps"]
            .as_array()
            .unwrap()
            .iter()
            .rev()
            .find(|m| m["id"] == s["id"])
            .unwrap_or_else(|| panic!("no outcome of step {}", s["id"]));
        assert_eq!(last["status"], s["status"], "step {}", s["id"]);
        assert_eq!(last["text"], s["text"]);
    }
    // Every node status change, as the trace has them.
    assert_eq!(
        count(read, "/bt/status"),
        events(trace, "status").count() as u64
    );
    // Poses at the trace's rate, plus the start and the end.
    let poses = events(trace, "pose").count() as u64;
    assert_eq!(count(read, "/pose/estimate"), poses + 2);
    assert_eq!(count(read, "/pose/true"), poses + 2);
    // Three fixed transforms, then odom → base_link with each pose.
    assert_eq!(count(read, "/tf"), 3 + poses + 2);
    // The URG scans at 10 Hz for the whole run.
    let sim_s = report["sim_time_s"].as_f64().unwrap();
    let scans = count(read, "/scan") as f64;
    assert!(
        (scans - 10.0 * sim_s).abs() <= 0.05 * 10.0 * sim_s + 2.0,
        "{scans} scans in {sim_s} s"
    );
    // Camera frames at most once a second.
    assert!(count(read, "/camera/image") as f64 <= sim_s + 1.0);
    // The known sensors, then each route a goto planned.
    let places = std::fs::read_to_string(root().join("maps/plant.places.yaml")).unwrap();
    assert!(places.contains("sensors"));
    let routes = events(trace, "route").count() as u64;
    assert!(routes > 0);
    assert!(count(read, "/scene") > routes, "{read}");
}

#[test]
fn replay_prints_the_step_timeline_from_the_recording() {
    let Recorded { dir, read, .. } = recorded();
    let r = rover(&["replay", dir.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let lines: Vec<&str> = r.stdout.lines().skip(1).collect();
    let steps = read["steps"].as_array().unwrap();
    assert_eq!(lines.len(), steps.len(), "{}", r.stdout);
    for (line, s) in lines.iter().zip(steps) {
        let t = s["robot_time_s"].as_f64().unwrap();
        assert!(line.contains(&format!("{t:.1} s")), "{line}");
        assert!(line.contains(s["text"].as_str().unwrap()), "{line}");
        assert!(line.contains(s["status"].as_str().unwrap()), "{line}");
    }
    assert!(r.stdout.contains("goto \"dock\""), "{}", r.stdout);
}

#[test]
fn replay_refuses_bad_recordings_naming_the_file() {
    let Recorded { dir, .. } = recorded();
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let bad = temp_dir("mcap-bad");

    // A run folder without a recording: I/O (2).
    let none = bad.join("no-recording");
    std::fs::create_dir_all(&none).unwrap();
    let r = rover(&["replay", none.to_str().unwrap()]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("no-recording/run.mcap"), "{}", r.stderr);
    let r = rover(&["replay", bad.join("missing").to_str().unwrap()]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("missing"), "{}", r.stderr);

    // Truncated: invalid content (1), at several cuts, never a panic.
    let cut = bad.join("truncated");
    std::fs::create_dir_all(&cut).unwrap();
    for len in [bytes.len() / 2, bytes.len() - 1, 9, 4] {
        std::fs::write(cut.join("run.mcap"), &bytes[..len]).unwrap();
        let r = rover(&["replay", cut.to_str().unwrap()]);
        assert_eq!(r.code, 1, "cut at {len}: {}", r.stderr);
        assert!(r.stderr.contains("truncated/run.mcap"), "{}", r.stderr);
        assert!(
            r.stderr.contains("truncated") || r.stderr.contains("not an MCAP"),
            "{}",
            r.stderr
        );
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        assert!(r.stdout.is_empty(), "no half timeline: {}", r.stdout);
    }
    // The Python reader agrees the truncated file is broken.
    std::fs::write(cut.join("run.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    let py = std::process::Command::new("python3")
        .arg("-c")
        .arg(READ_BACK)
        .arg(cut.join("run.mcap"))
        .env("PYTHONPATH", root().join(".pydeps"))
        .output()
        .unwrap();
    assert!(!py.status.success());

    // Not MCAP at all.
    let text = bad.join("text");
    std::fs::create_dir_all(&text).unwrap();
    std::fs::write(text.join("run.mcap"), "{\"not\": \"mcap\"}\n").unwrap();
    let r = rover(&["replay", text.to_str().unwrap()]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("text/run.mcap: not an MCAP file"),
        "{}",
        r.stderr
    );

    // Corrupt inside, whole at both ends: a clear error, no panic.
    let mut flipped = bytes.clone();
    for b in &mut flipped[64..bytes.len() / 2] {
        *b ^= 0x5a;
    }
    let corrupt = bad.join("corrupt");
    std::fs::create_dir_all(&corrupt).unwrap();
    std::fs::write(corrupt.join("run.mcap"), &flipped).unwrap();
    let r = rover(&["replay", corrupt.to_str().unwrap()]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("corrupt/run.mcap"), "{}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
}

#[test]
fn no_record_leaves_no_recording() {
    let out = temp_dir("mcap-no-record");
    let r = rover(&[
        "exec",
        "missions/known-sensors.mis",
        "--no-record",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let dir = run_dir(&out);
    assert!(dir.join("report.json").is_file());
    assert!(!dir.join("run.mcap").exists());
    assert!(!dir.join("run.mcap.part").exists());
}

#[cfg(unix)]
#[test]
fn an_interrupted_run_leaves_a_finished_recording() {
    use std::process::{Command, Stdio};
    let out = temp_dir("mcap-sigint");
    let child = Command::new(env!("CARGO_BIN_EXE_rover"))
        .args([
            "exec",
            "missions/test-course.mis",
            "--realtime",
            "--out",
            out.to_str().unwrap(),
        ])
        .env("XDG_DATA_HOME", data_home())
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(2500));
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let done = child.wait_with_output().unwrap();
    assert_eq!(done.status.code(), Some(1));
    let dir = run_dir(&out);
    assert_eq!(report(&dir)["outcome"], "interrupted");
    assert!(!dir.join("run.mcap.part").exists());
    let read = read_back(&dir.join("run.mcap"));
    assert!(count(&read, "/scan") > 0, "{read}");
    assert!(count(&read, "/pose/estimate") > 0, "{read}");
    let r = rover(&["replay", dir.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);

    // The resumed run records run-2.mcap; onto a full disk (/dev/full),
    // recording stops with a warning and the robot goes on to the end.
    std::os::unix::fs::symlink("/dev/full", dir.join("run-2.mcap.part")).unwrap();
    let r = rover(&["exec", "--resume", dir.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert!(
        r.stderr.contains("warning: recording stopped"),
        "{}",
        r.stderr
    );
    let rep = report(&dir);
    assert_eq!(rep["outcome"], "succeeded");
    let log = rep["log"].to_string();
    assert!(log.contains("recording stopped"), "{log}");
    assert!(!dir.join("run-2.mcap").exists());
    assert!(!dir.join("run-2.mcap.part").exists());
    // The first part is still read back.
    let r = rover(&["replay", dir.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn slam_records_the_mapping_of_a_log() {
    let out = temp_dir("mcap-slam");
    let mcap = out.join("exp1.mcap");
    let log = test_data().join("hokuyo_urg04lx/breezyslam_exp1.dat");
    let r = rover(&[
        "slam",
        log.to_str().unwrap(),
        "--mcap",
        mcap.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let stats: Value = serde_json::from_str(&r.stdout).unwrap();
    let read = read_back(&mcap);
    let scans = stats["scans"].as_u64().unwrap();
    assert_eq!(count(&read, "/scan"), scans);
    assert_eq!(count(&read, "/pose/estimate"), scans);
    assert_eq!(count(&read, "/tf"), 2 + scans);
    // The growing map, then the final one.
    assert!(count(&read, "/map") >= 2, "{read}");
    assert_eq!(count(&read, "/scene"), 1);
    for (topic, t) in read["topics"].as_object().unwrap() {
        let want = SCHEMAS.iter().find(|(n, _)| n == topic).unwrap().1;
        assert_eq!(t["schema"], want);
    }
    // An unwritable path is refused before the log is replayed.
    let r = rover(&[
        "slam",
        log.to_str().unwrap(),
        "--mcap",
        out.join("no/such/dir/x.mcap").to_str().unwrap(),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("no/such/dir/x.mcap.part"), "{}", r.stderr);
}
