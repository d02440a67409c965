//! A taught place added to a places file as text: one line in its
//! `places:` block, so the technician's comments and layout stay as they
//! were. The caller checks the result parses to the old places plus the
//! new one before it replaces the file.

/// A place name `rover teach` writes: a bare word of the mission language
/// (letters, digits, `_` and `-`, starting with a letter or `_`), so it
/// needs no quoting in YAML and reads the same in the mission.
pub fn check_name(name: &str) -> Result<(), String> {
    let mut chars = name.chars();
    let first_ok = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
    if !first_ok || !chars.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return Err(format!(
            "`{name}` is not a place name: use letters, digits, `_` and `-`, starting with a letter"
        ));
    }
    Ok(())
}

/// `text` with `name` added to its `places:` block (made at the end when
/// there is none), with a comment saying when it was taught.
pub fn add_place(
    text: &str,
    name: &str,
    x_m: f64,
    y_m: f64,
    heading_deg: f64,
    comment: &str,
) -> Result<String, String> {
    check_name(name)?;
    let entry = |indent: &str| {
        format!(
            "{indent}{name}: {{ x_m: {x_m:.2}, y_m: {y_m:.2}, heading_deg: {heading_deg:.0} }}  # {comment}\n"
        )
    };
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    let is_key = |l: &str| {
        let rest = l.strip_prefix("places:");
        rest.map(|r| r.trim_start().is_empty() || r.trim_start().starts_with('#'))
    };
    let Some(head) = lines.iter().position(|l| is_key(l).is_some()) else {
        let mut out = text.to_string();
        if !out.is_empty() && !out.ends_with('\n') {
            out.push('\n');
        }
        out.push_str("places:\n");
        out.push_str(&entry("  "));
        return Ok(out);
    };
    if is_key(lines[head]) == Some(false) {
        return Err(format!(
            "line {}: `places:` is written inline; write it as a block (one place a line) so rover can add to it",
            head + 1
        ));
    }
    let indent_of = |l: &str| l.len() - l.trim_start_matches(' ').len();
    let blank_or_comment = |l: &str| {
        let t = l.trim();
        t.is_empty() || t.starts_with('#')
    };
    // The block runs to its last indented line before a top-level key.
    let mut last = head;
    let mut indent = None;
    for (i, l) in lines.iter().enumerate().skip(head + 1) {
        if blank_or_comment(l) {
            continue;
        }
        if indent_of(l) == 0 {
            break;
        }
        if l.starts_with('\t') {
            return Err(format!("line {}: a tab indents the places block", i + 1));
        }
        indent.get_or_insert(indent_of(l));
        last = i;
    }
    let pad = " ".repeat(indent.unwrap_or(2));
    let mut out: String = lines[..=last].concat();
    if !out.ends_with('\n') {
        out.push('\n');
    }
    out.push_str(&entry(&pad));
    out.push_str(&lines[last + 1..].concat());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::places::Places;
    use std::path::Path;

    const FILE: &str = "# The hall.\nplaces:\n  dock: { x_m: 0.6, y_m: 0.8, heading_deg: 180 }\n  # the door\n  door: { x_m: 2, y_m: 6 }\n\nsensors:\n  - { id: p, ble_address: \"C4:7C:8D:6A:12:01\", x_m: 1, y_m: 1 }\n";

    fn parse(t: &str) -> Places {
        Places::parse(Path::new("t.places.yaml"), t).unwrap()
    }

    #[test]
    fn a_place_goes_into_the_block_and_everything_else_stays() {
        let out = add_place(FILE, "bench", 3.456, 1.0, 90.0, "taught 12:00").unwrap();
        let (before, after) = (parse(FILE), parse(&out));
        let mut expected = before.clone();
        expected.places.insert(
            "bench".into(),
            crate::places::Pose {
                x_m: 3.46,
                y_m: 1.0,
                heading_deg: 90.0,
            },
        );
        assert_eq!(after, expected);
        assert!(out.starts_with("# The hall.\nplaces:\n"));
        assert!(out.contains("  # the door\n  door: { x_m: 2, y_m: 6 }\n  bench: {"));
        assert!(out.ends_with(&FILE[FILE.find("\nsensors:").unwrap()..]));
    }

    #[test]
    fn a_file_without_places_gets_a_block() {
        let t = "sensors: []";
        let out = add_place(t, "a", 1.0, 2.0, 0.0, "c").unwrap();
        assert_eq!(parse(&out).places.len(), 1);
        assert_eq!(parse(&out).sensors.len(), 0);
        assert_eq!(
            parse(&add_place("", "a", 1.0, 2.0, 0.0, "c").unwrap())
                .places
                .len(),
            1
        );
    }

    #[test]
    fn an_empty_block_and_an_inline_one() {
        let out = add_place("places:\nsensors: []\n", "a", 1.0, 2.0, 0.0, "c").unwrap();
        assert_eq!(parse(&out).places.len(), 1);
        let e = add_place(
            "places: {dock: {x_m: 1, y_m: 1}}\n",
            "a",
            1.0,
            2.0,
            0.0,
            "c",
        )
        .unwrap_err();
        assert!(e.starts_with("line 1:"), "{e}");
    }

    #[test]
    fn names_must_be_bare_words() {
        for bad in ["", "9a", "a b", "a:b", "é", "a\"b"] {
            assert!(check_name(bad).is_err(), "{bad}");
        }
        for good in ["bench", "room-a", "_x", "P2"] {
            check_name(good).unwrap();
        }
    }
}
