//! The grid A* on the Moving AI benchmark (Sturtevant 2012): every problem of
//! the three shipped scenario sets is solved to within 1e-6 of its listed
//! optimum. Older-style files (6 significant digits, 0 for "no path") are
//! judged to the precision they print. Malformed `.map` and `.scen` text
//! gives an error naming the file and line, never a panic.

mod common;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rover::exit::Outcome;
use rover::plan::movingai::{Problem, parse_map, parse_scen};
use rover::plan::{Traversability, grid_astar};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/movingai");

const TOLERANCE: f64 = 1e-6;

fn load(scen_name: &str) -> (PathBuf, Vec<Problem>, Traversability) {
    let scen = Path::new(DATA).join(scen_name);
    let problems = parse_scen(&scen, &fs::read_to_string(&scen).unwrap()).unwrap();
    let map_path = Path::new(DATA).join(&problems[0].map);
    let map = parse_map(&map_path, &fs::read_to_string(&map_path).unwrap()).unwrap();
    (scen, problems, map)
}

/// Solve every problem of a scenario; panic listing the first misses.
fn check_all_optimal(scen_name: &str, expected_count: usize) {
    let (scen, problems, map) = load(scen_name);
    assert_eq!(problems.len(), expected_count);
    let t0 = Instant::now();
    let mut misses = Vec::new();
    for p in &problems {
        assert_eq!(p.map, problems[0].map, "one map per scenario file");
        let (start, goal) = p.cells(&scen, &map).unwrap();
        match grid_astar(&map, start, goal) {
            Some(path) if (path.length_cells - p.optimal_length).abs() <= TOLERANCE => {}
            found => misses.push(format!(
                "line {}: found {:?}, optimal {}",
                p.line,
                found.map(|f| f.length_cells),
                p.optimal_length
            )),
        }
    }
    eprintln!(
        "{scen_name}: {} problems in {:.2} s",
        problems.len(),
        t0.elapsed().as_secs_f64()
    );
    assert!(
        misses.is_empty(),
        "{} of {} not optimal, first: {:#?}",
        misses.len(),
        problems.len(),
        &misses[..misses.len().min(5)]
    );
}

#[test]
fn dao_arena2_every_problem_is_optimal() {
    check_all_optimal("arena2.map.scen", 910);
}

#[test]
fn room_8room_000_every_problem_is_optimal() {
    check_all_optimal("8room_000.map.scen", 2140);
}

#[test]
fn street_berlin_0_512_every_problem_is_optimal() {
    check_all_optimal("Berlin_0_512.map.scen", 1870);
}

#[test]
fn path_cells_are_connected_moves_on_free_cells() {
    let (scen, problems, map) = load("arena2.map.scen");
    for p in problems.iter().step_by(50) {
        let (start, goal) = p.cells(&scen, &map).unwrap();
        let path = grid_astar(&map, start, goal).unwrap();
        assert_eq!(path.cells.first(), Some(&start));
        assert_eq!(path.cells.last(), Some(&goal));
        let mut length = 0.0;
        for pair in path.cells.windows(2) {
            let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
            let (dx, dy) = (x0.abs_diff(x1), y0.abs_diff(y1));
            assert!(dx <= 1 && dy <= 1 && dx + dy > 0, "line {}", p.line);
            assert!(map.is_free(x1, y1));
            if dx + dy == 2 {
                assert!(map.is_free(x1, y0) && map.is_free(x0, y1), "corner cut");
                length += std::f64::consts::SQRT_2;
            } else {
                length += 1.0;
            }
        }
        assert!((length - path.length_cells).abs() < 1e-9);
    }
}

// ---- malformed input --------------------------------------------------

const MAP_FILE: &str = "bad.map";
const SCEN_FILE: &str = "bad.map.scen";
const SMALL_MAP: &str = "type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n";

fn map_err(text: &str) -> String {
    let d = parse_map(Path::new(MAP_FILE), text).expect_err("must be an error");
    d.render(None)
}

fn scen_err(text: &str) -> String {
    let d = parse_scen(Path::new(SCEN_FILE), text).expect_err("must be an error");
    d.render(None)
}

