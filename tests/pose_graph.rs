//! The pose-graph back end: SE(2) optimisation, g2o files, the Kümmerle
//! relation metric, and the `rover slam --optimize/--score` commands.

mod common;

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use rover::robot::Pose2;
use rover::slam::g2o::{self, G2oErrorKind};
use rover::slam::pose_graph::{Algorithm, OptimizeOptions, PoseGraph, RobustKernel};
use rover::slam::relations::{self, ScoreOptions};
use rover::slam::se2;
use std::path::PathBuf;

/// g2o χ² of GTSAM 4.3.0's Levenberg-Marquardt result on w100.g2o.gz, from
/// `python3 scripts/gtsam_reference.py tests/fixtures/g2o/w100.g2o.gz`
/// ("g2o chi2 final"; GTSAM's own error there is 0.568927312 ≈ χ²/2).
const GTSAM_W100_FINAL_CHI2: f64 = 1.13782505;
/// The same script's initial χ², which only depends on the file.
const W100_INITIAL_CHI2: f64 = 76.9527288;

fn fixture(name: &str) -> PathBuf {
    common::root().join("tests/fixtures/g2o").join(name)
}

fn read_gz(path: &std::path::Path) -> String {
    use std::io::Read;
    let mut text = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(path).expect("fixture exists"))
        .read_to_string(&mut text)
        .expect("fixture is gzip text");
    text
}

fn identity_info(weight: f64) -> [[f64; 3]; 3] {
    [[weight, 0.0, 0.0], [0.0, weight, 0.0], [0.0, 0.0, weight]]
}

fn pose_error(a: Pose2, b: Pose2) -> (f64, f64) {
    let d = se2::relative(a, b);
    (d.x_m.hypot(d.y_m), d.theta_rad.abs())
}

/// Ground truth for a robot driving `laps` times round a 4 m square, one
/// pose every 0.5 m, turning on the spot at the corners.
fn square_truth(laps: usize) -> Vec<Pose2> {
    let mut truth = vec![Pose2::default()];
    for _ in 0..laps * 4 {
        for _ in 0..8 {
            let last = *truth.last().expect("non-empty");
            truth.push(se2::compose(last, Pose2::new(0.5, 0.0, 0.0)));
        }
        let last = *truth.last().expect("non-empty");
        truth.push(se2::compose(
            last,
            Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        ));
    }
    truth
}

/// Odometry edges with Gaussian noise, dead-reckoned initial poses, and
/// loop closures (exact) from each pose of a later lap to the same place
/// on the first.
fn square_graph(truth: &[Pose2], sigma_m: f64, sigma_rad: f64, seed: u64) -> PoseGraph {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise_m = Normal::new(0.0, sigma_m).expect("valid sigma");
    let noise_rad = Normal::new(0.0, sigma_rad).expect("valid sigma");
    let odo_info = [
        [1.0 / (sigma_m * sigma_m), 0.0, 0.0],
        [0.0, 1.0 / (sigma_m * sigma_m), 0.0],
        [0.0, 0.0, 1.0 / (sigma_rad * sigma_rad)],
    ];
    let mut graph = PoseGraph::new();
    let mut estimate = truth[0];
    graph.add_node(estimate);
    for k in 1..truth.len() {
        let exact = se2::relative(truth[k - 1], truth[k]);
        let measured = Pose2::new(
            exact.x_m + noise_m.sample(&mut rng),
            exact.y_m + noise_m.sample(&mut rng),
            exact.theta_rad + noise_rad.sample(&mut rng),
        );
        estimate = se2::compose(estimate, measured);
        let node = graph.add_node(estimate);
        graph.add_edge(node - 1, node, measured, odo_info);
    }
    let lap = 4 * 9;
    for k in lap..truth.len() {
        let j = k % lap;
        graph.add_edge(j, k, se2::relative(truth[j], truth[k]), identity_info(1e4));
    }
    graph
}

