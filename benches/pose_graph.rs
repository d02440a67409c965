//! Pose-graph optimisation speed: rover's sparse Levenberg-Marquardt on
//! public 2D g2o graphs, from the file's initial guess to convergence.
//!
//! Graphs:
//! * `tests/fixtures/g2o/w100.g2o.gz` (stored; GTSAM's w100, 100 poses);
//! * MIT-CSAIL's keyframe graph as rover's SLAM builds it from
//!   `tests/data/slam_mit_csail/mit-csail.clf.gz` (when that is there),
//!   nodes at the scan-matched chain, every closure edge kept: what
//!   `rover slam LOG --graph G.g2o` writes;
//! * any further g2o files named in `ROVER_G2O_BENCH` (colon-separated), e.g.
//!   GTSAM's w10000 (10,000 poses, 64,311 edges: too large to store here),
//!   made by
//!   `python3 scripts/gtsam_reference.py --convert-toro $(python3 -c
//!   'import gtsam; print(gtsam.findExampleFile("w10000.graph"))') w10000.g2o`.
//!
//! For each graph it prints one full optimisation (χ², iterations, time),
//! then criterion times the whole optimisation (a fresh copy each time, the
//! copy made outside the timed part). Compare with
//! `python3 scripts/gtsam_reference.py GRAPH.g2o`, which prints GTSAM's
//! figures on the same file. Run: `cargo bench --bench pose_graph`.

use criterion::{BatchSize, Criterion};
use rover::cmd::slam;
use rover::slam::g2o;
use rover::slam::mapper::MotionPrior;
use rover::slam::pose_graph::{OptimizeOptions, PoseGraph};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn load(path: &Path) -> PoseGraph {
    let file = std::fs::File::open(path).expect("graph file opens");
    let mut text = String::new();
    if path.extension().is_some_and(|e| e == "gz") {
        flate2::read::GzDecoder::new(file)
            .read_to_string(&mut text)
            .expect("gzip text");
    } else {
        std::io::BufReader::new(file)
            .read_to_string(&mut text)
            .expect("text");
    }
    g2o::parse(&text).expect("valid g2o").graph
}

fn main() {
    let mut paths = vec![PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/g2o/w100.g2o.gz"
    ))];
    if let Some(extra) = std::env::var_os("ROVER_G2O_BENCH") {
        paths.extend(std::env::split_paths(&extra));
    }
    let mut graphs: Vec<(String, PoseGraph)> = Vec::new();
    let mit =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/slam_mit_csail/mit-csail.clf.gz");
    if mit.exists() {
        let bytes = slam::read_log(&mit).expect("the MIT-CSAIL log reads");
        let log = rover::slam::log::parse(&bytes).expect("the MIT-CSAIL log parses");
        let opts = slam::options_for(&log, MotionPrior::Odometry);
        let r = slam::replay(log, opts);
        graphs.push((
            "mit-csail keyframes".into(),
            slam::unoptimised(&r.mapper.graph),
        ));
    }
    graphs.extend(paths.iter().map(|path| {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        (name, load(path))
    }));
    let opts = OptimizeOptions::default();
    let mut c = Criterion::default().configure_from_args();
    for (name, graph) in &graphs {
        // One run, reported as the CLI reports it.
        let mut once = graph.clone();
        let start = Instant::now();
        let report = once.optimize(&opts);
        let time_s = start.elapsed().as_secs_f64();
        println!(
            "{name}: {} poses, {} edges: chi2 {:.6} -> {:.6} in {} iterations ({:?}), {:.3} ms",
            graph.nodes.len(),
            graph.edges.len(),
            report.initial_chi2,
            report.final_chi2,
            report.iterations,
            report.stop,
            time_s * 1e3
        );
        let mut group = c.benchmark_group(format!("pose_graph/{name}"));
        group.sample_size(10);
        group.measurement_time(Duration::from_secs(if time_s > 0.5 { 30 } else { 5 }));
        group.bench_function("rover LM to convergence", |b| {
            b.iter_batched(
                || graph.clone(),
                |mut g| g.optimize(&opts),
                BatchSize::LargeInput,
            )
        });
        group.finish();
    }
    c.final_summary();
}
