//! Grid A* speed on the Moving AI 512×512 maps (`8room_000`, `Berlin_0_512`):
//! rover's [`grid_astar`] against the `pathfinding` crate's `astar` on the same
//! grid, with the same moves (8-connected, no corner cutting), the same
//! integer costs (rover's: straight 1136689, diagonal 1607521, whose ratio is
//! √2 within 3e-13) and the same octile heuristic. Both are called as a
//! user calls them: `grid_astar` keeps its per-cell arrays per thread between
//! calls; `pathfinding` builds its hash map and heap per call.
//!
//! One run, two parts:
//! 1. the **median time per query** over every problem of each scenario, each
//!    query timed alone and the two searches interleaved (so a busy machine
//!    slows both alike), with a check that both found optimal lengths;
//! 2. criterion over every 20th problem (all length buckets), per iteration.
//!
//! Run: `cargo bench --bench astar`.

use criterion::Criterion;
use pathfinding::prelude::astar;
use rover::plan::movingai::{Problem, parse_map, parse_scen};
use rover::plan::{Traversability, grid_astar};
use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/movingai");
const MAPS: [&str; 2] = ["8room_000", "Berlin_0_512"];
const STRAIGHT: u64 = 1_136_689;
const DIAGONAL: u64 = 1_607_521;
const TOLERANCE: f64 = 1e-6;

type Query = ((usize, usize), (usize, usize), f64);

fn load(name: &str) -> (Traversability, Vec<Query>) {
    let read = |file: String| {
        let path = Path::new(DATA).join(file);
        let text = std::fs::read_to_string(&path).expect("Moving AI file");
        (path, text)
    };
    let (map_path, map_text) = read(format!("{name}.map"));
    let (scen_path, scen_text) = read(format!("{name}.map.scen"));
    let map = parse_map(&map_path, &map_text).expect("map");
    let problems: Vec<Problem> = parse_scen(&scen_path, &scen_text).expect("scenario");
    let queries = problems
        .iter()
        .map(|p| {
            let (start, goal) = p.cells(&scen_path, &map).expect("problem on the map");
            (start, goal, p.optimal_length)
        })
        .collect();
    (map, queries)
}

fn octile(t: &Traversability, cell: usize, goal: (usize, usize)) -> u64 {
    let (x, y) = (cell % t.width, cell / t.width);
    let (dx, dy) = (x.abs_diff(goal.0) as u64, y.abs_diff(goal.1) as u64);
    let (long, short) = (dx.max(dy), dx.min(dy));
    (long - short) * STRAIGHT + short * DIAGONAL
}

/// The moves from `cell`, without allocating: `pathfinding` calls this once
/// per expansion.
fn successors(t: &Traversability, cell: usize) -> impl Iterator<Item = (usize, u64)> {
    let (w, h, free) = (t.width, t.height, &t.free);
    let (x, y) = (cell % w, cell / w);
    let east = x + 1 < w && free[cell + 1];
    let west = x > 0 && free[cell - 1];
    let north = y + 1 < h && free[cell + w];
    let south = y > 0 && free[cell - w];
    let candidates = [
        (east, cell + 1, STRAIGHT),
        (west, cell.wrapping_sub(1), STRAIGHT),
        (north, cell + w, STRAIGHT),
        (south, cell.wrapping_sub(w), STRAIGHT),
        (east && north && free[cell + w + 1], cell + w + 1, DIAGONAL),
        (
            east && south && free[cell + 1 - w],
            cell.wrapping_sub(w) + 1,
            DIAGONAL,
        ),
        (west && north && free[cell + w - 1], cell + w - 1, DIAGONAL),
        (
            west && south && free[cell - w - 1],
            cell.wrapping_sub(w + 1),
            DIAGONAL,
        ),
    ];
    let mut out = [(0, 0); 8];
    let mut n = 0;
    for (ok, next, cost) in candidates {
        if ok {
            out[n] = (next, cost);
            n += 1;
        }
    }
    out.into_iter().take(n)
}

/// `pathfinding`'s A*; the length in cells, counted from the moves.
fn pathfinding_astar(t: &Traversability, start: (usize, usize), goal: (usize, usize)) -> f64 {
    let w = t.width;
    let goal_cell = goal.1 * w + goal.0;
    let (path, _) = astar(
        &(start.1 * w + start.0),
        |&c| successors(t, c),
        |&c| octile(t, c, goal),
        |&c| c == goal_cell,
    )
    .expect("a path");
    path.windows(2)
        .map(|p| {
            if p[0].abs_diff(p[1]) == 1 || p[0].abs_diff(p[1]) == w {
                1.0
            } else {
                std::f64::consts::SQRT_2
            }
        })
        .sum()
}

fn rover_astar(t: &Traversability, start: (usize, usize), goal: (usize, usize)) -> f64 {
    grid_astar(t, start, goal).expect("a path").length_cells
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2
    }
}

/// Part 1: the median per query over every problem, both searches interleaved.
fn median_table(maps: &[(&str, Traversability, Vec<Query>)]) {
    println!("median time per query, every problem, each query timed alone:");
    println!(
        "{:<14} {:>9} {:>12} {:>14} {:>8}  both optimal",
        "map", "problems", "rover µs", "pathfinding µs", "ratio"
    );
    for (name, map, queries) in maps {
        let (mut ours, mut theirs) = (Vec::new(), Vec::new());
        let mut optimal = true;
        for &(start, goal, opt) in queries {
            let t0 = Instant::now();
            let a = black_box(rover_astar(map, start, goal));
            ours.push(t0.elapsed());
            let t0 = Instant::now();
            let b = black_box(pathfinding_astar(map, start, goal));
            theirs.push(t0.elapsed());
            optimal &= (a - opt).abs() <= TOLERANCE && (b - opt).abs() <= TOLERANCE;
        }
        let (ours, theirs) = (median(ours), median(theirs));
        println!(
            "{:<14} {:>9} {:>12.1} {:>14.1} {:>7.2}×  {}",
            name,
            queries.len(),
            ours.as_secs_f64() * 1e6,
            theirs.as_secs_f64() * 1e6,
            theirs.as_secs_f64() / ours.as_secs_f64(),
            if optimal { "yes" } else { "NO" }
        );
    }
    println!();
}

/// Part 2: criterion over every 20th problem.
fn criterion_groups(c: &mut Criterion, maps: &[(&str, Traversability, Vec<Query>)]) {
    for (name, map, queries) in maps {
        let sample: Vec<Query> = queries.iter().step_by(20).copied().collect();
        let mut group = c.benchmark_group(format!("astar/{name} ({} queries)", sample.len()));
        group.sample_size(10);
        group.measurement_time(Duration::from_secs(10));
        group.bench_function("rover grid_astar", |b| {
            b.iter(|| {
                for &(s, g, _) in &sample {
                    black_box(rover_astar(map, s, g));
                }
            })
        });
        group.bench_function("pathfinding astar", |b| {
            b.iter(|| {
                for &(s, g, _) in &sample {
                    black_box(pathfinding_astar(map, s, g));
                }
            })
        });
        group.finish();
    }
}

fn main() {
    let maps: Vec<_> = MAPS
        .iter()
        .map(|&name| {
            let (map, queries) = load(name);
            (name, map, queries)
        })
        .collect();
    median_table(&maps);
    let mut c = Criterion::default().configure_from_args();
    criterion_groups(&mut c, &maps);
    c.final_summary();
}
