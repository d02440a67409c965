//! The Moving AI Lab's grid benchmark formats (N. Sturtevant, "Benchmarks for
//! Grid-Based Pathfinding", IEEE TCIAIG 4(2), 2012): `.map` grids and `.scen`
//! lists of problems with their optimal lengths. Text in, data out: the
//! caller reads the files (`cmd/scen.rs`).
//!
//! - **Terrain.** `.`, `G` and `S` (swamp) are passable; `@`, `O` (out of
//!   bounds) and `T` (trees) are not. `W` (water) is "passable from water
//!   only" in the format, which a grid of free and blocked cells cannot say;
//!   the optimal lengths of the benchmark sets (`dao`, `room`, `street`)
//!   assume `.`-like terrain only, so water is **blocked** here.
//! - **Rows.** A `.map` lists its top row first, and a scenario's `(x, y)` is
//!   (column, row from the top). The [`Traversability`] keeps rover's
//!   convention, row 0 at the **bottom**, so the file's first map row is grid
//!   row `height - 1`; [`Problem::cells`] converts a problem's ends the same
//!   way. Path lengths do not depend on the flip.
//! - **Precision.** Newer files print optima to 8 decimals; older ones (GPPC,
//!   the DAO `arena` set, StarCraft maps) print 6 significant digits, C++
//!   stream style, dropping trailing zeros (`1.41421`, `12.5`, `5`). Each
//!   problem carries the [`Problem::tolerance`] its printed digits allow.
//! - **No path.** A listed length of 0 between two distinct cells marks a
//!   problem with no path ([`Problem::expects_no_path`]).
//! - **Errors** name the file and the line (and column, where one field or
//!   character is wrong); no input panics.

use super::Traversability;
use crate::diagnostic::Diagnostic;
use std::path::Path;

/// One line of a `.scen` file: a start, a goal and the optimal length.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// 1-based line in the scenario file, for messages.
    pub line: usize,
    pub bucket: u32,
    /// The map file as the scenario names it.
    pub map: String,
    pub map_width: usize,
    pub map_height: usize,
    /// (column, row from the top), as the file has it.
    pub start: (usize, usize),
    /// (column, row from the top), as the file has it.
    pub goal: (usize, usize),
    /// In cells: straight moves cost 1, diagonals √2, no corner cutting.
    pub optimal_length: f64,
    /// How far a found length may be from `optimal_length` and still be the
    /// optimum the file printed, cells: half a unit in the last digit the
    /// file gives (see [`printed_tolerance`]) plus [`FLOAT_SLACK`].
    pub tolerance: f64,
}

/// Slack for floating-point arithmetic on either side (the generator's
/// sums, ours), relative to the length; at least this much absolute.
pub const FLOAT_SLACK: f64 = 1e-9;

/// The decimal exponent of the last digit a number's text prints and how
/// many significant digits it prints: `"1.41421"` → (-5, 6), `"29"` → (0, 2),
/// `"5.00000000"` → (-8, 9), `"1.5e+03"` → (2, 2). `None` when the text is
/// not a plain decimal number.
fn printed_digits(text: &str) -> Option<(i32, usize)> {
    let t = text.trim();
    let (mantissa, exponent) = match t.find(['e', 'E']) {
        Some(i) => (&t[..i], t[i + 1..].parse::<i32>().ok()?),
        None => (t, 0),
    };
    let mantissa = mantissa.strip_prefix('+').unwrap_or(mantissa);
    let (int, frac) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    if (int.is_empty() && frac.is_empty())
        || !int.bytes().chain(frac.bytes()).all(|b| b.is_ascii_digit())
    {
        return None;
    }
    let digits: String = format!("{int}{frac}");
    let significant = digits.trim_start_matches('0').len().max(1);
    let last = exponent.checked_sub(i32::try_from(frac.len()).ok()?)?;
    Some((last, significant))
}

/// Half a unit in the last printed digit of `text`, the value it prints being
/// `value` and the file printing `file_significant` significant digits with
/// trailing zeros dropped (`None` for a file of fixed decimals, which keeps
/// them): in such a file `5` stands for `5.00000`, so the unit is that of the
/// file's last significant digit, not of the `5`.
pub fn printed_tolerance(text: &str, value: f64, file_significant: Option<usize>) -> f64 {
    let slack = FLOAT_SLACK * value.abs().max(1.0);
    let Some((mut last, _)) = printed_digits(text) else {
        return slack;
    };
    // Such a file prints anything but an exact 0 with digits (`1e-05`).
    if file_significant.is_some() && value == 0.0 {
        return slack;
    }
    if let Some(s) = file_significant
        && value > 0.0
    {
        // The exponent of the leading digit; s digits from there.
        let lead = value.log10().floor() as i32;
        last = last.min(lead + 1 - s as i32);
    }
    0.5 * 10f64.powi(last) + slack
}