#[test]
fn small_map_parses_and_solves() {
    let map = parse_map(Path::new(MAP_FILE), SMALL_MAP).unwrap();
    let scen = "version 1\n0\tbad.map\t4\t3\t0\t1\t3\t1\t5.00000000\n";
    let p = parse_scen(Path::new(SCEN_FILE), scen).unwrap();
    let (start, goal) = p[0].cells(Path::new(SCEN_FILE), &map).unwrap();
    let path = grid_astar(&map, start, goal).unwrap();
    assert!((path.length_cells - p[0].optimal_length).abs() < TOLERANCE);
}

#[test]
fn truncated_map_names_file_and_last_line() {
    let text = "type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n";
    let e = map_err(text);
    assert!(e.contains("the map ends after 2 of its 3 rows"), "{e}");
    assert!(e.contains("bad.map:6:1"), "{e}");
    let e = map_err("type octile\nheight 3\n");
    assert!(
        e.contains("the map ends before its `height` and `width` lines"),
        "{e}"
    );
    assert!(e.contains("bad.map:3:1"), "{e}");
    let e = map_err("");
    assert!(
        e.contains("ends before its `type` line") && e.contains("bad.map:1:1"),
        "{e}"
    );
}

#[test]
fn bad_map_header_is_an_error_at_its_line() {
    let e = map_err("type tile\nheight 3\nwidth 4\nmap\n");
    assert!(e.contains("map type `tile` is not supported") && e.contains("bad.map:1:"));
    let e = map_err("type octile\nheight three\nwidth 4\nmap\n");
    assert!(
        e.contains("height `three` is not a positive whole number"),
        "{e}"
    );
    assert!(e.contains("bad.map:2:8"), "{e}");
    let e = map_err("type octile\nheight 0\nwidth 4\nmap\n");
    assert!(e.contains("not a positive whole number"), "{e}");
    let e = map_err("type octile\nheight 3\nheight 3\nmap\n");
    assert!(
        e.contains("`height` is given twice") && e.contains("bad.map:3:1"),
        "{e}"
    );
    let e = map_err("type octile\nheight 3\nwidth 4\nmop\n");
    assert!(
        e.contains("expected `map`") && e.contains("bad.map:4:1"),
        "{e}"
    );
    // A header promising a huge map is refused before any allocation.
    let e = map_err("type octile\nheight 999999999999\nwidth 999999999999\nmap\n");
    assert!(e.contains("cannot fit"), "{e}");
}

#[test]
fn bad_map_rows_are_errors_at_the_cell() {
    let e = map_err("type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n");
    assert!(
        e.contains("unknown terrain `x`") && e.contains("bad.map:6:2"),
        "{e}"
    );
    let e = map_err("type octile\nheight 2\nwidth 3\nmap\n...\n....\n");
    assert!(e.contains("map row 2 has 4 cells; the width is 3"), "{e}");
    let e = map_err("type octile\nheight 1\nwidth 3\nmap\n...\n...\n");
    assert!(
        e.contains("more than its 1 rows") && e.contains("bad.map:6:1"),
        "{e}"
    );
    // Trailing blank lines and CRLF line ends are fine.
    parse_map(
        Path::new(MAP_FILE),
        "type octile\r\nheight 1\r\nwidth 3\r\nmap\r\n.T.\r\n\r\n",
    )
    .unwrap();
}

#[test]
fn water_is_blocked() {
    let map = parse_map(
        Path::new(MAP_FILE),
        "type octile\nheight 1\nwidth 4\nmap\n.SWG\n",
    )
    .unwrap();
    assert_eq!(map.free, vec![true, true, false, true]);
}

