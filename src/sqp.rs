//! Sequential quadratic programming on the discretized problem (eq. 12), each
//! iteration a convex QP solved by Clarabel (or, with [`QpSolver::Reduced`], by the
//! interior-point method of [`crate::qp`] on the same data).
//!
//! # The lifted problem
//! With the epigraph variables `s_n` of eq. 10 and elastic variables `t_n ≥ 0` for the
//! motor envelope, the NLP is
//!
//! ```text
//! min  Σ_n s_n + ν·Σ_n t_n
//! s.t. s_n ≥ (1 + p·w_n)·f_n(v),  s_n ≥ g_n(v)          (forward / regenerative branch)
//!      c_nj(v) ≤ t_n,  j ∈ {T ≤ T_peak, Tω ≤ P_peak, −T ≤ T_reg, −Tω ≤ P_reg}
//!      linear: distance, 0 ≤ v ≤ v_max, acceleration bounds
//! ```
//!
//! For η-maps `f = E/η`, `g = η·E` (exact for eq. 10 since `η ≤ 1`); for the loss model
//! `f = g = E + P_loss·Δt`. At a solution `s_n = max(…)` is the battery energy of step `n`.
//!
//! # One iteration
//! At the iterate `v` the QP in the step `d` (interior speeds), `s` and `t` is
//!
//! ```text
//! min  ½ dᵀ H d + Σ s_n + ν Σ t_n
//! s.t. b_nk(v) + ∇b_nk(v)·d ≤ s_n,  c_nj(v) + ∇c_nj(v)·d ≤ t_n,  t ≥ 0,
//!      linear constraints in v + d,  |d|∞ ≤ Δ            (trust region)
//! ```
//!
//! `H` is the Hessian of the Lagrangian, `Σ λ_nk ∇²b_nk + Σ μ_nj ∇²c_nj`, assembled from the
//! 2×2 blocks of each step (finite differences of the analytic gradients w.r.t.
//! `(v_n, v_{n+1})`) and made positive definite in two stages: an augmentation `ρ·∇c∇cᵀ`
//! for every constraint active at `v` (both branches at a kink, an acceleration bound, a
//! speed bound), which leaves the QP step unchanged while the active set holds; then a
//! modified Cholesky factorization of the tridiagonal result (`modified_ldl`), with a
//! small floor. Both are relaxed while the model proves too pessimistic (see
//! `Convexification`). The weight `ρ|∇c|²` of a kink's term is set by [`KinkWeight`].
//! The multipliers `λ, μ` come from the previous QP (cold: `λ = 1`
//! on the active branch). The QP's sparsity is fixed by N, so it is built once and only
//! its values are updated ([`clarabel::solver::DefaultSolver::update_data`]).
//!
//! Globalization is a trust region on the exact ℓ1 merit
//! `φ(v) = Σ_n ΔE_bat[n](v) + ν Σ_n max(0, max_j c_nj(v))`, whose QP model is the QP's
//! objective: a step is taken when the actual decrease is a fair fraction of the predicted
//! one. The iteration stops on a KKT residual (stationarity `‖H d‖∞`, complementarity of
//! the branch and envelope rows at `v`, envelope violation), or reports why not in
//! [`SqpStatus`].
//!
//! On some paths the KKT residual stays above tolerance while the merit falls by parts
//! per million per iteration: vehicle 1 / map type 5 / 2100 m (N = 300) polished from a
//! pulse-and-glide seed takes 190 steps of about 2·10⁻⁵ m/s inside the trust region, each
//! lowering the merit by 4·10⁻⁵ kJ, with the actual decrease twice the predicted (the
//! model is far more curved along the step than the merit), to the iteration limit. A
//! run whose merit fell by less than [`SqpSettings::tol_stagnation`] (relative) over its
//! last [`SqpSettings::stagnation_window`] accepted iterations stops as
//! [`SqpStatus::Stagnated`]. Measured on the 120 problems of the peer sweep with 10
//! iterations and 10⁻⁵, the cold planner with either QP solver: no plan's energy moved
//! by more than 0.011 %, and the plans took 7 % (Clarabel) and 9 % (reduced) fewer SQP
//! iterations. The stop can also end a slow stretch that a run would later leave: from
//! the 6-pulse seed of vehicle 1 / map type 2 / 2100 m (N = 100) it stops at 1295.06 kWs,
//! where 200 iterations without it reach 1282.95 (0.94 % lower); the cold start's other
//! candidates covered that on all 120 problems. (Doubling such steps while the merit
//! falls, a line search along the QP step, ended the first run 0.03 % lower in 25
//! iterations, but moved three of the 120 cold plans by more than 0.1 % — one lower, two
//! higher by 0.38 % and 0.42 % — for 4 % fewer iterations; not adopted.)
//!
//! A run given the optima already found on its problem ([`Sqp::known_optima`]: the cold
//! start's earlier polishes) stops as [`SqpStatus::SameBasin`] once an accepted iterate is
//! within [`SAME_BASIN_MPS`] of one at every node with no lower merit `φ`. On the peer
//! sweep's 120 cold starts that saved 1.7–1.8 % of the SQP iterations (either QP solver)
//! and moved no plan's energy. Such a run whose merit after [`OUTCLASSED_AT_ITERATION`]
//! (120) iterations is still more than [`OUTCLASSED_MARGIN`] (5 %) above the best known
//! optimum's stops as [`SqpStatus::Outclassed`]: the cold start's polishes of the DP paths
//! start as staircases two to three times the optimum, and those that have not come
//! within 5 % of the best plan by then crawl on to the iteration limit far above it
//! (vehicle 1 / map type 1 / 350 m, N = 300: eight of 13 polishes, 36–70 % above). On the
//! 120 cold starts that saved another 3.9 % of the SQP iterations and moved no plan's
//! energy; stopping at iteration 40, or within 10 % at iteration 100, lost plans by 0.12 %
//! and more (their winners were still that far above).
//!
//! A level alone cannot stop the hopeless runs early, because a winner can still be far
//! above at iteration 40 while it falls fast (vehicle 1 / map type 5 / 210 m, N = 300: the
//! winning polish of the coarse DP path is at 218 kWs after 40 iterations and ends at
//! 89.49). So the run also stops as `Outclassed` at a checkpoint
//! ([`OUTCLASSED_CHECKPOINTS`]: every 10 iterations to 40, every 20 to 120, and 150; the
//! first projection at 30) where its merit, projected to the iteration limit at
//! [`OUTCLASSED_PROJECTION`] (2) times the faster of its mean falls per
//! iteration over the last [`OUTCLASSED_FALL_WINDOW`] (2) intervals between checkpoints,
//! still ends more than [`OUTCLASSED_PROJECTED_MARGIN`] (1 %) above the best known optimum
//! `φ*`: `φ_k − 2·r·(max_iter − k) > φ* + 0.01·|φ*|`. The window is for plateaus: from the
//! fall of the last interval alone, the winning polish of vehicle 2 / map type 5 /
//! 2100 m at 10 m/s (Δt = 0.5 s) was given up at iteration 30 (701.3, 699.7, 699.4 kWs at
//! iterations 10, 20, 30; then 686.5 at 40 and 675.0 at 53), and that plan rose 0.06 %.
//! With the window, on the peer sweep's 120 cold starts the projection saved another
//! 5.2 % (Clarabel) and 4.7 % (reduced QP solver) of the SQP iterations, and 5.5 % on the
//! study's 54 cells, and moved no plan's energy; the polishes it gives up are the
//! full-grid ones, and on map type 1 at N = 300 the cold start took 0.51–0.63 of its time.
//!
//! # Requirements on the problem
//! The start point must satisfy the linear constraints; [`project`] makes any guess do so.
//!
//! # References
//! Nocedal & Wright, *Numerical Optimization*, 2nd ed., ch. 18 (SQP, ℓ1 merit, trust
//! regions); Fletcher, *Practical Methods of Optimization*, ch. 14 (SL1QP).

use crate::energy::{EnergyBreakdown, EnergyModel};
use crate::problem::Problem;
use crate::profile::SpeedProfile;
use crate::qp::{self, ReducedQp};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use std::time::Duration;

/// Energy unit inside the QP, J (the QP works in kJ).
const ENERGY_SCALE_J: f64 = 1000.0;

/// Envelope violation (fraction of a limit) within which an iterate counts as inside the
/// motor envelope; a run that stops early (iteration or time budget, stall, failed QP)
/// outside it returns the best iterate inside it instead, if it met one.
const ENVELOPE_FEASIBLE: f64 = 1e-7;

/// A source of elapsed time, injected so that the core reads no clock itself.
pub trait Stopwatch {
    /// Time elapsed since the stopwatch's origin (any fixed instant, e.g. its creation).
    /// Solvers only ever use differences of two readings.
    fn elapsed(&self) -> Duration;

    /// Whether the readings advance with time (`true` unless a stopwatch says
    /// otherwise). On one that does not, a time budget can never run out, and the cold
    /// planner plans as it does without one ([`crate::planner::Planner::plan_with_clock`]).
    fn advances(&self) -> bool {
        true
    }
}

/// A stopwatch that never advances: deterministic runs (tests, replay, simulation).
/// Time budgets do not apply on it.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoClock;

impl Stopwatch for NoClock {
    fn elapsed(&self) -> Duration {
        Duration::ZERO
    }

    fn advances(&self) -> bool {
        false
    }
}

/// SQP settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SqpSettings {
    /// Maximum number of SQP iterations (QP solves).
    pub max_iter: usize,
    /// KKT residual below which the iterate is optimal (kJ per m/s).
    pub tol_kkt: f64,
    /// Relative predicted decrease below which no progress is possible.
    pub tol_decrease: f64,
    /// Initial trust-region radius, m/s.
    pub tr_initial_mps: f64,
    /// Initial trust-region radius of a warm start, m/s.
    pub tr_warm_mps: f64,
    /// Smallest trust-region radius before the run is declared stalled, m/s.
    pub tr_min_mps: f64,
    /// ℓ1 penalty on motor-envelope violation (kJ per unit of relative violation).
    pub penalty_nu: f64,
    /// Floor added to the Hessian diagonal (kJ per (m/s)²).
    pub hessian_floor: f64,
    /// Convexify with ρ·∇c∇cᵀ of the active constraints before the modified Cholesky.
    pub hessian_augment: bool,
    /// The weight of that term at a kink of eq. 10 (both branches active).
    pub kink_weight: KinkWeight,
    /// Accepted iterations over which [`SqpSettings::tol_stagnation`] is measured; 0
    /// turns the test off.
    pub stagnation_window: usize,
    /// Relative decrease of the merit over the last [`SqpSettings::stagnation_window`]
    /// accepted iterations below which the run stops as [`SqpStatus::Stagnated`].
    pub tol_stagnation: f64,
    /// Iteration limit of each QP.
    pub qp_max_iter: u32,
    /// The solver of each QP.
    pub qp_solver: QpSolver,
    /// Wall-time budget; checked between iterations with the injected stopwatch: a run
    /// stops once it is spent, or when an iteration as long as the last one on the same
    /// QP layout would end past it. The planner's cold start
    /// ([`crate::planner::Planner::plan_with_clock`]) spends it on the whole plan, its
    /// seeds and polishes together.
    pub time_budget: Option<Duration>,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            max_iter: 200,
            tol_kkt: 1e-4,
            tol_decrease: 1e-10,
            tr_initial_mps: 1.0,
            tr_warm_mps: 0.05,
            tr_min_mps: 1e-9,
            penalty_nu: 1e3,
            hessian_floor: 1e-6,
            hessian_augment: true,
            kink_weight: KinkWeight::AllSteps,
            stagnation_window: 10,
            tol_stagnation: 1e-5,
            qp_max_iter: 60,
            qp_solver: QpSolver::Clarabel,
            time_budget: None,
        }
    }
}

