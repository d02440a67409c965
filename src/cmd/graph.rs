//! `rover slam --optimize GRAPH.g2o --out OUT.g2o` and
//! `rover slam --score RELATIONS POSES.txt`.

use crate::cli::Outcome;
use std::path::Path;

pub fn run_optimize(graph: &Path, _out: Option<&Path>, _json: bool) -> Outcome {
    eprintln!(
        "error: {}: pose-graph optimisation is not available yet",
        graph.display()
    );
    Outcome::IoError
}

pub fn run_score(relations: &Path, _poses: &Path, _time_offset_s: f64, _json: bool) -> Outcome {
    eprintln!(
        "error: {}: relation scoring is not available yet",
        relations.display()
    );
    Outcome::IoError
}
