//! Fleet publishing against a real Mosquitto broker (Debian's `mosquitto`,
//! started here on 127.0.0.1 as a child process, never the system
//! service): a subscriber sees every reading of a run, by `reading_id`,
//! even when the broker is stopped and started again mid-run; `rover
//! publish --pending` drains a backlog made while no broker ran.

mod common;
use common::*;
use rumqttc::{Client, Event, MqttOptions, Packet, QoS};
use std::collections::{BTreeMap, BTreeSet};
use std::io::BufRead;
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A Mosquitto of the test's own, with persistence so that QoS 1 messages
/// queued for the subscriber's session survive a restart.
struct Broker {
    conf: PathBuf,
    port: u16,
    child: Option<Child>,
}

impl Broker {
    fn new(dir: &Path, port: u16) -> Broker {
        Broker::with(dir, port, "allow_anonymous true\n")
    }

    fn with(dir: &Path, port: u16, auth: &str) -> Broker {
        let data = dir.join("mosquitto");
        std::fs::create_dir_all(&data).unwrap();
        // Mosquitto started as root drops to the `mosquitto` user, which
        // must be able to write its persistence file.
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&data, std::fs::Permissions::from_mode(0o777)).unwrap();
        let conf = dir.join("mosquitto.conf");
        std::fs::write(
            &conf,
            format!(
                "listener {port} 127.0.0.1\n{auth}persistence true\npersistence_location {}/\nlog_dest stderr\n",
                data.display()
            ),
        )
        .unwrap();
        Broker {
            conf,
            port,
            child: None,
        }
    }

    fn start(&mut self) {
        // /usr/sbin is not on every user's PATH.
        let exe = if Path::new("/usr/sbin/mosquitto").exists() {
            "/usr/sbin/mosquitto"
        } else {
            "mosquitto"
        };
        let child = Command::new(exe)
            .arg("-c")
            .arg(&self.conf)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("mosquitto runs (scripts/setup installs it)");
        self.child = Some(child);
        let until = Instant::now() + Duration::from_secs(10);
        while TcpStream::connect(("127.0.0.1", self.port)).is_err() {
            assert!(Instant::now() < until, "mosquitto did not listen");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// SIGTERM: Mosquitto saves its persistence file as it stops.
    fn stop(&mut self) {
        if let Some(mut c) = self.child.take() {
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
            c.wait().unwrap();
        }
    }
}

impl Drop for Broker {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A persistent-session subscriber to `PREFIX/#` at QoS 1, collecting
/// (topic, payload) on a thread; it reconnects by itself.
struct Subscriber {
    got: Arc<Mutex<Vec<(String, serde_json::Value)>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Subscriber {
    fn start(port: u16, prefix: &str, id: &str) -> Subscriber {
        let mut o = MqttOptions::new(id, "127.0.0.1", port);
        o.set_clean_session(false);
        o.set_keep_alive(Duration::from_secs(5));
        let (client, mut conn) = Client::new(o, 16);
        client
            .subscribe(format!("{prefix}/#"), QoS::AtLeastOnce)
            .unwrap();
        let got = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (g, s) = (Arc::clone(&got), Arc::clone(&stop));
        let topic = format!("{prefix}/#");
        let (subscribed_tx, subscribed) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                match conn.recv_timeout(Duration::from_millis(200)) {
                    // A broker that lost the session (no persistence
                    // file) needs the subscription again.
                    Ok(Ok(Event::Incoming(Packet::ConnAck(a)))) if !a.session_present => {
                        let _ = client.try_subscribe(topic.clone(), QoS::AtLeastOnce);
                    }
                    Ok(Ok(Event::Incoming(Packet::SubAck(_)))) => {
                        let _ = subscribed_tx.send(());
                    }
                    Ok(Ok(Event::Incoming(Packet::Publish(p)))) => {
                        let v = serde_json::from_slice(&p.payload).expect("JSON payload");
                        g.lock().unwrap().push((p.topic.clone(), v));
                    }
                    Ok(Err(_)) => std::thread::sleep(Duration::from_millis(200)),
                    _ => {}
                }
            }
        });
        subscribed
            .recv_timeout(Duration::from_secs(10))
            .expect("SUBACK");
        Subscriber {
            got,
            stop,
            thread: Some(thread),
        }
    }

    fn messages(&self) -> Vec<(String, serde_json::Value)> {
        self.got.lock().unwrap().clone()
    }

    /// reading_id → how many times it arrived.
    fn readings(&self) -> BTreeMap<String, usize> {
        let mut m = BTreeMap::new();
        for (topic, v) in self.messages() {
            if topic.contains("/readings/") {
                *m.entry(v["reading_id"].as_str().unwrap().to_string())
                    .or_insert(0) += 1;
            }
        }
        m
    }

    /// Wait until every id in `want` has arrived (or 10 s pass).
    fn wait_for(&self, want: &BTreeSet<String>) -> BTreeMap<String, usize> {
        let until = Instant::now() + Duration::from_secs(10);
        loop {
            let got = self.readings();
            if want.iter().all(|id| got.contains_key(id)) || Instant::now() > until {
                return got;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Subscriber {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The store's reading ids ("RUN/SEQ") and its pending count.
fn stored(store: &Path) -> (BTreeSet<String>, u64) {
    let s = rover::store::Store::open_existing(store).unwrap();
    let ids = s
        .readings(&rover::store::Filter::default())
        .unwrap()
        .iter()
        .map(|r| format!("{}/{}", r.run_id, r.seq))
        .collect();
    (ids, s.pending_count().unwrap())
}

fn check_once(got: &BTreeMap<String, usize>, want: &BTreeSet<String>, what: &str) {
    let dups: usize = got.values().map(|n| n - 1).sum();
    eprintln!(
        "{what}: {} reading(s) stored, {} distinct received, {dups} duplicate(s) (QoS 1 is at-least-once)",
        want.len(),
        got.len()
    );
    let ids: BTreeSet<String> = got.keys().cloned().collect();
    assert_eq!(
        &ids, want,
        "{what}: the subscriber's reading ids are the store's"
    );
}

#[test]
fn every_reading_arrives_across_a_broker_restart_mid_run() {
    let dir = temp_dir("mqtt-restart");
    let port = free_port();
    let mut broker = Broker::new(&dir, port);
    broker.start();
    let sub = Subscriber::start(port, "plant-a", "rover-test-restart");
    let store = dir.join("readings.sqlite");
    let url = format!("mqtt://127.0.0.1:{port}/plant-a");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rover"))
        .args(["exec", "missions/known-sensors.mis", "--out"])
        .arg(dir.join("runs"))
        .arg("--store")
        .arg(&store)
        .args(["--publish", &url])
        .env("XDG_DATA_HOME", data_home())
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let err_thread = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap());
    // Stop the broker at the first stored reading, start it again 1.5 s
    // later on the same port, while the run goes on.
    let broker = Arc::new(Mutex::new(broker));
    let mut restarter = None;
    let (mut before, mut during) = (0, 0);
    let stopped_at = Arc::new(Mutex::new(None::<Instant>));
    for line in std::io::BufReader::new(child.stdout.take().unwrap()).lines() {
        let line = line.unwrap();
        if !line.trim_start().starts_with("stored reading ") {
            continue;
        }
        if restarter.is_none() {
            before += 1;
            broker.lock().unwrap().stop();
            *stopped_at.lock().unwrap() = Some(Instant::now());
            let (b, s) = (Arc::clone(&broker), Arc::clone(&stopped_at));
            restarter = Some(std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(1500));
                b.lock().unwrap().start();
                *s.lock().unwrap() = None;
            }));
        } else if stopped_at.lock().unwrap().is_some() {
            during += 1;
        }
    }
    let status = child.wait().unwrap();
    let stderr = err_thread.join().unwrap();
    restarter.expect("the run stored readings").join().unwrap();
    assert!(status.success(), "{stderr}");
    eprintln!("{before} reading(s) before the broker stopped, {during} while it was down");
    assert!(
        stderr.contains("warning: MQTT broker"),
        "the outage is reported: {stderr}"
    );
    let (want, pending) = stored(&store);
    assert!(want.len() >= 4, "{want:?}");
    assert_eq!(pending, 0, "the outbox drained: {stderr}");
    assert!(stderr.contains("none pending"), "{stderr}");
    let got = sub.wait_for(&want);
    check_once(&got, &want, "broker restarted mid-run");
    // The run's status, started and ended, and each step's outcome.
    let messages = sub.messages();
    let run = run_dir(&dir.join("runs"));
    let run_id = run.file_name().unwrap().to_str().unwrap();
    let status_topic = format!("plant-a/runs/{run_id}/status");
    let states: Vec<&str> = messages
        .iter()
        .filter(|(t, _)| *t == status_topic)
        .map(|(_, v)| v["state"].as_str().unwrap())
        .collect();
    assert!(
        states.contains(&"started") && states.contains(&"ended"),
        "{states:?}"
    );
    let ended = messages
        .iter()
        .find(|(t, v)| *t == status_topic && v["state"] == "ended")
        .unwrap();
    assert_eq!(ended.1["outcome"], "succeeded");
    assert!(
        messages.iter().any(
            |(t, v)| t.starts_with(&format!("plant-a/runs/{run_id}/steps/"))
                && v["status"].is_string()
        ),
        "step outcomes are published"
    );
}

#[test]
fn publish_pending_drains_a_backlog_made_without_a_broker() {
    let dir = temp_dir("mqtt-pending");
    let port = free_port();
    let store = dir.join("readings.sqlite");
    let s = store.to_str().unwrap();
    let url = format!("mqtt://127.0.0.1:{port}/plant-b");
    let out = dir.join("runs");
    // No broker: the mission still runs and succeeds; the messages wait.
    let r = rover(&[
        "exec",
        "missions/known-sensors.mis",
        "--out",
        out.to_str().unwrap(),
        "--store",
        s,
        "--publish",
        &url,
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("still pending"), "{}", r.stderr);
    let (want, pending) = stored(&store);
    assert!(
        pending as usize > want.len(),
        "readings and statuses wait: {pending}"
    );

    let r = rover(&[
        "publish",
        "--pending",
        "--store",
        s,
        "--publish",
        &url,
        "--wait",
        "1",
    ]);
    assert_eq!(r.code, 1, "broker unreachable: {}", r.stderr);
    assert!(r.stderr.contains("still pending"), "{}", r.stderr);
    let r = rover(&[
        "publish",
        "--pending",
        "--store",
        s,
        "--publish",
        "mqtts://127.0.0.1/x",
    ]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("TLS is not available yet"),
        "{}",
        r.stderr
    );

    let mut broker = Broker::new(&dir, port);
    broker.start();
    let sub = Subscriber::start(port, "plant-b", "rover-test-pending");
    let r = rover(&["publish", "--pending", "--store", s, "--publish", &url]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("none pending"), "{}", r.stderr);
    assert_eq!(stored(&store).1, 0);
    let got = sub.wait_for(&want);
    check_once(&got, &want, "backlog");
    // Nothing left: a second flush has nothing to do.
    let r = rover(&["publish", "--pending", "--store", s, "--publish", &url]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("nothing pending"), "{}", r.stderr);
}

#[test]
fn credentials_come_from_the_environment_or_a_config_file() {
    use std::os::unix::fs::PermissionsExt;
    let dir = temp_dir("mqtt-auth");
    let port = free_port();
    let passwd = dir.join("passwd");
    let st = Command::new("mosquitto_passwd")
        .args(["-b", "-c"])
        .arg(&passwd)
        .args(["robot-7", "s3cret"])
        .status()
        .expect("mosquitto_passwd runs (scripts/setup installs mosquitto)");
    assert!(st.success());
    // Readable by the `mosquitto` user the broker drops to.
    std::fs::set_permissions(&passwd, std::fs::Permissions::from_mode(0o644)).unwrap();
    let mut broker = Broker::with(
        &dir,
        port,
        &format!(
            "allow_anonymous false\npassword_file {}\n",
            passwd.display()
        ),
    );
    broker.start();
    let store = dir.join("readings.sqlite");
    let s = store.to_str().unwrap();
    let queue = |n: u32| {
        let st = rover::store::Store::open(&store).unwrap();
        st.enqueue(
            "readings/pump-1",
            &serde_json::json!({ "reading_id": format!("r/{n}") }),
        )
        .unwrap();
    };
    queue(0);
    let url = format!("mqtt://127.0.0.1:{port}/plant-c");
    let r = rover(&[
        "publish",
        "--pending",
        "--store",
        s,
        "--publish",
        &url,
        "--wait",
        "2",
    ]);
    assert_eq!(r.code, 1, "no credentials: {}", r.stderr);
    assert!(r.stderr.contains("refused"), "{}", r.stderr);
    let r = rover_env(
        &root(),
        &["publish", "--pending", "--store", s, "--publish", &url],
        &[
            ("ROVER_MQTT_USERNAME", "robot-7"),
            ("ROVER_MQTT_PASSWORD", "s3cret"),
        ],
    );
    assert_eq!(r.code, 0, "from the environment: {}", r.stderr);
    assert!(!r.stderr.contains("s3cret"));
    queue(1);
    let config = dir.join("mqtt.yaml");
    std::fs::write(&config, "username: robot-7\npassword: s3cret\n").unwrap();
    let c = config.to_str().unwrap();
    let r = rover(&[
        "publish",
        "--pending",
        "--store",
        s,
        "--publish",
        &url,
        "--mqtt-config",
        c,
    ]);
    assert_eq!(r.code, 0, "from the config file: {}", r.stderr);
    std::fs::write(&config, "user: robot-7\n").unwrap();
    let r = rover(&[
        "publish",
        "--pending",
        "--store",
        s,
        "--publish",
        &url,
        "--mqtt-config",
        c,
    ]);
    assert_eq!(r.code, 2, "a bad config file: {}", r.stderr);
    assert!(r.stderr.contains("mqtt.yaml"), "{}", r.stderr);
}