/// The weight `γ` of the Hessian's augmentation term `ρ·∇c∇cᵀ`, `ρ = γ/|∇c|²`, at a
/// step where both branches of eq. 10 are active (`c` their difference, the kink).
///
/// The term has to dominate the step's own curvature; [`KinkWeight::AllSteps`] also
/// raises it to `augment_scale` × the largest curvature of all steps, which keeps the
/// long first steps on their kinks. At fine grids that largest entry grows as 1/Δt² and
/// can be orders of magnitude above a coasting step's own, so the two weights give the
/// QP different shapes and the polish can end in different local optima: the planner's
/// cold start polishes its direct DP paths with both ([`crate::planner`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum KinkWeight {
    /// The larger of the step's own curvature scale and `augment_scale` × the largest
    /// of all steps (the speed and acceleration bounds' terms always use this one).
    #[default]
    AllSteps,
    /// The step's own curvature scale (at least the Hessian floor).
    OwnStep,
}

/// The solver of the SQP's QPs; both take the same data and tolerances (10⁻⁸).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpSolver {
    /// Clarabel's interior-point method on the full KKT system.
    #[default]
    Clarabel,
    /// The interior-point method of [`crate::qp`] on the reduced KKT system (the
    /// inequality rows eliminated), factored by QDLDL's LDLᵀ. Measured on the peer
    /// sweep's 120 problems: 1.6× faster, and its SQP paths end in different local
    /// optima in 6 of them (2 lower, 4 higher by more than 0.1 %; `docs/optimizer.md`).
    Reduced,
}

impl QpSolver {
    /// Text for logs, tables and the command line.
    pub fn as_str(&self) -> &'static str {
        match self {
            QpSolver::Clarabel => "clarabel",
            QpSolver::Reduced => "reduced",
        }
    }
}

impl std::str::FromStr for QpSolver {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "clarabel" => Ok(QpSolver::Clarabel),
            "reduced" => Ok(QpSolver::Reduced),
            other => Err(format!(
                "unknown QP solver {other:?} (expected \"clarabel\" or \"reduced\")"
            )),
        }
    }
}

/// Why the SQP stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[non_exhaustive]
pub enum SqpStatus {
    /// KKT residual below tolerance.
    Solved,
    /// Iteration limit reached; the last accepted iterate is returned (or, if that is
    /// outside the motor envelope, the best accepted one inside it).
    MaxIterations,
    /// No further decrease possible (trust region collapsed or no predicted decrease)
    /// while the KKT residual is still above tolerance.
    Stalled,
    /// The time budget ran out; returned as for `MaxIterations`.
    TimeBudget,
    /// The merit fell by less than [`SqpSettings::tol_stagnation`] (relative) over the
    /// last [`SqpSettings::stagnation_window`] accepted iterations while the KKT residual
    /// stayed above tolerance: the energy has converged to that precision, the
    /// multipliers have not (module docs: steps far shorter than the trust region where
    /// the model is much more curved along them than the merit).
    Stagnated,
    /// A QP failed (numerical error); the last accepted iterate is returned.
    QpFailed,
    /// An accepted iterate came within [`SAME_BASIN_MPS`] of an optimum already found
    /// ([`Sqp::known_optima`]) at no lower merit: the run would end there, so it stops
    /// and returns that iterate.
    SameBasin,
    /// The merit, projected to the iteration limit from its recent fall at one of the
    /// [`OUTCLASSED_CHECKPOINTS`], or as it was after [`OUTCLASSED_AT_ITERATION`]
    /// iterations, was more than the margin above the best optimum already found
    /// ([`Sqp::known_optima`]): the run is given up and returns its iterate.
    Outclassed,
}

impl SqpStatus {
    /// Text for logs and tables.
    pub fn as_str(&self) -> &'static str {
        match self {
            SqpStatus::Solved => "Solved",
            SqpStatus::MaxIterations => "MaxIterations",
            SqpStatus::Stalled => "Stalled",
            SqpStatus::TimeBudget => "TimeBudget",
            SqpStatus::Stagnated => "Stagnated",
            SqpStatus::QpFailed => "QpFailed",
            SqpStatus::SameBasin => "SameBasin",
            SqpStatus::Outclassed => "Outclassed",
        }
    }
}

/// Multipliers of the nonlinear constraints, per step, for warm starts.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Multipliers {
    /// `[λ_fwd, λ_reg]` of each step (they sum to 1).
    pub branch: Vec<[f64; 2]>,
    /// `[μ_T, μ_P, μ_Treg, μ_Preg]` of each step.
    pub envelope: Vec<[f64; 4]>,
    /// The last QP's primal and dual, with [`QpSolver::Reduced`]: the start of the first
    /// QP of a re-plan whole steps later on the same grid ([`Multipliers::shifted`]).
    pub qp: Option<QpIterate>,
}

/// Where an SQP iteration's QP starts (the reduced solver; Clarabel always starts cold).
#[derive(Debug, Clone, Copy)]
enum QpStart<'a> {
    Cold,
    /// The QP before, in the same run.
    Previous,
    /// A start point's iterate (a re-plan's first QP).
    Given(&'a QpIterate),
}

/// A QP iterate (primal `x`, dual `z`) in the QP layout of `n` steps.
///
/// Columns: the `N − 1` speed steps `d`, then the `N` battery epigraphs, then the `N`
/// envelope slacks; rows: the distance, then eight groups of one row per node or step
/// (speed bounds up and down, acceleration bounds up and down, the two branches of
/// eq. 10, the envelope, its slack's sign). A shift by `k` steps drops the first `k`
/// entries of every group.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct QpIterate {
    n: usize,
    x: Vec<f64>,
    z: Vec<f64>,
}

impl QpIterate {
    /// Group sizes of the columns and rows for `n` steps (the distance row first, kept
    /// whole).
    fn groups(n: usize) -> ([usize; 3], [usize; 9]) {
        let nd = n - 1;
        ([nd, n, n], [1, nd, nd, n, n, n, n, n, n])
    }

    /// The iterate of the problem `k` steps later: every group without its first `k`
    /// entries. `None` if that leaves no step.
    fn shifted(&self, k: usize) -> Option<QpIterate> {
        let n = self.n.checked_sub(k).filter(|&n| n >= 2)?;
        let tails = |v: &[f64], sizes: &[usize], whole_first: bool| -> Option<Vec<f64>> {
            if sizes.iter().sum::<usize>() != v.len() {
                return None;
            }
            let mut out = Vec::with_capacity(v.len());
            let mut at = 0;
            for (g, &size) in sizes.iter().enumerate() {
                let skip = if g == 0 && whole_first { 0 } else { k };
                out.extend_from_slice(&v[at + skip..at + size]);
                at += size;
            }
            Some(out)
        };
        let (cols, rows) = Self::groups(self.n);
        Some(QpIterate {
            n,
            x: tails(&self.x, &cols, false)?,
            z: tails(&self.z, &rows, true)?,
        })
    }
}

/// Largest relative difference of the step lengths for which a new grid still counts as
/// the old one moved on by whole steps ([`whole_step_shift`]).
pub const RETIME_TOL: f64 = 0.05;

/// Largest distance, in old steps, of a shift from a whole number of steps for which the
/// new grid still counts as the old one moved on by whole steps ([`whole_step_shift`]).
/// A timer's jitter is a few thousandths of a step; a re-plan at the advisor's 0.1 s
/// status tick, a fifth of a 0.5 s step off, is not a shift by whole steps (the plan
/// sampled in time is its guess, as before).
pub const SHIFT_TOL_STEPS: f64 = 0.05;

/// The whole number of steps `m` by which a grid of `n` steps of `new_dt` is a grid of
/// `old_n` steps of `old_dt` moved on `shift_steps` (fractional) old steps later, up to a
/// re-timing: `m = old_n − n`, within [`SHIFT_TOL_STEPS`] of `shift_steps`, and the
/// step lengths differ by at most [`RETIME_TOL`]. Node `k` of the new grid is then node
/// `k + m` of the old one, its time moved by at most that fraction of a step (most at the
/// start, none at the end). `None` otherwise.
///
/// This is the advisor's re-plan: it re-plans every Δt, the horizon's end stays put and
/// its N is the rounded remaining time over Δt, so its steps are Δt only when the
/// remaining time is a whole number of Δt, and a re-plan a little late or early (a
/// timer's jitter) is a fraction of a step off. Before, only an exact match of the grids
/// counted, so a node on a real clock, or given a stop whose time is not a whole number
/// of Δt, never started a re-plan from the plan's QP iterate.
pub fn whole_step_shift(
    shift_steps: f64,
    old_n: usize,
    old_dt: f64,
    new_dt: f64,
    n: usize,
) -> Option<usize> {
    let m = old_n.checked_sub(n)?;
    ((shift_steps - m as f64).abs() <= SHIFT_TOL_STEPS
        && (new_dt - old_dt).abs() <= RETIME_TOL * old_dt)
        .then_some(m)
}

impl Multipliers {
    /// Resamples per-step multipliers to `n` steps of `new_dt` by nearest step in time,
    /// skipping the first `shift_steps` (fractional) steps of the old grid. The QP
    /// iterate moves along by whole steps, and only when the new grid is the old one
    /// whole steps on ([`whole_step_shift`]); it is a start point for the interior point,
    /// so a re-timing by a fraction of a step does not make it worse than a cold start.
    pub fn shifted(&self, shift_steps: f64, old_dt: f64, new_dt: f64, n: usize) -> Multipliers {
        let m = self.branch.len();
        if m == 0 {
            return Multipliers::default();
        }
        let pick = |k: usize| -> usize {
            let t = shift_steps * old_dt + (k as f64 + 0.5) * new_dt;
            ((t / old_dt).floor() as usize).min(m - 1)
        };
        let qp = self
            .qp
            .as_ref()
            .zip(whole_step_shift(shift_steps, m, old_dt, new_dt, n))
            .and_then(|(it, w)| it.shifted(w))
            .filter(|it| it.n == n);
        Multipliers {
            branch: (0..n).map(|k| self.branch[pick(k)]).collect(),
            envelope: (0..n)
                .map(|k| self.envelope.get(pick(k)).copied().unwrap_or_default())
                .collect(),
            qp,
        }
    }
}

/// One SQP iteration, as observed (returned in [`SqpResult::record`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationRecord {
    /// Merit `φ` at the iterate, kJ.
    pub merit_kj: f64,
    /// Decrease predicted by the QP model, kJ.
    pub predicted_kj: f64,
    /// Actual decrease of the merit at the trial point, kJ.
    pub actual_kj: f64,
    /// Step length `‖d‖∞`, m/s.
    pub step_mps: f64,
    /// Trust-region radius, m/s.
    pub radius_mps: f64,
    /// KKT residual at the iterate.
    pub kkt_residual: f64,
    /// Whether the trial point was accepted.
    pub accepted: bool,
}

