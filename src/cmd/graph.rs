//! `rover slam --optimize GRAPH.g2o [--out OUT.g2o] [--json]` and
//! `rover slam --score RELATIONS POSES.txt [--time-offset S] [--json]`.
//!
//! Exit 0 on success; 1 when a file's content is bad (or no relation could
//! be scored); 2 when a file cannot be read or written. Inputs ending in
//! `.gz` are unpacked. The output graph is written to a temporary file beside
//! `OUT` and renamed over it, so a failed write never destroys `OUT`.

use crate::diagnostic::Diagnostic;
use crate::exit::{Outcome, eprint_diags};
use crate::slam::g2o;
use crate::slam::pose_graph::{OptimizeOptions, OptimizeReport};
use crate::slam::relations::{self, ScoreOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Files larger than this (unpacked) are refused: a 2D graph of a million
/// poses is about 100 MB of text.
const MAX_FILE_BYTES: u64 = 512 << 20;

pub fn run_optimize(graph: &Path, out: Option<&Path>, json: bool) -> Outcome {
    // Step 1: read and parse the graph.
    let text = match read(graph) {
        Ok(t) => t,
        Err((d, outcome)) => return fail(&d, outcome),
    };
    let file = match g2o::parse(&text) {
        Ok(f) => f,
        Err(e) => {
            let mut d = Diagnostic::file_error(graph, e.kind.to_string()).at_line_col(e.line, 1);
            if let Some(help) = e.kind.help() {
                d = d.with_help(help);
            }
            return fail(&d, Outcome::Invalid);
        }
    };
    let skipped = file.skipped_lines();
    let mut pose_graph = file.graph;
    // Step 2: optimise, timing the optimiser alone.
    let start = Instant::now();
    let report = pose_graph.optimize(&OptimizeOptions::default());
    let time_s = start.elapsed().as_secs_f64();
    // Step 3: write the optimised graph.
    if let Some(out) = out
        && let Err(d) = write_atomically(out, &g2o::to_string(&pose_graph))
    {
        return fail(&d, Outcome::IoError);
    }
    if json {
        let value = serde_json::json!({
            "graph": graph.display().to_string(),
            "out": out.map(|p| p.display().to_string()),
            "vertices": pose_graph.nodes.len(),
            "edges": pose_graph.edges.len(),
            "skipped_lines": skipped,
            "skipped_by_tag": file.skipped,
            "initial_chi2": report.initial_chi2,
            "final_chi2": report.final_chi2,
            "iterations": report.iterations,
            "converged": report.converged,
            "stop": format!("{:?}", report.stop),
            "time_s": time_s,
        });
        println!("{value}");
    } else {
        print_report(graph, &pose_graph, &file.skipped, &report, time_s, out);
    }
    Outcome::Ok
}

fn print_report(
    graph: &Path,
    pose_graph: &crate::slam::pose_graph::PoseGraph,
    skipped: &std::collections::BTreeMap<String, usize>,
    report: &OptimizeReport,
    time_s: f64,
    out: Option<&Path>,
) {
    println!(
        "{}: {} vertices, {} edges",
        graph.display(),
        pose_graph.nodes.len(),
        pose_graph.edges.len()
    );
    if !skipped.is_empty() {
        let tags: Vec<String> = skipped.iter().map(|(t, n)| format!("{t} ×{n}")).collect();
        println!(
            "skipped {} lines: {}",
            skipped.values().sum::<usize>(),
            tags.join(", ")
        );
    }
    println!("initial chi2: {:.6}", report.initial_chi2);
    println!("final chi2:   {:.6}", report.final_chi2);
    println!(
        "iterations:   {} ({}{:?})",
        report.iterations,
        if report.converged { "converged, " } else { "" },
        report.stop
    );
    println!("time:         {:.3} ms", time_s * 1e3);
    if let Some(out) = out {
        println!("wrote {}", out.display());
    }
}

pub fn run_score(
    relations_path: &Path,
    poses_path: &Path,
    time_offset_s: f64,
    json: bool,
) -> Outcome {
    // Step 1: read and parse both files.
    let parsed = read(relations_path)
        .and_then(|t| parsed(relations_path, relations::parse_relations(&t)))
        .and_then(|r| {
            read(poses_path)
                .and_then(|t| parsed(poses_path, relations::parse_poses(&t)))
                .map(|p| (r, p))
        });
    let (rels, poses) = match parsed {
        Ok(v) => v,
        Err((d, outcome)) => return fail(&d, outcome),
    };
    // Step 2: match and score.
    let opts = ScoreOptions {
        time_offset_s,
        ..ScoreOptions::default()
    };
    let score = relations::score(&rels, &poses, &opts);
    if json {
        let value = serde_json::json!({
            "relations": relations_path.display().to_string(),
            "poses": poses_path.display().to_string(),
            "time_offset_s": time_offset_s,
            "match_tolerance_s": opts.match_tolerance_s,
            "score": score,
        });
        println!("{value}");
    } else {
        println!(
            "matched {} of {} relations at both ends (±{:.0} ms; {} at one end only)",
            score.matched,
            score.total,
            opts.match_tolerance_s * 1e3,
            score.matched_one_end
        );
        if score.matched > 0 {
            let t = score.translation_m;
            let r = score.rotation_rad;
            let d = score.rotation_deg;
            println!(
                "translation: abs {:.4} ± {:.4} m, squared {:.6} ± {:.6} m², max {:.4} m",
                t.mean, t.std, t.mean_squared, t.std_squared, t.max
            );
            println!(
                "rotation:    abs {:.4} ± {:.4} rad ({:.3} ± {:.3}°), squared {:.6} ± {:.6} rad² ({:.3} ± {:.3} deg²), max {:.3}°",
                r.mean,
                r.std,
                d.mean,
                d.std,
                r.mean_squared,
                r.std_squared,
                d.mean_squared,
                d.std_squared,
                d.max
            );
        }
    }
    if score.matched == 0 {
        let d = Diagnostic::file_error(poses_path, "no relation matched a pose at both ends")
            .with_help(format!(
                "pose times (+ --time-offset) must lie within {:.0} ms of the relations' times; \
                 for the relative-time Intel log use --time-offset 976052857.338",
                opts.match_tolerance_s * 1e3
            ));
        return fail(&d, Outcome::Invalid);
    }
    Outcome::Ok
}

fn parsed<T>(
    path: &Path,
    result: Result<T, relations::ParseError>,
) -> Result<T, (Diagnostic, Outcome)> {
    result.map_err(|e| {
        (
            Diagnostic::file_error(path, e.message).at_line_col(e.line, 1),
            Outcome::Invalid,
        )
    })
}

/// Reads a text file, unpacking `.gz`. Missing or unreadable → I/O (2);
/// not gzip, not UTF-8 or too large → invalid (1).
fn read(path: &Path) -> Result<String, (Diagnostic, Outcome)> {
    let io = |e: std::io::Error| {
        (
            Diagnostic::file_error(path, format!("cannot read: {e}")),
            Outcome::IoError,
        )
    };
    let invalid = |m: String| (Diagnostic::file_error(path, m), Outcome::Invalid);
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    let gz = path.extension().is_some_and(|e| e == "gz");
    let limit = MAX_FILE_BYTES + 1;
    let read = if gz {
        flate2::read::GzDecoder::new(file)
            .take(limit)
            .read_to_end(&mut bytes)
            .map_err(|e| invalid(format!("not a valid gzip file: {e}")))?
    } else {
        file.take(limit).read_to_end(&mut bytes).map_err(io)?
    };
    if read as u64 > MAX_FILE_BYTES {
        return Err(invalid(format!(
            "larger than {} MiB, the limit",
            MAX_FILE_BYTES >> 20
        )));
    }
    String::from_utf8(bytes).map_err(|_| invalid("not UTF-8 text".to_string()))
}

/// Writes `text` to `.NAME.PID.tmp` beside `path`, syncs it and renames it
/// over `path`; on failure the temporary file is removed and `path` is untouched.
fn write_atomically(path: &Path, text: &str) -> Result<(), Diagnostic> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "graph.g2o".to_string());
    let temp: PathBuf = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = std::fs::File::create(&temp)
        .and_then(|mut f| {
            f.write_all(text.as_bytes())?;
            f.sync_all()
        })
        .and_then(|()| std::fs::rename(&temp, path));
    result.map_err(|e| {
        let _ = std::fs::remove_file(&temp);
        Diagnostic::file_error(path, format!("cannot write: {e}"))
    })
}

fn fail(d: &Diagnostic, outcome: Outcome) -> Outcome {
    eprint_diags(std::slice::from_ref(d), None);
    outcome
}
