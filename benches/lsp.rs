//! Diagnostics latency of `rover lsp` after an edit, on a 500-line mission
//! of the plant bundle: what the server does once typing pauses (parse,
//! load the bundle, check):
//!
//!     cargo bench --bench lsp
//!
//! The aim (issue 18) is under 20 ms.

use criterion::{Criterion, criterion_group, criterion_main};
use std::path::PathBuf;

/// A 500-line mission: settings, then goto/wait/log steps over the plant's places.
fn mission_500_lines() -> String {
    let places = [
        "dock",
        "hall-centre",
        "door-a",
        "room-a",
        "door-b",
        "room-b",
        "door-c",
    ];
    let mut s =
        String::from("mission \"bench\" {\n  map \"../maps/plant.yaml\"\n  robot \"nexus-2wd\"\n");
    let mut i = 0;
    while s.lines().count() < 499 {
        s.push_str(&format!(
            "  goto \"{}\"  # stop {i}\n",
            places[i % places.len()]
        ));
        if i % 5 == 4 {
            s.push_str("  wait 2 s\n");
        }
        i += 1;
    }
    s.push_str("}\n");
    s
}

fn diagnostics_after_edit(c: &mut Criterion) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("missions/bench-lsp.mis");
    let text = mission_500_lines();
    assert_eq!(text.lines().count(), 500);
    // The edit: one stop renamed to a typo and back, so both the error path
    // and the clean path are timed.
    let edited = text.replacen("goto \"room-a\"", "goto \"room-x\"", 1);
    assert!(rover::lsp::analysis::diagnostics(&path, &text).is_empty());
    assert_eq!(rover::lsp::analysis::diagnostics(&path, &edited).len(), 1);
    let mut g = c.benchmark_group("lsp");
    g.bench_function("diagnostics 500 lines, clean", |b| {
        b.iter(|| rover::lsp::analysis::diagnostics(&path, &text))
    });
    g.bench_function("diagnostics 500 lines, one error", |b| {
        b.iter(|| rover::lsp::analysis::diagnostics(&path, &edited))
    });
    // The floor: the same bundle under a 3-line mission, i.e. loading the
    // map and its places and readying them for the robot's footprint.
    let tiny = "mission \"t\" {\n  map \"../maps/plant.yaml\"\n}\n";
    g.bench_function("diagnostics 3 lines (bundle load)", |b| {
        b.iter(|| rover::lsp::analysis::diagnostics(&path, tiny))
    });
    g.finish();
}

criterion_group!(benches, diagnostics_after_edit);
criterion_main!(benches);
