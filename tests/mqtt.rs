//! Fleet publishing against a real Mosquitto broker (Debian's `mosquitto`,
//! started here on 127.0.0.1 as a child process, never the system
//! service): a subscriber sees every reading of a run, by `reading_id`,
//! even when the broker is stopped and started again mid-run; `rover
//! publish --pending` drains a backlog made while no broker ran; over
//! TLS, the broker's certificate and name are checked and a client
//! certificate is presented (Mosquitto's own `mosquitto_sub` listens).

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
    let step_prefix = format!("plant-a/runs/{run_id}/steps/");
    let first_step = messages
        .iter()
        .position(|(t, v)| t.starts_with(&step_prefix) && v["status"].is_string())
        .expect("step outcomes are published");
    // As each step ends, not at the run's end: the first step's outcome
    // comes before the run's last reading.
    let last_reading = messages
        .iter()
        .rposition(|(t, _)| t.starts_with("plant-a/readings/"))
        .unwrap();
    assert!(
        first_step < last_reading,
        "step {first_step}, last reading {last_reading}"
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

fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl")
        .args(args)
        .current_dir(dir)
        .output()
        .expect("openssl runs (scripts/setup installs it)");
    assert!(
        out.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A plant CA, the broker's certificate for 127.0.0.1 only, a client
/// certificate, and a second CA nobody trusts, made with OpenSSL's CLI.
fn make_pki(dir: &Path) {
    let ca = |name: &str| {
        openssl(
            dir,
            &[
                "req",
                "-x509",
                "-newkey",
                "rsa:2048",
                "-nodes",
                "-days",
                "2",
                "-subj",
                &format!("/CN={name}"),
                "-keyout",
                &format!("{name}.key"),
                "-out",
                &format!("{name}.crt"),
            ],
        )
    };
    ca("plant-ca");
    ca("rogue-ca");
    let leaf = |name: &str, ext: &str| {
        openssl(
            dir,
            &[
                "req",
                "-newkey",
                "rsa:2048",
                "-nodes",
                "-subj",
                &format!("/CN={name}"),
                "-keyout",
                &format!("{name}.key"),
                "-out",
                &format!("{name}.csr"),
            ],
        );
        std::fs::write(dir.join(format!("{name}.ext")), ext).unwrap();
        openssl(
            dir,
            &[
                "x509",
                "-req",
                "-in",
                &format!("{name}.csr"),
                "-CA",
                "plant-ca.crt",
                "-CAkey",
                "plant-ca.key",
                "-CAcreateserial",
                "-days",
                "2",
                "-extfile",
                &format!("{name}.ext"),
                "-out",
                &format!("{name}.crt"),
            ],
        );
    };
    leaf(
        "broker",
        "subjectAltName = IP:127.0.0.1\nextendedKeyUsage = serverAuth\n",
    );
    leaf("robot-7", "extendedKeyUsage = clientAuth\n");
    // The broker drops to the `mosquitto` user, which must read them.
    use std::os::unix::fs::PermissionsExt;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o644)).unwrap();
    }
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).unwrap();
}

