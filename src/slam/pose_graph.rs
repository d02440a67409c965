//! A 2D pose graph and its least-squares optimiser (Gauss-Newton or
//! Levenberg-Marquardt on SE(2)).
//!
//! The error of an edge is g2o's `EdgeSE2`: `e = t2v(Z⁻¹ · (Xi⁻¹ · Xj))`, and
//! the graph's χ² is `Σ eᵀ Ω e`, so figures compare with g2o's.
//!
//! A step δ moves a pose on the manifold, `X ← X · Exp(δ)` (GTSAM's
//! retraction), by default. To first order that is g2o's additive update of
//! `(x, y, θ)` (also offered), but it moves a pose along an arc, so the rigid
//! rotation of a long chain about a far pivot — the typical correction of a
//! loop closure — is exact rather than a straight-line approximation. On
//! GTSAM's w10000 graph that is the difference between about a dozen LM
//! iterations and hundreds.
//!
//! The gauge: nodes with `fixed` set stay put; when none is set, the first
//! node is held fixed while optimising (its flag is left alone).

use crate::localize::odometry::wrap_angle;
use crate::robot::Pose2;
use crate::slam::se2;
use nalgebra::{Matrix3, Vector3};

/// A pose in the graph. `id` is the caller's (g2o's vertex id); the graph
/// refers to nodes by their index in `PoseGraph::nodes`.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub id: i64,
    pub pose: Pose2,
    pub fixed: bool,
}

/// A relative-pose constraint: `measurement` is node `to`'s pose in node
/// `from`'s frame; `information` is the inverse covariance over
/// `(x, y, θ)` of that measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    pub from: usize,
    pub to: usize,
    pub measurement: Pose2,
    pub information: [[f64; 3]; 3],
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct PoseGraph {
    pub nodes: Vec<Node>,
    pub edges: Vec<Edge>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Algorithm {
    GaussNewton,
    LevenbergMarquardt,
}

/// A robust kernel ρ(s) on the squared error `s = eᵀΩe`, to blunt wrong
/// loop closures. `width` is in units of the whitened error (g2o's `delta`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobustKernel {
    Huber {
        width: f64,
    },
    Cauchy {
        width: f64,
    },
    /// Dynamic covariance scaling (Agarwal, Tipaldi, Spinello, Stachniss &
    /// Burgard, "Robust map optimization using dynamic covariance scaling",
    /// ICRA 2013): the closed form of switchable constraints (Sünderhauf &
    /// Protzel, IROS 2012). Each edge's switch `w = min(1, 2Φ/(Φ + s))` is
    /// the optimum of `w²s + Φ(1 − w)²` for the current error, so an edge
    /// the rest of the graph disagrees with is switched off (its information
    /// scaled by `w²`) rather than merely down-weighted. `phi` is Φ, in χ².
    Dcs {
        phi: f64,
    },
}

impl RobustKernel {
    /// `(ρ(s), ρ'(s))`; ρ' is the weight on the edge's information.
    pub fn eval(self, s: f64) -> (f64, f64) {
        match self {
            RobustKernel::Huber { width } => {
                let d2 = width * width;
                if s <= d2 {
                    (s, 1.0)
                } else {
                    let r = s.sqrt();
                    (2.0 * width * r - d2, width / r)
                }
            }
            RobustKernel::Cauchy { width } => {
                let c2 = width * width;
                (c2 * (s / c2).ln_1p(), 1.0 / (1.0 + s / c2))
            }
            RobustKernel::Dcs { phi } => {
                let w = dcs_switch(phi, s);
                // By the envelope theorem, dρ/ds = w² at the optimal switch.
                (w * w * s + phi * (1.0 - w).powi(2), w * w)
            }
        }
    }
}

/// DCS's switch value `min(1, 2Φ/(Φ + s))` for an edge of squared error `s`.
pub fn dcs_switch(phi: f64, s: f64) -> f64 {
    if s <= phi {
        1.0
    } else {
        (2.0 * phi / (phi + s)).min(1.0)
    }
}

/// Which edges the robust kernel applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RobustEdges {
    /// Every edge (g2o's behaviour with a kernel set on all edges).
    #[default]
    All,
    /// Only edges between nodes whose indices are not consecutive: in a
    /// SLAM graph built in order these are the loop closures, while the
    /// odometry chain stays a plain least-squares term (as in DCS's and
    /// switchable constraints' papers, where only loop edges get switches).
    LoopsOnly,
}

impl RobustEdges {
    fn applies(self, e: &Edge) -> bool {
        match self {
            RobustEdges::All => true,
            RobustEdges::LoopsOnly => e.from.abs_diff(e.to) != 1,
        }
    }
}

/// How to optimise. The defaults are g2o's Levenberg-Marquardt with
/// tolerances tight enough to reach the minimum GTSAM reaches.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizeOptions {
    pub algorithm: Algorithm,
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub relative_cost_tolerance: f64,
    /// Stop when the cost falls below this.
    pub absolute_cost_tolerance: f64,
    /// Stop when no pose component moves by more than this (m or rad).
    pub step_tolerance: f64,
    /// LM: the first damping λ (GTSAM's default). Scaling it by the
    /// Hessian's diagonal (Nielsen's `τ · max diag H`, g2o's) started GTSAM's
    /// w10000 graph so damped that LM settled in a worse local minimum
    /// (χ² 351 against 290).
    pub lm_initial_lambda: f64,
    /// LM: the damping is divided by this after an accepted step and
    /// multiplied by it after a rejected one (Marquardt's schedule, as
    /// GTSAM's). Nielsen's gain-ratio rule, g2o's, keeps the damping high
    /// when the gain ratio hovers near ½, which on GTSAM's w10000 graph
    /// took hundreds of iterations where this takes about a dozen.
    pub lm_lambda_factor: f64,
    /// LM: rejected steps tried before giving up on an iteration.
    pub lm_max_rejections: usize,
    pub robust_kernel: Option<RobustKernel>,
    /// Which edges `robust_kernel` applies to.
    pub robust_edges: RobustEdges,
    pub retraction: Retraction,
}