#[test]
fn bad_scen_lines_are_errors_at_the_field() {
    let e = scen_err("0\tbad.map\t4\t3\t0\t1\t3\t1\t3.8\n");
    assert!(e.contains("expected `version 1`") && e.contains("bad.map.scen:1:1"));
    let e = scen_err("version 1\n0\tbad.map\t4\t3\tx\t1\t3\t1\t3.8\n");
    assert!(e.contains("start x `x` is not a whole number"), "{e}");
    assert!(e.contains("bad.map.scen:2:15"), "{e}");
    let e = scen_err("version 1\n0\tbad.map\t4\t3\t0\t1\t3\t1\tlong\n");
    assert!(e.contains("optimal length `long`"), "{e}");
    let e = scen_err("version 1\n0\tbad.map\t4\t3\t0\t1\t3\t1\n");
    assert!(
        e.contains("expected 9 tab-separated fields, found 8"),
        "{e}"
    );
    let e = scen_err("version 1\n0\tbad.map\t4\t3\t0\t-1\t3\t1\t3.8\n");
    assert!(e.contains("start y `-1`"), "{e}");
    assert!(scen_err("version 1\n\n").contains("holds no problems"));
}

#[test]
fn out_of_range_or_blocked_ends_are_errors() {
    let map = parse_map(Path::new(MAP_FILE), SMALL_MAP).unwrap();
    let check = |line: &str| {
        let p = parse_scen(Path::new(SCEN_FILE), &format!("version 1\n{line}\n")).unwrap();
        p[0].cells(Path::new(SCEN_FILE), &map)
            .expect_err("must be an error")
            .render(None)
    };
    let e = check("0\tbad.map\t4\t3\t4\t1\t3\t1\t3.8");
    assert!(e.contains("start (4, 1) is outside the 4×3 map"), "{e}");
    assert!(e.contains("bad.map.scen:2:1"), "{e}");
    let e = check("0\tbad.map\t4\t3\t0\t1\t3\t3\t3.8");
    assert!(e.contains("goal (3, 3) is outside"), "{e}");
    let e = check("0\tbad.map\t4\t3\t1\t1\t3\t1\t3.8");
    assert!(e.contains("start (1, 1) is on a blocked cell"), "{e}");
    let e = check("0\tbad.map\t5\t3\t0\t1\t3\t1\t3.8");
    assert!(e.contains("for a 5×3 map, but `bad.map` is 4×3"), "{e}");
}

/// Cut and corrupt the shipped files at many places: each result is either
/// parsed (and then searchable) or an error, never a panic.
#[test]
fn mutated_files_never_panic() {
    let mut rng = StdRng::seed_from_u64(4);
    let map_text = fs::read_to_string(Path::new(DATA).join("arena2.map")).unwrap();
    let scen_text = fs::read_to_string(Path::new(DATA).join("arena2.map.scen")).unwrap();
    let alphabet = [b'.', b'@', b'T', b'W', b'\n', b'\t', b'9', b'-', b'x', b' '];
    for round in 0..60 {
        let mut m = map_text.clone().into_bytes();
        let mut s = scen_text.clone().into_bytes();
        if round % 3 == 0 {
            m.truncate(rng.random_range(0..m.len()));
            s.truncate(rng.random_range(0..s.len()));
        } else {
            for _ in 0..rng.random_range(1..6) {
                let i = rng.random_range(0..m.len().min(400));
                m[i] = alphabet[rng.random_range(0..alphabet.len())];
                let j = rng.random_range(0..s.len());
                s[j] = alphabet[rng.random_range(0..alphabet.len())];
            }
        }
        let (m, s) = (String::from_utf8_lossy(&m), String::from_utf8_lossy(&s));
        let map = parse_map(Path::new(MAP_FILE), &m);
        let problems = parse_scen(Path::new(SCEN_FILE), &s);
        if let (Ok(map), Ok(problems)) = (map, problems) {
            for p in problems.iter().take(3) {
                if let Ok((a, b)) = p.cells(Path::new(SCEN_FILE), &map) {
                    let _ = grid_astar(&map, a, b);
                }
            }
        }
    }
}

// ---- the command ------------------------------------------------------

/// A fresh folder under the system temp dir, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> TempDir {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "rover-movingai-test-{}-{name}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