/// Whether a file's length texts read as C++-stream style, a fixed count of
/// significant digits with trailing zeros dropped, and if so how many. That
/// style shows in two ways together: no fraction ends in `0`, and the texts
/// do not all print one fraction length (some are shorter, `12.5`, or have
/// none, `5`; a listed `0`, the no-path mark, does not count). A file of
/// fixed decimals (`%.8f`) keeps its zeros and its fraction length, and a
/// file whose fractions all have one length reads the same either way.
fn file_significant_digits(texts: &[&str]) -> Option<usize> {
    let mut most = None;
    let mut fraction_lengths = (usize::MAX, 0);
    let mut bare_integer = false;
    for t in texts {
        let t = t.trim();
        let mantissa = t.split(['e', 'E']).next().unwrap_or(t);
        match mantissa.split_once('.') {
            Some((_, frac)) => {
                if frac.is_empty() || frac.ends_with('0') {
                    return None;
                }
                let (_, s) = printed_digits(t)?;
                most = Some(most.map_or(s, |m: usize| m.max(s)));
                fraction_lengths = (
                    fraction_lengths.0.min(frac.len()),
                    fraction_lengths.1.max(frac.len()),
                );
            }
            None => bare_integer |= mantissa.bytes().any(|b| b != b'0'),
        }
    }
    (bare_integer || fraction_lengths.0 < fraction_lengths.1)
        .then_some(most)
        .flatten()
}

/// Parse a `.map` file's text. `file` only names it in errors.
pub fn parse_map(file: &Path, text: &str) -> Result<Traversability, Diagnostic> {
    let err = |line: usize, column: usize, msg: String| {
        Diagnostic::file_error(file, msg).at_line_col(line, column)
    };
    let mut lines = text.lines().map(|l| l.trim_end_matches('\r')).enumerate();
    let mut read = 0;
    let mut next_line = |what: &str| match lines.next() {
        Some((i, l)) => {
            read = i + 1;
            Ok((read, l))
        }
        None => Err(err(read + 1, 1, format!("the map ends before its {what}"))
            .with_help("a .map starts `type octile`, `height H`, `width W`, `map`, then H rows")),
    };

    // Step 1: the header. Height and width may come in either order.
    let (n, l) = next_line("`type` line")?;
    match l.split_whitespace().collect::<Vec<_>>()[..] {
        ["type", "octile"] => {}
        ["type", other] => {
            return Err(err(n, 6, format!("map type `{other}` is not supported"))
                .with_help("only `type octile` maps are supported"));
        }
        _ => return Err(err(n, 1, "expected `type octile`".into())),
    }
    let (mut height, mut width) = (None, None);
    for _ in 0..2 {
        let (n, l) = next_line("`height` and `width` lines")?;
        let (key, value) = match l.split_whitespace().collect::<Vec<_>>()[..] {
            [key @ ("height" | "width"), value] => (key, value),
            _ => return Err(err(n, 1, "expected `height H` or `width W`".into())),
        };
        let column = l.find(value).map_or(1, |c| c + 1);
        let v: usize = match value.parse() {
            Ok(v) if v > 0 => v,
            _ => {
                return Err(err(
                    n,
                    column,
                    format!("{key} `{value}` is not a positive whole number"),
                ));
            }
        };
        let slot = if key == "height" {
            &mut height
        } else {
            &mut width
        };
        if slot.replace(v).is_some() {
            return Err(err(n, 1, format!("`{key}` is given twice")));
        }
    }
    let (Some(h), Some(w)) = (height, width) else {
        return Err(Diagnostic::file_error(
            file,
            "the header lacks `height` or `width`",
        ));
    };
    let (n, l) = next_line("`map` line")?;
    if l.trim() != "map" {
        return Err(err(n, 1, "expected `map`".into()));
    }

    // Step 2: H rows of W cells, the top row first; fill rows from the top of
    // the grid (row h - 1) down. Capacity is capped by the text's size, so a
    // huge header cannot make a huge allocation.
    let cells = w
        .checked_mul(h)
        .filter(|&c| c <= text.len())
        .ok_or_else(|| {
            err(
                n,
                1,
                format!("a {w}×{h} map cannot fit in a file of {} bytes", text.len()),
            )
        })?;
    let mut free = vec![false; cells];
    let mut rows = 0;
    let mut last_line = n;
    for (i, l) in lines.by_ref() {
        let n = i + 1;
        last_line = n;
        if rows == h {
            if l.trim().is_empty() {
                continue;
            }
            return Err(err(n, 1, format!("the map has more than its {h} rows")));
        }
        let count = l.chars().count();
        if count != w {
            return Err(err(
                n,
                count.min(w) + 1,
                format!("map row {} has {count} cells; the width is {w}", rows + 1),
            ));
        }
        let grid_row = h - 1 - rows;
        for (x, c) in l.chars().enumerate() {
            free[grid_row * w + x] = match c {
                '.' | 'G' | 'S' => true,
                '@' | 'O' | 'T' | 'W' => false,
                other => {
                    return Err(err(n, x + 1, format!("unknown terrain `{other}`"))
                        .with_help("passable: `.` `G` `S`; blocked: `@` `O` `T` `W`"));
                }
            };
        }
        rows += 1;
    }
    if rows < h {
        return Err(err(
            last_line,
            1,
            format!("the map ends after {rows} of its {h} rows"),
        ));
    }
    Ok(Traversability {
        width: w,
        height: h,
        resolution_m: 1.0,
        free,
    })
}

