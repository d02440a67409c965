//! `Action`: a leaf — the long-running work a tree orders (drive, scan, …).

use super::node::{Behavior, Exec, Kind, Outcome};
use super::{Context, Node, Status};

/// A stateful leaf action, BehaviorTree.CPP's `StatefulActionNode`.
pub trait Action<C> {
    /// Called on the first tick, and on the first tick after the action
    /// finished or was halted.
    fn on_start(&mut self, ctx: &mut C) -> Status;

    /// Called on each later tick while the action is `Running`.
    fn on_running(&mut self, ctx: &mut C) -> Status;

    /// Called when the action is halted while `Running` (never otherwise):
    /// stop the work; the next tick calls `on_start` again.
    fn on_halted(&mut self, ctx: &mut C);

    /// The display name the node gets (see [`Node::named`] to override).
    fn name(&self) -> String;

    /// Why the action failed, asked right after `on_start` or `on_running`
    /// returned `Failure`. `None` makes the reason `"<name> failed"`.
    fn failure_reason(&self) -> Option<String> {
        None
    }
}

impl<C, A: Action<C> + ?Sized> Action<C> for Box<A> {
    fn on_start(&mut self, ctx: &mut C) -> Status {
        (**self).on_start(ctx)
    }

    fn on_running(&mut self, ctx: &mut C) -> Status {
        (**self).on_running(ctx)
    }

    fn on_halted(&mut self, ctx: &mut C) {
        (**self).on_halted(ctx)
    }

    fn name(&self) -> String {
        (**self).name()
    }

    fn failure_reason(&self) -> Option<String> {
        (**self).failure_reason()
    }
}

impl<C: Context> Node<C> {
    /// A leaf running `action`, named after [`Action::name`].
    /// - Starting over (idle, finished or halted): calls `on_start`.
    /// - While `Running`: calls `on_running`.
    /// - Returns what the action returns; a `Failure` carries
    ///   [`Action::failure_reason`], or `"<name> failed"` without one.
    /// - Halt: calls `on_halted`, only if `Running`.
    pub fn action(action: impl Action<C> + 'static) -> Self {
        let name = action.name();
        Node::new(
            name,
            Kind::Action(ActionLeaf {
                action: Box::new(action),
            }),
        )
    }
}

pub(crate) struct ActionLeaf<C> {
    action: Box<dyn Action<C>>,
}

impl<C: Context> Behavior<C> for ActionLeaf<C> {
    fn kind_name(&self) -> &'static str {
        "Action"
    }

    fn tick(&mut self, exec: &mut Exec<'_, C>, fresh: bool, name: &str) -> Outcome {
        if let Some(reason) = exec.ctx.fault() {
            if !fresh {
                self.action.on_halted(exec.ctx);
            }
            return Outcome::Failure(reason);
        }
        let status = if fresh {
            self.action.on_start(exec.ctx)
        } else {
            self.action.on_running(exec.ctx)
        };
        match status {
            Status::Running => Outcome::Running,
            Status::Success => Outcome::Success,
            Status::Failure => Outcome::Failure(
                self.action
                    .failure_reason()
                    .unwrap_or_else(|| format!("{name} failed")),
            ),
        }
    }

    fn halt(&mut self, ctx: &mut C) {
        self.action.on_halted(ctx);
    }

    fn children(&self) -> &[Node<C>] {
        &[]
    }

    fn children_mut(&mut self) -> &mut [Node<C>] {
        &mut []
    }
}
