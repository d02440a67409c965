//! `rover exec`: run a checked plan as a behaviour tree on a `Robot`.
//!
//! Entry points: [`run::run`] (the run loop), [`lower::lower`] (plan → tree),
//! [`record::RunDir`] (the run folder: report, checkpoint, trace).
//! `context` is what the tree is ticked with; `actions` are its leaves.
//!
//! **Architecture Invariant:** the executor reaches the world only through
//! the `Robot` trait; the algorithms it calls (planning, control, odometry)
//! do no I/O.

pub mod actions;
pub mod context;
pub mod explore;
pub mod floor;
pub mod localize;
pub mod looking;
pub mod lower;
pub mod record;
pub mod run;
pub mod sweep;