/// Parse a `.scen` file's text (`version 1`, then one tab-separated problem
/// a line). `file` only names it in errors. A scenario with no problems is an
/// error.
pub fn parse_scen(file: &Path, text: &str) -> Result<Vec<Problem>, Diagnostic> {
    let err = |line: usize, column: usize, msg: String| {
        Diagnostic::file_error(file, msg).at_line_col(line, column)
    };
    let mut lines = text.lines().map(|l| l.trim_end_matches('\r')).enumerate();
    match lines.next() {
        Some((_, l)) if is_version_1(l) => {}
        _ => {
            return Err(err(1, 1, "expected `version 1`".into())
                .with_help("a .scen file starts with the line `version 1`"));
        }
    }
    let mut problems = Vec::new();
    let mut length_texts = Vec::new();
    for (i, l) in lines {
        let n = i + 1;
        if l.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = l.split('\t').collect();
        if fields.len() != 9 {
            return Err(err(
                n,
                1,
                format!("expected 9 tab-separated fields, found {}", fields.len()),
            )
            .with_help("bucket, map, map width, map height, start x, start y, goal x, goal y, optimal length"));
        }
        // The 1-based column where field k starts.
        let column = |k: usize| {
            fields[..k]
                .iter()
                .map(|f| f.chars().count() + 1)
                .sum::<usize>()
                + 1
        };
        let whole = |k: usize, what: &str| -> Result<usize, Diagnostic> {
            fields[k].trim().parse().map_err(|_| {
                err(
                    n,
                    column(k),
                    format!("{what} `{}` is not a whole number", fields[k]),
                )
            })
        };
        let bucket = whole(0, "bucket")?;
        let map = fields[1].trim();
        if map.is_empty() {
            return Err(err(n, column(1), "the map name is empty".into()));
        }
        let optimal_length = match fields[8].trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => v,
            _ => {
                return Err(err(
                    n,
                    column(8),
                    format!(
                        "optimal length `{}` is not a non-negative number",
                        fields[8]
                    ),
                ));
            }
        };
        problems.push(Problem {
            line: n,
            bucket: u32::try_from(bucket)
                .map_err(|_| err(n, 1, format!("bucket {bucket} is too large")))?,
            map: map.to_string(),
            map_width: whole(2, "map width")?,
            map_height: whole(3, "map height")?,
            start: (whole(4, "start x")?, whole(5, "start y")?),
            goal: (whole(6, "goal x")?, whole(7, "goal y")?),
            optimal_length,
            tolerance: 0.0,
        });
        length_texts.push(fields[8]);
    }
    if problems.is_empty() {
        return Err(Diagnostic::file_error(
            file,
            "the scenario holds no problems",
        ));
    }
    // The precision of each length depends on the file's style, so it is set
    // once every line is read.
    let significant = file_significant_digits(&length_texts);
    for (p, text) in problems.iter_mut().zip(&length_texts) {
        p.tolerance = printed_tolerance(text, p.optimal_length, significant);
    }
    Ok(problems)
}

fn is_version_1(line: &str) -> bool {
    match line.split_whitespace().collect::<Vec<_>>()[..] {
        ["version", v] => v.parse::<f64>() == Ok(1.0),
        _ => false,
    }
}

/// A start and a goal cell.
pub type Ends = ((usize, usize), (usize, usize));

impl Problem {
    /// A listed length of 0 between two distinct cells: the file says there
    /// is no path.
    pub fn expects_no_path(&self) -> bool {
        self.optimal_length == 0.0 && self.start != self.goal
    }