/// An SQP result.
#[derive(Debug, Clone)]
pub struct SqpResult {
    /// Every iteration that reached a trial step (for diagnostics and tests).
    pub record: Vec<IterationRecord>,
    /// The profile (on the problem's grid).
    pub profile: SpeedProfile,
    /// Its energy by the energy model (total and per step).
    pub energy: EnergyBreakdown,
    /// SQP iterations (QP solves).
    pub iterations: usize,
    /// Interior-point iterations of those QPs (either solver), failed ones included.
    pub qp_iterations: usize,
    /// Final KKT residual.
    pub kkt_residual: f64,
    /// Why it stopped.
    pub status: SqpStatus,
    /// Time from the injected stopwatch.
    pub solve_time: Duration,
    /// Final multipliers.
    pub multipliers: Multipliers,
}

/// A start point: a guess on the problem's grid and, for warm starts, multipliers.
#[derive(Debug, Clone)]
pub struct StartPoint {
    /// The guess.
    pub profile: SpeedProfile,
    /// Multipliers from a previous solve (shifted), if any.
    pub multipliers: Option<Multipliers>,
}

/// Fixed-pattern sparse matrix builder: entries are registered once, then values are
/// written by slot.
#[derive(Debug, Default)]
struct Pattern {
    entries: Vec<(usize, usize)>,
}

impl Pattern {
    fn add(&mut self, row: usize, col: usize) -> usize {
        self.entries.push((row, col));
        self.entries.len() - 1
    }

    /// Builds the CSC structure; returns it and the CSC position of every slot.
    /// (Entries are bucketed by column, then each column sorted by row: the advisor
    /// builds a layout at every re-plan.)
    fn finalize(&self, m: usize, n: usize) -> (CscMatrix<f64>, Vec<usize>) {
        let mut colptr = vec![0usize; n + 1];
        for &(_, c) in &self.entries {
            colptr[c + 1] += 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        let mut order = vec![0usize; self.entries.len()];
        let mut next = colptr.clone();
        for (i, &(_, c)) in self.entries.iter().enumerate() {
            order[next[c]] = i;
            next[c] += 1;
        }
        for c in 0..n {
            order[colptr[c]..colptr[c + 1]].sort_unstable_by_key(|&i| self.entries[i].0);
        }
        let rowval = order.iter().map(|&i| self.entries[i].0).collect();
        let mut pos = vec![0usize; self.entries.len()];
        for (p, &i) in order.iter().enumerate() {
            pos[i] = p;
        }
        let nz = vec![0.0; order.len()];
        (CscMatrix::new(m, n, colptr, rowval, nz), pos)
    }
}

/// Row and slot layout of the QP for N steps.
struct Layout {
    n: usize,
    nd: usize,
    rows: usize,
    cols: usize,
    /// Window of the transient penalty in steps (0 when inactive).
    k_pen: usize,
    // Row offsets.
    r_vup: usize,
    r_vlo: usize,
    r_aup: usize,
    r_alo: usize,
    r_fwd: usize,
    r_reg: usize,
    r_env: usize,
    r_tnn: usize,
    // A slots.
    a_dist: Vec<usize>,
    a_vup: Vec<usize>,
    a_vlo: Vec<usize>,
    a_acc: Vec<[Option<usize>; 4]>,
    /// Forward-branch row of step n: (node index, slot) pairs, then the s slot.
    a_fwd: Vec<(Vec<(usize, usize)>, usize)>,
    a_reg: Vec<([Option<usize>; 2], usize)>,
    a_env: Vec<([Option<usize>; 2], usize)>,
    a_tnn: Vec<usize>,
    a_pos: Vec<usize>,
    a_csc: CscMatrix<f64>,
    // P slots: diagonal of node i (1..N-1) and super-diagonal (i, i+1).
    p_diag: Vec<usize>,
    p_off: Vec<usize>,
    p_pos: Vec<usize>,
    p_csc: CscMatrix<f64>,
}

impl Layout {
    fn new(n: usize, k_pen: usize) -> Self {
        let nd = n - 1;
        let col_d = |node: usize| -> Option<usize> { (1..n).contains(&node).then(|| node - 1) };
        let col_s = |step: usize| nd + step;
        let col_t = |step: usize| nd + n + step;
        let cols = nd + 2 * n;
        let mut a = Pattern::default();
        let mut row = 0;
        let a_dist: Vec<usize> = (0..nd).map(|i| a.add(row, i)).collect();
        row += 1;
        let r_vup = row;
        let a_vup: Vec<usize> = (0..nd).map(|i| a.add(r_vup + i, i)).collect();
        row += nd;
        let r_vlo = row;
        let a_vlo: Vec<usize> = (0..nd).map(|i| a.add(r_vlo + i, i)).collect();
        row += nd;
        let r_aup = row;
        row += n;
        let r_alo = row;
        row += n;
        let mut a_acc = Vec::with_capacity(n);
        for s in 0..n {
            let mut slots = [None; 4];
            if let Some(c) = col_d(s) {
                slots[0] = Some(a.add(r_aup + s, c));
                slots[2] = Some(a.add(r_alo + s, c));
            }
            if let Some(c) = col_d(s + 1) {
                slots[1] = Some(a.add(r_aup + s, c));
                slots[3] = Some(a.add(r_alo + s, c));
            }
            a_acc.push(slots);
        }
        let r_fwd = row;
        row += n;
        let r_reg = row;
        row += n;
        let mut a_fwd = Vec::with_capacity(n);
        let mut a_reg = Vec::with_capacity(n);
        for s in 0..n {
            let lo = s.saturating_sub(k_pen);
            let nodes: Vec<(usize, usize)> = (lo..=s + 1)
                .filter_map(|node| col_d(node).map(|c| (node, a.add(r_fwd + s, c))))
                .collect();
            let ss = a.add(r_fwd + s, col_s(s));
            a_fwd.push((nodes, ss));
            let pair = [
                col_d(s).map(|c| a.add(r_reg + s, c)),
                col_d(s + 1).map(|c| a.add(r_reg + s, c)),
            ];
            let sr = a.add(r_reg + s, col_s(s));
            a_reg.push((pair, sr));
        }
        let r_env = row;
        row += n;
        let mut a_env = Vec::with_capacity(n);
        for s in 0..n {
            let r = r_env + s;
            let pair = [
                col_d(s).map(|c| a.add(r, c)),
                col_d(s + 1).map(|c| a.add(r, c)),
            ];
            a_env.push((pair, a.add(r, col_t(s))));
        }
        let r_tnn = row;
        let a_tnn: Vec<usize> = (0..n).map(|s| a.add(r_tnn + s, col_t(s))).collect();
        row += n;
        let rows = row;
        let (a_csc, a_pos) = a.finalize(rows, cols);
        let mut p = Pattern::default();
        let p_diag: Vec<usize> = (0..nd).map(|i| p.add(i, i)).collect();
        let p_off: Vec<usize> = (0..nd.saturating_sub(1)).map(|i| p.add(i, i + 1)).collect();
        let (p_csc, p_pos) = p.finalize(cols, cols);
        Layout {
            n,
            nd,
            rows,
            cols,
            k_pen,
            r_vup,
            r_vlo,
            r_aup,
            r_alo,
            r_fwd,
            r_reg,
            r_env,
            r_tnn,
            a_dist,
            a_vup,
            a_vlo,
            a_acc,
            a_fwd,
            a_reg,
            a_env,
            a_tnn,
            a_pos,
            a_csc,
            p_diag,
            p_off,
            p_pos,
            p_csc,
        }
    }

    /// The elimination order of the reduced solver's columns: every battery and envelope
    /// column first, then the speeds in time order (the equality's row comes last).
    /// Each battery or envelope column couples only the speeds of its step's rows, which
    /// `P` and the rows themselves already couple with each other, and the speeds form a
    /// band; so this order adds no fill beyond the band, with or without the penalty's
    /// window, and needs no ordering analysis at each new horizon. (At N = 300 its factor
    /// has 1 793 nonzeros without the penalty and 5 333 with a 1 s window; approximate
    /// minimum degree found 1 793 and 5 337.)
    fn elimination_order(&self) -> Vec<usize> {
        (self.nd..self.cols).chain(0..self.nd).collect()
    }
}

/// The QP workspace: a Clarabel solver built once for a given N and penalty window.
struct Workspace {
    layout: Layout,
    solver: Option<DefaultSolver<f64>>,
    /// The reduced-KKT solver, when [`QpSolver::Reduced`] is chosen (built on first use).
    reduced: Option<ReducedQp>,
    a_nz: Vec<f64>,
    p_nz: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// How long the last timed iteration on this layout took (runs under a budget), the
    /// estimate of the next one when a run starts.
    last_iteration: Option<Duration>,
}

impl Linearization {
    /// The multipliers of a cold start: λ = 1 on the active branch of each step, μ = 0.
    fn cold_multipliers(&self) -> Multipliers {
        Multipliers {
            branch: self
                .fwd
                .iter()
                .zip(&self.reg)
                .map(|(f, r)| if f >= r { [1.0, 0.0] } else { [0.0, 1.0] })
                .collect(),
            envelope: vec![[0.0; 4]; self.fwd.len()],
            qp: None,
        }
    }
}

/// Linearization of the nonlinear functions at an iterate.
struct Linearization {
    /// Battery energy of each step (kJ), the merit's first part.
    battery: Vec<f64>,
    fwd: Vec<f64>,
    /// Gradient of the forward branch (penalised) w.r.t. the nodes n−K … n+1.
    d_fwd: Vec<Vec<f64>>,
    reg: Vec<f64>,
    d_reg: Vec<[f64; 2]>,
    /// The most binding envelope function of each step, its index j and gradient.
    env: Vec<f64>,
    env_which: Vec<usize>,
    d_env: Vec<[f64; 2]>,
    /// Penalty factor (1 + p w_n) per step.
    factor: Vec<f64>,
}

/// The SQP solver; keeps its QP workspace between solves of the same size.
pub struct Sqp {
    /// Settings.
    pub settings: SqpSettings,
    /// Optima already found on this problem: a run whose accepted iterate comes within
    /// [`SAME_BASIN_MPS`] of one of them at no lower merit stops as
    /// [`SqpStatus::SameBasin`]. Empty by default (and for every warm re-plan).
    pub known_optima: Vec<KnownOptimum>,
    workspace: Option<Workspace>,
}

/// An optimum already found on the problem being solved ([`Sqp::known_optima`]).
#[derive(Debug, Clone, PartialEq)]
pub struct KnownOptimum {
    /// Its node speeds `v_0 … v_N`, m/s.
    pub speeds_mps: Vec<f64>,
    /// Its merit `φ`, kJ (its battery energy when it is feasible).
    pub merit_kj: f64,
}

/// How close (largest node-speed difference, m/s) an accepted iterate must come to a
/// known optimum, at no lower merit, for a run to stop as [`SqpStatus::SameBasin`].
pub const SAME_BASIN_MPS: f64 = 0.01;

/// The iteration at which a run given known optima ([`Sqp::known_optima`]) is compared
/// with the best of them ([`SqpStatus::Outclassed`]).
pub const OUTCLASSED_AT_ITERATION: usize = 120;

/// How far above the best known optimum's merit (relative) a run's merit may still be at
/// [`OUTCLASSED_AT_ITERATION`] without being given up.
pub const OUTCLASSED_MARGIN: f64 = 0.05;

/// The iterations at which a run given known optima ([`Sqp::known_optima`]) projects its
/// merit to the iteration limit ([`SqpStatus::Outclassed`]): from each checkpoint on, at
/// [`OUTCLASSED_PROJECTION`] times the faster of its mean falls per iteration over the
/// last [`OUTCLASSED_FALL_WINDOW`] intervals between checkpoints.
pub const OUTCLASSED_CHECKPOINTS: [usize; 9] = [10, 20, 30, 40, 60, 80, 100, 120, 150];

/// How many of the last intervals between [`OUTCLASSED_CHECKPOINTS`] the projection takes
/// the fastest fall of: a run that pauses on a plateau for one interval and then drops is
/// not given up at the plateau.
pub const OUTCLASSED_FALL_WINDOW: usize = 2;

/// How much faster than its recent fall ([`OUTCLASSED_FALL_WINDOW`]) a run's merit is
/// assumed to go on falling, in the projection of [`OUTCLASSED_CHECKPOINTS`].
pub const OUTCLASSED_PROJECTION: f64 = 2.0;

/// How far above the best known optimum's merit (relative) a run's projected merit at
/// the iteration limit may be without the run being given up ([`OUTCLASSED_CHECKPOINTS`]).
pub const OUTCLASSED_PROJECTED_MARGIN: f64 = 0.01;

impl std::fmt::Debug for Sqp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sqp")
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

/// Steps of the transient penalty's window on `problem`'s grid; 0 without a penalty.
fn penalty_window(problem: &Problem) -> usize {
    if problem.request.penalty.is_active() {
        problem.request.penalty.window_steps(problem.dt_s)
    } else {
        0
    }
}

/// Tolerance of every QP (gap, absolute and relative, and feasibility).
const QP_TOL: f64 = 1e-8;

fn qp_settings(max_iter: u32) -> DefaultSettings<f64> {
    // Iterative refinement roughly doubles the cost of each IPM iteration and buys
    // nothing at the accuracy the SQP needs (measured: 15 → 8 ms per QP at N = 300).
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .iterative_refinement_enable(false)
        .max_iter(max_iter)
        .tol_gap_abs(QP_TOL)
        .tol_gap_rel(QP_TOL)
        .tol_feas(QP_TOL)
        .build()
        .expect("static Clarabel settings are valid")
}

/// Nonlinear functions of one step, as a closure of the step's two speeds.
struct StepFns<'m> {
    model: EnergyModel<'m>,
    dt: f64,
}

