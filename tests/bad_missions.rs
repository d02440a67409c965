//! A corpus of bad missions under `tests/bad/`, each with its expected stderr
//! in `NAME.stderr`. `UPDATE_GOLDEN=1 cargo test --release --test bad_missions` rewrites
//! the golden files; review the diff before committing.

mod common;
use common::*;

fn normalise(s: &str) -> String {
    let root = root().canonicalize().unwrap();
    s.replace(&root.display().to_string(), "<workspace>")
}

#[test]
fn bad_missions_match_golden_stderr() {
    let dir = root().join("tests/bad");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "mis"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.len() >= 20, "the corpus has {} missions", names.len());
    let update = std::env::var_os("UPDATE_GOLDEN").is_some();
    let mut failures = Vec::new();
    for name in names {
        let r = rover(&["check", &format!("tests/bad/{name}.mis")]);
        let got = normalise(&r.stderr);
        assert_eq!(r.code, 1, "{name}: exit code\n{got}");
        assert!(
            r.stdout.is_empty(),
            "{name}: nothing on stdout for an invalid mission"
        );
        assert!(
            got.contains(&format!("tests/bad/{name}.mis")),
            "{name}: names the file"
        );
        let golden = dir.join(format!("{name}.stderr"));
        if update {
            std::fs::write(&golden, &got).unwrap();
            continue;
        }
        let want = std::fs::read_to_string(&golden).unwrap_or_default();
        if got != want {
            failures.push(format!("--- {name}: expected\n{want}--- got\n{got}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_error_points_at_line_and_column() {
    for entry in std::fs::read_dir(root().join("tests/bad"))
        .unwrap()
        .flatten()
    {
        let p = entry.path();
        if p.extension().is_none_or(|e| e != "stderr") {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        for (i, line) in text.lines().enumerate() {
            if line.starts_with("error:") {
                let next = text.lines().nth(i + 1).unwrap_or("");
                let pos = next.trim_start().trim_start_matches("--> ");
                let parts: Vec<&str> = pos.rsplitn(3, ':').collect();
                assert!(
                    parts.len() == 3
                        && parts[0].parse::<usize>().is_ok()
                        && parts[1].parse::<usize>().is_ok(),
                    "{}: `{line}` is followed by `{next}`, not file:line:col",
                    p.display()
                );
            }
        }
    }
}