    /// Whether a found length is the listed optimum, to the printed precision.
    pub fn matches(&self, found: f64) -> bool {
        (found - self.optimal_length).abs() <= self.tolerance
    }

    /// The start and goal as grid cells of `map` (row 0 at the bottom), after
    /// checking that the map is the size the scenario says and that both ends
    /// lie on it, on passable cells. `scen` names the scenario in errors.
    pub fn cells(&self, scen: &Path, map: &Traversability) -> Result<Ends, Diagnostic> {
        let err = |msg: String| Diagnostic::file_error(scen, msg).at_line_col(self.line, 1);
        if (self.map_width, self.map_height) != (map.width, map.height) {
            return Err(err(format!(
                "the problem is for a {}×{} map, but `{}` is {}×{}",
                self.map_width, self.map_height, self.map, map.width, map.height
            )));
        }
        let cell = |(x, y): (usize, usize), what: &str| {
            if x >= map.width || y >= map.height {
                return Err(err(format!(
                    "{what} ({x}, {y}) is outside the {}×{} map",
                    map.width, map.height
                ))
                .with_help("x is the column and y the row from the top, both from 0"));
            }
            let c = (x, map.height - 1 - y);
            if !map.is_free(c.0, c.1) {
                return Err(err(format!("{what} ({x}, {y}) is on a blocked cell")));
            }
            Ok(c)
        };
        Ok((cell(self.start, "start")?, cell(self.goal, "goal")?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAP: &str = "type octile\nheight 2\nwidth 3\nmap\n.@T\nG.W\n";

    #[test]
    fn first_file_row_is_the_top_grid_row() {
        let t = parse_map(Path::new("m.map"), MAP).unwrap();
        assert_eq!((t.width, t.height), (3, 2));
        // File row 0 (".@T") is grid row 1.
        assert!(t.is_free(0, 1) && !t.is_free(1, 1) && !t.is_free(2, 1));
        assert!(t.is_free(0, 0) && t.is_free(1, 0) && !t.is_free(2, 0));
    }

    #[test]
    fn problem_cells_flip_the_row() {
        let t = parse_map(Path::new("m.map"), MAP).unwrap();
        let scen = "version 1\n0\tm.map\t3\t2\t0\t0\t1\t1\t1.41421356\n";
        let p = parse_scen(Path::new("m.scen"), scen).unwrap();
        assert_eq!(
            p[0].cells(Path::new("m.scen"), &t).unwrap(),
            ((0, 1), (1, 0))
        );
    }

    #[test]
    fn printed_digits_read_the_last_place() {
        assert_eq!(printed_digits("1.41421"), Some((-5, 6)));
        assert_eq!(printed_digits("29"), Some((0, 2)));
        assert_eq!(printed_digits("5.00000000"), Some((-8, 9)));
        assert_eq!(printed_digits("1.5e+03"), Some((2, 2)));
        assert_eq!(printed_digits("0"), Some((0, 1)));
        assert_eq!(printed_digits("x"), None);
        assert_eq!(printed_digits("."), None);
    }

    #[test]
    fn tolerance_follows_the_file_style() {
        // Fixed decimals: each line's own last place.
        let t = printed_tolerance("5.00000000", 5.0, None);
        assert!(t > 5e-9 && t < 2e-8, "{t}");
        // Six significant digits, zeros dropped: `5` is 5.00000.
        let texts = ["1.41421", "5", "123.457"];
        let s = file_significant_digits(&texts);
        assert_eq!(s, Some(6));
        let t = printed_tolerance("5", 5.0, s);
        assert!(t > 5e-6 && t < 6e-6, "{t}");
        let t = printed_tolerance("123.457", 123.457, s);
        assert!(t > 5e-4 && t < 6e-4, "{t}");
        // A listed 0 there is exactly 0 (start = goal), not 0 ± 0.5.
        assert!(printed_tolerance("0", 0.0, s) < 1e-8);
        // A file that keeps trailing zeros is fixed-decimal.
        assert_eq!(file_significant_digits(&["1.41421356", "5.00000000"]), None);
        // Integers only: no fraction seen, each line on its own.
        assert_eq!(file_significant_digits(&["5", "7"]), None);
        // Eight decimals where, by chance, none ends in 0: still fixed, so a
        // short length is not held to 10 digits.
        let fixed = ["1.41421356", "12.48528137", "0"];
        assert_eq!(file_significant_digits(&fixed), None);
        // Six digits across magnitudes, no bare integer: the lengths differ.
        assert_eq!(file_significant_digits(&["1.41421", "12.4853"]), Some(6));
    }
}