impl StepFns<'_> {
    /// `(fwd, d_fwd, reg, d_reg)` (J) at `(va, vb)`; the forward branch without penalty.
    fn branches(&self, va: f64, vb: f64) -> (f64, [f64; 2], f64, [f64; 2]) {
        let kin = self.model.kinematics(va, vb, self.dt);
        let b = self.model.branches(&kin, self.dt);
        (b.fwd, b.d_fwd, b.reg, b.d_reg)
    }

    /// Envelope functions `c_j ≤ 0` (relative) and gradients at `(va, vb)`.
    fn envelope(&self, va: f64, vb: f64) -> ([f64; 4], [[f64; 2]; 4]) {
        let kin = self.model.kinematics(va, vb, self.dt);
        let m = &self.model.vehicle.motor;
        let (t, w) = (kin.torque, kin.omega);
        let p = t * w;
        let dp = [
            kin.d_torque[0] * w + t * kin.d_omega[0],
            kin.d_torque[1] * w + t * kin.d_omega[1],
        ];
        let preg = m.regen_power_w;
        (
            [
                t / m.peak_torque_nm - 1.0,
                p / m.peak_power_w - 1.0,
                -t / m.regen_torque_nm - 1.0,
                -p / preg - 1.0,
            ],
            [
                [
                    kin.d_torque[0] / m.peak_torque_nm,
                    kin.d_torque[1] / m.peak_torque_nm,
                ],
                [dp[0] / m.peak_power_w, dp[1] / m.peak_power_w],
                [
                    -kin.d_torque[0] / m.regen_torque_nm,
                    -kin.d_torque[1] / m.regen_torque_nm,
                ],
                [-dp[0] / preg, -dp[1] / preg],
            ],
        )
    }
}

/// How hard [`Sqp::hessian`] convexifies the Lagrangian's Hessian. The SQP starts at
/// [`Convexification::FULL`], relaxes both parts while interior steps decrease the merit
/// by more than 1.5 × the predicted amount (the model is too pessimistic), tightens them
/// below 0.5 × and returns to full after a rejected step.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Convexification {
    /// Weight of the negative-curvature correction of [`modified_ldl`].
    kappa: f64,
    /// Scale of the largest step curvature in the augmentation weight.
    augment_scale: f64,
}

impl Convexification {
    const FULL: Convexification = Convexification {
        kappa: 1.0,
        augment_scale: 1.0,
    };
}

/// Makes a symmetric tridiagonal matrix (diagonal `d`, super-diagonal `e`) positive
/// definite in place by the modified Cholesky factorization of Gill, Murray and Wright
/// (Practical Optimization, 1981, §4.4.2.2), restricted to a tridiagonal matrix: the
/// factor `L·D·Lᵀ` is again tridiagonal, equals the input where it was sufficiently
/// positive definite, and has `|L_{i+1,i}|·√D_i ≤ β` elsewhere.
pub(crate) fn modified_ldl(d: &mut [f64], e: &mut [f64], floor: f64, kappa: f64) {
    let n = d.len();
    if n == 0 {
        return;
    }
    let gamma = d.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
    let xi = e.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
    let nn = (n as f64).max(2.0);
    let beta2 = gamma.max(xi / (nn * nn - 1.0).sqrt()).max(f64::EPSILON);
    let delta = floor.max(1e-12 * gamma);
    // D and the sub-diagonal of L.
    let mut dd = vec![0.0; n];
    let mut l = vec![0.0; n.saturating_sub(1)];
    let mut c = d[0];
    for j in 0..n {
        let theta = if j + 1 < n { e[j].abs() } else { 0.0 };
        let c_mod = if c < 0.0 { -kappa * c } else { c };
        dd[j] = c_mod.max(theta * theta / beta2).max(delta);
        if j + 1 < n {
            l[j] = e[j] / dd[j];
            c = d[j + 1] - l[j] * e[j];
        }
    }
    // Re-assemble L·D·Lᵀ.
    for j in 0..n {
        d[j] = dd[j]
            + if j >= 1 {
                l[j - 1] * l[j - 1] * dd[j - 1]
            } else {
                0.0
            };
        if j + 1 < n {
            e[j] = l[j] * dd[j];
        }
    }
}

impl Sqp {
    /// A solver with the given settings.
    pub fn new(settings: SqpSettings) -> Self {
        Self {
            settings,
            known_optima: Vec::new(),
            workspace: None,
        }
    }

    /// How long the last iteration run under a time budget took on the workspace for
    /// `n_steps` steps (and the transient penalty's window of `problem`), if one has: the
    /// estimate of an iteration there, for a caller deciding whether a run is worth
    /// starting.
    pub fn iteration_estimate(&self, problem: &Problem) -> Option<Duration> {
        let k_pen = penalty_window(problem);
        self.workspace
            .as_ref()
            .filter(|ws| ws.layout.n == problem.n_steps && ws.layout.k_pen == k_pen)
            .and_then(|ws| ws.last_iteration)
    }

    /// The node speeds `v` (of a plan of `problem`) as a known optimum, with their merit,
    /// for [`Sqp::known_optima`].
    pub fn known_optimum(&self, problem: &Problem, v: &[f64]) -> KnownOptimum {
        KnownOptimum {
            speeds_mps: v.to_vec(),
            merit_kj: self.merit(&self.linearize(problem, v, penalty_window(problem))),
        }
    }

    /// Linearizes everything at `v` (node speeds, v_0 … v_N).
    fn linearize(&self, problem: &Problem, v: &[f64], k_pen: usize) -> Linearization {
        let n = problem.n_steps;
        let dt = problem.dt_s;
        let model = problem.energy_model();
        let fns = StepFns { model, dt };
        let kins: Vec<_> = v
            .windows(2)
            .map(|w| model.kinematics(w[0], w[1], dt))
            .collect();
        let torques: Vec<f64> = kins.iter().map(|k| k.torque).collect();
        let weights = model.penalty_weights(&torques, dt);
        let sig = if k_pen > 0 {
            model.increase_indicators(&torques)
        } else {
            Vec::new()
        };
        let p = problem.request.penalty.fraction;
        let s = 1.0 / ENERGY_SCALE_J;
        let mut lin = Linearization {
            battery: Vec::with_capacity(n),
            fwd: Vec::with_capacity(n),
            d_fwd: Vec::with_capacity(n),
            reg: Vec::with_capacity(n),
            d_reg: Vec::with_capacity(n),
            env: Vec::with_capacity(n),
            env_which: Vec::with_capacity(n),
            d_env: Vec::with_capacity(n),
            factor: Vec::with_capacity(n),
        };
        for step in 0..n {
            let (f, df, g, dg) = fns.branches(v[step], v[step + 1]);
            let factor = 1.0 + p * weights[step];
            let fwd = factor * f;
            let lo = step.saturating_sub(k_pen);
            let mut grad = vec![0.0; step + 2 - lo];
            grad[step - lo] += factor * df[0];
            grad[step + 1 - lo] += factor * df[1];
            if k_pen > 0 && p > 0.0 {
                // d w_n / d T_j for j in the window, then T_j's dependence on v_j, v_{j+1}.
                let first = (step + 1).saturating_sub(k_pen);
                let prod: f64 = sig[first..=step].iter().map(|x| 1.0 - x.0).product();
                for j in first..=step {
                    let one_minus = 1.0 - sig[j].0;
                    let others = if one_minus.abs() > 1e-12 {
                        prod / one_minus
                    } else {
                        sig[first..=step]
                            .iter()
                            .enumerate()
                            .filter(|(i, _)| first + i != j)
                            .map(|(_, x)| 1.0 - x.0)
                            .product()
                    };
                    let dw_dsig = others;
                    let ds = sig[j].1; // dσ_j / d(T_j − T_{j−1})
                    let coef = p * f * dw_dsig * ds;
                    // + dT_j
                    grad[j - lo] += coef * kins[j].d_torque[0];
                    grad[j + 1 - lo] += coef * kins[j].d_torque[1];
                    // − dT_{j−1}
                    if j >= 1 {
                        let jm = j - 1;
                        if jm >= lo {
                            grad[jm - lo] -= coef * kins[jm].d_torque[0];
                            grad[jm + 1 - lo] -= coef * kins[jm].d_torque[1];
                        }
                    }
                }
            }
            let (e, de) = fns.envelope(v[step], v[step + 1]);
            lin.battery.push(fwd.max(g) * s);
            lin.fwd.push(fwd * s);
            lin.d_fwd.push(grad.into_iter().map(|x| x * s).collect());
            lin.reg.push(g * s);
            lin.d_reg.push([dg[0] * s, dg[1] * s]);
            let j = (0..4).fold(0, |b, j| if e[j] > e[b] { j } else { b });
            lin.env.push(e[j]);
            lin.env_which.push(j);
            lin.d_env.push(de[j]);
            lin.factor.push(factor);
        }
        lin
    }

    /// Merit `φ(v)` in kJ: battery energy plus ν·envelope violation.
    fn merit(&self, lin: &Linearization) -> f64 {
        let e: f64 = lin.battery.iter().sum();
        let viol: f64 = lin.env.iter().map(|&c| c.max(0.0)).sum();
        e + self.settings.penalty_nu * viol
    }

