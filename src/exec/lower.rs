//! Lowering: the checked `Plan` → a behaviour tree. The only file that knows
//! both sides. Each step's outermost node is named `[ID] text` (ID `3` for
//! the third top-level step, `3.1` for the first step inside it) so status
//! changes can be mapped back to steps.

use super::actions::{Goto, Log, ReadBle, Wait};
use super::context::{CURRENT_SENSOR, ExecContext};
use super::record::{StepRecord, StepStatus};
use crate::bt::Node;
use crate::mission::plan::{Action, FailurePolicy, Goal, Plan, PlanStep};
use std::collections::HashMap;

pub struct Lowered<'a> {
    pub root: Node<ExecContext<'a>>,
    pub steps: Vec<StepRecord>,
    pub step_of_node: HashMap<String, usize>,
    /// Body block name of each top-level `for each sensor` → (its index, its list key).
    pub for_each_blocks: HashMap<String, (usize, String)>,
    /// The blackboard list of every `for each sensor`, to fill before the run.
    pub sensor_lists: Vec<String>,
}

/// Each `for each sensor` iterates its own list, so a resumed run can leave
/// out, per loop, the sensors it already handled.
pub fn sensor_list_key(step_id: &str) -> String {
    format!("sensors@{step_id}")
}

/// Lower `plan`, leaving out the top-level steps in `skip` (finished before a resume).
pub fn lower<'a>(plan: &Plan, skip: &[usize]) -> Lowered<'a> {
    let mut l = Lowerer {
        steps: Vec::new(),
        step_of_node: HashMap::new(),
        for_each_blocks: HashMap::new(),
        sensor_lists: Vec::new(),
    };
    let mut children = Vec::new();
    for (i, step) in plan.steps.iter().enumerate() {
        let id = (i + 1).to_string();
        if skip.contains(&i) {
            l.record(&id, step, StepStatus::Done);
            l.list_skipped_children(&id, step);
            continue;
        }
        children.push(l.step(&id, step));
    }
    Lowered {
        root: Node::sequence(children).named("mission"),
        steps: l.steps,
        step_of_node: l.step_of_node,
        for_each_blocks: l.for_each_blocks,
        sensor_lists: l.sensor_lists,
    }
}

struct Lowerer {
    steps: Vec<StepRecord>,
    step_of_node: HashMap<String, usize>,
    for_each_blocks: HashMap<String, (usize, String)>,
    sensor_lists: Vec<String>,
}

impl Lowerer {
    fn record(&mut self, id: &str, step: &PlanStep, status: StepStatus) -> String {
        let name = format!("[{id}] {}", step.text);
        self.step_of_node.insert(name.clone(), self.steps.len());
        self.steps.push(StepRecord {
            id: id.to_string(),
            line: step.line,
            text: step.text.clone(),
            status,
            reason: None,
            runs: 0,
            progress: None,
            started_at: None,
        });
        name
    }

    fn list_skipped_children(&mut self, id: &str, step: &PlanStep) {
        for (b, body) in step.action.body().iter().enumerate() {
            for (j, s) in body.iter().enumerate() {
                let cid = child_id(id, b, j);
                self.record(&cid, s, StepStatus::Done);
                self.list_skipped_children(&cid, s);
            }
        }
    }

    fn block<'a>(&mut self, id: &str, branch: usize, steps: &[PlanStep]) -> Node<ExecContext<'a>> {
        let children = steps
            .iter()
            .enumerate()
            .map(|(j, s)| self.step(&child_id(id, branch, j), s))
            .collect();
        Node::sequence(children).named(format!("{id} block"))
    }