#[test]
fn noise_free_loop_is_recovered_exactly_from_a_bad_start() {
    let truth = square_truth(2);
    let mut graph = square_graph(&truth, 1e-9, 1e-9, 1);
    // Measurements are (nearly) exact; spoil the initial guess instead.
    let mut rng = StdRng::seed_from_u64(2);
    let kick = Normal::new(0.0, 0.3).expect("valid sigma");
    for node in graph.nodes.iter_mut().skip(1) {
        node.pose.x_m += kick.sample(&mut rng);
        node.pose.y_m += kick.sample(&mut rng);
        node.pose.theta_rad += 0.3 * kick.sample(&mut rng);
    }
    let report = graph.optimize(&OptimizeOptions::default());
    assert!(report.converged, "{report:?}");
    assert!(report.final_chi2 < 1e-6, "{report:?}");
    for (node, t) in graph.nodes.iter().zip(&truth) {
        let (dt_m, dr_rad) = pose_error(node.pose, *t);
        assert!(
            dt_m < 1e-6 && dr_rad < 1e-6,
            "node {}: {dt_m} m {dr_rad} rad",
            node.id
        );
    }
}

#[test]
fn noisy_loop_closures_pull_dead_reckoning_back_to_truth() {
    let truth = square_truth(3);
    let mut graph = square_graph(&truth, 0.02, 0.01, 7);
    let worst = |g: &PoseGraph| {
        g.nodes
            .iter()
            .zip(&truth)
            .map(|(n, t)| pose_error(n.pose, *t).0)
            .fold(0.0, f64::max)
    };
    let before_m = worst(&graph);
    for algorithm in [Algorithm::LevenbergMarquardt, Algorithm::GaussNewton] {
        let mut g = graph.clone();
        let report = g.optimize(&OptimizeOptions {
            algorithm,
            ..OptimizeOptions::default()
        });
        assert!(report.converged, "{algorithm:?}: {report:?}");
        assert!(report.final_chi2 < report.initial_chi2, "{report:?}");
        let after_m = worst(&g);
        assert!(
            after_m < 0.1 && after_m < before_m / 3.0,
            "{before_m} -> {after_m}"
        );
    }
    // The first node is the gauge: it stays put.
    graph.optimize(&OptimizeOptions::default());
    assert_eq!(graph.nodes[0].pose, truth[0]);
}

#[test]
fn fixed_nodes_stay_put() {
    let truth = square_truth(2);
    let mut graph = square_graph(&truth, 0.02, 0.01, 3);
    graph.nodes[10].fixed = true;
    graph.nodes[20].fixed = true;
    let before = (graph.nodes[10].pose, graph.nodes[20].pose);
    let report = graph.optimize(&OptimizeOptions::default());
    assert!(report.final_chi2 < report.initial_chi2);
    assert_eq!((graph.nodes[10].pose, graph.nodes[20].pose), before);
    // With fixed nodes given, node 0 is free.
    assert_ne!(graph.nodes[0].pose, truth[0]);
}

#[test]
fn robust_kernel_shrugs_off_a_wrong_loop_closure() {
    let truth = square_truth(2);
    let mut clean = square_graph(&truth, 0.01, 0.005, 11);
    let mut bad = clean.clone();
    // A closure that claims node 50 is 3 m from where it is.
    bad.add_edge(
        5,
        50,
        se2::compose(
            se2::relative(truth[5], truth[50]),
            Pose2::new(3.0, 0.0, 1.0),
        ),
        identity_info(1e4),
    );
    let kernel = OptimizeOptions {
        robust_kernel: Some(RobustKernel::Cauchy { width: 1.0 }),
        ..OptimizeOptions::default()
    };
    clean.optimize(&OptimizeOptions::default());
    bad.optimize(&kernel);
    let (dt_m, _) = pose_error(bad.nodes[50].pose, clean.nodes[50].pose);
    assert!(dt_m < 0.05, "{dt_m}");
}

#[test]
fn empty_and_degenerate_graphs_do_not_panic() {
    let mut g = PoseGraph::new();
    let r = g.optimize(&OptimizeOptions::default());
    assert_eq!((r.initial_chi2, r.final_chi2), (0.0, 0.0));
    g.add_node(Pose2::default());
    g.add_edge(0, 7, Pose2::default(), identity_info(1.0));
    assert!(g.validate().is_err());
    assert_eq!(g.chi2(), 0.0);
    g.optimize(&OptimizeOptions::default());
    // Two nodes, no gauge issue, a zero information matrix: LM damps it.
    let mut g = PoseGraph::new();
    g.add_node(Pose2::default());
    g.add_node(Pose2::new(1.0, 0.0, 0.0));
    g.add_edge(0, 1, Pose2::new(2.0, 0.0, 0.0), [[0.0; 3]; 3]);
    let r = g.optimize(&OptimizeOptions::default());
    assert!(r.final_chi2.is_finite());
}