    /// Hessian of the Lagrangian, written into the workspace's P values.
    fn hessian(
        &self,
        problem: &Problem,
        v: &[f64],
        lin: &Linearization,
        mult: &Multipliers,
        conv: Convexification,
        ws: &mut Workspace,
    ) {
        let Convexification {
            kappa,
            augment_scale,
        } = conv;
        let n = problem.n_steps;
        let dt = problem.dt_s;
        let fns = StepFns {
            model: problem.energy_model(),
            dt,
        };
        let lay = &ws.layout;
        let mut diag = vec![0.0; lay.nd];
        let mut off = vec![0.0; lay.nd.saturating_sub(1)];
        let s = 1.0 / ENERGY_SCALE_J;
        let mut blocks = Vec::with_capacity(n);
        for step in 0..n {
            let (va, vb) = (v[step], v[step + 1]);
            let h = 1e-5 * (1.0 + va.abs().max(vb.abs()));
            let lam = mult.branch.get(step).copied().unwrap_or([0.5, 0.5]);
            let mu = mult.envelope.get(step).copied().unwrap_or_default();
            let active_env: bool = mu.iter().any(|&m| m > 0.0);
            let mut blk = [[0.0f64; 2]; 2];
            for (col, (pa, pb)) in [(h, 0.0), (0.0, h)].into_iter().enumerate() {
                let (_, dfp, _, dgp) = fns.branches(va + pa, vb + pb);
                let (_, dfm, _, dgm) = fns.branches(va - pa, vb - pb);
                for r in 0..2 {
                    blk[r][col] += s
                        * (lam[0] * lin.factor[step] * (dfp[r] - dfm[r])
                            + lam[1] * (dgp[r] - dgm[r]))
                        / (2.0 * h);
                }
                if active_env {
                    let (_, dep) = fns.envelope(va + pa, vb + pb);
                    let (_, dem) = fns.envelope(va - pa, vb - pb);
                    for j in 0..4 {
                        for r in 0..2 {
                            blk[r][col] += mu[j] * (dep[j][r] - dem[j][r]) / (2.0 * h);
                        }
                    }
                }
            }
            blocks.push((blk[0][0], 0.5 * (blk[0][1] + blk[1][0]), blk[1][1]));
        }
        // Augmented-Lagrangian convexification: for every constraint active at `v`, add
        // ρ·∇c·∇cᵀ. On the tangent space of the active constraints this changes nothing,
        // so the QP step is unchanged while the active set holds, but it removes the
        // negative curvature that the constraints already control (notably the kinetic
        // terms of adjacent steps with different branches, eq. 8 with eq. 10).
        // The largest curvature of all steps: the weight of the speed bounds' term below.
        let gamma_all = blocks
            .iter()
            .fold(self.settings.hessian_floor, |g, &(a, b, c)| {
                g.max(a.abs()).max(b.abs()).max(c.abs())
            });
        let (lo_step, hi_step) = problem.step_bounds();
        for (step, blk) in blocks.iter_mut().enumerate() {
            if !self.settings.hessian_augment {
                break;
            }
            // The weight: at least the step's own curvature scale, which is what the term
            // has to dominate, and `augment_scale` × the largest of all steps (which keeps
            // the first, long steps on their active set). The SQP lowers the scale while
            // the model is too pessimistic: the largest entry grows as 1/Δt² with the
            // torque's dependence on the acceleration, and at N = 300 it swamped the true
            // curvature of the coasting steps — QP steps a fraction of the Newton step,
            // the actual decrease twice the predicted one for hundreds of iterations.
            let own = self
                .settings
                .hessian_floor
                .max(blk.0.abs())
                .max(blk.1.abs())
                .max(blk.2.abs());
            let gamma = own.max(augment_scale * gamma_all);
            let gamma_kink = match self.settings.kink_weight {
                KinkWeight::AllSteps => gamma,
                KinkWeight::OwnStep => own,
            };
            let lam = mult.branch.get(step).copied().unwrap_or([0.0, 0.0]);
            if lam[0] > 1e-6 && lam[1] > 1e-6 {
                let lo_node = step.saturating_sub(lay.k_pen);
                let df = &lin.d_fwd[step];
                let g = [
                    df[step - lo_node] - lin.d_reg[step][0],
                    df[step + 1 - lo_node] - lin.d_reg[step][1],
                ];
                let nrm2 = g[0] * g[0] + g[1] * g[1];
                if nrm2 > 1e-300 {
                    let rho = gamma_kink / nrm2;
                    blk.0 += rho * g[0] * g[0];
                    blk.1 += rho * g[0] * g[1];
                    blk.2 += rho * g[1] * g[1];
                }
            }
            let dvs = v[step + 1] - v[step];
            if dvs >= hi_step - 1e-7 || dvs <= lo_step + 1e-7 {
                blk.0 += gamma;
                blk.1 -= gamma;
                blk.2 += gamma;
            }
        }
        for (step, &(a, b, c)) in blocks.iter().enumerate() {
            let ia = (1..n).contains(&step).then(|| step - 1);
            let ib = (1..n).contains(&(step + 1)).then_some(step);
            if let Some(i) = ia {
                diag[i] += a;
            }
            if let Some(i) = ib {
                diag[i] += c;
            }
            if let (Some(i), Some(_)) = (ia, ib) {
                off[i] += b;
            }
        }
        if self.settings.hessian_augment {
            for i in 0..lay.nd {
                let vi = v[i + 1];
                if vi <= 1e-7 || vi >= problem.v_max_mps - 1e-7 {
                    diag[i] += gamma_all;
                }
            }
        }
        modified_ldl(&mut diag, &mut off, self.settings.hessian_floor, kappa);
        for (i, &d) in diag.iter().enumerate() {
            ws.p_nz[lay.p_pos[lay.p_diag[i]]] = d;
        }
        for (i, &o) in off.iter().enumerate() {
            ws.p_nz[lay.p_pos[lay.p_off[i]]] = o;
        }
    }

    /// Writes A, b, q for the iterate `v` with trust radius `radius`.
    fn fill(
        &self,
        problem: &Problem,
        v: &[f64],
        lin: &Linearization,
        radius: f64,
        ws: &mut Workspace,
    ) {
        let lay = &ws.layout;
        let n = lay.n;
        let a = &mut ws.a_nz;
        let b = &mut ws.b;
        let set = |a: &mut Vec<f64>, slot: usize, val: f64| a[lay.a_pos[slot]] = val;
        let dist: f64 = v
            .windows(2)
            .map(|w| 0.5 * (w[0] + w[1]) * problem.dt_s)
            .sum();
        for &sl in &lay.a_dist {
            set(a, sl, 1.0);
        }
        b[0] = (problem.distance_m() - dist) / problem.dt_s;
        for i in 0..lay.nd {
            let vi = v[i + 1];
            set(a, lay.a_vup[i], 1.0);
            b[lay.r_vup + i] = (problem.v_max_mps - vi).max(0.0).min(radius);
            set(a, lay.a_vlo[i], -1.0);
            b[lay.r_vlo + i] = vi.max(0.0).min(radius);
        }
        let (lo, hi) = problem.step_bounds();
        for s in 0..n {
            let dvs = v[s + 1] - v[s];
            let sl = lay.a_acc[s];
            if let Some(x) = sl[0] {
                set(a, x, -1.0);
            }
            if let Some(x) = sl[1] {
                set(a, x, 1.0);
            }
            if let Some(x) = sl[2] {
                set(a, x, 1.0);
            }
            if let Some(x) = sl[3] {
                set(a, x, -1.0);
            }
            b[lay.r_aup + s] = (hi - dvs).max(0.0);
            b[lay.r_alo + s] = (dvs - lo).max(0.0);
        }
        for s in 0..n {
            let lo_node = s.saturating_sub(lay.k_pen);
            let (nodes, ss) = &lay.a_fwd[s];
            for &(node, slot) in nodes {
                set(a, slot, lin.d_fwd[s][node - lo_node]);
            }
            set(a, *ss, -1.0);
            b[lay.r_fwd + s] = -lin.fwd[s];
            let (pair, sr) = &lay.a_reg[s];
            for (k, slot) in pair.iter().enumerate() {
                if let Some(x) = slot {
                    set(a, *x, lin.d_reg[s][k]);
                }
            }
            set(a, *sr, -1.0);
            b[lay.r_reg + s] = -lin.reg[s];
            let (pair, st) = &lay.a_env[s];
            for (k, slot) in pair.iter().enumerate() {
                if let Some(x) = slot {
                    set(a, *x, lin.d_env[s][k]);
                }
            }
            set(a, *st, -1.0);
            b[lay.r_env + s] = -lin.env[s];
            set(a, lay.a_tnn[s], -1.0);
            b[lay.r_tnn + s] = 0.0;
        }
    }

