//! The 2D subset of the g2o text format: the interchange format of g2o,
//! GTSAM (`readG2o`/`writeG2o`) and Ceres' pose-graph examples.
//!
//! ```text
//! VERTEX_SE2 id x y theta
//! EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33   (upper triangle of Ω)
//! FIX id
//! ```
//!
//! Other tags (landmarks, 3D, parameters) are skipped and counted; `#`
//! comments and blank lines are ignored. Vertices may come after the edges
//! that name them (Carlone's Intel and M3500 files put them last), so edges
//! are resolved once the whole text is read.

use crate::robot::Pose2;
use crate::slam::pose_graph::PoseGraph;
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::io::{self, Write};

/// A parsed file: the graph plus what was left out.
#[derive(Debug, Clone, PartialEq)]
pub struct G2oFile {
    pub graph: PoseGraph,
    /// Lines with a tag this reader does not handle, by tag.
    pub skipped: BTreeMap<String, usize>,
}

impl G2oFile {
    pub fn skipped_lines(&self) -> usize {
        self.skipped.values().sum()
    }
}

/// A bad line: its 1-based number and what is wrong with it.
#[derive(Debug, Clone, PartialEq)]
pub struct G2oError {
    pub line: usize,
    pub kind: G2oErrorKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum G2oErrorKind {
    FieldCount {
        tag: &'static str,
        expected: usize,
        found: usize,
    },
    BadNumber {
        field: usize,
        text: String,
    },
    NotFinite {
        field: usize,
    },
    BadId {
        text: String,
    },
    DuplicateVertex {
        id: i64,
    },
    UnknownVertex {
        id: i64,
    },
    NegativeInformation {
        field: usize,
    },
}

impl fmt::Display for G2oError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.kind)?;
        if let Some(help) = self.kind.help() {
            write!(f, " (help: {help})")?;
        }
        Ok(())
    }
}

impl G2oErrorKind {
    /// How to fix the line, where there is more to say than the message.
    pub fn help(&self) -> Option<String> {
        match self {
            G2oErrorKind::FieldCount { tag, .. } => Some(format!("the form is `{}`", form(tag))),
            G2oErrorKind::UnknownVertex { id } => {
                Some(format!("add `VERTEX_SE2 {id} x y theta`, or drop the line"))
            }
            G2oErrorKind::NegativeInformation { .. } => Some(
                "Ω must be positive semi-definite; the values are I11 I12 I13 I22 I23 I33".into(),
            ),
            _ => None,
        }
    }
}

impl fmt::Display for G2oErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            G2oErrorKind::FieldCount {
                tag,
                expected,
                found,
            } => write!(f, "{tag} takes {expected} values, found {found}"),
            G2oErrorKind::BadNumber { field, text } => {
                write!(f, "value {field} `{text}` is not a number")
            }
            G2oErrorKind::NotFinite { field } => write!(f, "value {field} is NaN or infinite"),
            G2oErrorKind::BadId { text } => write!(f, "`{text}` is not an integer vertex id"),
            G2oErrorKind::DuplicateVertex { id } => write!(f, "vertex {id} is defined twice"),
            G2oErrorKind::UnknownVertex { id } => {
                write!(f, "vertex {id} is used but never defined")
            }
            G2oErrorKind::NegativeInformation { field } => {
                write!(f, "information diagonal (value {field}) is negative")
            }
        }
    }
}

impl std::error::Error for G2oError {}

fn form(tag: &str) -> &'static str {
    match tag {
        "VERTEX_SE2" => "VERTEX_SE2 id x y theta",
        "EDGE_SE2" => "EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33",
        _ => "FIX id",
    }
}

struct RawEdge {
    line: usize,
    from: i64,
    to: i64,
    measurement: Pose2,
    information: [[f64; 3]; 3],
}