#[test]
fn scen_command_exit_codes() {
    let dir = TempDir::new("cmd");
    let scen = dir.0.join("small.map.scen");
    // All optimal: 0.
    fs::write(dir.0.join("small.map"), SMALL_MAP).unwrap();
    fs::write(
        &scen,
        "version 1\n0\tmaps/small.map\t4\t3\t0\t1\t3\t1\t5.00000000\n",
    )
    .unwrap();
    assert!(matches!(rover::cmd::scen::run(&scen, true), Outcome::Ok));
    // A wrong optimum: 1.
    fs::write(&scen, "version 1\n0\tsmall.map\t4\t3\t0\t1\t3\t1\t3.5\n").unwrap();
    assert!(matches!(
        rover::cmd::scen::run(&scen, false),
        Outcome::Invalid
    ));
    // Unreachable goal: 1.
    let walled = "type octile\nheight 3\nwidth 4\nmap\n.@..\n.@..\n.@..\n";
    fs::write(dir.0.join("small.map"), walled).unwrap();
    fs::write(&scen, "version 1\n0\tsmall.map\t4\t3\t0\t1\t3\t1\t3.0\n").unwrap();
    assert!(matches!(
        rover::cmd::scen::run(&scen, true),
        Outcome::Invalid
    ));
    // A malformed map: 1.
    fs::write(dir.0.join("small.map"), "type octile\nheight 3\n").unwrap();
    assert!(matches!(
        rover::cmd::scen::run(&scen, true),
        Outcome::Invalid
    ));
    // The map is missing: 2; the scenario is missing: 2.
    fs::write(&scen, "version 1\n0\tnone.map\t4\t3\t0\t1\t3\t1\t3.0\n").unwrap();
    assert!(matches!(
        rover::cmd::scen::run(&scen, true),
        Outcome::IoError
    ));
    let missing = dir.0.join("missing.scen");
    assert!(matches!(
        rover::cmd::scen::run(&missing, true),
        Outcome::IoError
    ));
}

// ---- older scenario files: 6 significant digits, 0 for no path ----------

/// C++ stream style (`std::cout << length` at its default precision, as the
/// GPPC, DAO `arena` and StarCraft files were written): 6 significant
/// digits, trailing zeros dropped.
fn six_digits(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let lead = v.abs().log10().floor() as i32;
    let decimals = (5 - lead).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Octile distances from `start` by Dijkstra, no corner cutting: a reference
/// written apart from `grid_astar`. Cells are (column, row from the top) on
/// `rows` as a .map lists them; `None` where unreachable.
fn reference_distances(rows: &[Vec<bool>], start: (usize, usize)) -> Vec<Vec<Option<f64>>> {
    let (h, w) = (rows.len(), rows[0].len());
    let mut d = vec![vec![None; w]; h];
    let mut done = vec![vec![false; w]; h];
    d[start.1][start.0] = Some(0.0);
    loop {
        // O(n²) selection: small maps, and nothing shared with the A*.
        let mut best: Option<(f64, usize, usize)> = None;
        for y in 0..h {
            for x in 0..w {
                if let (false, Some(v)) = (done[y][x], d[y][x])
                    && best.is_none_or(|b| v < b.0)
                {
                    best = Some((v, x, y));
                }
            }
        }
        let Some((v, x, y)) = best else { break };
        done[y][x] = true;
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if (dx, dy) == (0, 0) || nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    continue;
                }
                let (nx, ny) = (nx as usize, ny as usize);
                let diagonal = dx != 0 && dy != 0;
                if !rows[ny][nx] || (diagonal && (!rows[y][nx] || !rows[ny][x])) {
                    continue;
                }
                let step = if diagonal {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                if d[ny][nx].is_none_or(|old| v + step < old) {
                    d[ny][nx] = Some(v + step);
                }
            }
        }
    }
    d
}