    /// Solves the QP in the workspace with the chosen solver, building it on first use;
    /// adds the interior-point iterations it took to `qp_iterations`.
    fn solve_qp(
        &self,
        ws: &mut Workspace,
        start: QpStart,
        qp_iterations: &mut usize,
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let lay = &ws.layout;
        if self.settings.qp_solver == QpSolver::Reduced {
            if ws.reduced.is_none() {
                ws.reduced = Some(ReducedQp::with_ordering(
                    &lay.p_csc,
                    &lay.a_csc,
                    Some(&lay.elimination_order()),
                )?);
            }
            let reduced = ws.reduced.as_mut()?;
            let start = match start {
                QpStart::Given(it) if reduced.load_start(&it.x, &it.z) => qp::Start::Previous,
                QpStart::Given(_) | QpStart::Cold => qp::Start::Cold,
                QpStart::Previous => qp::Start::Previous,
            };
            let sol = reduced.solve(
                &ws.p_nz,
                &ws.q,
                &ws.a_nz,
                &ws.b,
                self.settings.qp_max_iter,
                QP_TOL,
                start,
            );
            *qp_iterations += match &sol {
                Ok(s) => s.iterations,
                Err(e) => e.iterations(),
            } as usize;
            return sol.ok().map(|s| (s.x, s.z));
        }
        if ws.solver.is_none() {
            let mut p = lay.p_csc.clone();
            p.nzval.copy_from_slice(&ws.p_nz);
            let mut a = lay.a_csc.clone();
            a.nzval.copy_from_slice(&ws.a_nz);
            let cones = [
                SupportedConeT::ZeroConeT(1),
                SupportedConeT::NonnegativeConeT(lay.rows - 1),
            ];
            let solver = DefaultSolver::new(
                &p,
                &ws.q,
                &a,
                &ws.b,
                &cones,
                qp_settings(self.settings.qp_max_iter),
            )
            .ok()?;
            ws.solver = Some(solver);
        } else {
            let solver = ws.solver.as_mut()?;
            solver.update_P(&ws.p_nz).ok()?;
            solver.update_A(&ws.a_nz).ok()?;
            solver.update_b(&ws.b).ok()?;
        }
        let solver = ws.solver.as_mut()?;
        solver.solve();
        *qp_iterations += solver.solution.iterations as usize;
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                Some((solver.solution.x.clone(), solver.solution.z.clone()))
            }
            _ => None,
        }
    }

    fn workspace_for(&mut self, n: usize, k_pen: usize) -> Workspace {
        match self.workspace.take() {
            Some(ws) if ws.layout.n == n && ws.layout.k_pen == k_pen => ws,
            _ => {
                let layout = Layout::new(n, k_pen);
                let mut q = vec![0.0; layout.cols];
                for s in 0..n {
                    q[layout.nd + s] = 1.0;
                    q[layout.nd + n + s] = self.settings.penalty_nu;
                }
                Workspace {
                    a_nz: vec![0.0; layout.a_csc.nzval.len()],
                    p_nz: vec![0.0; layout.p_csc.nzval.len()],
                    b: vec![0.0; layout.rows],
                    q,
                    solver: None,
                    reduced: None,
                    last_iteration: None,
                    layout,
                }
            }
        }
    }

    /// Runs the SQP from `start` (which must satisfy the linear constraints; see
    /// [`project`]).
    pub fn solve(
        &mut self,
        problem: &Problem,
        start: &StartPoint,
        clock: &dyn Stopwatch,
    ) -> SqpResult {
        let t_start = clock.elapsed();
        let n = problem.n_steps;
        let k_pen = penalty_window(problem);
        let mut ws = self.workspace_for(n, k_pen);
        let start_iterate = start
            .multipliers
            .as_ref()
            .and_then(|m| m.qp.as_ref())
            .filter(|it| it.n == n);
        let mut v = start.profile.speeds_mps.clone();
        let mut lin = self.linearize(problem, &v, k_pen);
        let mut phi = self.merit(&lin);
        let mut mult = start
            .multipliers
            .clone()
            .filter(|m| m.branch.len() == n)
            .unwrap_or_else(|| lin.cold_multipliers());
        // A warm start is near a solution: start with a small trust region so that the
        // first steps stay in its basin.
        let warm = start
            .multipliers
            .as_ref()
            .is_some_and(|m| m.branch.len() == n);
        let mut radius = if warm {
            self.settings.tr_warm_mps
        } else {
            self.settings.tr_initial_mps
        };
        let mut status = SqpStatus::MaxIterations;
        let mut kkt = f64::INFINITY;
        let mut iterations = 0;
        let mut qp_iterations = 0;
        let mut need_hessian = true;
        let mut record = Vec::new();
        // How hard the Hessian is convexified, adapted to the ratio of actual to predicted
        // decrease (see `Convexification`).
        let mut conv = Convexification::FULL;
        // The best iterate within the motor envelope so far (merit, speeds, multipliers):
        // returned instead of the last one when the run stops early outside it.
        let within = |lin: &Linearization| lin.env.iter().all(|&c| c <= ENVELOPE_FEASIBLE);
        let mut best_within: Option<(f64, Vec<f64>, Multipliers)> =
            within(&lin).then(|| (phi, v.clone(), mult.clone()));
        // The merit at the start and after each accepted iteration.
        let mut accepted_merits = vec![phi];
        // The best known optimum's merit, for the outclassed stop.
        let best_known = self
            .known_optima
            .iter()
            .map(|k| k.merit_kj)
            .fold(f64::INFINITY, f64::min);
        // For the projected outclassed stop: the merit at the checkpoint before, and the
        // mean fall per iteration between each two checkpoints so far.
        let mut checkpoint_before: Option<(usize, f64)> = None;
        let mut falls: Vec<f64> = Vec::new();
        // When the iteration running started (under a budget).
        let mut iteration_start: Option<Duration> = None;
        while iterations < self.settings.max_iter {
            if best_known.is_finite() && OUTCLASSED_CHECKPOINTS.contains(&iterations) {
                let gap = phi - best_known;
                if let Some((at, merit)) = checkpoint_before {
                    falls.push(((merit - phi) / (iterations - at) as f64).max(0.0));
                }
                let projected = falls.len() >= OUTCLASSED_FALL_WINDOW && {
                    let recent = &falls[falls.len() - OUTCLASSED_FALL_WINDOW..];
                    let rate = recent.iter().fold(0.0f64, |a, &b| a.max(b));
                    let left = self.settings.max_iter.saturating_sub(iterations) as f64;
                    gap - OUTCLASSED_PROJECTION * rate * left
                        > OUTCLASSED_PROJECTED_MARGIN * best_known.abs()
                };
                let late = iterations == OUTCLASSED_AT_ITERATION
                    && gap > OUTCLASSED_MARGIN * best_known.abs();
                if projected || late {
                    status = SqpStatus::Outclassed;
                    break;
                }
                checkpoint_before = Some((iterations, phi));
            }
            if let Some(budget) = self.settings.time_budget {
                // Stop once the budget is spent, or when an iteration as long as the last
                // one on this layout (in this run or one before) would end past it: a
                // polish started with 2.7 ms left at N = 420 ran its first iteration (a
                // cold QP of 18 interior-point iterations) for 6 ms.
                let now = clock.elapsed();
                if let Some(at) = iteration_start {
                    ws.last_iteration = Some(now.saturating_sub(at));
                }
                let next = ws.last_iteration.unwrap_or_default();
                if now.saturating_sub(t_start) + next >= budget {
                    status = SqpStatus::TimeBudget;
                    break;
                }
                iteration_start = Some(now);
            }
            if need_hessian {
                self.hessian(problem, &v, &lin, &mult, conv, &mut ws);
            }
            self.fill(problem, &v, &lin, radius, &mut ws);
            iterations += 1;
            // The first QP of a run starts from the start point's QP iterate if it has
            // one (a re-plan), else cold, so that a run depends on nothing but its start;
            // the next ones from the QP before.
            let qp_start = if iterations == 1 {
                match start_iterate {
                    Some(it) => QpStart::Given(it),
                    None => QpStart::Cold,
                }
            } else {
                QpStart::Previous
            };
            let Some((x, z)) = self.solve_qp(&mut ws, qp_start, &mut qp_iterations) else {
                record.push(IterationRecord {
                    merit_kj: phi,
                    predicted_kj: f64::NAN,
                    actual_kj: f64::NAN,
                    step_mps: f64::NAN,
                    radius_mps: radius,
                    kkt_residual: f64::NAN,
                    accepted: false,
                });
                if radius > 10.0 * self.settings.tr_min_mps {
                    radius *= 0.25;
                    need_hessian = false;
                    continue;
                }
                status = SqpStatus::QpFailed;
                break;
            };
            let lay = &ws.layout;
            let d = &x[..lay.nd];
            // Model value m(d) and predicted decrease.
            let mut hd = vec![0.0; lay.nd];
            for i in 0..lay.nd {
                hd[i] += ws.p_nz[lay.p_pos[lay.p_diag[i]]] * d[i];
            }
            for i in 0..lay.nd.saturating_sub(1) {
                let o = ws.p_nz[lay.p_pos[lay.p_off[i]]];
                hd[i] += o * d[i + 1];
                hd[i + 1] += o * d[i];
            }
            let quad: f64 = 0.5 * d.iter().zip(&hd).map(|(a, b)| a * b).sum::<f64>();
            let lin_part: f64 = x[lay.nd..]
                .iter()
                .zip(&ws.q[lay.nd..])
                .map(|(a, b)| a * b)
                .sum();
            let model_val = quad + lin_part;
            let pred = phi - model_val;
            let dnorm = d.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
            // KKT residual at v with the QP's multipliers.
            let stat = hd.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
            let mut compl = 0.0f64;
            for s in 0..n {
                let bat = lin.battery[s];
                compl = compl
                    .max(z[lay.r_fwd + s] * (bat - lin.fwd[s]))
                    .max(z[lay.r_reg + s] * (bat - lin.reg[s]));
                let viol = lin.env[s].max(0.0);
                compl = compl.max(z[lay.r_env + s] * (viol - lin.env[s]).min(1.0));
            }
            let env_viol = lin.env.iter().fold(0.0f64, |a, &x| a.max(x));
            let tr_active = dnorm >= 0.999 * radius;
            kkt = stat
                .max(compl)
                .max(env_viol.max(0.0) * self.settings.penalty_nu);
            let new_mult = Multipliers {
                branch: (0..n)
                    .map(|s| [z[lay.r_fwd + s], z[lay.r_reg + s]])
                    .collect(),
                envelope: (0..n)
                    .map(|s| {
                        let mut m = [0.0; 4];
                        m[lin.env_which[s]] = z[lay.r_env + s];
                        m
                    })
                    .collect(),
                qp: None,
            };
            if !tr_active && kkt <= self.settings.tol_kkt {
                mult = new_mult;
                status = SqpStatus::Solved;
                // Take the (tiny) final step if it does not increase the merit, nor move
                // the iterate off the linear constraints: the QP's equality holds only to
                // its tolerance, which near a degenerate solution is the reduced accuracy
                // (a re-plan on the constant map ended 1.3 mm off the distance).
                let mut trial = v.clone();
                for i in 0..lay.nd {
                    trial[i + 1] = (v[i + 1] + d[i]).clamp(0.0, problem.v_max_mps);
                }
                let tl = self.linearize(problem, &trial, k_pen);
                if self.merit(&tl) <= phi && linear_no_worse(problem, &trial, &v) {
                    v = trial;
                }
                break;
            }
            if pred <= self.settings.tol_decrease * phi.abs().max(1.0) {
                mult = new_mult;
                status = if kkt <= 10.0 * self.settings.tol_kkt {
                    SqpStatus::Solved
                } else {
                    SqpStatus::Stalled
                };
                break;
            }
            let mut trial = v.clone();
            for i in 0..lay.nd {
                trial[i + 1] = (v[i + 1] + d[i]).clamp(0.0, problem.v_max_mps);
            }
            let trial_lin = self.linearize(problem, &trial, k_pen);
            let trial_phi = self.merit(&trial_lin);
            let ared = phi - trial_phi;
            let rho = ared / pred;
            record.push(IterationRecord {
                merit_kj: phi,
                predicted_kj: pred,
                actual_kj: ared,
                step_mps: dnorm,
                radius_mps: radius,
                kkt_residual: kkt,
                accepted: rho >= 1e-4,
            });
            if rho >= 1e-4 {
                v = trial;
                lin = trial_lin;
                phi = trial_phi;
                mult = new_mult;
                if within(&lin) && best_within.as_ref().is_none_or(|b| phi <= b.0) {
                    best_within = Some((phi, v.clone(), mult.clone()));
                }
                need_hessian = true;
                if rho > 1.5 && !tr_active {
                    conv.kappa = (conv.kappa * 0.5).max(0.05);
                    conv.augment_scale *= 0.25;
                } else if rho < 0.5 {
                    conv.kappa = (conv.kappa * 2.0).min(1.0);
                    conv.augment_scale = (conv.augment_scale * 4.0).clamp(1e-4, 1.0);
                }
                if rho > 0.75 && tr_active {
                    radius = (radius * 2.0).min(problem.v_max_mps);
                } else if rho < 0.25 {
                    radius = (0.5 * dnorm).max(self.settings.tr_min_mps);
                }
                accepted_merits.push(phi);
                let known = self.known_optima.iter().any(|k| {
                    phi >= k.merit_kj
                        && k.speeds_mps.len() == v.len()
                        && k.speeds_mps
                            .iter()
                            .zip(&v)
                            .all(|(a, b)| (a - b).abs() <= SAME_BASIN_MPS)
                });
                if known {
                    status = SqpStatus::SameBasin;
                    break;
                }
                let w = self.settings.stagnation_window;
                if w > 0 && accepted_merits.len() > w {
                    let before = accepted_merits[accepted_merits.len() - 1 - w];
                    if before - phi <= self.settings.tol_stagnation * phi.abs().max(1.0) {
                        status = SqpStatus::Stagnated;
                        break;
                    }
                }
            } else {
                radius = 0.25 * dnorm;
                if conv != Convexification::FULL {
                    conv = Convexification::FULL;
                    need_hessian = true;
                } else {
                    need_hessian = false;
                }
                if radius < self.settings.tr_min_mps {
                    status = SqpStatus::Stalled;
                    break;
                }
            }
        }
        if status != SqpStatus::Solved && !within(&self.linearize(problem, &v, k_pen)) {
            if let Some((_, bv, bm)) = best_within {
                v = bv;
                mult = bm;
            }
        }
        mult.qp = ws
            .reduced
            .as_ref()
            .and_then(|r| r.last_solution())
            .map(|(x, z)| QpIterate {
                n,
                x: x.to_vec(),
                z: z.to_vec(),
            });
        let profile = SpeedProfile::new(problem.dt_s, v);
        let energy = problem.energy_model().evaluate(&profile);
        self.workspace = Some(ws);
        SqpResult {
            profile,
            energy,
            record,
            iterations,
            qp_iterations,
            kkt_residual: kkt,
            status,
            solve_time: clock.elapsed().saturating_sub(t_start),
            multipliers: mult,
        }
    }
}

