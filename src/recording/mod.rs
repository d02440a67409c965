//! Recordings Foxglove Studio opens as they are: `run.mcap` in each run
//! folder (`rover exec`), the mapping of a log (`rover slam --mcap`), and
//! the step timeline read back (`rover replay`).
//!
//! - [`McapFile`] (`mcap_file.rs`): the file itself, written as
//!   `NAME.part` and renamed when finished; an I/O error is a warning and
//!   ends the recording, never the run.
//! - [`foxglove`]: the topics, their JSON schemas and the messages, built
//!   from rover's types.
//! - [`RunRecorder`] (`run_recorder.rs`): what the executor feeds, with
//!   the throttles; [`MappingRecorder`] (`mapping.rs`) the same for a log's
//!   mapping.
//! - [`timeline`]: the step outcomes of a run folder's recordings.
//!
//! Time: a message's log time is the wall clock when the recording started
//! plus the robot time since then ([`LogClock`]), so a simulated run that
//! took 5 s of wall time still shows its 300 s of robot time in Foxglove.

pub mod foxglove;
mod mapping;
mod mcap_file;
mod run_recorder;
pub mod timeline;

pub use mapping::MappingRecorder;
pub use mcap_file::{LogClock, McapFile};
pub use run_recorder::{RunRecorder, run_mcap_path};