    fn step<'a>(&mut self, id: &str, step: &PlanStep) -> Node<ExecContext<'a>> {
        let name = self.record(id, step, StepStatus::NotStarted);
        let node = match &step.action {
            Action::ForEachSensor { body } => {
                let list = sensor_list_key(id);
                let block = self.block(id, 0, body);
                // `on failure skip` / `retry N` of a loop are per sensor: a
                // sensor that cannot be read is skipped, the rest still run.
                // The wrapper takes the block's name: a sensor counts as
                // visited (for `--resume`) when its iteration is over.
                let name = block.name().to_string();
                let block = match &step.on_failure {
                    FailurePolicy::Skip => Node::skip(block.named(format!("{id} body"))),
                    FailurePolicy::Retry { times } => {
                        Node::retry(*times, block.named(format!("{id} body")))
                    }
                    _ => block,
                }
                .named(name);
                if !id.contains('.') {
                    self.for_each_blocks.insert(
                        block.name().to_string(),
                        (id.parse::<usize>().unwrap_or(1) - 1, list.clone()),
                    );
                }
                self.sensor_lists.push(list.clone());
                Node::for_each(list, CURRENT_SENSOR, block)
            }
            Action::Repeat { times, body } => Node::repeat(*times, self.block(id, 0, body)),
            Action::Retry { attempts, body } => Node::retry(*attempts, self.block(id, 0, body)),
            Action::Timeout { limit_s, body } => Node::timeout(*limit_s, self.block(id, 0, body)),
            Action::Try { body, otherwise } if otherwise.is_empty() => {
                Node::skip(self.block(id, 0, body))
            }
            Action::Try { body, otherwise } => {
                let first = self.block(id, 0, body);
                let second = self.block(id, 1, otherwise);
                Node::fallback(vec![first, second])
            }
            Action::Goto { goal } => Node::action(Goto::new(goal.clone(), goal_label(goal))),
            Action::ReadBle { target, timeout_s } => {
                Node::action(ReadBle::new(target.clone(), *timeout_s))
            }
            Action::Wait { duration_s } => Node::action(Wait::new(*duration_s)),
            Action::Log { message } => Node::action(Log {
                message: message.clone(),
            }),
            Action::Localize { near, tolerance_m } => {
                Node::action(super::localize::Localize::new(near.clone(), *tolerance_m))
            }
            Action::Sweep { spacing_m, zone } => {
                Node::action(super::sweep::Sweep::new(*spacing_m, zone.clone()))
            }
            Action::Detect { spin_rad } => Node::action(super::looking::Detect::new(*spin_rad)),
            Action::MapRoom {
                max_width_m,
                max_height_m,
                save_to,
            } => Node::action(super::explore::MapRoom::new(
                *max_width_m,
                *max_height_m,
                save_to.clone(),
            )),
        };
        let per_sensor = matches!(step.action, Action::ForEachSensor { .. })
            && matches!(
                step.on_failure,
                FailurePolicy::Skip | FailurePolicy::Retry { .. }
            );
        let node = match &step.on_failure {
            _ if per_sensor => node,
            FailurePolicy::Propagate => node,
            FailurePolicy::Retry { times } => Node::retry(*times, node),
            FailurePolicy::Skip => Node::skip(node),
            FailurePolicy::Abort => Node::abort(node),
            FailurePolicy::ReturnTo(place) => {
                let back = Goal::Place(place.clone());
                Node::return_to(
                    node,
                    Node::action(Goto::new(back.clone(), goal_label(&back))),
                )
            }
        };
        node.named(name)
    }
}

fn child_id(id: &str, branch: usize, j: usize) -> String {
    // An else block continues the numbering after the try block's steps.
    if branch == 0 {
        format!("{id}.{}", j + 1)
    } else {
        format!("{id}.else.{}", j + 1)
    }
}

pub fn goal_label(goal: &Goal) -> String {
    match goal {
        Goal::Place(p) => format!("\"{}\"", p.name),
        Goal::Start => "start".into(),
        Goal::Pose(p) => format!("({:.2}, {:.2})", p.x_m, p.y_m),
        Goal::Sensor { id: Some(id), .. } => format!("sensor \"{id}\""),
        Goal::Sensor { id: None, .. } => "the current sensor".into(),
    }
}
