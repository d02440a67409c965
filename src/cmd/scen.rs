//! `rover plan --scen FILE.map.scen [--json]`: every problem of a Moving AI
//! scenario through the grid A*, each length against the listed optimum.
//!
//! The map a problem names is looked up beside the scenario file, by the
//! last component of its name (`dao/arena2.map` → `arena2.map`). Each length
//! is judged to the precision the file prints it with
//! ([`Problem::tolerance`]); a listed 0 between distinct cells means "no path
//! expected", confirmed when the search finds none. Exit 0 when every problem
//! comes out as listed; 1 when a length is not the optimum, a listed path is
//! not found, a path is found where none is listed, or a file is malformed;
//! 2 when a file cannot be read.

use crate::diagnostic::Diagnostic;
use crate::exit::{Outcome, eprint_diags};
use crate::plan::movingai::{Problem, parse_map, parse_scen};
use crate::plan::{Traversability, grid_astar};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Scenario and map files larger than this are refused.
const MAX_FILE_BYTES: u64 = 64 << 20;

/// How a problem came out against its listing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// A path of the listed length, to the printed precision.
    Optimal,
    /// A path, but not of the listed length.
    NotOptimal,
    /// A length is listed, no path was found.
    Unreachable,
    /// Listed as no path (0 between distinct cells), and none was found.
    NoPathAsListed,
    /// Listed as no path, but a path was found.
    PathWhereNoneListed,
}

impl Verdict {
    /// The problem came out as the file says.
    fn passes(self) -> bool {
        matches!(self, Verdict::Optimal | Verdict::NoPathAsListed)
    }

    /// The text table's mark.
    fn mark(self) -> &'static str {
        match self {
            Verdict::Optimal => "",
            Verdict::NotOptimal => "  NOT OPTIMAL",
            Verdict::Unreachable => "  UNREACHABLE",
            Verdict::NoPathAsListed => "  no path, as listed",
            Verdict::PathWhereNoneListed => "  PATH FOUND WHERE NONE LISTED",
        }
    }
}

/// One problem's outcome.
struct Solved<'a> {
    problem: &'a Problem,
    found: Option<f64>,
    time_us: f64,
}

impl Solved<'_> {
    /// How far the found length is from a listed one; `None` when there is
    /// no path or none is listed.
    fn error(&self) -> Option<f64> {
        if self.problem.expects_no_path() {
            return None;
        }
        self.found.map(|f| (f - self.problem.optimal_length).abs())
    }

    fn verdict(&self) -> Verdict {
        match (self.problem.expects_no_path(), self.found) {
            (true, None) => Verdict::NoPathAsListed,
            (true, Some(_)) => Verdict::PathWhereNoneListed,
            (false, None) => Verdict::Unreachable,
            (false, Some(f)) if self.problem.matches(f) => Verdict::Optimal,
            (false, Some(_)) => Verdict::NotOptimal,
        }
    }
}

/// `rover plan --scen FILE [--json]`.
pub fn run(scen: &Path, json: bool) -> Outcome {
    // Step 1: read and parse the scenario.
    let problems = match read(scen, "scenario file")
        .and_then(|text| parse_scen(scen, &text).map_err(|d| (d, Outcome::Invalid)))
    {
        Ok(p) => p,
        Err((d, outcome)) => return fail(&d, outcome),
    };
    // Step 2: load each map the problems name, once, from beside the scenario.
    let mut maps: Vec<(&str, PathBuf, Traversability)> = Vec::new();
    for p in &problems {
        if maps.iter().any(|(name, ..)| *name == p.map) {
            continue;
        }
        let Some(file_name) = Path::new(&p.map).file_name() else {
            let d = Diagnostic::file_error(scen, format!("`{}` does not name a map file", p.map))
                .at_line_col(p.line, 1);
            return fail(&d, Outcome::Invalid);
        };
        let path = scen.parent().unwrap_or(Path::new("")).join(file_name);
        let map = match read(&path, "map file")
            .and_then(|text| parse_map(&path, &text).map_err(|d| (d, Outcome::Invalid)))
        {
            Ok(m) => m,
            Err((d, outcome)) => return fail(&d, outcome),
        };
        maps.push((&p.map, path, map));
    }
    // Step 3: check every problem against its map before searching any.
    let mut queries = Vec::with_capacity(problems.len());
    for p in &problems {
        let Some((_, _, map)) = maps.iter().find(|(name, ..)| *name == p.map) else {
            continue; // every name was loaded in step 2
        };
        match p.cells(scen, map) {
            Ok(ends) => queries.push((p, map, ends)),
            Err(d) => return fail(&d, Outcome::Invalid),
        }
    }
    // Step 4: search, timing each query alone.
    let solved: Vec<Solved> = queries
        .into_iter()
        .map(|(problem, map, (start, goal))| {
            let t0 = Instant::now();
            let path = grid_astar(map, start, goal);
            // To 0.01 µs: finer is noise, and it keeps the JSON short.
            let time_us = (t0.elapsed().as_secs_f64() * 1e8).round() / 100.0;
            Solved {
                problem,
                found: path.map(|p| p.length_cells),
                time_us,
            }
        })
        .collect();
    // Step 5: report.
    let summary = Summary::of(&solved);
    if json {
        print_json(scen, &maps, &solved, &summary);
    } else {
        print_text(scen, &maps, &solved, &summary);
    }
    if summary.all_as_listed {
        Outcome::Ok
    } else {
        Outcome::Invalid
    }
}