/// Parses g2o text. Never panics; the first bad line is the error.
pub fn parse(text: &str) -> Result<G2oFile, G2oError> {
    let mut graph = PoseGraph::new();
    let mut index_of: HashMap<i64, usize> = HashMap::new();
    let mut edges = Vec::new();
    let mut fixes = Vec::new();
    let mut skipped = BTreeMap::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let mut fields = raw.split_whitespace();
        let Some(tag) = fields.next() else { continue };
        if tag.starts_with('#') {
            continue;
        }
        let values: Vec<&str> = fields.collect();
        match tag {
            "VERTEX_SE2" => {
                check_count(line, "VERTEX_SE2", 4, &values)?;
                let id = parse_id(line, values[0])?;
                let v = parse_numbers::<3>(line, &values[1..], 2)?;
                if index_of.contains_key(&id) {
                    return Err(G2oError {
                        line,
                        kind: G2oErrorKind::DuplicateVertex { id },
                    });
                }
                let pose = Pose2 {
                    x_m: v[0],
                    y_m: v[1],
                    theta_rad: v[2],
                };
                index_of.insert(id, graph.add_node_with_id(id, pose, false));
            }
            "EDGE_SE2" => {
                check_count(line, "EDGE_SE2", 11, &values)?;
                let from = parse_id(line, values[0])?;
                let to = parse_id(line, values[1])?;
                let v = parse_numbers::<9>(line, &values[2..], 3)?;
                for (k, &d) in [3, 6, 8].iter().enumerate() {
                    if v[d] < 0.0 {
                        return Err(G2oError {
                            line,
                            kind: G2oErrorKind::NegativeInformation {
                                field: [6, 9, 11][k],
                            },
                        });
                    }
                }
                edges.push(RawEdge {
                    line,
                    from,
                    to,
                    measurement: Pose2 {
                        x_m: v[0],
                        y_m: v[1],
                        theta_rad: v[2],
                    },
                    information: [[v[3], v[4], v[5]], [v[4], v[6], v[7]], [v[5], v[7], v[8]]],
                });
            }
            "FIX" => {
                check_count(line, "FIX", 1, &values)?;
                fixes.push((line, parse_id(line, values[0])?));
            }
            other => *skipped.entry(other.to_string()).or_insert(0) += 1,
        }
    }
    let lookup = |line: usize, id: i64| {
        index_of.get(&id).copied().ok_or(G2oError {
            line,
            kind: G2oErrorKind::UnknownVertex { id },
        })
    };
    for e in edges {
        let from = lookup(e.line, e.from)?;
        let to = lookup(e.line, e.to)?;
        graph.add_edge(from, to, e.measurement, e.information);
    }
    for (line, id) in fixes {
        let index = lookup(line, id)?;
        graph.nodes[index].fixed = true;
    }
    Ok(G2oFile { graph, skipped })
}

fn check_count(
    line: usize,
    tag: &'static str,
    expected: usize,
    values: &[&str],
) -> Result<(), G2oError> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(G2oError {
            line,
            kind: G2oErrorKind::FieldCount {
                tag,
                expected,
                found: values.len(),
            },
        })
    }
}

fn parse_id(line: usize, text: &str) -> Result<i64, G2oError> {
    text.parse().map_err(|_| G2oError {
        line,
        kind: G2oErrorKind::BadId {
            text: text.to_string(),
        },
    })
}

/// `first_field` is the 1-based position of `texts[0]` after the tag, for messages.
fn parse_numbers<const N: usize>(
    line: usize,
    texts: &[&str],
    first_field: usize,
) -> Result<[f64; N], G2oError> {
    let mut out = [0.0; N];
    for (k, (slot, text)) in out.iter_mut().zip(texts).enumerate() {
        let field = first_field + k;
        let v: f64 = text.parse().map_err(|_| G2oError {
            line,
            kind: G2oErrorKind::BadNumber {
                field,
                text: text.to_string(),
            },
        })?;
        if !v.is_finite() {
            return Err(G2oError {
                line,
                kind: G2oErrorKind::NotFinite { field },
            });
        }
        *slot = v;
    }
    Ok(out)
}

/// Writes the graph: vertices, then `FIX` lines, then edges. Numbers use
/// Rust's shortest round-trip form, so `parse(write(g)) == g` exactly.
pub fn write(graph: &PoseGraph, out: &mut impl Write) -> io::Result<()> {
    for n in &graph.nodes {
        let p = n.pose;
        writeln!(
            out,
            "VERTEX_SE2 {} {} {} {}",
            n.id, p.x_m, p.y_m, p.theta_rad
        )?;
    }
    for n in graph.nodes.iter().filter(|n| n.fixed) {
        writeln!(out, "FIX {}", n.id)?;
    }
    for e in &graph.edges {
        let (Some(from), Some(to)) = (graph.nodes.get(e.from), graph.nodes.get(e.to)) else {
            continue;
        };
        let m = e.measurement;
        let i = e.information;
        writeln!(
            out,
            "EDGE_SE2 {} {} {} {} {} {} {} {} {} {} {}",
            from.id,
            to.id,
            m.x_m,
            m.y_m,
            m.theta_rad,
            i[0][0],
            i[0][1],
            i[0][2],
            i[1][1],
            i[1][2],
            i[2][2]
        )?;
    }
    Ok(())
}

pub fn to_string(graph: &PoseGraph) -> String {
    let mut out = Vec::new();
    // Writing to a Vec cannot fail.
    let _ = write(graph, &mut out);
    String::from_utf8(out).unwrap_or_default()
}