/// A 48×32 map with random blocks (seeded) and a walled pocket nothing
/// reaches, and `count` problems between free cells, listed GPPC style: the
/// reference length to 6 significant digits, 0 where there is no path.
/// Returns the .map text, the .scen text, and (expected no path, exact
/// length) per problem.
fn old_style_files(seed: u64, count: usize) -> (String, String, Vec<(bool, f64)>) {
    let (w, h) = (48usize, 32usize);
    let mut rng = StdRng::seed_from_u64(seed);
    let mut rows: Vec<Vec<bool>> = (0..h)
        .map(|_| (0..w).map(|_| rng.random_range(0..100) >= 22).collect())
        .collect();
    // The pocket: columns 38..46, rows 2..10, inside a wall of `@`.
    for (y, row) in rows.iter_mut().enumerate().take(11).skip(1) {
        for (x, cell) in row.iter_mut().enumerate().take(47).skip(37) {
            *cell = !(y == 1 || y == 10 || x == 37 || x == 46);
        }
    }
    let mut map = format!("type octile\nheight {h}\nwidth {w}\nmap\n");
    for row in &rows {
        map.extend(row.iter().map(|&f| if f { '.' } else { '@' }));
        map.push('\n');
    }
    let free: Vec<(usize, usize)> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| rows[y][x])
        .collect();
    let pocket: Vec<(usize, usize)> = free
        .iter()
        .copied()
        .filter(|&(x, y)| (38..46).contains(&x) && (2..10).contains(&y))
        .collect();
    let mut scen = String::from("version 1\n");
    let mut truth = Vec::new();
    for k in 0..count {
        let start = free[rng.random_range(0..free.len())];
        // Every fourth goal is in the pocket: a listed 0, no path.
        let goal = if k % 4 == 3 {
            pocket[rng.random_range(0..pocket.len())]
        } else {
            free[rng.random_range(0..free.len())]
        };
        let exact = reference_distances(&rows, start)[goal.1][goal.0];
        let no_path = exact.is_none() && start != goal;
        let listed = exact.map_or("0".to_string(), six_digits);
        scen.push_str(&format!(
            "{}\told.map\t{w}\t{h}\t{}\t{}\t{}\t{}\t{listed}\n",
            k / 10,
            start.0,
            start.1,
            goal.0,
            goal.1
        ));
        truth.push((no_path, exact.unwrap_or(0.0)));
    }
    (map, scen, truth)
}

fn scen_json(dir: &Path) -> (i32, serde_json::Value, String) {
    let scen = dir.join("old.map.scen");
    let r = common::rover(&["plan", "--scen", scen.to_str().unwrap(), "--json"]);
    let v = serde_json::from_str(&r.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}\n{}", r.stdout, r.stderr));
    (r.code, v, r.stderr)
}

#[test]
fn six_digit_scenarios_with_no_path_problems_are_all_as_listed() {
    let dir = TempDir::new("six-digits");
    let (map, scen, truth) = old_style_files(17, 120);
    fs::write(dir.0.join("old.map"), &map).unwrap();
    fs::write(dir.0.join("old.map.scen"), &scen).unwrap();
    // The file really is coarser than the old 1e-6 rule, and has no-path lines.
    let rounded = scen
        .lines()
        .skip(1)
        .zip(&truth)
        .filter(|(l, (_, exact))| {
            let listed: f64 = l.rsplit('\t').next().unwrap().parse().unwrap();
            (listed - exact).abs() > 1e-6
        })
        .count();
    let no_path = truth.iter().filter(|t| t.0).count();
    assert!(rounded >= 20, "only {rounded} lengths lose digits");
    assert!(no_path >= 20, "only {no_path} no-path problems");

    let (code, v, stderr) = scen_json(&dir.0);
    let s = &v["summary"];
    assert_eq!(code, 0, "{s}\n{stderr}");
    assert_eq!(s["all_optimal"], true, "{s}");
    assert_eq!(s["count"], 120);
    assert_eq!(s["expected_no_path"], no_path as u64, "{s}");
    assert_eq!(s["no_path_confirmed"], no_path as u64, "{s}");
    assert_eq!(s["optimal_count"], (120 - no_path) as u64, "{s}");
    assert_eq!(s["unreachable"], 0);
    assert_eq!(s["path_where_none_listed"], 0);
    for (p, (none, exact)) in v["problems"].as_array().unwrap().iter().zip(&truth) {
        assert_eq!(p["expected_no_path"], *none, "{p}");
        if *none {
            assert_eq!(p["verdict"], "no_path_as_listed", "{p}");
            assert!(p["found_length"].is_null(), "{p}");
        } else {
            assert_eq!(p["verdict"], "optimal", "{p}");
            let found = p["found_length"].as_f64().unwrap();
            assert!((found - exact).abs() < 1e-9, "{p}: exact {exact}");
            // The tolerance is the printed precision: under 1e-5 relative.
            let tol = p["tolerance"].as_f64().unwrap();
            assert!(tol <= 1e-5 * exact.max(1.0), "{p}");
        }
    }
    // The human summary says both kinds.
    let scen_path = dir.0.join("old.map.scen");
    let text = common::rover(&["plan", "--scen", scen_path.to_str().unwrap()]);
    assert_eq!(text.code, 0, "{}", text.stderr);
    assert!(text.stdout.contains("all optimal: yes"), "{}", text.stdout);
    assert!(
        text.stdout.contains(&format!(
            "{no_path} of {no_path} listed as no path confirmed"
        )),
        "{}",
        text.stdout
    );
    assert!(
        text.stdout.contains("no path, as listed"),
        "{}",
        text.stdout
    );
}