/// How a step moves a pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Retraction {
    /// `X · Exp(δ)`, δ in the pose's own frame.
    Exponential,
    /// `(x, y, θ) + δ`, as g2o's `VertexSE2`.
    Additive,
}

impl Default for OptimizeOptions {
    fn default() -> Self {
        OptimizeOptions {
            algorithm: Algorithm::LevenbergMarquardt,
            max_iterations: 100,
            relative_cost_tolerance: 1e-9,
            absolute_cost_tolerance: 1e-12,
            step_tolerance: 1e-10,
            lm_initial_lambda: 1e-5,
            lm_lambda_factor: 10.0,
            lm_max_rejections: 10,
            robust_kernel: None,
            robust_edges: RobustEdges::All,
            retraction: Retraction::Exponential,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The cost or the step fell below a tolerance.
    Converged,
    MaxIterations,
    /// LM could not find a step that lowers the cost.
    NoImprovement,
    /// The linear system could not be factored (GN on an unconstrained graph).
    Singular,
    /// Nothing to optimise: no edges or no free nodes.
    Empty,
}

#[derive(Debug, Clone, PartialEq)]
pub struct OptimizeReport {
    /// Plain χ² (no robust kernel) before and after.
    pub initial_chi2: f64,
    pub final_chi2: f64,
    /// The cost the optimiser minimised: χ², or Σρ(eᵀΩe) with a kernel.
    pub final_cost: f64,
    /// Linearisations done.
    pub iterations: usize,
    pub converged: bool,
    pub stop: StopReason,
    /// Levenberg-Marquardt's damping at the end (0 for Gauss-Newton).
    pub final_lambda: f64,
}

impl PoseGraph {
    pub fn new() -> Self {
        PoseGraph::default()
    }

    /// Adds a free node whose id is its index; returns the index.
    pub fn add_node(&mut self, pose: Pose2) -> usize {
        let index = self.nodes.len();
        self.nodes.push(Node {
            id: index as i64,
            pose,
            fixed: false,
        });
        index
    }

    /// Adds a node with the caller's id (g2o vertex ids need not be dense).
    pub fn add_node_with_id(&mut self, id: i64, pose: Pose2, fixed: bool) -> usize {
        self.nodes.push(Node { id, pose, fixed });
        self.nodes.len() - 1
    }

    /// Adds a constraint between node indices. An edge naming a missing
    /// node, or a node to itself, is kept but ignored by `chi2` and
    /// `optimize` ([`PoseGraph::validate`] reports it).
    pub fn add_edge(
        &mut self,
        from: usize,
        to: usize,
        measurement: Pose2,
        information: [[f64; 3]; 3],
    ) {
        self.edges.push(Edge {
            from,
            to,
            measurement,
            information,
        });
    }

    /// The first edge that names a missing node, if any.
    pub fn validate(&self) -> Result<(), String> {
        for (k, e) in self.edges.iter().enumerate() {
            if e.from >= self.nodes.len() || e.to >= self.nodes.len() {
                return Err(format!(
                    "edge {k} joins nodes {} and {}, but the graph has {} nodes",
                    e.from,
                    e.to,
                    self.nodes.len()
                ));
            }
        }
        Ok(())
    }

    /// g2o's χ²: `Σ eᵀ Ω e` over the edges.
    pub fn chi2(&self) -> f64 {
        self.edges
            .iter()
            .filter(|e| self.usable(e))
            .map(|e| {
                let err = edge_error(self.nodes[e.from].pose, self.nodes[e.to].pose, e);
                (err.transpose() * info(e) * err)[0]
            })
            .sum()
    }

    fn usable(&self, e: &Edge) -> bool {
        e.from < self.nodes.len() && e.to < self.nodes.len() && e.from != e.to
    }

    /// The cost under an optional robust kernel.
    fn cost(&self, kernel: Option<RobustKernel>, on: RobustEdges) -> f64 {
        self.edges
            .iter()
            .filter(|e| self.usable(e))
            .map(|e| robust_cost(self.edge_chi2(e), e, kernel, on))
            .sum()
    }

    /// One edge's `eᵀΩe` at the current poses (0 for an unusable edge).
    fn edge_chi2(&self, e: &Edge) -> f64 {
        if !self.usable(e) {
            return 0.0;
        }
        let err = edge_error(self.nodes[e.from].pose, self.nodes[e.to].pose, e);
        (err.transpose() * info(e) * err)[0]
    }

    /// The weight `opts`' robust kernel puts on edge `k`'s information at
    /// the current poses: 1 for a plain edge, near 0 for one the optimiser
    /// switched off. `None` for a missing or unusable edge.
    pub fn edge_weight(&self, k: usize, opts: &OptimizeOptions) -> Option<f64> {
        let e = self.edges.get(k).filter(|e| self.usable(e))?;
        Some(match opts.robust_kernel {
            Some(kernel) if opts.robust_edges.applies(e) => kernel.eval(self.edge_chi2(e)).1,
            _ => 1.0,
        })
    }

    /// Minimises the χ² (or the robust cost) over the free nodes' poses.
    pub fn optimize(&mut self, opts: &OptimizeOptions) -> OptimizeReport {
        let mut system = LinearSystem::new(self, opts.retraction);
        self.optimize_on(opts, system.as_mut())
    }

    /// [`Self::optimize`] with each of `passes` in turn, each from where
    /// the last left the poses: the passes share the linear system's
    /// symbolic part (the edges are the same), built once.
    pub fn optimize_passes(&mut self, passes: &[OptimizeOptions]) -> Vec<OptimizeReport> {
        let mut system: Option<LinearSystem> = None;
        let mut reports = Vec::with_capacity(passes.len());
        for (i, opts) in passes.iter().enumerate() {
            if i == 0
                || system
                    .as_ref()
                    .is_some_and(|s| s.retraction != opts.retraction)
            {
                system = LinearSystem::new(self, opts.retraction);
            }
            reports.push(self.optimize_on(opts, system.as_mut()));
        }
        reports
    }

    /// [`Self::optimize`] on `system`, built for this graph's edges and
    /// `opts.retraction`; `None` when there is nothing to optimise.
    fn optimize_on(
        &mut self,
        opts: &OptimizeOptions,
        system: Option<&mut LinearSystem>,
    ) -> OptimizeReport {
        let Some(system) = system else {
            let initial_chi2 = self.chi2();
            return OptimizeReport {
                initial_chi2,
                final_chi2: initial_chi2,
                final_cost: self.cost(opts.robust_kernel, opts.robust_edges),
                iterations: 0,
                converged: true,
                stop: StopReason::Empty,
                final_lambda: 0.0,
            };
        };
        // Without a kernel the cost is the χ², the same sum.
        let initial_chi2 = system.cost(self, None, opts.robust_edges);
        let mut cost = match opts.robust_kernel {
            None => initial_chi2,
            kernel => system.cost(self, kernel, opts.robust_edges),
        };
        let mut report = OptimizeReport {
            initial_chi2,
            final_chi2: initial_chi2,
            final_cost: cost,
            iterations: 0,
            converged: false,
            stop: StopReason::Empty,
            final_lambda: 0.0,
        };
        let mut lambda = 0.0;
        let mut lambda_min = 0.0;
        report.stop = StopReason::MaxIterations;
        // One comment per step of Levenberg-Marquardt (Madsen, Nielsen &
        // Tingleff 2004, §3.2); Gauss-Newton is the same with λ = 0.
        for iteration in 0..opts.max_iterations {
            report.iterations = iteration + 1;
            // 1. Linearise every edge at the current poses: H Δ = -b.
            system.linearize(self, opts.robust_kernel, opts.robust_edges);
            if opts.algorithm == Algorithm::LevenbergMarquardt && iteration == 0 {
                // 2. The first damping; a floor, so that a rejected step can always raise it.
                lambda_min = (1e-15 * system.max_diagonal()).max(1e-300);
                lambda = opts.lm_initial_lambda.max(lambda_min);
            }
            if system.max_gradient() == 0.0 {
                // Already at a stationary point: no step can help.
                report.stop = StopReason::Converged;
                report.converged = true;
                return self.finish(system, report, opts, cost, lambda);
            }
            let mut accepted = None;
            for _ in 0..=opts.lm_max_rejections {
                // 3. Solve the damped system; a failed factorisation is a
                //    rejected step (LM) or the end (GN).
                let Some(step) = system.solve(lambda) else {
                    if opts.algorithm == Algorithm::GaussNewton {
                        report.stop = StopReason::Singular;
                        return self.finish(system, report, opts, cost, lambda);
                    }
                    lambda = lambda.max(lambda_min) * opts.lm_lambda_factor;
                    continue;
                };
                let saved = self.apply(system, &step);
                let new_cost = system.cost(self, opts.robust_kernel, opts.robust_edges);
                if opts.algorithm == Algorithm::GaussNewton {
                    accepted = Some((new_cost, step));
                    break;
                }
                // 4. Gain ratio: actual over predicted decrease Δᵀ(λΔ − b).
                let predicted = system.predicted_decrease(&step, lambda);
                let rho = (cost - new_cost) / predicted;
                if new_cost.is_finite() && rho > 0.0 && predicted > 0.0 {
                    lambda = (lambda / opts.lm_lambda_factor).max(lambda_min);
                    accepted = Some((new_cost, step));
                    break;
                }
                // 5. Rejected: undo and damp harder.
                self.restore(system, &saved);
                lambda = lambda.max(lambda_min) * opts.lm_lambda_factor;
            }
            let Some((new_cost, step)) = accepted else {
                report.stop = StopReason::NoImprovement;
                // No step lowers the cost: this is the minimum to the
                // precision the linearisation allows.
                report.converged = true;
                return self.finish(system, report, opts, cost, lambda);
            };
            let decrease = cost - new_cost;
            cost = new_cost;
            let max_step = step.iter().map(|v| v.amax()).fold(0.0, f64::max);
            // 6. Stop on a small cost, a small relative decrease or a small step.
            if cost <= opts.absolute_cost_tolerance
                || (decrease >= 0.0 && decrease <= opts.relative_cost_tolerance * cost)
                || max_step <= opts.step_tolerance
            {
                report.stop = StopReason::Converged;
                report.converged = true;
                return self.finish(system, report, opts, cost, lambda);
            }
        }
        self.finish(system, report, opts, cost, lambda)
    }

    fn finish(
        &self,
        system: &mut LinearSystem,
        mut report: OptimizeReport,
        opts: &OptimizeOptions,
        cost: f64,
        lambda: f64,
    ) -> OptimizeReport {
        // `cost` is the cost at the poses as they are (a rejected step's
        // are restored), so without a kernel it is their χ².
        report.final_chi2 = match opts.robust_kernel {
            None => cost,
            Some(_) => system.cost(self, None, opts.robust_edges),
        };
        report.final_cost = cost;
        report.final_lambda = if opts.algorithm == Algorithm::LevenbergMarquardt {
            lambda
        } else {
            0.0
        };
        report
    }

    /// Adds the step to the free poses; returns their old values.
    fn apply(&mut self, system: &LinearSystem, step: &[Vector3<f64>]) -> Vec<Pose2> {
        let mut saved = Vec::with_capacity(system.free.len());
        for (v, &n) in system.free.iter().enumerate() {
            let p = &mut self.nodes[n].pose;
            saved.push(*p);
            match system.retraction {
                Retraction::Additive => {
                    p.x_m += step[v][0];
                    p.y_m += step[v][1];
                    p.theta_rad = wrap_angle(p.theta_rad + step[v][2]);
                }
                Retraction::Exponential => *p = se2::compose(*p, exp(step[v])),
            }
        }
        saved
    }

    fn restore(&mut self, system: &LinearSystem, saved: &[Pose2]) {
        for (v, &n) in system.free.iter().enumerate() {
            self.nodes[n].pose = saved[v];
        }
    }
}

fn info(e: &Edge) -> Matrix3<f64> {
    // Symmetrise: files give the upper triangle and rounding can differ.
    let m = Matrix3::from_fn(|r, c| e.information[r][c]);
    (m + m.transpose()) * 0.5
}

/// SE(2)'s exponential map: the pose reached by moving with constant
/// twist `(vx, vy, ω)` for unit time.
fn exp(delta: Vector3<f64>) -> Pose2 {
    let w = delta[2];
    // sin(w)/w and (1 − cos w)/w, by series near 0.
    let (a, b) = if w.abs() < 1e-6 {
        (1.0 - w * w / 6.0, w / 2.0)
    } else {
        (w.sin() / w, (1.0 - w.cos()) / w)
    };
    Pose2 {
        x_m: a * delta[0] - b * delta[1],
        y_m: b * delta[0] + a * delta[1],
        theta_rad: w,
    }
}

/// Edge `e`'s share of the cost, given its `eᵀΩe`: under `kernel` where
/// `on` applies it to `e`.
fn robust_cost(chi2: f64, e: &Edge, kernel: Option<RobustKernel>, on: RobustEdges) -> f64 {
    match kernel {
        Some(k) if on.applies(e) => k.eval(chi2).0,
        _ => chi2,
    }
}

/// `diag(R(θ), 1)`, from θ's sine and cosine: a step in a pose's frame
/// expressed in the map frame.
fn frame_rotation((s, c): (f64, f64)) -> Matrix3<f64> {
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// g2o's `EdgeSE2` error `t2v(Z⁻¹ · (Xi⁻¹ · Xj))`.
fn edge_error(xi: Pose2, xj: Pose2, e: &Edge) -> Vector3<f64> {
    edge_error_trig(
        xi,
        xj,
        e,
        xi.theta_rad.sin_cos(),
        e.measurement.theta_rad.sin_cos(),
    )
}

/// [`edge_error`] given the sines and cosines of `xi`'s and the
/// measurement's angles.
fn edge_error_trig(
    xi: Pose2,
    xj: Pose2,
    e: &Edge,
    trig_i: (f64, f64),
    trig_z: (f64, f64),
) -> Vector3<f64> {
    let d = se2::relative_trig(e.measurement, trig_z, se2::relative_trig(xi, trig_i, xj));
    Vector3::new(d.x_m, d.y_m, d.theta_rad)
}

/// The error and its Jacobians with respect to additive updates of `xi`
/// and `xj` (g2o's `EdgeSE2::linearizeOplus`), given the sines and
/// cosines of `xi`'s and the measurement's angles.
fn linearize_edge(
    xi: Pose2,
    xj: Pose2,
    e: &Edge,
    trig_i: (f64, f64),
    trig_z: (f64, f64),
) -> (Vector3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let err = edge_error_trig(xi, xj, e, trig_i, trig_z);
    let (si, ci) = trig_i;
    let dx = xj.x_m - xi.x_m;
    let dy = xj.y_m - xi.y_m;
    let ai = Matrix3::new(
        -ci,
        -si,
        -si * dx + ci * dy,
        si,
        -ci,
        -ci * dx - si * dy,
        0.0,
        0.0,
        -1.0,
    );
    let aj = Matrix3::new(ci, si, 0.0, -si, ci, 0.0, 0.0, 0.0, 1.0);
    // Rotate by Z⁻¹.
    let (sz, cz) = trig_z;
    let rz = Matrix3::new(cz, sz, 0.0, -sz, cz, 0.0, 0.0, 0.0, 1.0);
    (err, rz * ai, rz * aj)
}

/// The normal equations over the free nodes, block-sparse: 3×3 blocks on
/// the diagonal and one per distinct pair of free nodes an edge joins.
struct LinearSystem {
    /// Free node indices, in variable order.
    free: Vec<usize>,
    /// Node index → variable index, `usize::MAX` for a held node.
    var_of: Vec<usize>,
    diag: Vec<Matrix3<f64>>,
    /// Off-diagonal blocks `H[a][b]` with `a < b` (variable indices).
    off: Vec<Matrix3<f64>>,
    /// Per edge: the slot in `off` and whether (from, to) is stored as (b, a).
    edge_slot: Vec<Option<(usize, bool)>>,
    rhs: Vec<Vector3<f64>>,
    solver: solver::Solver,
    retraction: Retraction,
    /// Per edge, the sine and cosine of its measurement's angle, and per
    /// node those of its pose's at the last pass over the edges: each
    /// edge's error and Jacobians took five or six `sin_cos`, of three angles.
    trig_z: Vec<(f64, f64)>,
    trig_node: Vec<(f64, f64)>,
    /// Per edge, [`info`] (symmetrised once, not at every pass), and the
    /// damped diagonal and negated gradient a solve hands the solver.
    omega: Vec<Matrix3<f64>>,
    damped: Vec<Matrix3<f64>>,
    neg_b: Vec<Vector3<f64>>,
}

impl LinearSystem {
    fn new(graph: &PoseGraph, retraction: Retraction) -> Option<LinearSystem> {
        let any_fixed = graph.nodes.iter().any(|n| n.fixed);
        let mut var_of = vec![usize::MAX; graph.nodes.len()];
        let mut free = Vec::new();
        for (i, n) in graph.nodes.iter().enumerate() {
            let held = n.fixed || (!any_fixed && i == 0);
            if !held {
                var_of[i] = free.len();
                free.push(i);
            }
        }
        if free.is_empty() || !graph.edges.iter().any(|e| graph.usable(e)) {
            return None;
        }
        let mut slot_of = std::collections::HashMap::new();
        let mut off_pairs = Vec::new();
        let mut edge_slot = Vec::with_capacity(graph.edges.len());
        for e in &graph.edges {
            if !graph.usable(e) {
                edge_slot.push(None);
                continue;
            }
            let (a, b) = (var_of[e.from], var_of[e.to]);
            if a == usize::MAX || b == usize::MAX || a == b {
                edge_slot.push(None);
                continue;
            }
            let key = (a.min(b), a.max(b));
            let slot = *slot_of.entry(key).or_insert_with(|| {
                off_pairs.push(key);
                off_pairs.len() - 1
            });
            edge_slot.push(Some((slot, a > b)));
        }
        let n = free.len();
        let solver = solver::Solver::new(n, &off_pairs);
        Some(LinearSystem {
            free,
            var_of,
            diag: vec![Matrix3::zeros(); n],
            off: vec![Matrix3::zeros(); off_pairs.len()],
            edge_slot,
            rhs: vec![Vector3::zeros(); n],
            solver,
            retraction,
            trig_z: graph
                .edges
                .iter()
                .map(|e| e.measurement.theta_rad.sin_cos())
                .collect(),
            trig_node: Vec::with_capacity(graph.nodes.len()),
            omega: graph.edges.iter().map(info).collect(),
            damped: Vec::with_capacity(n),
            neg_b: Vec::with_capacity(n),
        })
    }

    /// Each node's `sin_cos` of its angle into `trig_node`.
    fn take_trig(&mut self, graph: &PoseGraph) {
        self.trig_node.clear();
        self.trig_node
            .extend(graph.nodes.iter().map(|n| n.pose.theta_rad.sin_cos()));
    }

    /// [`PoseGraph::cost`] at the graph's poses, the same sum.
    fn cost(&mut self, graph: &PoseGraph, kernel: Option<RobustKernel>, on: RobustEdges) -> f64 {
        self.take_trig(graph);
        let (trig_node, trig_z, omega) = (&self.trig_node, &self.trig_z, &self.omega);
        graph
            .edges
            .iter()
            .enumerate()
            .filter(|(_, e)| graph.usable(e))
            .map(|(k, e)| {
                let (xi, xj) = (graph.nodes[e.from].pose, graph.nodes[e.to].pose);
                let err = edge_error_trig(xi, xj, e, trig_node[e.from], trig_z[k]);
                robust_cost((err.transpose() * omega[k] * err)[0], e, kernel, on)
            })
            .sum()
    }

    fn linearize(&mut self, graph: &PoseGraph, kernel: Option<RobustKernel>, on: RobustEdges) {
        self.take_trig(graph);
        self.diag.iter_mut().for_each(|m| *m = Matrix3::zeros());
        self.off.iter_mut().for_each(|m| *m = Matrix3::zeros());
        self.rhs.iter_mut().for_each(|v| *v = Vector3::zeros());
        for (k, e) in graph.edges.iter().enumerate() {
            if !graph.usable(e) {
                continue;
            }
            let (xi, xj) = (graph.nodes[e.from].pose, graph.nodes[e.to].pose);
            let (ti, tj) = (self.trig_node[e.from], self.trig_node[e.to]);
            let (err, mut ji, mut jj) = linearize_edge(xi, xj, e, ti, self.trig_z[k]);
            if self.retraction == Retraction::Exponential {
                // d(x, y, θ) = diag(R(θ), 1) δ for X · Exp(δ), to first order.
                ji *= frame_rotation(ti);
                jj *= frame_rotation(tj);
            }
            let mut omega = self.omega[k];
            if let Some(kernel) = kernel.filter(|_| on.applies(e)) {
                let s = (err.transpose() * omega * err)[0];
                omega *= kernel.eval(s).1;
            }
            let (a, b) = (self.var_of[e.from], self.var_of[e.to]);
            let wi = ji.transpose() * omega;
            let wj = jj.transpose() * omega;
            if a != usize::MAX {
                self.diag[a] += wi * ji;
                self.rhs[a] += wi * err;
            }
            if b != usize::MAX {
                self.diag[b] += wj * jj;
                self.rhs[b] += wj * err;
            }
            if let Some((slot, swapped)) = self.edge_slot[k] {
                let hij = wi * jj;
                self.off[slot] += if swapped { hij.transpose() } else { hij };
            }
        }
    }

    fn max_gradient(&self) -> f64 {
        self.rhs.iter().map(|b| b.amax()).fold(0.0, f64::max)
    }

    fn max_diagonal(&self) -> f64 {
        self.diag
            .iter()
            .flat_map(|m| (0..3).map(move |i| m[(i, i)]))
            .fold(0.0, f64::max)
    }

    /// Solves `(H + λI) Δ = −b`.
    fn solve(&mut self, lambda: f64) -> Option<Vec<Vector3<f64>>> {
        let damp = Matrix3::identity() * lambda;
        self.damped.clear();
        self.damped.extend(self.diag.iter().map(|d| d + damp));
        self.neg_b.clear();
        self.neg_b.extend(self.rhs.iter().map(|b| -b));
        self.solver
            .factor_and_solve(&self.damped, &self.off, &self.neg_b)
    }

    /// The decrease of the quadratic model for the step: `Δᵀ(λΔ − b)`.
    fn predicted_decrease(&self, step: &[Vector3<f64>], lambda: f64) -> f64 {
        step.iter()
            .zip(&self.rhs)
            .map(|(d, b)| d.dot(&(d * lambda - b)))
            .sum()
    }
}

/// Sparse block LDLᵀ for the normal equations: every entry is a 3×3 block
/// (one pose), the ordering is minimum degree on the pose graph, and the
/// factor is Davis's up-looking LDL (Davis 2005, "Algorithm 849") with
/// blocks for scalars: `H = P L D Lᵀ Pᵀ`, L unit lower block triangular, D
/// block diagonal. The symbolic part (ordering, elimination tree, column
/// counts) depends only on which poses an edge joins, so it is done once per
/// optimisation and each LM step only refactors the numbers.
mod solver {
    use nalgebra::{Matrix3, Vector3};
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;

    const NONE: usize = usize::MAX;

    pub(super) struct Solver {
        n: usize,
        /// New position → variable, and its inverse.
        perm: Vec<usize>,
        /// Upper part of the permuted matrix, by column: `(row, slot, transposed)`.
        a_start: Vec<usize>,
        a_entries: Vec<(usize, usize, bool)>,
        parent: Vec<usize>,
        l_start: Vec<usize>,
        l_rows: Vec<usize>,
        l_blocks: Vec<Matrix3<f64>>,
        l_len: Vec<usize>,
        d_inv: Vec<Matrix3<f64>>,
        // Work space kept between factorisations.
        y: Vec<Matrix3<f64>>,
        flag: Vec<usize>,
        pattern: Vec<usize>,
    }

    impl Solver {
        /// `pairs[s] = (a, b)`, `a < b`: off-diagonal block `s` is `H[a][b]`.
        pub(super) fn new(n: usize, pairs: &[(usize, usize)]) -> Solver {
            let perm = minimum_degree(n, pairs);
            let mut iperm = vec![0; n];
            for (k, &v) in perm.iter().enumerate() {
                iperm[v] = k;
            }
            // The permuted upper triangle in compressed columns.
            let mut count = vec![0usize; n + 1];
            for &(a, b) in pairs {
                count[iperm[a].max(iperm[b]) + 1] += 1;
            }
            for k in 0..n {
                count[k + 1] += count[k];
            }
            let a_start = count.clone();
            let mut fill = count;
            let mut a_entries = vec![(0, 0, false); pairs.len()];
            for (slot, &(a, b)) in pairs.iter().enumerate() {
                let (pa, pb) = (iperm[a], iperm[b]);
                let col = pa.max(pb);
                // Stored block is H[a][b]; A(row, col) is it, or its transpose.
                a_entries[fill[col]] = (pa.min(pb), slot, pa > pb);
                fill[col] += 1;
            }
            // Elimination tree and column counts of L (Davis's ldl_symbolic).
            let mut parent = vec![NONE; n];
            let mut flag = vec![NONE; n];
            let mut l_len = vec![0usize; n];
            for k in 0..n {
                flag[k] = k;
                for &(row, _, _) in &a_entries[a_start[k]..a_start[k + 1]] {
                    let mut i = row;
                    while flag[i] != k {
                        if parent[i] == NONE {
                            parent[i] = k;
                        }
                        l_len[i] += 1;
                        flag[i] = k;
                        i = parent[i];
                    }
                }
            }
            let mut l_start = vec![0usize; n + 1];
            for k in 0..n {
                l_start[k + 1] = l_start[k] + l_len[k];
            }
            let nnz = l_start[n];
            Solver {
                n,
                perm,
                a_start,
                a_entries,
                parent,
                l_start,
                l_rows: vec![0; nnz],
                l_blocks: vec![Matrix3::zeros(); nnz],
                l_len,
                d_inv: vec![Matrix3::zeros(); n],
                y: vec![Matrix3::zeros(); n],
                flag,
                pattern: vec![0; n],
            }
        }

        /// Off-diagonal blocks of L, a measure of fill.
        #[cfg(test)]
        pub(super) fn factor_blocks(&self) -> usize {
            self.l_start[self.n]
        }

        /// Factors `H` (diagonal blocks by variable, off-diagonal blocks by
        /// slot) and solves `H x = rhs`. `None` when `H` is not positive
        /// definite.
        pub(super) fn factor_and_solve(
            &mut self,
            diag: &[Matrix3<f64>],
            off: &[Matrix3<f64>],
            rhs: &[Vector3<f64>],
        ) -> Option<Vec<Vector3<f64>>> {
            self.factor(diag, off)?;
            Some(self.solve(rhs))
        }

        fn factor(&mut self, diag: &[Matrix3<f64>], off: &[Matrix3<f64>]) -> Option<()> {
            let n = self.n;
            for k in 0..n {
                // Scatter column k of A above the diagonal into y, and find
                // the pattern of row k of L by walking up the etree.
                let mut top = n;
                self.flag[k] = k;
                self.l_len[k] = 0;
                for &(row, slot, transposed) in
                    &self.a_entries[self.a_start[k]..self.a_start[k + 1]]
                {
                    let block = off[slot];
                    self.y[row] += if transposed { block.transpose() } else { block };
                    let mut len = 0;
                    let mut i = row;
                    while self.flag[i] != k {
                        self.pattern[len] = i;
                        len += 1;
                        self.flag[i] = k;
                        i = self.parent[i];
                    }
                    while len > 0 {
                        top -= 1;
                        len -= 1;
                        self.pattern[top] = self.pattern[len];
                    }
                }
                let mut d = diag[self.perm[k]];
                // Sparse triangular solve L w = A(0:k, k), in etree order.
                for t in top..n {
                    let i = self.pattern[t];
                    let w = self.y[i];
                    self.y[i] = Matrix3::zeros();
                    let start = self.l_start[i];
                    for p in start..start + self.l_len[i] {
                        let r = self.l_rows[p];
                        self.y[r] -= self.l_blocks[p] * w;
                    }
                    // L(k, i) = wᵀ D_i⁻¹ and D_k −= L(k, i) w.
                    let l_ki = w.transpose() * self.d_inv[i];
                    d -= l_ki * w;
                    let p = start + self.l_len[i];
                    self.l_rows[p] = k;
                    self.l_blocks[p] = l_ki;
                    self.l_len[i] += 1;
                }
                let d = (d + d.transpose()) * 0.5;
                let chol = d.cholesky()?;
                self.d_inv[k] = chol.inverse();
                if !self.d_inv[k].iter().all(|v| v.is_finite()) {
                    return None;
                }
            }
            Some(())
        }

        fn solve(&self, rhs: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
            let n = self.n;
            let mut x: Vec<Vector3<f64>> = self.perm.iter().map(|&v| rhs[v]).collect();
            // L z = P b.
            for i in 0..n {
                let xi = x[i];
                for p in self.l_start[i]..self.l_start[i] + self.l_len[i] {
                    x[self.l_rows[p]] -= self.l_blocks[p] * xi;
                }
            }
            // D and Lᵀ.
            for (xi, d_inv) in x.iter_mut().zip(&self.d_inv) {
                *xi = d_inv * *xi;
            }
            for i in (0..n).rev() {
                let mut xi = x[i];
                for p in self.l_start[i]..self.l_start[i] + self.l_len[i] {
                    xi -= self.l_blocks[p].transpose() * x[self.l_rows[p]];
                }
                x[i] = xi;
            }
            let mut out = vec![Vector3::zeros(); n];
            for (k, &v) in self.perm.iter().enumerate() {
                out[v] = x[k];
            }
            out
        }
    }

    /// A fill-reducing order: repeatedly eliminate a vertex of least degree
    /// in the elimination graph (ties to the lowest index, so the order is
    /// deterministic). Pose graphs are nearly chains with few loop closures,
    /// so the explicit graph stays small and this is cheap next to a
    /// factorisation; it is not AMD's quotient graph.
    pub(super) fn minimum_degree(n: usize, pairs: &[(usize, usize)]) -> Vec<usize> {
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &(a, b) in pairs {
            adj[a].push(b);
            adj[b].push(a);
        }
        for list in &mut adj {
            list.sort_unstable();
            list.dedup();
        }
        let mut eliminated = vec![false; n];
        let mut degree: Vec<usize> = adj.iter().map(Vec::len).collect();
        let mut heap: BinaryHeap<Reverse<(usize, usize)>> =
            (0..n).map(|v| Reverse((degree[v], v))).collect();
        let mut mark = vec![NONE; n];
        let mut order = Vec::with_capacity(n);
        let mut nbrs = Vec::new();
        while let Some(Reverse((d, v))) = heap.pop() {
            if eliminated[v] || d != degree[v] {
                continue;
            }
            eliminated[v] = true;
            order.push(v);
            nbrs.clear();
            nbrs.extend(adj[v].iter().copied().filter(|&u| !eliminated[u]));
            adj[v] = Vec::new();
            // The neighbours become a clique.
            for &u in &nbrs {
                let mut merged = std::mem::take(&mut adj[u]);
                merged.retain(|&w| !eliminated[w]);
                for &w in &merged {
                    mark[w] = u;
                }
                mark[u] = u;
                for &w in &nbrs {
                    if mark[w] != u {
                        mark[w] = u;
                        merged.push(w);
                    }
                }
                degree[u] = merged.len();
                adj[u] = merged;
                heap.push(Reverse((degree[u], u)));
            }
        }
        order
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        /// A random SPD block matrix on a sparse pattern, solved by the
        /// sparse factor and by dense Cholesky.
        #[test]
        fn sparse_ldl_matches_dense_cholesky() {
            use nalgebra::{DMatrix, DVector};
            let n = 12;
            let pairs = [
                (0, 1),
                (1, 2),
                (2, 3),
                (3, 4),
                (0, 4),
                (5, 6),
                (6, 7),
                (2, 7),
                (8, 9),
                (9, 11),
                (1, 10),
                (10, 11),
            ];
            let mut seed = 7u64;
            let mut rand = move || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
            };
            let off: Vec<Matrix3<f64>> = pairs
                .iter()
                .map(|_| Matrix3::from_fn(|_, _| rand()))
                .collect();
            // Diagonally dominant, so positive definite.
            let diag: Vec<Matrix3<f64>> = (0..n)
                .map(|_| {
                    let m = Matrix3::from_fn(|_, _| rand());
                    m * m.transpose() + Matrix3::identity() * 8.0
                })
                .collect();
            let rhs: Vec<Vector3<f64>> = (0..n).map(|_| Vector3::from_fn(|_, _| rand())).collect();
            let mut solver = Solver::new(n, &pairs);
            let x = solver.factor_and_solve(&diag, &off, &rhs).expect("SPD");
            let mut h = DMatrix::<f64>::zeros(3 * n, 3 * n);
            for (i, d) in diag.iter().enumerate() {
                h.fixed_view_mut::<3, 3>(3 * i, 3 * i).copy_from(d);
            }
            for (&(a, b), m) in pairs.iter().zip(&off) {
                h.fixed_view_mut::<3, 3>(3 * a, 3 * b).copy_from(m);
                h.fixed_view_mut::<3, 3>(3 * b, 3 * a)
                    .copy_from(&m.transpose());
            }
            let b = DVector::from_iterator(3 * n, rhs.iter().flat_map(|v| v.iter().copied()));
            let dense = h.cholesky().expect("SPD").solve(&b);
            for i in 0..n {
                for r in 0..3 {
                    assert!((x[i][r] - dense[3 * i + r]).abs() < 1e-10, "{i} {r}");
                }
            }
        }

        #[test]
        fn minimum_degree_keeps_a_chain_free_of_fill() {
            let pairs: Vec<(usize, usize)> = (0..99).map(|i| (i, i + 1)).collect();
            let solver = Solver::new(100, &pairs);
            assert_eq!(solver.factor_blocks(), 99);
        }

        #[test]
        fn indefinite_matrix_is_refused() {
            let mut solver = Solver::new(2, &[(0, 1)]);
            let diag = [Matrix3::identity(), Matrix3::identity()];
            let off = [Matrix3::identity() * 2.0];
            assert!(
                solver
                    .factor_and_solve(&diag, &off, &[Vector3::zeros(); 2])
                    .is_none()
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_follows_an_arc() {
        // A quarter turn at unit speed along x: a circle of radius 2/π.
        let w = std::f64::consts::FRAC_PI_2;
        let p = exp(Vector3::new(1.0, 0.0, w));
        let r = 1.0 / w;
        assert!((p.x_m - r).abs() < 1e-12 && (p.y_m - r).abs() < 1e-12);
        assert!((p.theta_rad - w).abs() < 1e-12);
        // Near zero rotation the series matches the closed form.
        let a = exp(Vector3::new(0.3, -0.2, 2e-6));
        let b = exp(Vector3::new(0.3, -0.2, 0.5e-6));
        assert!((a.x_m - 0.3).abs() < 1e-6 && (b.y_m + 0.2).abs() < 1e-6);
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let xi = Pose2 {
            x_m: 1.0,
            y_m: -2.0,
            theta_rad: 0.7,
        };
        let xj = Pose2 {
            x_m: 3.5,
            y_m: 0.5,
            theta_rad: -2.9,
        };
        let e = Edge {
            from: 0,
            to: 1,
            measurement: Pose2 {
                x_m: 2.0,
                y_m: 1.0,
                theta_rad: 2.8,
            },
            information: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        };
        let trig = (xi.theta_rad.sin_cos(), e.measurement.theta_rad.sin_cos());
        let (_, ji, jj) = linearize_edge(xi, xj, &e, trig.0, trig.1);
        let h = 1e-6;
        for k in 0..3 {
            let bump = |p: Pose2, s: f64| {
                let mut v = [p.x_m, p.y_m, p.theta_rad];
                v[k] += s;
                Pose2 {
                    x_m: v[0],
                    y_m: v[1],
                    theta_rad: v[2],
                }
            };
            let di =
                (edge_error(bump(xi, h), xj, &e) - edge_error(bump(xi, -h), xj, &e)) / (2.0 * h);
            let dj =
                (edge_error(xi, bump(xj, h), &e) - edge_error(xi, bump(xj, -h), &e)) / (2.0 * h);
            assert!((di - ji.column(k)).amax() < 1e-7, "d/dxi[{k}]");
            assert!((dj - jj.column(k)).amax() < 1e-7, "d/dxj[{k}]");
        }
    }
}