#[test]
fn tls_checks_the_broker_and_presents_a_client_certificate() {
    let dir = temp_dir("mqtt-tls");
    let pki = dir.join("pki");
    std::fs::create_dir_all(&pki).unwrap();
    make_pki(&pki);
    let port = free_port();
    let f = |n: &str| pki.join(n).display().to_string();
    let mut broker = Broker::with(
        &dir,
        port,
        &format!(
            "allow_anonymous true\ncafile {}\ncertfile {}\nkeyfile {}\nrequire_certificate true\ntls_version tlsv1.2\n",
            f("plant-ca.crt"),
            f("broker.crt"),
            f("broker.key")
        ),
    );
    broker.start();
    // Mosquitto's own client, over TLS with the robot's certificate: a
    // durable QoS 1 subscription now (`-c`, `-E`: exit once subscribed),
    // collected after the publish (its stdout is a pipe, so block-buffered:
    // no waiting on its lines while it runs).
    let sub = |extra: &[&str]| {
        Command::new("mosquitto_sub")
            .args(["-h", "127.0.0.1", "-p", &port.to_string(), "-q", "1", "-c"])
            .args(["-i", "tls-listener", "-t", "plant-t/#"])
            .args(["--cafile", &f("plant-ca.crt"), "--cert", &f("robot-7.crt")])
            .args(["--key", &f("robot-7.key")])
            .args(extra)
            .output()
            .expect("mosquitto_sub runs (scripts/setup installs mosquitto-clients)")
    };
    let subscribed = sub(&["-E"]);
    assert!(
        subscribed.status.success(),
        "{}",
        String::from_utf8_lossy(&subscribed.stderr)
    );

    let store = dir.join("readings.sqlite");
    let s = store.to_str().unwrap();
    rover::store::Store::open(&store)
        .unwrap()
        .enqueue(
            "readings/pump-1",
            &serde_json::json!({ "reading_id": "tls/0" }),
        )
        .unwrap();
    let config = |name: &str, text: &str| {
        let p = pki.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let url = format!("mqtts://127.0.0.1:{port}/plant-t");
    let publish = |url: &str, cfg: &str| {
        rover(&[
            "publish",
            "--pending",
            "--store",
            s,
            "--publish",
            url,
            "--mqtt-config",
            cfg,
            "--wait",
            "3",
        ])
    };
    // Paths relative to the config file.
    let good = config(
        "good.yaml",
        "ca_file: plant-ca.crt\nclient_cert: robot-7.crt\nclient_key: robot-7.key\n",
    );

    // A broker whose certificate another CA signed is not the plant's.
    let rogue = config(
        "rogue.yaml",
        "ca_file: rogue-ca.crt\nclient_cert: robot-7.crt\nclient_key: robot-7.key\n",
    );
    let r = publish(&url, &rogue);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("TLS failed"), "{}", r.stderr);
    assert!(
        r.stderr.contains("certificate verify failed"),
        "{}",
        r.stderr
    );
    // The right CA, but the broker's certificate is for 127.0.0.1, not
    // for `localhost`: the name is checked too.
    let r = publish(&format!("mqtts://localhost:{port}/plant-t"), &good);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("TLS failed"), "{}", r.stderr);
    // No client certificate: this broker requires one.
    let no_cert = config("no-cert.yaml", "ca_file: plant-ca.crt\n");
    let r = publish(&url, &no_cert);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert_eq!(stored(&store).1, 1, "still pending after three refusals");

    let r = publish(&url, &good);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stderr.contains("none pending"), "{}", r.stderr);
    assert!(r.stderr.contains("mqtts://127.0.0.1"), "{}", r.stderr);
    let received = sub(&["-C", "1", "-W", "10"]);
    let got = String::from_utf8_lossy(&received.stdout).trim().to_string();
    let v: serde_json::Value = serde_json::from_str(&got).expect("mosquitto_sub got the payload");
    assert_eq!(v["reading_id"], "tls/0");

    // Files that are not what they should be: exit 2, the file named.
    let not_pem = config("not-pem.crt", "hello\n");
    let bad = config("bad.yaml", &format!("ca_file: {not_pem}\n"));
    let r = publish(&url, &bad);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("not-pem.crt"), "{}", r.stderr);
    let half = config(
        "half.yaml",
        "ca_file: plant-ca.crt\nclient_cert: robot-7.crt\n",
    );
    let r = publish(&url, &half);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("client_key"), "{}", r.stderr);
    let r = publish(&format!("mqtt://127.0.0.1:{port}/plant-t"), &good);
    assert_eq!(r.code, 2, "TLS files for a plain URL: {}", r.stderr);
    assert!(r.stderr.contains("use mqtts://"), "{}", r.stderr);
}
