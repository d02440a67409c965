//! The roadmap (thesis §7.2–7.3): a graph on the skeleton of the workspace
//! (its generalised Voronoi diagram), so routes keep as far from obstacles as
//! the space allows. Nodes are the skeleton pixels whose 3×3 neighbourhood
//! says end (one neighbour) or junction (three or more); edges follow the
//! skeleton between them, with their length and their minimum clearance.
//! A query joins start and goal to the graph by straight, clear hops to
//! nearby skeleton pixels and runs A* over the nodes. The neighbourhood is
//! read as its crossing number (0→1 transitions round the 8 neighbours): 1 is
//! an end, 3 or more a junction.

use super::{Traversability, line_of_sight};
use std::collections::{BinaryHeap, HashMap};

type Cell = (usize, usize);
/// A way between an end point and a graph node: (node, cost, cells).
type Way = (usize, f64, Vec<Cell>);

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeKind {
    End,
    Junction,
    /// A node put on a skeleton loop that has no end or junction.
    Loop,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct RoadNode {
    pub cell: Cell,
    pub kind: NodeKind,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct RoadEdge {
    pub a: usize,
    pub b: usize,
    /// Skeleton cells from node `a` to node `b`, both included.
    pub cells: Vec<Cell>,
    pub length_cells: f64,
    /// The smallest obstacle distance along the edge, cells.
    pub min_clearance_cells: f64,
}

#[derive(Debug, Clone)]
pub struct Roadmap {
    pub width: usize,
    pub height: usize,
    pub nodes: Vec<RoadNode>,
    pub edges: Vec<RoadEdge>,
    adjacency: Vec<Vec<usize>>,
    /// For each skeleton cell on an edge: (edge, index in its cells).
    on_edge: HashMap<Cell, (usize, usize)>,
    skeleton: Vec<bool>,
}

/// How far a query first looks for skeleton pixels to join start and goal
/// to: 40 cells on the 5 cm maps this was tuned on.
pub const JOIN_RADIUS_M: f64 = 2.0;
/// How far the search widens (doubling from [`JOIN_RADIUS_M`]) when nothing
/// visible is that near: an end in a wide hall can be metres from the
/// skeleton, and a straight, clear hop to it beats grid A* along the walls.
pub const JOIN_MAX_RADIUS_M: f64 = 8.0;
/// How many of the nearest visible skeleton pixels a query tries.
const JOIN_CANDIDATES: usize = 6;

/// A length in metres as a whole number of cells of `resolution_m`, at
/// least one, so thresholds mean the same on any grid.
pub fn metres_to_cells(length_m: f64, resolution_m: f64) -> usize {
    let cells = (length_m / resolution_m).round();
    if cells.is_finite() && cells >= 1.0 {
        cells as usize
    } else {
        1
    }
}

fn step_len(a: Cell, b: Cell) -> f64 {
    if a.0 != b.0 && a.1 != b.1 {
        std::f64::consts::SQRT_2
    } else {
        1.0
    }
}

fn dist(a: Cell, b: Cell) -> f64 {
    ((a.0 as f64 - b.0 as f64).powi(2) + (a.1 as f64 - b.1 as f64).powi(2)).sqrt()
}

impl Roadmap {
    /// Build from a skeleton (row-major, row 0 = bottom like the grids) and
    /// the obstacle distance of every cell (cells).
    pub fn build(
        skeleton: &[bool],
        width: usize,
        height: usize,
        clearance_cells: &[f64],
    ) -> Roadmap {
        let on = |x: isize, y: isize| {
            x >= 0
                && y >= 0
                && (x as usize) < width
                && (y as usize) < height
                && skeleton[y as usize * width + x as usize]
        };
        let neighbours = |c: Cell| -> Vec<Cell> {
            let mut v = Vec::with_capacity(8);
            for dy in -1isize..=1 {
                for dx in -1isize..=1 {
                    if (dx, dy) != (0, 0) && on(c.0 as isize + dx, c.1 as isize + dy) {
                        v.push(((c.0 as isize + dx) as usize, (c.1 as isize + dy) as usize));
                    }
                }
            }
            v
        };
        let mut nodes = Vec::new();
        let mut node_at: HashMap<Cell, usize> = HashMap::new();
        for y in 0..height {
            for x in 0..width {
                if !skeleton[y * width + x] {
                    continue;
                }
                // The 3×3 neighbourhood, read as its crossing number (the
                // 0→1 transitions round the ring): a plain count would call
                // every pixel beside a junction a junction too.
                let ring = [
                    (0, 1),
                    (1, 1),
                    (1, 0),
                    (1, -1),
                    (0, -1),
                    (-1, -1),
                    (-1, 0),
                    (-1, 1),
                ];
                let bits: Vec<bool> = ring
                    .iter()
                    .map(|&(dx, dy)| on(x as isize + dx, y as isize + dy))
                    .collect();
                let crossings = (0..8).filter(|&k| !bits[k] && bits[(k + 1) % 8]).count();
                let kind = match (bits.iter().any(|&b| b), crossings) {
                    (false, _) | (_, 1) => NodeKind::End,
                    (_, 2) => continue,
                    _ => NodeKind::Junction,
                };
                node_at.insert((x, y), nodes.len());
                nodes.push(RoadNode { cell: (x, y), kind });
            }
        }
        let mut map = Roadmap {
            width,
            height,
            nodes,
            edges: Vec::new(),
            adjacency: Vec::new(),
            on_edge: HashMap::new(),
            skeleton: skeleton.to_vec(),
        };
        let mut visited: Vec<bool> = vec![false; width * height];
        let clearance = |c: Cell| {
            clearance_cells
                .get(c.1 * width + c.0)
                .copied()
                .unwrap_or(0.0)
        };
        let trace_from = |map: &mut Roadmap,
                          node_at: &mut HashMap<Cell, usize>,
                          visited: &mut Vec<bool>,
                          start: usize| {
            let origin = map.nodes[start].cell;
            for first in neighbours(origin) {
                // An edge to a neighbouring node directly: record it once.
                if let Some(&b) = node_at.get(&first) {
                    if start < b {
                        map.push_edge(
                            start,
                            b,
                            vec![origin, first],
                            clearance(origin).min(clearance(first)),
                        );
                    }
                    continue;
                }
                if visited[first.1 * width + first.0] {
                    continue;
                }
                let mut cells = vec![origin, first];
                let (mut prev, mut here) = (origin, first);
                visited[here.1 * width + here.0] = true;
                let end = loop {
                    // Prefer an unvisited chain pixel, straight steps first,
                    // never back to where we came from.
                    let next = neighbours(here)
                        .into_iter()
                        .filter(|&c| c != prev && !cells.contains(&c))
                        .filter(|&c| node_at.contains_key(&c) || !visited[c.1 * width + c.0])
                        .min_by(|&a, &b| {
                            let na = node_at.contains_key(&a);
                            let nb = node_at.contains_key(&b);
                            nb.cmp(&na)
                                .then(step_len(here, a).total_cmp(&step_len(here, b)))
                        });
                    match next {
                        Some(c) if node_at.contains_key(&c) => {
                            cells.push(c);
                            break Some(node_at[&c]);
                        }
                        Some(c) => {
                            visited[c.1 * width + c.0] = true;
                            cells.push(c);
                            (prev, here) = (here, c);
                        }
                        // A dead end that is not a node (a 2-neighbour
                        // pixel whose neighbours touch): make it one.
                        None => {
                            let id = map.nodes.len();
                            map.nodes.push(RoadNode {
                                cell: here,
                                kind: NodeKind::End,
                            });
                            node_at.insert(here, id);
                            break Some(id);
                        }
                    }
                };
                if let Some(b) = end {
                    let min_c = cells
                        .iter()
                        .map(|&c| clearance(c))
                        .fold(f64::INFINITY, f64::min);
                    map.push_edge(start, b, cells, min_c);
                }
            }
        };
        let mut i = 0;
        while i < map.nodes.len() {
            trace_from(&mut map, &mut node_at, &mut visited, i);
            i += 1;
        }
        // Loops without any node: put one on each and trace it.
        for y in 0..height {
            for x in 0..width {
                if skeleton[y * width + x]
                    && !visited[y * width + x]
                    && !node_at.contains_key(&(x, y))
                {
                    let id = map.nodes.len();
                    map.nodes.push(RoadNode {
                        cell: (x, y),
                        kind: NodeKind::Loop,
                    });
                    node_at.insert((x, y), id);
                    visited[y * width + x] = true;
                    trace_from(&mut map, &mut node_at, &mut visited, id);
                }
            }
        }
        map
    }

    fn push_edge(&mut self, a: usize, b: usize, cells: Vec<Cell>, min_clearance_cells: f64) {
        let length_cells = cells.windows(2).map(|w| step_len(w[0], w[1])).sum();
        let e = self.edges.len();
        for (k, &c) in cells.iter().enumerate() {
            self.on_edge.entry(c).or_insert((e, k));
        }
        self.adjacency
            .resize(self.nodes.len().max(a + 1).max(b + 1), Vec::new());
        self.adjacency[a].push(e);
        self.adjacency[b].push(e);
        self.edges.push(RoadEdge {
            a,
            b,
            cells,
            length_cells,
            min_clearance_cells,
        });
    }

    /// Skeleton cells near `c` that a straight, clear hop reaches, nearest
    /// first: within [`JOIN_RADIUS_M`], else within twice that and so on up
    /// to [`JOIN_MAX_RADIUS_M`].
    fn joins(&self, t: &Traversability, c: Cell) -> Vec<Cell> {
        let max_cells = metres_to_cells(JOIN_MAX_RADIUS_M, t.resolution_m);
        let mut radius = metres_to_cells(JOIN_RADIUS_M, t.resolution_m).min(max_cells);
        loop {
            let found = self.joins_within(t, c, radius);
            if !found.is_empty() || radius >= max_cells {
                return found;
            }
            radius = (radius * 2).min(max_cells);
        }
    }

    /// [`Roadmap::joins`] in a square of `radius` cells about `c`.
    fn joins_within(&self, t: &Traversability, c: Cell, radius: usize) -> Vec<Cell> {
        let r = radius as isize;
        let mut found: Vec<(f64, Cell)> = Vec::new();
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (c.0 as isize + dx, c.1 as isize + dy);
                if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
                    continue;
                }
                let p = (x as usize, y as usize);
                if self.skeleton[p.1 * self.width + p.0] && self.on_edge.contains_key(&p) {
                    found.push((dist(c, p), p));
                }
            }
        }
        found.sort_by(|a, b| a.0.total_cmp(&b.0));
        found
            .into_iter()
            .filter(|&(_, p)| line_of_sight(t, c, p))
            .take(JOIN_CANDIDATES)
            .map(|(_, p)| p)
            .collect()
    }

    /// A route from `start` to `goal` along the roadmap: cells, start and
    /// goal included, and its length in cells. `None` when either end cannot
    /// be joined to the graph or the graph does not connect them.
    pub fn route(&self, t: &Traversability, start: Cell, goal: Cell) -> Option<(Vec<Cell>, f64)> {
        let (js, jg) = (self.joins(t, start), self.joins(t, goal));
        if js.is_empty() || jg.is_empty() {
            return None;
        }
        // Virtual nodes: n = source, n + 1 = target.
        let n = self.nodes.len();
        let (src, dst) = (n, n + 1);
        // Ways onto the graph: (node, cost, cells from the end point to the node).
        let ways = |c: Cell, joins: &[Cell], outward: bool| -> Vec<Way> {
            let mut v = Vec::new();
            for &p in joins {
                let (e, k) = self.on_edge[&p];
                let edge = &self.edges[e];
                let hop = dist(c, p);
                let to_a: Vec<Cell> = edge.cells[..=k].iter().rev().copied().collect();
                let to_b: Vec<Cell> = edge.cells[k..].to_vec();
                for (node, along) in [(edge.a, to_a), (edge.b, to_b)] {
                    let len = hop + along.windows(2).map(|w| step_len(w[0], w[1])).sum::<f64>();
                    let mut cells = vec![c];
                    cells.extend(along);
                    if !outward {
                        cells.reverse();
                    }
                    v.push((node, len, cells));
                }
            }
            v
        };
        let from_start = ways(start, &js, true);
        let to_goal = ways(goal, &jg, false);
        let h = |i: usize| {
            if i == dst {
                0.0
            } else if i == src {
                dist(start, goal)
            } else {
                dist(self.nodes[i].cell, goal)
            }
        };
        #[derive(PartialEq)]
        struct Open(f64, f64, usize);
        impl Eq for Open {}
        impl Ord for Open {
            fn cmp(&self, o: &Self) -> std::cmp::Ordering {
                o.0.total_cmp(&self.0)
            }
        }
        impl PartialOrd for Open {
            fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
                Some(self.cmp(o))
            }
        }
        let mut g = vec![f64::INFINITY; n + 2];
        // How each node was reached: (previous node, the cells of that step).
        let mut came: Vec<Option<(usize, Vec<Cell>)>> = vec![None; n + 2];
        let mut heap = BinaryHeap::new();
        g[src] = 0.0;
        heap.push(Open(h(src), 0.0, src));
        let goal_ways: HashMap<usize, Vec<&Way>> =
            to_goal.iter().fold(HashMap::new(), |mut m, w| {
                m.entry(w.0).or_insert_with(Vec::new).push(w);
                m
            });
        while let Some(Open(_, gc, u)) = heap.pop() {
            if gc > g[u] {
                continue;
            }
            if u == dst {
                break;
            }
            let mut relax = |v: usize, cost: f64, cells: Vec<Cell>, heap: &mut BinaryHeap<Open>| {
                let ng = gc + cost;
                if ng < g[v] {
                    g[v] = ng;
                    came[v] = Some((u, cells));
                    heap.push(Open(ng + h(v), ng, v));
                }
            };
            if u == src {
                for (node, cost, cells) in &from_start {
                    relax(*node, *cost, cells.clone(), &mut heap);
                }
                continue;
            }
            for &e in self.adjacency.get(u).into_iter().flatten() {
                let edge = &self.edges[e];
                let (v, cells) = if edge.a == u {
                    (edge.b, edge.cells.clone())
                } else {
                    (edge.a, edge.cells.iter().rev().copied().collect())
                };
                relax(v, edge.length_cells, cells, &mut heap);
            }
            for w in goal_ways.get(&u).into_iter().flatten() {
                relax(dst, w.1, w.2.clone(), &mut heap);
            }
        }
        if !g[dst].is_finite() {
            return None;
        }
        let mut pieces = Vec::new();
        let mut at = dst;
        while let Some((prev, cells)) = came[at].take() {
            pieces.push(cells);
            at = prev;
        }
        let mut cells: Vec<Cell> = Vec::new();
        for piece in pieces.into_iter().rev() {
            for c in piece {
                if cells.last() != Some(&c) {
                    cells.push(c);
                }
            }
        }
        Some((cells, g[dst]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plus-shaped skeleton in a 21×21 open grid.
    fn plus() -> (Vec<bool>, Traversability) {
        let (w, h) = (21, 21);
        let mut s = vec![false; w * h];
        for i in 2..19 {
            s[10 * w + i] = true;
            s[i * w + 10] = true;
        }
        (s, Traversability::all_free(w, h, 1.0))
    }

    #[test]
    fn a_plus_has_four_ends_one_junction_and_four_edges() {
        let (s, _) = plus();
        let clearance = vec![3.0; 21 * 21];
        let r = Roadmap::build(&s, 21, 21, &clearance);
        let ends = r.nodes.iter().filter(|n| n.kind == NodeKind::End).count();
        let junctions = r
            .nodes
            .iter()
            .filter(|n| n.kind == NodeKind::Junction)
            .count();
        assert_eq!((ends, junctions), (4, 1), "{:?}", r.nodes);
        assert_eq!(r.edges.len(), 4);
        assert!(
            r.edges
                .iter()
                .all(|e| (e.length_cells - 8.0).abs() < 1e-9 && e.min_clearance_cells == 3.0)
        );
    }

    #[test]
    fn route_goes_along_the_skeleton() {
        let (s, t) = plus();
        let r = Roadmap::build(&s, 21, 21, &vec![3.0; 21 * 21]);
        let (cells, len) = r.route(&t, (3, 12), (12, 3)).expect("a route");
        assert_eq!(cells.first(), Some(&(3, 12)));
        assert_eq!(cells.last(), Some(&(12, 3)));
        assert!(len >= dist((3, 12), (12, 3)));
        assert!(cells.contains(&(10, 10)), "through the junction");
    }

    /// A straight skeleton along row 100 of a 200×200 grid of `res` m cells.
    fn line(res: f64) -> (Roadmap, Traversability) {
        let (w, h) = (200, 200);
        let mut s = vec![false; w * h];
        for x in 10..190 {
            s[100 * w + x] = true;
        }
        let r = Roadmap::build(&s, w, h, &vec![3.0; w * h]);
        (r, Traversability::all_free(w, h, res))
    }

    #[test]
    fn joins_reach_as_far_in_metres_at_any_resolution() {
        // 1.8 m from the skeleton: 60 cells at 3 cm, past the old 40-cell radius.
        let (r, t) = line(0.03);
        let (cells, _) = r.route(&t, (20, 40), (180, 160)).expect("joined at 3 cm");
        assert!(cells.contains(&(100, 100)), "along the skeleton");
        // The same 1.8 m at 5 cm is 36 cells.
        let (r, t) = line(0.05);
        assert!(r.route(&t, (20, 64), (180, 136)).is_some());
        assert_eq!(
            metres_to_cells(JOIN_RADIUS_M, 0.05),
            40,
            "as it was at 5 cm"
        );
    }

    #[test]
    fn joins_widen_up_to_the_max_radius() {
        // 2.85 m away at 3 cm (95 cells): beyond the first radius, within the widened one.
        let (r, t) = line(0.03);
        assert!(r.route(&t, (20, 5), (180, 195)).is_some());
        // Beyond the max radius nothing joins: at 1 m cells it is 8 cells,
        // and the start is 95 away.
        let (r, t) = line(1.0);
        assert!(r.route(&t, (20, 5), (180, 195)).is_none());
    }

    #[test]
    fn metres_to_cells_rounds_and_keeps_one() {
        assert_eq!(metres_to_cells(2.0, 0.03), 67);
        assert_eq!(metres_to_cells(0.05, 0.03), 2);
        assert_eq!(metres_to_cells(0.01, 0.05), 1);
        assert_eq!(metres_to_cells(1.0, 0.0), 1);
        assert_eq!(metres_to_cells(f64::NAN, 0.05), 1);
    }
}