#[test]
fn w100_reaches_the_minimum_gtsam_reaches() {
    let file = g2o::parse(&read_gz(&fixture("w100.g2o.gz"))).expect("fixture parses");
    let mut graph = file.graph;
    assert_eq!((graph.nodes.len(), graph.edges.len()), (100, 300));
    let report = graph.optimize(&OptimizeOptions::default());
    assert!(report.converged, "{report:?}");
    assert!((report.initial_chi2 - W100_INITIAL_CHI2).abs() < 1e-6 * W100_INITIAL_CHI2);
    // rover minimises the g2o χ² itself, so it may only be lower than
    // GTSAM's figure (GTSAM minimises a slightly different error).
    let rel = (report.final_chi2 - GTSAM_W100_FINAL_CHI2) / GTSAM_W100_FINAL_CHI2;
    assert!(
        rel.abs() < 1e-5,
        "rover {} gtsam {GTSAM_W100_FINAL_CHI2}",
        report.final_chi2
    );
    let mut gn = g2o::parse(&read_gz(&fixture("w100.g2o.gz")))
        .expect("parses")
        .graph;
    let gn_report = gn.optimize(&OptimizeOptions {
        algorithm: Algorithm::GaussNewton,
        ..OptimizeOptions::default()
    });
    assert!((gn_report.final_chi2 - report.final_chi2).abs() < 1e-6);
}

#[test]
fn g2o_round_trip_is_exact() {
    let text = read_gz(&fixture("w100.g2o.gz"));
    let mut graph = g2o::parse(&text).expect("parses").graph;
    graph.nodes[3].fixed = true;
    graph.nodes[5].pose.theta_rad = 0.1 + 0.2; // not a short decimal
    let written = g2o::to_string(&graph);
    let again = g2o::parse(&written).expect("own output parses");
    assert_eq!(again.graph, graph);
    assert_eq!(again.skipped_lines(), 0);
}

#[test]
fn g2o_skips_other_tags_and_reads_vertices_after_edges() {
    let text = "# a comment\n\
                EDGE_SE2 7 9 1 0 0 1 0 0 1 0 1\n\
                VERTEX_XY 100 1 2\n\
                EDGE_SE2_XY 7 100 1 2 1 0 1\n\
                \n\
                VERTEX_SE2 9 1 0 0\n\
                VERTEX_SE2 7 0 0 0\n\
                FIX 7\n";
    let file = g2o::parse(text).expect("parses");
    assert_eq!(file.skipped_lines(), 2);
    assert_eq!(file.skipped.get("VERTEX_XY"), Some(&1));
    let g = &file.graph;
    assert_eq!(g.nodes.len(), 2);
    assert!(g.nodes[1].fixed && !g.nodes[0].fixed);
    assert_eq!((g.edges[0].from, g.edges[0].to), (1, 0));
    assert_eq!(g.chi2(), 0.0);
}

/// Does the error kind match the one a case expects?
type KindCheck = fn(&G2oErrorKind) -> bool;