/// Read a file; not UTF-8 or too large is bad input (1), anything else I/O (2).
fn read(path: &Path, what: &str) -> Result<String, (Diagnostic, Outcome)> {
    crate::yaml::read_text(path, what, MAX_FILE_BYTES).map_err(|d| {
        let invalid = d.message.contains("not UTF-8") || d.message.contains("the limit is");
        let outcome = if invalid {
            Outcome::Invalid
        } else {
            Outcome::IoError
        };
        (d, outcome)
    })
}

fn fail(d: &Diagnostic, outcome: Outcome) -> Outcome {
    eprint_diags(std::slice::from_ref(d), None);
    outcome
}

struct Summary {
    count: usize,
    /// Verdict counts.
    optimal: usize,
    not_optimal: usize,
    unreachable: usize,
    no_path_listed: usize,
    no_path_as_listed: usize,
    path_where_none_listed: usize,
    /// Every problem came out as listed.
    all_as_listed: bool,
    median_time_us: f64,
    max_error: f64,
    max_tolerance: f64,
}

impl Summary {
    fn of(solved: &[Solved]) -> Summary {
        let count = |v: Verdict| solved.iter().filter(|s| s.verdict() == v).count();
        let mut times: Vec<f64> = solved.iter().map(|s| s.time_us).collect();
        times.sort_by(f64::total_cmp);
        let median_time_us = match times.len() {
            0 => 0.0,
            n if n % 2 == 1 => times[n / 2],
            n => (times[n / 2 - 1] + times[n / 2]) / 2.0,
        };
        Summary {
            count: solved.len(),
            optimal: count(Verdict::Optimal),
            not_optimal: count(Verdict::NotOptimal),
            unreachable: count(Verdict::Unreachable),
            no_path_listed: solved
                .iter()
                .filter(|s| s.problem.expects_no_path())
                .count(),
            no_path_as_listed: count(Verdict::NoPathAsListed),
            path_where_none_listed: count(Verdict::PathWhereNoneListed),
            all_as_listed: solved.iter().all(|s| s.verdict().passes()),
            median_time_us,
            max_error: solved.iter().filter_map(Solved::error).fold(0.0, f64::max),
            max_tolerance: solved
                .iter()
                .filter(|s| !s.problem.expects_no_path())
                .map(|s| s.problem.tolerance)
                .fold(0.0, f64::max),
        }
    }
}

fn map_list(maps: &[(&str, PathBuf, Traversability)]) -> String {
    maps.iter()
        .map(|(_, path, m)| format!("{} ({}×{})", path.display(), m.width, m.height))
        .collect::<Vec<_>>()
        .join(", ")
}

fn print_text(
    scen: &Path,
    maps: &[(&str, PathBuf, Traversability)],
    solved: &[Solved],
    s: &Summary,
) {
    println!(
        "{}: {} problem{} on {}",
        scen.display(),
        s.count,
        if s.count == 1 { "" } else { "s" },
        map_list(maps)
    );
    println!(
        "{:>6} {:>6}  {:>11} {:>11}  {:>14} {:>14} {:>9}",
        "line", "bucket", "start", "goal", "found", "optimal", "time_us"
    );
    for r in solved {
        let p = r.problem;
        let found = r
            .found
            .map_or_else(|| "no path".to_string(), |f| format!("{f:.8}"));
        let mark = r.verdict().mark();
        println!(
            "{:>6} {:>6}  {:>11} {:>11}  {:>14} {:>14.8} {:>9.1}{mark}",
            p.line,
            p.bucket,
            format!("({},{})", p.start.0, p.start.1),
            format!("({},{})", p.goal.0, p.goal.1),
            found,
            p.optimal_length,
            r.time_us
        );
    }
    let listed_paths = s.count - s.no_path_listed;
    println!(
        "all optimal: {} ({} of {} listed paths optimal to the printed precision, \
         {} not optimal, {} unreachable; {} of {} listed as no path confirmed, \
         {} with a path found)",
        if s.all_as_listed { "yes" } else { "no" },
        s.optimal,
        listed_paths,
        s.not_optimal,
        s.unreachable,
        s.no_path_as_listed,
        s.no_path_listed,
        s.path_where_none_listed
    );
    println!("median time per query: {:.1} µs", s.median_time_us);
    println!(
        "max error: {:.3e} cells (largest tolerance {:.3e})",
        s.max_error, s.max_tolerance
    );
}

fn print_json(
    scen: &Path,
    maps: &[(&str, PathBuf, Traversability)],
    solved: &[Solved],
    s: &Summary,
) {
    let problems: Vec<_> = solved
        .iter()
        .map(|r| {
            let p = r.problem;
            serde_json::json!({
                "line": p.line,
                "bucket": p.bucket,
                "map": p.map,
                "start": [p.start.0, p.start.1],
                "goal": [p.goal.0, p.goal.1],
                "found_length": r.found,
                "optimal_length": p.optimal_length,
                "expected_no_path": p.expects_no_path(),
                "tolerance": p.tolerance,
                "error": r.error(),
                "verdict": r.verdict(),
                "optimal": r.verdict() == Verdict::Optimal,
                "time_us": r.time_us,
            })
        })
        .collect();
    let map_files: Vec<_> = maps
        .iter()
        .map(|(_, path, _)| path.display().to_string())
        .collect();
    let out = serde_json::json!({
        "scenario": scen.display().to_string(),
        "maps": map_files,
        "problems": problems,
        "summary": {
            "count": s.count,
            "optimal_count": s.optimal,
            "not_optimal_count": s.not_optimal,
            "unreachable": s.unreachable,
            "expected_no_path": s.no_path_listed,
            "no_path_confirmed": s.no_path_as_listed,
            "path_where_none_listed": s.path_where_none_listed,
            "all_optimal": s.all_as_listed,
            "median_time_us": s.median_time_us,
            "max_error": s.max_error,
            "max_tolerance": s.max_tolerance,
        },
    });
    println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
}