#[test]
fn six_digit_scenarios_still_catch_wrong_lengths_and_paths_where_none_is_listed() {
    let dir = TempDir::new("six-digits-wrong");
    let (map, scen, truth) = old_style_files(29, 40);
    fs::write(dir.0.join("old.map"), &map).unwrap();
    let lines: Vec<&str> = scen.lines().collect();
    let reachable = truth.iter().position(|t| !t.0 && t.1 > 10.0).unwrap() + 1;
    let unreachable = truth.iter().position(|t| t.0).unwrap() + 1;
    let with_length = |line: &str, length: &str| {
        let mut f: Vec<&str> = line.split('\t').collect();
        f[8] = length;
        f.join("\t")
    };
    let exact = truth[reachable - 1].1;
    let cases = [
        // Off by 2 units in the 6th significant digit: beyond half a unit.
        (reachable, six_digits(exact * (1.0 + 2e-5)), "not_optimal"),
        // A reachable goal listed as no path.
        (reachable, "0".to_string(), "path_where_none_listed"),
        // An unreachable goal listed with a length.
        (unreachable, "12.5".to_string(), "unreachable"),
    ];
    for (k, length, verdict) in cases {
        // One line changed in the whole file, which shows its 6 digits.
        let mut changed: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        changed[k] = with_length(lines[k], &length);
        fs::write(dir.0.join("old.map.scen"), changed.join("\n") + "\n").unwrap();
        let (code, v, _) = scen_json(&dir.0);
        let s = &v["summary"];
        assert_eq!(code, 1, "{}: {s}", changed[k]);
        assert_eq!(s["all_optimal"], false);
        assert_eq!(v["problems"][k - 1]["verdict"], verdict, "{}", changed[k]);
        let wrong = v["problems"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| !matches!(p["verdict"].as_str(), Some("optimal" | "no_path_as_listed")))
            .count();
        assert_eq!(wrong, 1, "only the changed line: {s}");
    }
    // In a 6-digit file a bare `3` means 3.00000, not "3 give or take 0.5":
    // the diagonal across a 3×3 room, 2√2 = 2.82843, is not it.
    let open = "type octile\nheight 3\nwidth 3\nmap\n...\n...\n...\n";
    fs::write(dir.0.join("old.map"), open).unwrap();
    let scen = "version 1\n0\told.map\t3\t3\t0\t0\t2\t1\t2.41421\n\
                0\told.map\t3\t3\t0\t0\t2\t2\t3\n";
    fs::write(dir.0.join("old.map.scen"), scen).unwrap();
    let (code, v, _) = scen_json(&dir.0);
    assert_eq!(code, 1, "{v}");
    assert_eq!(v["problems"][0]["verdict"], "optimal", "{v}");
    assert_eq!(v["problems"][1]["verdict"], "not_optimal", "{v}");
}