#[test]
fn g2o_bad_lines_are_errors_with_their_line_number() {
    let v = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\n";
    let cases: &[(&str, usize, KindCheck)] = &[
        ("VERTEX_SE2 0 0 0\n", 1, |k| {
            matches!(k, G2oErrorKind::FieldCount { .. })
        }),
        ("VERTEX_SE2 0 0 0 nan\n", 1, |k| {
            matches!(k, G2oErrorKind::NotFinite { field: 4 })
        }),
        ("VERTEX_SE2 0 inf 0 0\n", 1, |k| {
            matches!(k, G2oErrorKind::NotFinite { field: 2 })
        }),
        ("VERTEX_SE2 0 1e999 0 0\n", 1, |k| {
            matches!(k, G2oErrorKind::NotFinite { .. })
        }),
        ("VERTEX_SE2 0 x 0 0\n", 1, |k| {
            matches!(k, G2oErrorKind::BadNumber { field: 2, .. })
        }),
        ("VERTEX_SE2 0.5 0 0 0\n", 1, |k| {
            matches!(k, G2oErrorKind::BadId { .. })
        }),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 0 1 1 1\n", 2, |k| {
            matches!(k, G2oErrorKind::DuplicateVertex { id: 0 })
        }),
        ("EDGE_SE2 0 1 1 0 0 1 0 0 1 0\n", 3, |k| {
            matches!(
                k,
                G2oErrorKind::FieldCount {
                    expected: 11,
                    found: 10,
                    ..
                }
            )
        }),
        ("EDGE_SE2 0 5 1 0 0 1 0 0 1 0 1\n", 3, |k| {
            matches!(k, G2oErrorKind::UnknownVertex { id: 5 })
        }),
        ("EDGE_SE2 0 1 1 0 0 1 0 0 -1 0 1\n", 3, |k| {
            matches!(k, G2oErrorKind::NegativeInformation { field: 9 })
        }),
        ("EDGE_SE2 0 1 1 0 NaN 1 0 0 1 0 1\n", 3, |k| {
            matches!(k, G2oErrorKind::NotFinite { field: 5 })
        }),
        ("FIX 3\n", 3, |k| {
            matches!(k, G2oErrorKind::UnknownVertex { id: 3 })
        }),
        ("FIX\n", 3, |k| matches!(k, G2oErrorKind::FieldCount { .. })),
    ];
    for (body, line, kind) in cases {
        // Cases that start with a vertex stand alone; the rest follow two.
        let text = if body.starts_with("VERTEX") {
            body.to_string()
        } else {
            format!("{v}{body}")
        };
        let err = g2o::parse(&text).expect_err(body);
        assert_eq!(err.line, *line, "{body}: {err}");
        assert!(kind(&err.kind), "{body}: {err}");
    }
    // Odd input never panics: an unknown tag is skipped, the rest refused.
    assert_eq!(
        g2o::parse("\u{0}\u{1}").expect("skipped").skipped_lines(),
        1
    );
    for text in ["EDGE_SE2", "VERTEX_SE2 99999999999999999999 0 0 0"] {
        assert!(g2o::parse(text).is_err(), "{text}");
    }
}

#[test]
fn relations_metric_on_a_hand_computed_example() {
    // Poses at t = 10, 11, 12 s (stored relative: offset 100 s).
    let poses_txt = "10 0 0 0\n11 1 0 0\n12 1 1 1.5707963267948966\n";
    // Relation 1: 10 → 11, truth 1.1 m ahead: error 0.1 m, 0 rad.
    // Relation 2: 11 → 12, truth (0, 1, π/2 + 0.1): translation exact,
    //             rotation off by 0.1 rad.
    // Relation 3: 10.004 → 12.006 (4–6 ms off, within 10 ms), truth equal
    //             to the estimate (1, 1, π/2): zero error.
    // Relation 4: 10 → 13: no pose near 13 s (one end only).
    let relations_txt = "110 111 1.1 0 0 0 0 0\n\
                         111 112 0 1 0 0 0 1.6707963267948966\n\
                         110.004 112.006 1 1 0 0 0 1.5707963267948966\n\
                         110 113 0 0 0 0 0 0\n";
    let rels = relations::parse_relations(relations_txt).expect("parses");
    let poses = relations::parse_poses(poses_txt).expect("parses");
    let s = relations::score(
        &rels,
        &poses,
        &ScoreOptions {
            time_offset_s: 100.0,
            ..ScoreOptions::default()
        },
    );
    assert_eq!((s.matched, s.total, s.matched_one_end), (3, 4, 1));
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    // Translation errors 0.1, 0, 0: mean 1/30, std sqrt(2)/30.
    assert!(
        close(s.translation_m.mean, 0.1 / 3.0),
        "{:?}",
        s.translation_m
    );
    assert!(close(
        s.translation_m.std,
        0.2_f64.sqrt() / 3.0 / 10.0_f64.sqrt()
    ));
    assert!(close(s.translation_m.mean_squared, 0.01 / 3.0));
    assert!(close(s.translation_m.max, 0.1));
    // Rotation errors 0, 0.1, 0.
    assert!(close(s.rotation_rad.mean, 0.1 / 3.0));
    assert!(close(
        s.rotation_deg.mean,
        0.1 / 3.0 * 180.0 / std::f64::consts::PI
    ));
    // Without the offset nothing matches.
    let none = relations::score(&rels, &poses, &ScoreOptions::default());
    assert_eq!(none.matched, 0);
    assert_eq!(none.translation_m.mean, 0.0);
}

