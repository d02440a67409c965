//! `Context`: what a tree is ticked with, and the reports it receives.

use super::{Blackboard, NodeId, Status};

/// The world as a tree sees it: a clock, a blackboard, and two hooks through
/// which every node's status changes are reported (for a trace file).
///
/// Reporting, as this module defines it:
/// - [`on_status_change`](Context::on_status_change) is called once each time
///   a tick changes a node's status, and only then: from idle (`from: None`),
///   or from `Running` to `Success`/`Failure`. A node that stays `Running` is
///   not reported again. A node ticked again after finishing starts over, so
///   its next report is again `from: None`.
/// - An action goes from idle straight to what it returned (`None` →
///   `Success` for one that finishes at once). A node with children, as in
///   BehaviorTree.CPP, becomes `Running` before it ticks them: `None` →
///   `Running` is reported before any child's report, and its end
///   (`Running` → `Success`/`Failure`) after. So a trace reads parent start,
///   children, parent end.
/// - [`on_halted`](Context::on_halted) is called when a `Running` node is
///   halted (by [`Tree::halt`](super::Tree::halt), a timeout, or a parent
///   resetting). Children are reported before their parent. Afterwards the
///   node is idle. A halt is never reported through `on_status_change`, and
///   halting a node that is not running reports nothing.
pub trait Context {
    /// The current time, in seconds, from any fixed origin. Only differences
    /// are used ([`Node::timeout`](super::Node::timeout)).
    fn now_s(&self) -> f64;

    fn blackboard(&mut self) -> &mut Blackboard;

    /// A node's status changed during a tick. Does nothing by default.
    fn on_status_change(&mut self, change: &StatusChange<'_>) {
        let _ = change;
    }

    /// A running node was halted and is idle again. Does nothing by default.
    fn on_halted(&mut self, node: NodeId, name: &str) {
        let _ = (node, name);
    }

    /// A reason no action can do its work now (a device link is down):
    /// while it is `Some`, every action ticked is halted and fails with it,
    /// so each step's failure policy decides what happens next.
    fn fault(&self) -> Option<String> {
        None
    }
}

/// One status change, as reported to [`Context::on_status_change`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StatusChange<'a> {
    pub node: NodeId,
    pub name: &'a str,
    /// `None` when the node was idle and starts with this tick; otherwise
    /// `Some(Running)`.
    pub from: Option<Status>,
    pub to: Status,
    /// Why the node failed when `to` is `Failure` (always set then). When `to`
    /// is `Success`, set only by [`Node::skip`](super::Node::skip): the
    /// failure it skipped.
    pub reason: Option<&'a str>,
}

impl StatusChange<'_> {
    /// Whether this is a [`Node::skip`](super::Node::skip) turning a failure
    /// into success.
    pub fn skipped(&self) -> bool {
        self.to == Status::Success && self.reason.is_some()
    }
}
