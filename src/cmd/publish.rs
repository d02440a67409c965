//! `rover exec --publish` and `rover publish --pending`: the store's outbox
//! to the plant's MQTT broker (src/mqtt.rs).

use crate::exit::Outcome;
use crate::mqtt::{Broker, Publisher, Stats};
use crate::store::Store;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How long `rover exec` waits at the end of a run for the outbox to drain.
pub const EXEC_DRAIN: Duration = Duration::from_secs(5);

/// The broker of `--publish URL` with its credentials and TLS files.
pub fn broker(url: &str, config: Option<&Path>) -> Result<Broker, String> {
    let mut b = crate::mqtt::parse_url(url)?;
    crate::mqtt::configure(&mut b, config)?;
    Ok(b)
}

/// A line on stderr for how a publisher ended.
pub fn report(broker: &Broker, stats: &Stats) {
    let pending = match stats.pending {
        Some(0) => {
            eprintln!(
                "published {} message(s) to {}; none pending",
                stats.sent,
                broker.url()
            );
            return;
        }
        Some(n) => n.to_string(),
        None => "an unknown number of".into(),
    };
    let why = stats
        .last_error
        .as_deref()
        .map(|e| format!(" (broker: {e})"))
        .unwrap_or_default();
    eprintln!(
        "warning: published {} message(s) to {}; {pending} message(s) still pending in the store's outbox{why}; `rover publish --pending --publish {}` sends them",
        stats.sent,
        broker.url(),
        broker.url()
    );
}

pub struct PendingArgs {
    pub publish: String,
    pub mqtt_config: Option<PathBuf>,
    pub store: Option<PathBuf>,
    pub wait_s: u64,
}

/// `rover publish --pending`: 0 when the outbox is empty at the end, 1 when
/// messages remain, 2 for a usage or store error.
pub fn pending(args: PendingArgs) -> Outcome {
    let broker = match broker(&args.publish, args.mqtt_config.as_deref()) {
        Ok(b) => b,
        Err(e) => return crate::cmd::exec::usage(e),
    };
    let path = match args.store.map_or_else(crate::store::default_path, Ok) {
        Ok(p) => p,
        Err(e) => return crate::cmd::exec::usage(e),
    };
    // Open (and migrate) it here, so a bad store is a clear error, not a
    // warning from the thread.
    let before = match Store::open_existing(&path).and_then(|s| s.pending_count()) {
        Ok(n) => n,
        Err(e) => return crate::cmd::exec::usage(format!("readings store: {e}")),
    };
    if before == 0 {
        eprintln!("{}: nothing pending in the outbox", path.display());
        return Outcome::Ok;
    }
    eprintln!(
        "{}: {before} message(s) pending; publishing to {}",
        path.display(),
        broker.url()
    );
    let stats = Publisher::start(&path, broker.clone()).finish(Duration::from_secs(args.wait_s));
    report(&broker, &stats);
    if stats.pending == Some(0) {
        Outcome::Ok
    } else {
        Outcome::Invalid
    }
}