#[test]
fn relations_and_poses_bad_lines_name_the_line() {
    let e = relations::parse_relations("1 2 0 0 0 0 0 0\n1 2 3\n").expect_err("short line");
    assert_eq!(e.line, 2);
    let e = relations::parse_poses("# t x y th\n1 2 nan 0\n").expect_err("nan");
    assert_eq!(e.line, 2);
    assert!(e.message.contains("NaN"), "{e}");
}

#[test]
fn cli_optimizes_and_writes_without_destroying_on_failure() {
    let dir = std::env::temp_dir().join(format!("rover-pose-graph-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join("out.g2o");
    let input = fixture("w100.g2o.gz");
    let run = common::rover(&[
        "slam",
        "--optimize",
        input.to_str().expect("utf-8 path"),
        "--out",
        out.to_str().expect("utf-8 path"),
        "--json",
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let v: serde_json::Value = serde_json::from_str(run.stdout.trim()).expect("json");
    let final_chi2 = v["final_chi2"].as_f64().expect("number");
    assert!((final_chi2 - GTSAM_W100_FINAL_CHI2).abs() < 1e-4);
    let written = g2o::parse(&std::fs::read_to_string(&out).expect("written")).expect("parses");
    assert!((written.graph.chi2() - final_chi2).abs() < 1e-9);

    // A bad graph: exit 1, the line named, and `out` left as it was.
    let bad = dir.join("bad.g2o");
    std::fs::write(&bad, "VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 4 1 0 0 1 0 0 1 0 1\n").expect("write");
    let before = std::fs::read(&out).expect("read");
    let run = common::rover(&[
        "slam",
        "--optimize",
        bad.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(run.code, 1, "{}", run.stderr);
    assert!(run.stderr.contains("vertex 4"), "{}", run.stderr);
    assert!(run.stderr.contains(":2"), "{}", run.stderr);
    assert_eq!(std::fs::read(&out).expect("read"), before);

    // A missing file, and an unwritable output: exit 2.
    let run = common::rover(&[
        "slam",
        "--optimize",
        dir.join("nope.g2o").to_str().expect("utf-8"),
    ]);
    assert_eq!(run.code, 2, "{}", run.stderr);
    let run = common::rover(&[
        "slam",
        "--optimize",
        input.to_str().expect("utf-8"),
        "--out",
        dir.join("no/such/dir/out.g2o").to_str().expect("utf-8"),
    ]);
    assert_eq!(run.code, 2, "{}", run.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_scores_a_trajectory() {
    let dir = std::env::temp_dir().join(format!("rover-score-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let rels = dir.join("r.relations");
    let poses = dir.join("poses.txt");
    std::fs::write(&rels, "110 111 1.1 0 0 0 0 0\n").expect("write");
    std::fs::write(&poses, "10 0 0 0\n11 1 0 0\n").expect("write");
    let (r, p) = (
        rels.to_str().expect("utf-8"),
        poses.to_str().expect("utf-8"),
    );
    let run = common::rover(&["slam", "--score", r, p, "--time-offset", "100", "--json"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let v: serde_json::Value = serde_json::from_str(run.stdout.trim()).expect("json");
    assert_eq!(v["score"]["matched"], 1);
    assert!(
        (v["score"]["translation_m"]["mean"]
            .as_f64()
            .expect("number")
            - 0.1)
            .abs()
            < 1e-9
    );
    // No offset: nothing matches, exit 1 with a hint.
    let run = common::rover(&["slam", "--score", r, p]);
    assert_eq!(run.code, 1, "{}", run.stderr);
    assert!(run.stderr.contains("--time-offset"), "{}", run.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}