#[test]
fn scen_command_passes_the_shipped_8_decimal_file() {
    let scen = Path::new(DATA).join("arena2.map.scen");
    let r = common::rover(&["plan", "--scen", scen.to_str().unwrap(), "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let s = &v["summary"];
    assert_eq!(s["optimal_count"], 910, "{s}");
    // 8 decimals: the tolerance stays near 5e-9 plus the float slack.
    assert!(s["max_tolerance"].as_f64().unwrap() < 1e-6, "{s}");
}

// ---- the committed GPPC-style fixture (tests/fixtures/six_digits) -------

const SIX_DIGITS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/six_digits");

/// The fixture's problem lines, split at tabs.
fn fixture_lines() -> Vec<Vec<String>> {
    let text = fs::read_to_string(Path::new(SIX_DIGITS).join("gppc_style.map.scen")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split('\t').map(str::to_string).collect())
        .collect()
}

#[test]
fn gppc_style_fixture_passes_with_its_no_path_lines() {
    let lines = fixture_lines();
    let listed_none = lines
        .iter()
        .filter(|f| f[8] == "0" && (&f[4], &f[5]) != (&f[6], &f[7]))
        .count();
    assert!(
        listed_none >= 8,
        "the fixture lists {listed_none} no-path lines"
    );
    let scen = Path::new(SIX_DIGITS).join("gppc_style.map.scen");
    let r = common::rover(&["plan", "--scen", scen.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&r.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}\n{}", r.stdout, r.stderr));
    let s = &v["summary"];
    assert_eq!(r.code, 0, "{s}\n{}", r.stderr);
    assert_eq!(s["count"], lines.len() as u64, "{s}");
    assert_eq!(s["expected_no_path"], listed_none as u64, "{s}");
    assert_eq!(s["no_path_confirmed"], listed_none as u64, "{s}");
    assert_eq!(
        s["optimal_count"],
        (lines.len() - listed_none) as u64,
        "{s}"
    );
    // The listed 6 digits are coarser than the old fixed 1e-6 rule.
    let coarse = v["problems"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["error"].as_f64().is_some_and(|e| e > 1e-6))
        .count();
    assert!(coarse >= 10, "only {coarse} lengths lose digits: {s}");
    // The bare `15` counts as 15.0000, and the 0 for start = goal is exact.
    assert!(s["max_tolerance"].as_f64().unwrap() < 1e-4, "{s}");
    let text = common::rover(&["plan", "--scen", scen.to_str().unwrap()]);
    assert_eq!(text.code, 0, "{}", text.stderr);
    let summary = format!("{listed_none} of {listed_none} listed as no path confirmed");
    assert!(text.stdout.contains(&summary), "{}", text.stdout);
}

#[test]
fn gppc_style_fixture_with_one_line_wrong_fails() {
    let lines = fixture_lines();
    let dir = TempDir::new("gppc-wrong");
    fs::copy(
        Path::new(SIX_DIGITS).join("gppc_style.map"),
        dir.0.join("gppc_style.map"),
    )
    .unwrap();
    let reachable = lines
        .iter()
        .position(|f| f[8].parse::<f64>().unwrap() >= 10.0)
        .unwrap();
    let listed: f64 = lines[reachable][8].parse().unwrap();
    // One unit more in the 6th digit (beyond half a unit), 0 for a path
    // that exists, and a length for a goal in the sealed pocket.
    let pocket = lines
        .iter()
        .position(|f| f[8] == "0" && f[4] != f[6] && f[6].parse::<usize>().unwrap() >= 30)
        .unwrap();
    let cases = [
        (reachable, format!("{:.4}", listed + 1e-4), "not_optimal"),
        (reachable, "0".to_string(), "path_where_none_listed"),
        (pocket, "9.41421".to_string(), "unreachable"),
    ];
    for (k, length, verdict) in cases {
        let mut changed = lines.clone();
        changed[k][8] = length;
        let text: String = std::iter::once("version 1".to_string())
            .chain(changed.iter().map(|f| f.join("\t")))
            .map(|l| l + "\n")
            .collect();
        let scen = dir.0.join("gppc_style.map.scen");
        fs::write(&scen, text).unwrap();
        let r = common::rover(&["plan", "--scen", scen.to_str().unwrap(), "--json"]);
        let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
        assert_eq!(r.code, 1, "{:?}: {}", changed[k], v["summary"]);
        assert_eq!(v["problems"][k]["verdict"], verdict, "{:?}", changed[k]);
        assert_eq!(v["summary"]["all_optimal"], false);
    }
}
