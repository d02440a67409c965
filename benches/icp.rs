//! ICP per scan pair on real URG-04LX scans (BreezySLAM `exp1.dat`),
//! point-to-point (the seed's) against point-to-line (PL-ICP):
//!
//!     cargo bench --bench icp
//!
//! Each iteration aligns 50 consecutive scan pairs (scan i+1 to scan i,
//! both preprocessed once outside the timing: features, normals, weights),
//! seeded with the odometry increment, so the time per pair is the
//! reported time / 50. Before timing, it prints how far each metric's
//! result lies from the other's and how many iterations it took.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rover::robot::Pose2;
use rover::slam::icp::{IcpMetric, IcpOptions, Target, align};
use rover::slam::log;
use rover::slam::preprocess::{PreprocessOptions, ScanPoint, preprocess};
use rover::slam::se2::relative;
use std::hint::black_box;
use std::path::Path;

const PAIRS: usize = 50;

fn pairs() -> Option<Vec<(Vec<ScanPoint>, Target, Pose2)>> {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/hokuyo_urg04lx/breezyslam_exp1.dat");
    let bytes = std::fs::read(path).ok()?;
    let log = log::parse(&bytes).ok()?;
    let opts = PreprocessOptions {
        mount: log.sensor.mount,
        ..PreprocessOptions::default()
    };
    let feats: Vec<Vec<ScanPoint>> = log.scans[200..201 + PAIRS]
        .iter()
        .map(|s| preprocess(&s.scan, &opts).features)
        .collect();
    Some(
        (0..PAIRS)
            .map(|i| {
                let guess = relative(log.scans[200 + i].odom, log.scans[201 + i].odom);
                (feats[i + 1].clone(), Target::new(feats[i].clone()), guess)
            })
            .collect(),
    )
}

fn bench(c: &mut Criterion) {
    let Some(pairs) = pairs() else {
        eprintln!("icp bench: tests/data/hokuyo_urg04lx/breezyslam_exp1.dat missing, skipped");
        return;
    };
    let metrics = [IcpMetric::PointToPoint, IcpMetric::PointToLine];
    let opts = |metric| IcpOptions {
        metric,
        ..IcpOptions::default()
    };
    // Iterations and agreement, once.
    let results: Vec<Vec<_>> = metrics
        .iter()
        .map(|&m| {
            pairs
                .iter()
                .map(|(s, t, g)| align(s, t, *g, &opts(m)))
                .collect()
        })
        .collect();
    for (m, rs) in metrics.iter().zip(&results) {
        let ok: Vec<_> = rs.iter().flatten().collect();
        let iters = ok.iter().map(|r| r.iterations).sum::<usize>() as f64 / ok.len().max(1) as f64;
        let rms = ok.iter().map(|r| r.rms_m).sum::<f64>() / ok.len().max(1) as f64;
        eprintln!(
            "{}: {}/{PAIRS} aligned, {iters:.1} iterations, residual {rms:.4} m on average",
            m.as_str(),
            ok.len()
        );
    }
    let mut group = c.benchmark_group("icp_urg04lx_50_pairs");
    for metric in metrics {
        group.bench_function(BenchmarkId::from_parameter(metric.as_str()), |b| {
            b.iter(|| {
                for (s, t, g) in &pairs {
                    black_box(align(s, t, *g, &opts(metric)));
                }
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
