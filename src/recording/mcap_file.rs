//! One MCAP file: JSON messages on topics with JSON schemas, uncompressed
//! chunks. Written to `NAME.part` and renamed to `NAME` when finished
//! (also on drop: an early return or a panic still leaves a valid file), so
//! a file under the real name is always complete.

use super::foxglove::Topic;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Robot time → MCAP log time (ns since the Unix epoch): the wall clock
/// when the recording started plus the robot time elapsed since `t0_s`.
#[derive(Debug, Clone, Copy)]
pub struct LogClock {
    pub epoch_ns: u64,
    pub t0_s: f64,
}

impl LogClock {
    /// Starting now, at robot time `t0_s`.
    pub fn starting_now(t0_s: f64) -> LogClock {
        let epoch_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        LogClock { epoch_ns, t0_s }
    }

    pub fn ns(&self, t_s: f64) -> u64 {
        let dt_s = t_s - self.t0_s;
        // A scan stamped just before the start, or a NaN: clamp, never wrap.
        let dt_ns = if dt_s.is_finite() && dt_s > 0.0 {
            (dt_s * 1e9) as u64
        } else {
            0
        };
        self.epoch_ns.saturating_add(dt_ns)
    }
}

pub struct McapFile {
    path: PathBuf,
    part: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: HashMap<&'static str, u16>,
    counts: BTreeMap<&'static str, u64>,
    sequence: u32,
    error: Option<String>,
}

impl McapFile {
    /// Start `path` (written as `path.part` until finished).
    pub fn create(path: &Path) -> Result<McapFile, String> {
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = PathBuf::from(part);
        let file = File::create(&part)
            .map_err(|e| format!("cannot create {}: {}", part.display(), io_reason(&e)))?;
        let writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("rover ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| format!("cannot start {}: {e}", part.display()))?;
        Ok(McapFile {
            path: path.to_path_buf(),
            part,
            writer: Some(writer),
            channels: HashMap::new(),
            counts: BTreeMap::new(),
            sequence: 0,
            error: None,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether messages are still written (no error so far, not finished).
    pub fn is_open(&self) -> bool {
        self.writer.is_some()
    }

    /// Messages written per topic.
    pub fn counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.counts
    }

    /// The error that stopped the recording, if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Write one message; the topic's schema and channel are added at its
    /// first message, so a topic with none (no camera) is not in the file.
    pub fn write(&mut self, topic: &Topic, log_time_ns: u64, message: &serde_json::Value) {
        if self.writer.is_none() {
            return;
        }
        match self.try_write(topic, log_time_ns, message) {
            Ok(()) => {
                self.sequence = self.sequence.wrapping_add(1);
                *self.counts.entry(topic.name).or_default() += 1;
            }
            Err(e) => self.fail(format!("{}: {e}", self.part.display())),
        }
    }

    fn try_write(
        &mut self,
        topic: &Topic,
        log_time_ns: u64,
        message: &serde_json::Value,
    ) -> Result<(), mcap::McapError> {
        let Some(w) = self.writer.as_mut() else {
            return Ok(());
        };
        let channel = match self.channels.get(topic.name) {
            Some(&c) => c,
            None => {
                let schema =
                    serde_json::to_vec(&(topic.schema.json)()).expect("a JSON value serializes");
                let s = w.add_schema(topic.schema.name, "jsonschema", &schema)?;
                let c = w.add_channel(s, topic.name, "json", &BTreeMap::new())?;
                self.channels.insert(topic.name, c);
                c
            }
        };
        let data = serde_json::to_vec(message).expect("a JSON value serializes");
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: self.sequence,
                log_time: log_time_ns,
                publish_time: log_time_ns,
            },
            &data,
        )
    }

    /// Close the file: summary, footer, then the rename. Idempotent;
    /// `Err` is why the recording was lost or cut short.
    pub fn finish(&mut self) -> Result<(), String> {
        if let Some(mut w) = self.writer.take() {
            let done = w
                .finish()
                .map_err(|e| e.to_string())
                .and_then(|_| {
                    let mut inner = w.into_inner();
                    std::io::Write::flush(&mut inner).map_err(|e| io_reason(&e))?;
                    inner.get_ref().sync_all().map_err(|e| io_reason(&e))
                })
                .and_then(|()| std::fs::rename(&self.part, &self.path).map_err(|e| io_reason(&e)));
            if let Err(e) = done {
                self.fail(format!("{}: {e}", self.part.display()));
            }
        }
        self.error.clone().map_or(Ok(()), Err)
    }

    /// An I/O error: warn once, stop writing, keep no partial file.
    fn fail(&mut self, reason: String) {
        if self.error.is_none() {
            eprintln!("warning: recording stopped: {reason}");
            self.error = Some(format!("recording stopped: {reason}"));
        }
        // Dropping the writer tries to finish it (its errors are ignored);
        // the part file is removed either way.
        drop(self.writer.take());
        let _ = std::fs::remove_file(&self.part);
    }
}

impl Drop for McapFile {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

fn io_reason(e: &std::io::Error) -> String {
    crate::yaml::io_reason(e)
}