/// Whether speeds `trial` violate the problem's linear constraints by no more than
/// `current` do (or by at most 10⁻⁹ of their units).
fn linear_no_worse(problem: &Problem, trial: &[f64], current: &[f64]) -> bool {
    let linear = |v: &[f64]| {
        problem
            .constraint_violation(&SpeedProfile::new(problem.dt_s, v.to_vec()))
            .linear_max()
    };
    linear(trial) <= linear(current).max(1e-9)
}

/// Projects a guess onto the linear constraints (distance, speed and acceleration
/// bounds, `v_0` and `v_N = 0` fixed) in the least-squares sense, by one Clarabel QP.
/// Returns `None` if the QP fails (the constraints are then inconsistent).
pub fn project(problem: &Problem, guess: &SpeedProfile) -> Option<SpeedProfile> {
    let n = problem.n_steps;
    let target = guess.resample(n);
    let nd = n - 1;
    let g = &target.speeds_mps;
    let mut a = Pattern::default();
    let mut b = Vec::new();
    let mut row = 0;
    let dist_slots: Vec<usize> = (0..nd).map(|i| a.add(0, i)).collect();
    // Σ v_i·Δt over interior nodes + ½(v_0 + v_N)Δt = X.
    b.push(problem.distance_m() / problem.dt_s - 0.5 * problem.v0_mps());
    row += 1;
    let mut vals: Vec<(usize, f64)> = dist_slots.iter().map(|&s| (s, 1.0)).collect();
    for i in 0..nd {
        vals.push((a.add(row, i), 1.0));
        b.push(problem.v_max_mps);
        row += 1;
        vals.push((a.add(row, i), -1.0));
        b.push(0.0);
        row += 1;
    }
    let (lo, hi) = problem.step_bounds();
    let v0 = problem.v0_mps();
    for s in 0..n {
        // v_{s+1} − v_s ≤ hi and −(v_{s+1} − v_s) ≤ −lo, with fixed ends moved to b.
        let mut fixed = 0.0;
        let mut row_entries = Vec::new();
        if s >= 1 {
            row_entries.push((s - 1, -1.0));
        } else {
            fixed -= v0;
        }
        if s + 1 < n {
            row_entries.push((s, 1.0));
        }
        for (sign, bound) in [(1.0, hi), (-1.0, -lo)] {
            for &(c, coef) in &row_entries {
                vals.push((a.add(row, c), sign * coef));
            }
            b.push(bound - sign * fixed);
            row += 1;
        }
    }
    let (mut acsc, pos) = a.finalize(row, nd);
    for (slot, val) in vals {
        acsc.nzval[pos[slot]] = val;
    }
    let mut p = Pattern::default();
    let diag: Vec<usize> = (0..nd).map(|i| p.add(i, i)).collect();
    let (mut pcsc, ppos) = p.finalize(nd, nd);
    for &d in &diag {
        pcsc.nzval[ppos[d]] = 1.0;
    }
    let q: Vec<f64> = (0..nd).map(|i| -g[i + 1]).collect();
    let cones = [
        SupportedConeT::ZeroConeT(1),
        SupportedConeT::NonnegativeConeT(row - 1),
    ];
    let mut solver = DefaultSolver::new(&pcsc, &q, &acsc, &b, &cones, qp_settings(100)).ok()?;
    solver.solve();
    if !matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return None;
    }
    let mut speeds = Vec::with_capacity(n + 1);
    speeds.push(v0);
    speeds.extend(
        solver
            .solution
            .x
            .iter()
            .map(|&x| x.clamp(0.0, problem.v_max_mps)),
    );
    speeds.push(0.0);
    // Restore the distance exactly after clamping (scale interior speeds).
    let mut prof = SpeedProfile::new(problem.dt_s, speeds);
    let err = problem.distance_m() - prof.distance_m();
    if err.abs() > 0.0 {
        let interior: f64 = prof.speeds_mps[1..n].iter().sum::<f64>() * problem.dt_s;
        if interior > 0.0 {
            let f = 1.0 + err / interior;
            for x in &mut prof.speeds_mps[1..n] {
                *x *= f;
            }
        }
    }
    Some(prof)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The upper triangle of the QP's KKT pattern `[P + I, Aᵀ; A, −I]`, as Clarabel
    /// assembles it for zero and nonnegative cones (diagonal cone blocks).
    fn kkt_pattern(lay: &Layout) -> CscMatrix<f64> {
        let (m, nc) = (lay.rows, lay.cols);
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); nc + m];
        for (j, col) in cols.iter_mut().enumerate().take(nc) {
            let p = &lay.p_csc;
            col.extend(
                p.rowval[p.colptr[j]..p.colptr[j + 1]]
                    .iter()
                    .filter(|&&i| i < j),
            );
            col.push(j);
        }
        let a = &lay.a_csc;
        for j in 0..nc {
            for &r in &a.rowval[a.colptr[j]..a.colptr[j + 1]] {
                cols[nc + r].push(j);
            }
        }
        for r in 0..m {
            cols[nc + r].push(nc + r);
        }
        let (mut colptr, mut rowval, mut nz) = (vec![0], Vec::new(), Vec::new());
        for (j, col) in cols.iter_mut().enumerate() {
            col.sort_unstable();
            for &i in col.iter() {
                rowval.push(i);
                // Quasi-definite values: +1 on the primal diagonal, −1 on the dual one.
                nz.push(if i != j {
                    0.25
                } else if j < nc {
                    1.0
                } else {
                    -1.0
                });
            }
            colptr.push(rowval.len());
        }
        CscMatrix::new(nc + m, nc + m, colptr, rowval, nz)
    }

    /// The cost of each interior-point iteration is the LDLᵀ factor of the KKT system;
    /// the QP's banded pattern (with its one dense distance row) must keep that factor
    /// linear in N under Clarabel's AMD ordering (measured: 5 685 nonzeros in L for the
    /// 3 298 rows at N = 300, `docs/optimizer.md`, *Re-measured at `6935d36`*).
    #[test]
    fn kkt_factor_has_no_fill_in() {
        for (n, k_pen) in [(60, 0), (300, 0), (300, 6)] {
            let lay = Layout::new(n, k_pen);
            let kkt = kkt_pattern(&lay);
            let f = clarabel::qdldl::QDLDLFactorisation::new(&kkt, None).unwrap();
            let rows = kkt.n;
            assert!(
                f.nnzL() <= 2 * kkt.nnz(),
                "N = {n}, K = {k_pen}: nnz(L) = {} for a KKT matrix of {rows} rows and {} nonzeros",
                f.nnzL(),
                kkt.nnz()
            );
        }
    }

    #[test]
    fn modified_ldl_keeps_pd_matrices_and_fixes_indefinite_ones() {
        // Positive definite: unchanged.
        let (mut d, mut e) = (vec![4.0, 4.0, 4.0], vec![1.0, 1.0]);
        modified_ldl(&mut d, &mut e, 1e-9, 1.0);
        assert!(d
            .iter()
            .zip([4.0, 4.0, 4.0])
            .all(|(a, b)| (a - b).abs() < 1e-12));
        assert!(e.iter().all(|x| (x - 1.0).abs() < 1e-12));
        // Indefinite: the result is positive definite (all leading minors > 0).
        let (mut d, mut e) = (vec![1.0, -3.0, 2.0], vec![2.0, 0.5]);
        modified_ldl(&mut d, &mut e, 1e-9, 1.0);
        let m1 = d[0];
        let m2 = d[0] * d[1] - e[0] * e[0];
        let m3 = d[2] * m2 - e[1] * e[1] * m1;
        assert!(m1 > 0.0 && m2 > 0.0 && m3 > 0.0, "{d:?} {e:?}");
    }
}

#[cfg(test)]
mod gradient_tests {
    use super::*;
    use crate::energy::TransientPenalty;
    use crate::map::Powertrain;
    use crate::problem::Request;
    use crate::Vehicle;

    /// The linearization's gradients (penalised forward branch with its window,
    /// regenerative branch, envelope) match central differences.
    #[test]
    fn linearization_gradients_match_central_differences() {
        let car = Vehicle::load("type1").unwrap();
        for map in ["type2", "loss-leaf"] {
            let pt = Powertrain::load(map, &car.motor).unwrap();
            let mut req = Request::stop_to_stop(120.0, 6.0).with_steps(40);
            req.penalty = TransientPenalty::with_fraction(0.3);
            let p = Problem::new(car.clone(), pt, req).unwrap();
            let n = p.n_steps;
            let k = p.request.penalty.window_steps(p.dt_s);
            // A wiggly profile with rises and falls of torque.
            let mut v: Vec<f64> = (0..=n)
                .map(|i| {
                    let t = i as f64 / n as f64;
                    8.0 * (std::f64::consts::PI * t).sin() + 0.7 * (17.0 * t).sin()
                })
                .collect();
            v[0] = 0.0;
            v[n] = 0.0;
            for x in v.iter_mut() {
                *x = x.max(0.0);
            }
            let sqp = Sqp::new(SqpSettings::default());
            let lin = sqp.linearize(&p, &v, k);
            let h = 1e-6;
            for node in 1..n {
                let mut vp = v.clone();
                vp[node] += h;
                let mut vm = v.clone();
                vm[node] -= h;
                let lp = sqp.linearize(&p, &vp, k);
                let lm = sqp.linearize(&p, &vm, k);
                for step in 0..n {
                    let lo = step.saturating_sub(k);
                    let fd = (lp.fwd[step] - lm.fwd[step]) / (2.0 * h);
                    let an = if (lo..=step + 1).contains(&node) {
                        lin.d_fwd[step][node - lo]
                    } else {
                        0.0
                    };
                    assert!(
                        (fd - an).abs() <= 1e-4 * (1.0 + fd.abs()),
                        "{map} fwd step {step} node {node}: fd {fd} an {an}"
                    );
                    let fd = (lp.reg[step] - lm.reg[step]) / (2.0 * h);
                    let an = match node as isize - step as isize {
                        0 => lin.d_reg[step][0],
                        1 => lin.d_reg[step][1],
                        _ => 0.0,
                    };
                    assert!(
                        (fd - an).abs() <= 1e-4 * (1.0 + fd.abs()),
                        "{map} reg step {step} node {node}: fd {fd} an {an}"
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod workspace_tests {
    use super::*;
    use crate::map::Powertrain;
    use crate::problem::Request;
    use crate::Vehicle;

    /// The QP iterate's column and row groups are the layout's, for any N and penalty
    /// window.
    #[test]
    fn qp_iterate_groups_are_the_layout() {
        for n in [2usize, 3, 17] {
            for k_pen in [0usize, 3] {
                let lay = Layout::new(n, k_pen);
                let (cols, rows) = QpIterate::groups(n);
                assert_eq!(cols.iter().sum::<usize>(), lay.cols);
                assert_eq!(rows.iter().sum::<usize>(), lay.rows);
                assert_eq!(cols[0], lay.nd);
                let starts: Vec<usize> = rows
                    .iter()
                    .scan(0, |at, &size| {
                        let start = *at;
                        *at += size;
                        Some(start)
                    })
                    .collect();
                let want = [
                    0, lay.r_vup, lay.r_vlo, lay.r_aup, lay.r_alo, lay.r_fwd, lay.r_reg, lay.r_env,
                    lay.r_tnn,
                ];
                assert_eq!(starts, want, "N = {n}, window {k_pen}");
            }
        }
    }

    /// The reduced solver's elimination order adds no fill: its factor has exactly the
    /// off-diagonal entries of the reduced matrix, for any N and penalty window.
    #[test]
    fn elimination_order_adds_no_fill() {
        for n in [2usize, 3, 17, 300] {
            for k_pen in [0usize, 2, 5] {
                let lay = Layout::new(n, k_pen);
                let order = lay.elimination_order();
                let mut sorted = order.clone();
                sorted.sort_unstable();
                assert_eq!(sorted, (0..lay.cols).collect::<Vec<_>>());
                let qp = ReducedQp::with_ordering(&lay.p_csc, &lay.a_csc, Some(&order)).unwrap();
                let (reduced, factor) = qp.nonzeros();
                assert_eq!(factor, reduced - (lay.cols + 1), "N = {n}, window {k_pen}");
            }
        }
    }

    /// A shift by k steps drops the first k entries of every group (the distance row
    /// whole), and moves along only onto the old grid whole steps later, to within
    /// [`SHIFT_TOL_STEPS`] of a step and [`RETIME_TOL`] of its length.
    #[test]
    fn qp_iterate_shifts_by_whole_steps_only() {
        let n = 6;
        let (cols, rows) = QpIterate::groups(n);
        // Entry i of group g is 100 g + i.
        let label = |sizes: &[usize]| -> Vec<f64> {
            sizes
                .iter()
                .enumerate()
                .flat_map(|(g, &size)| (0..size).map(move |i| (100 * g + i) as f64))
                .collect()
        };
        let it = QpIterate {
            n,
            x: label(&cols),
            z: label(&rows),
        };
        let moved = it.shifted(2).unwrap();
        assert_eq!(moved.n, 4);
        let (cols4, rows4) = QpIterate::groups(4);
        let want = |sizes: &[usize], whole_first: bool| -> Vec<f64> {
            sizes
                .iter()
                .enumerate()
                .flat_map(|(g, &size)| {
                    let skip = if g == 0 && whole_first { 0 } else { 2 };
                    (0..size).map(move |i| (100 * g + i + skip) as f64)
                })
                .collect()
        };
        assert_eq!(moved.x, want(&cols4, false));
        assert_eq!(moved.z, want(&rows4, true));
        assert_eq!(it.shifted(0).as_ref(), Some(&it));
        assert!(it.shifted(5).is_none(), "a single step is left");
        let mult = Multipliers {
            branch: vec![[1.0, 0.0]; n],
            envelope: vec![[0.0; 4]; n],
            qp: Some(it),
        };
        assert_eq!(mult.shifted(2.0, 0.5, 0.5, 4).qp, Some(moved.clone()));
        // A timer's jitter and steps re-timed by a few per cent: still two steps on.
        assert_eq!(mult.shifted(2.01, 0.5, 0.51, 4).qp, Some(moved.clone()));
        assert_eq!(mult.shifted(1.96, 0.5, 0.49, 4).qp, Some(moved));
        // A fifth of a step off whole steps, steps 20 % longer, or a grid that is not the
        // old one whole steps on: the iterate is dropped.
        assert_eq!(mult.shifted(1.8, 0.5, 0.5, 4).qp, None);
        assert_eq!(mult.shifted(2.0, 0.5, 0.4, 4).qp, None);
        assert_eq!(mult.shifted(2.0, 0.5, 0.5, 5).qp, None);
    }

    /// The projected feasible seed of `p` and a second, different iterate near it.
    fn two_iterates(p: &Problem) -> [Vec<f64>; 2] {
        let n = p.n_steps;
        let a = project(p, &crate::planner::feasible_seed(p))
            .unwrap()
            .speeds_mps;
        let b = a
            .iter()
            .enumerate()
            .map(|(i, v)| if i == 0 || i == n { *v } else { v * 0.97 + 0.2 })
            .collect();
        [a, b]
    }

    /// Clarabel and the reduced-KKT solver reach the same optimal value on the SQP's own
    /// QPs: short and long grids, with and without the transient penalty's window, at
    /// the cold start and at a perturbed iterate.
    #[test]
    fn reduced_qp_matches_clarabel_on_sqp_qps() {
        use crate::energy::TransientPenalty;
        for (map, n, penalty) in [("type2", 40, 0.0), ("type5", 300, 0.0), ("type3", 120, 0.3)] {
            let car = Vehicle::load("type1").unwrap();
            let pt = Powertrain::load(map, &car.motor).unwrap();
            let mut req = Request::stop_to_stop(350.0, 7.0).with_steps(n);
            req.penalty = TransientPenalty::with_fraction(penalty);
            let p = Problem::new(car, pt, req).unwrap();
            let k_pen = penalty_window(&p);
            for v in two_iterates(&p) {
                let mut objective = Vec::new();
                for qp_solver in [QpSolver::Clarabel, QpSolver::Reduced] {
                    let mut sqp = Sqp::new(SqpSettings {
                        qp_solver,
                        ..SqpSettings::default()
                    });
                    let mut ws = sqp.workspace_for(n, k_pen);
                    let lin = sqp.linearize(&p, &v, k_pen);
                    let mult = lin.cold_multipliers();
                    sqp.hessian(&p, &v, &lin, &mult, Convexification::FULL, &mut ws);
                    sqp.fill(&p, &v, &lin, 0.5, &mut ws);
                    let (x, z) = sqp
                        .solve_qp(&mut ws, QpStart::Cold, &mut 0)
                        .expect("QP solves");
                    assert_eq!(z.len(), ws.layout.rows);
                    let lay = &ws.layout;
                    let mut px = vec![0.0; lay.cols];
                    for j in 0..lay.cols {
                        for idx in lay.p_csc.colptr[j]..lay.p_csc.colptr[j + 1] {
                            let i = lay.p_csc.rowval[idx];
                            px[i] += ws.p_nz[idx] * x[j];
                            if i != j {
                                px[j] += ws.p_nz[idx] * x[i];
                            }
                        }
                    }
                    let f: f64 = (0..lay.cols)
                        .map(|j| 0.5 * x[j] * px[j] + ws.q[j] * x[j])
                        .sum();
                    objective.push(f);
                }
                let (c, r) = (objective[0], objective[1]);
                assert!(
                    (c - r).abs() <= 1e-6 * c.abs().max(1.0),
                    "{map}, N = {n}, p = {penalty}: Clarabel {c} vs reduced {r}"
                );
            }
        }
    }

    /// A QP whose data were updated in place gives the same step as a freshly built one.
    #[test]
    fn updated_qp_equals_fresh_qp() {
        let car = Vehicle::load("type1").unwrap();
        let pt = Powertrain::load("type2", &car.motor).unwrap();
        let p = Problem::new(car, pt, Request::stop_to_stop(200.0, 6.0).with_steps(40)).unwrap();
        let sqp = Sqp::new(SqpSettings::default());
        let n = p.n_steps;
        let [a, b] = two_iterates(&p);
        let solve = |ws: &mut Workspace, v: &[f64]| {
            let lin = sqp.linearize(&p, v, 0);
            let mult = lin.cold_multipliers();
            sqp.hessian(&p, v, &lin, &mult, Convexification::FULL, ws);
            sqp.fill(&p, v, &lin, 0.5, ws);
            let x = sqp
                .solve_qp(ws, QpStart::Cold, &mut 0)
                .expect("QP solves")
                .0;
            (x, ws.solver.as_ref().expect("built").solution.obj_val)
        };
        let mut fresh_ws = Sqp::new(SqpSettings::default()).workspace_for(n, 0);
        let fresh = solve(&mut fresh_ws, &b);
        let mut reused = Sqp::new(SqpSettings::default()).workspace_for(n, 0);
        let _ = solve(&mut reused, &a);
        let updated = solve(&mut reused, &b);
        // The same optimal value to the QP's tolerance. The step itself is only as well
        // determined as the model's flattest direction allows (measured: values equal to
        // 1.4e-9 relative while one speed step differed by 2.5e-4 m/s, within a trust
        // radius of 0.5 m/s), so it is compared to 1e-3 m/s: stale data would differ by
        // far more.
        let (fresh, fresh_obj) = fresh;
        let (updated, updated_obj) = updated;
        assert!(
            (fresh_obj - updated_obj).abs() <= 1e-7 * fresh_obj.abs().max(1.0),
            "{fresh_obj} vs {updated_obj}"
        );
        for (x, y) in fresh.iter().zip(&updated).take(n - 1) {
            assert!((x - y).abs() < 1e-3, "{x} vs {y}");
        }
    }

    /// A stopwatch that advances `step` at every reading: one reading per SQP iteration,
    /// so each iteration lasts one step.
    struct Ticks(std::cell::Cell<Duration>, Duration);

    impl Stopwatch for Ticks {
        fn elapsed(&self) -> Duration {
            let t = self.0.get();
            self.0.set(t + self.1);
            t
        }
    }

    /// An iteration starts only if one as long as the last one on the layout still fits:
    /// under 2.5 ticks the second iteration (from tick 2 to 3) would end past the budget,
    /// so one runs; a run after it on the same solver, under 1.5 ticks, knows an iteration
    /// takes a tick and runs none, where a fresh solver runs one.
    #[test]
    fn a_budgeted_run_starts_no_iteration_that_would_end_past_it() {
        let car = Vehicle::load("type1").unwrap();
        let pt = Powertrain::load("type2", &car.motor).unwrap();
        let p = Problem::new(car, pt, Request::stop_to_stop(200.0, 6.0).with_steps(40)).unwrap();
        let start = StartPoint {
            profile: project(&p, &p.accelerate_cruise_brake().unwrap()).unwrap(),
            multipliers: None,
        };
        let tick = Duration::from_millis(10);
        let budgeted = |ticks: f64| {
            Sqp::new(SqpSettings {
                time_budget: Some(tick.mul_f64(ticks)),
                ..SqpSettings::default()
            })
        };
        let clock = || Ticks(std::cell::Cell::new(Duration::ZERO), tick);
        let mut sqp = budgeted(2.5);
        let first = sqp.solve(&p, &start, &clock());
        assert_eq!(first.status, SqpStatus::TimeBudget);
        assert_eq!(first.iterations, 1);
        sqp.settings.time_budget = Some(tick.mul_f64(1.5));
        assert_eq!(sqp.iteration_estimate(&p), Some(tick));
        let second = sqp.solve(&p, &start, &clock());
        assert_eq!(
            (second.status, second.iterations),
            (SqpStatus::TimeBudget, 0)
        );
        let fresh = budgeted(1.5).solve(&p, &start, &clock());
        assert_eq!((fresh.status, fresh.iterations), (SqpStatus::TimeBudget, 1));
        // Without a budget the estimate is not kept.
        let mut free = Sqp::new(SqpSettings::default());
        let _ = free.solve(&p, &start, &clock());
        assert_eq!(free.iteration_estimate(&p), None);
    }
}
