//! The planner: global initializers (coarse DPs over speed × distance, a fine DP over
//! speed with the distance relaxed by a multiplier, fine DPs over speed × distance bins
//! at that multiplier, and pulse-and-glide profiles) + SQP polish of eq. 12 for a cold
//! start, and the warm-start entry point for receding-horizon re-planning.

use crate::dp::{self, DpSettings};
use crate::problem::{Grid, Problem};

/// DP grids of the cold start's seeds, relative to the problem: (stage length s, speed
/// step m/s, distance step m, largest number of distance nodes). Measured on the paper's
/// cases: which grid seeds the best basin varies from case to case (e.g. 2100 m on map
/// type 5 wants 1 s stages and a coarse speed grid, 350 m on type 1 a fine speed grid).
pub const SEED_GRIDS: [(f64, f64, f64, usize); 4] = [
    (1.0, 0.5, 3.5, 1000),
    (1.0, 0.2, 1.75, 400),
    (2.0, 0.3, 0.875, 1000),
    (2.0, 0.2, 3.5, 600),
];

/// The DP settings of one seed grid for a problem.
fn seed_settings(problem: &Problem, grid: (f64, f64, f64, usize)) -> DpSettings {
    let (stage_s, dv, dx, max_nodes) = grid;
    DpSettings {
        stages: ((problem.duration_s() / stage_s).round() as usize)
            .clamp(10, problem.n_steps.max(10)),
        speed_step_mps: dv,
        distance_nodes: ((problem.distance_m() / dx).round() as usize).clamp(100, max_nodes),
    }
}

/// Bin counts of the cold start's binned DPs at the relaxed multiplier
/// ([`dp::solve_binned`]: Δb = X/50 and X/100). The relaxed DP's optimum jumps over the
/// distance on long trips (from standing still, or from a short path, to 2210–2800 m on
/// 2100 m), and its two bracketing paths polished into basins 0.3–2.1 % above the best
/// known in 9 of the peer sweep's 120 problems. Polished, the binned paths closed all of
/// them but one (vehicle 1 / map type 5 / 700 m at 7 m/s, N = 300: 0.64 → 0.28 % above),
/// lowering none of the other plans by more than 0.1 % and raising none. Neither bin
/// count alone did: on the eight misses, X/50 left 700 m on map type 5 at 0.66 % above
/// and X/100 two 2100 m problems at 0.10 and 0.17 %. In the study (Δt = 0.5 s) they
/// lowered eight plans by 0.15–0.71 % (2100 m at N = 420–600, 700 m at N = 200) and
/// raised none. The two DPs and polishes cost 20 % more time on the sweep. Problems
/// over [`dp::BINNED_MAX_STATES`] (long trips on fine grids) go without them.
pub const BINNED_BINS: [usize; 2] = [50, 100];

/// The advisor's default Δt, s, on which the study's cells and the advisor's plans are
/// solved: the yardstick of [`fine_grid`].
pub const ADVISOR_STEP_S: f64 = 0.5;

/// Whether `problem`'s grid is much finer than the advisor's: at least 1.5 times as many
/// steps as a grid of [`ADVISOR_STEP_S`] over its duration (rounded), and that grid at
/// least 10 steps. On such a grid an unbudgeted cold start polishes the per-step DP's path
/// alone of the direct DP candidates, and none where there is no per-step DP (fewer than
/// three steps per coarse DP stage: trips under about 44 s) (*Which direct polishes run*
/// in `docs/optimizer.md`).
pub fn fine_grid(problem: &Problem) -> bool {
    let m = (problem.duration_s() / ADVISOR_STEP_S).round() as usize;
    m >= 10 && 2 * problem.n_steps >= 3 * m
}

/// Pulse counts of the cold start's pulse-and-glide seeds ([`Problem::pulse_and_glide`]).
pub const PULSE_COUNTS: [usize; 10] = [1, 2, 3, 4, 5, 6, 8, 10, 12, 16];

/// Acceleration levels of the soft pulse-and-glide seeds, as fractions of the hardest
/// launch the limits allow ([`Problem::pulse_and_glide`]); the hard seeds use 1. On maps
/// whose efficiency peaks at moderate torque the optimum launches softer than the limits:
/// vehicle 1 / map type 3 / 350 m, N = 300, IPOPT's 405.06 kWs launches at about
/// 3 m/s² against the 4.6 m/s² of a hard seed.
pub const SOFT_PULSE_ACCELS: [f64; 2] = [0.65, 0.4];

/// Pulse windows of the cold start's pulse-and-glide seeds that end on one long glide:
/// their pulses are spread over this fraction of the trip ([`Problem::pulse_and_glide`]
/// spreads them over all of it). On long trips the optimum cruises on short pulses and
/// then coasts a long way to the stop: vehicle 1 / map type 2 / 2100 m at 10 m/s
/// (N = 300) coasts the last 90 of its 210 s, from 13 m/s, and polished from the
/// best pulse-and-glide seed spread over the whole trip a budgeted plan stayed 9.5 %
/// above the whole cold plan, in the basin of two large pulses.
pub const PULSE_WINDOWS: [f64; 2] = [0.5, 0.7];

/// Pulse counts of the seeds of [`PULSE_WINDOWS`], each at the hardest launch and at the
/// first of [`SOFT_PULSE_ACCELS`].
pub const WINDOWED_PULSE_COUNTS: [usize; 5] = [2, 3, 4, 8, 12];

/// Speed step of a budgeted cold start's first relaxed DP ([`dp::solve_relaxed_until`]),
/// m/s: a backward pass costs about `(0.3 / 0.1)² = 9` times less than at
/// [`dp::RELAXED_SPEED_STEP_MPS`], on which the DP runs next only if the first one's time
/// times that ratio fits in the time left.
pub const BUDGET_RELAXED_SPEED_STEP_MPS: f64 = 0.3;

/// The relaxed DP ([`dp::solve_relaxed`]) of a cold start. Without a budget, at
/// [`dp::RELAXED_SPEED_STEP_MPS`]. Under one, each pass only while time is left
/// ([`dp::solve_relaxed_until`]): first on the coarser [`BUDGET_RELAXED_SPEED_STEP_MPS`],
/// then, if the time it took times the ratio of the two grids' work fits in the time
/// left, on the fine step, whose result replaces the coarse one's if its search ran to
/// the end; cut otherwise.
///
/// Uninterrupted on the fine step, the DP took 39–55 ms of a 50 ms budget at 2100 m,
/// Δt = 0.5 s (N = 420–600). With this and the other DPs stopping at the deadline
/// (`solve --qp-solver reduced --time-budget-ms B`, vehicles 1 and 2 × the seven maps ×
/// 350, 700 and 2100 m, the binaries before and after run in turn on each problem):
/// under 50 ms at Δt = 0.5 s the plans took 50–53 ms (median 50) against 50–119 ms
/// (median 55), under 30 ms at N = 300 30–34 ms (median 30) against 30–54 ms (median
/// 33); their energy above the unbudgeted plan was as before (median 0.01 % and 0.07 %
/// against 0.01 % and 0.08 %, 18 and 20 of the 42 problems above 0.1 % in both, worst
/// 11.7 % and 10.4 % against 11.6 % and 10.1 %: at 2100 m on maps type 2–4 neither
/// budget leaves the first candidate's basin).
fn relaxed_in_time(
    problem: &Problem,
    deadline: Deadline,
    cut: &mut bool,
    clock: &dyn Stopwatch,
) -> Option<dp::RelaxedSolution> {
    if deadline.skips(clock, cut) {
        return None;
    }
    if deadline.0.is_none() {
        return dp::solve_relaxed(problem, dp::RELAXED_SPEED_STEP_MPS);
    }
    // One reading of the clock per pass, and one between the two DPs.
    let stopped = std::cell::Cell::new(false);
    let stop = &mut || {
        let passed = deadline.passed(clock);
        stopped.set(passed);
        passed
    };
    let t0 = clock.elapsed();
    let coarse = dp::solve_relaxed_until(problem, BUDGET_RELAXED_SPEED_STEP_MPS, stop);
    let fine = (!stopped.get())
        .then(|| {
            let now = clock.elapsed();
            let ratio = (BUDGET_RELAXED_SPEED_STEP_MPS / dp::RELAXED_SPEED_STEP_MPS).powi(2);
            let predicted = now.saturating_sub(t0).mul_f64(ratio);
            (predicted <= deadline.left_at(now))
                .then(|| dp::solve_relaxed_until(problem, dp::RELAXED_SPEED_STEP_MPS, stop))
        })
        .flatten()
        .flatten()
        .filter(|r| r.complete);
    // Cut unless the fine DP ran to its end.
    *cut |= fine.is_none();
    fine.or(coarse)
}

/// The first candidate of a cold start under a budget (and the last without one): the better
/// of the accelerate–cruise–brake profile and the pulse-and-glide profiles on the
/// problem's grid, unpolished, each within every constraint: first the 20 whose pulses
/// fall within [`PULSE_WINDOWS`] of the trip and end on a long glide, then the 30 spread
/// over all of it. The pulse-and-glide peak speeds are searched (regula falsi) only
/// until they cover the distance to [`RAW_SEED_DISTANCE_TOL`], then moved onto it exactly
/// ([`Problem::shifted_onto_distance`]); they are tried for a [`RAW_SHARE_DIVISOR`]th of
/// the time left (`cut` set when it runs out first), and at least until one profile is
/// in.
///
/// Both bounds are for the polishes after it. Bisected to the same tolerance and tried
/// until the deadline, the 30 whole-trip seeds took 20–28 ms of a 30 ms budget at
/// N = 300 (vehicle 1 / map loss-leaf / 350 m at 7 m/s), and the plan came out 3.75 %
/// above the whole plan, where 5 SQP iterations (6 ms) after them reach it. Measured over
/// both vehicles × the 7 maps at 350 m, N = 300, and 3 maps at 2100 m, Δt = 0.5 s
/// (N = 600), against the whole cold plan (one run each, reduced QP solver): under 30 ms,
/// the 350 m plans were 0.00–9.43 % above it before (median 0.65 %) and 0.00–0.41 % after
/// (median 0.06 %); under 50 ms, 0.00–1.73 % and 0.00–0.41 %.
///
/// At 2100 m the whole-trip seeds alone left budgeted plans in the basin of a few large
/// pulses, 8–12 % above the whole plan on maps type 2–4. With the windowed seeds first
/// (and the raw candidate's polish given half the time left instead of a quarter), over
/// vehicles 1 and 2 × the 7 maps × 350, 700 and 2100 m (two runs of each, the binaries
/// before and after in turn, against the whole plan after): under 50 ms at Δt = 0.5 s, 13
/// of the 42 plans are more than 0.1 % above it against 19, 7 more than 1 % against 13,
/// the worst 2.3 % against 11.7 %; under 30 ms at N = 300, 16 against 18, 8 against 10,
/// the worst 5.9 % against 9.9 %. Polished last in an unbudgeted cold start they lowered
/// 9 of the peer sweep's 120 plans by 0.13–2.1 % (Clarabel), each below the best any
/// solver had found, and raised none.
fn raw_candidate(
    problem: &Problem,
    deadline: Deadline,
    cut: &mut bool,
    clock: &dyn Stopwatch,
) -> Option<(SpeedProfile, Start)> {
    // A quarter of the time left, so that the polishes after it get the rest.
    let share = Deadline(
        deadline
            .left(clock)
            .map(|left| clock.elapsed() + left / RAW_SHARE_DIVISOR),
    );
    let model = problem.energy_model();
    let feasible = |p: &SpeedProfile| problem.constraint_violation(p).is_feasible(FEASIBLE_TOL);
    let mut raw: Option<(f64, SpeedProfile, Start)> = problem
        .accelerate_cruise_brake()
        .filter(feasible)
        .map(|p| (model.evaluate(&p).total_j, p, Start::Fallback));
    let tol_m = RAW_SEED_DISTANCE_TOL * problem.distance_m();
    // The seeds that end on a long glide first: on long trips they are the better start
    // and the whole-trip ones after them may not fit in the time.
    let windowed = PULSE_WINDOWS.iter().flat_map(|&w| {
        WINDOWED_PULSE_COUNTS
            .iter()
            .flat_map(move |&k| [1.0, SOFT_PULSE_ACCELS[0]].map(|f| (k, f, w)))
    });
    let whole = PULSE_COUNTS.iter().flat_map(|&k| {
        std::iter::once(1.0)
            .chain(SOFT_PULSE_ACCELS)
            .map(move |f| (k, f, 1.0))
    });
    for (k, f, w) in windowed.chain(whole) {
        if raw.is_some() && share.passed(clock) {
            *cut = true;
            break;
        }
        let Some(p) = problem
            .pulse_and_glide_within(k, f, w, tol_m)
            .and_then(|p| problem.shifted_onto_distance(&p))
            .filter(feasible)
        else {
            continue;
        };
        let e = model.evaluate(&p).total_j;
        if raw.as_ref().is_none_or(|(best, _, _)| e < *best) {
            raw = Some((e, p, Start::PulseGlide));
        }
    }
    raw.map(|(_, p, start)| (p, start))
}

/// The unpolished candidates of a budgeted cold start ([`raw_candidate`]) are tried for
/// at most the time left divided by this (once one is in).
const RAW_SHARE_DIVISOR: u32 = 4;

/// A budgeted cold start polishes its raw candidate with the time left divided by this
/// (*Seeds that end on a long glide* in `docs/optimizer.md`: half, where a quarter left
/// the long-trip polishes short of their basin's optimum).
const RAW_POLISH_DIVISOR: u32 = 2;

/// A budgeted cold start polishes each path of the relaxed DP with the time left divided
/// by this.
const RELAXED_POLISH_DIVISOR: u32 = 4;

/// Relative distance error to which a cold start searches the peak speed of its unpolished
/// pulse-and-glide candidate before moving it onto the distance
/// ([`Problem::shifted_onto_distance`]).
const RAW_SEED_DISTANCE_TOL: f64 = 1e-6;

/// SQP iterations spent on each seed before the best is polished fully.
pub const SCREEN_ITERATIONS: usize = 15;

/// `problem` on `n` steps of the same trip (`None` if that grid cannot carry it).
fn on_steps(problem: &Problem, n: usize) -> Option<Problem> {
    let mut req = problem.request.clone();
    req.grid = Grid::Steps(n);
    Problem::new(problem.vehicle.clone(), problem.powertrain.clone(), req).ok()
}

/// Steps of the coarse grid on which the seeds are polished: Δt about 1.5 s, at least 60.
fn coarse_steps(problem: &Problem) -> usize {
    ((problem.duration_s() / 1.5).round() as usize)
        .max(60)
        .min(problem.n_steps)
}
use crate::profile::SpeedProfile;
use crate::sqp::{
    self, KinkWeight, KnownOptimum, Multipliers, NoClock, Sqp, SqpResult, SqpSettings, SqpStatus,
    StartPoint, Stopwatch,
};
use std::time::Duration;

/// The end of a cold plan's time budget on the injected stopwatch, if it has one.
#[derive(Debug, Clone, Copy)]
struct Deadline(Option<Duration>);

impl Deadline {
    /// Time left: `None` without a budget, `Some(ZERO)` once it has run out.
    fn left(self, clock: &dyn Stopwatch) -> Option<Duration> {
        self.0.map(|_| self.left_at(clock.elapsed()))
    }

    /// Time left at the reading `now` (zero without a budget).
    fn left_at(self, now: Duration) -> Duration {
        self.0.map_or(Duration::ZERO, |at| at.saturating_sub(now))
    }

    /// Whether the budget has run out.
    fn passed(self, clock: &dyn Stopwatch) -> bool {
        self.left(clock) == Some(Duration::ZERO)
    }

    /// [`Deadline::passed`], also setting `cut` when it has (a step is left out).
    fn skips(self, clock: &dyn Stopwatch, cut: &mut bool) -> bool {
        let passed = self.passed(clock);
        *cut |= passed;
        passed
    }
}

/// Constraint violation up to which a candidate counts as feasible when the cold start
/// picks the best (the advisor accepts a plan to the same tolerance).
pub const FEASIBLE_TOL: f64 = 1e-6;

/// Violation of the linear constraints (m/s, m, m/s²) within which a guess is polished as
/// it is, without the projection QP.
const LINEAR_TOL: f64 = 1e-9;

/// Whether candidate `a` is better than `b` for `problem`: within every constraint to
/// [`FEASIBLE_TOL`] beats outside; then the lower energy, or for two infeasible ones the
/// smaller violation. (An SQP stopped at its iteration limit can return an iterate that
/// is short of the distance and so cheaper than every feasible candidate.)
fn better(problem: &Problem, a: &SqpResult, b: &SqpResult) -> bool {
    let va = problem.constraint_violation(&a.profile).max();
    let vb = problem.constraint_violation(&b.profile).max();
    match (va <= FEASIBLE_TOL, vb <= FEASIBLE_TOL) {
        (true, false) => true,
        (false, true) => false,
        (true, true) => a.energy.total_j < b.energy.total_j,
        (false, false) => va < vb,
    }
}

/// How a plan was initialized.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// A DP path (over speed × distance, or over speed with the distance relaxed by a
    /// multiplier), resampled and projected.
    Dp,
    /// A pulse-and-glide profile ([`Problem::pulse_and_glide`]), projected.
    PulseGlide,
    /// A given guess (warm start).
    Warm,
    /// A feasible profile that needs no seed ([`feasible_seed`]: the request's
    /// accelerate–cruise–brake profile, or the fastest profile blended with the slowest):
    /// used when no seed gives a plan, and unpolished as a budgeted cold start's first
    /// candidate.
    Fallback,
}

/// A plan: the SQP result and how it was started.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The SQP result (profile, energies, iterations, status, multipliers).
    pub result: SqpResult,
    /// How it was initialized.
    pub start: Start,
}

/// Cold and warm planning with a reusable SQP workspace.
#[derive(Debug)]
pub struct Planner {
    sqp: Sqp,
    /// The value table of the seed DPs, reused from plan to plan.
    dp: dp::DpWorkspace,
}

impl Default for Planner {
    fn default() -> Self {
        Self::new(SqpSettings::default())
    }
}

/// A feasible seed when the DP cannot provide one: the request's accelerate–cruise–brake
/// profile ([`Problem::accelerate_cruise_brake`], within every limit by construction),
/// or, should that not check out, the fastest profile blended with the slowest so that it
/// covers the distance. (The blend alone is not enough: the motor envelope is not convex,
/// and on steep descents the blend of two profiles within it asked up to 9 % more
/// regenerative power than the motor gives.)
pub fn feasible_seed(problem: &Problem) -> SpeedProfile {
    if let Some(p) = problem.accelerate_cruise_brake() {
        return p;
    }
    let (fast, _) = problem.fastest_profile(problem.n_steps, problem.dt_s);
    let slow = problem.slowest_profile(problem.n_steps, problem.dt_s);
    let (df, ds) = (fast.distance_m(), slow.distance_m());
    let a = if df > ds {
        ((problem.distance_m() - ds) / (df - ds)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let speeds = fast
        .speeds_mps
        .iter()
        .zip(&slow.speeds_mps)
        .map(|(f, s)| a * f + (1.0 - a) * s)
        .collect();
    SpeedProfile::new(problem.dt_s, speeds)
}

/// The guess a warm start begins from: `previous` from `shift_s` seconds on, on the
/// problem's grid, starting at the problem's `v_0` and ending at rest. When the grid is
/// the old one whole steps on up to a re-timing ([`sqp::whole_step_shift`]: the
/// advisor's re-plan on a real clock, its steps not quite Δt or its timer a few
/// milliseconds late) node `k` takes the old node `k + m`, so that the guess is the
/// plan's tail, whose QP iterate moves along with it ([`Multipliers::shifted`]);
/// otherwise the old profile is sampled at the new nodes' times. (On an exactly aligned
/// grid both are the same.)
///
/// Sampling a pulse-and-glide plan a fraction of a step off its nodes smears each pulse
/// over the steps that straddle its ends: `tests/warm_start.rs` re-plans 2 ms late on
/// steps of 0.498 s took 2–13 SQP iterations from the sampled guess and 1–2 from the
/// tail.
pub fn shifted_guess(problem: &Problem, previous: &SpeedProfile, shift_s: f64) -> SpeedProfile {
    let n = problem.n_steps;
    let old = &previous.speeds_mps;
    let whole = old.len().checked_sub(1).and_then(|old_n| {
        sqp::whole_step_shift(
            shift_s / previous.dt_s,
            old_n,
            previous.dt_s,
            problem.dt_s,
            n,
        )
    });
    let mut speeds: Vec<f64> = match whole {
        Some(m) => old[m..].to_vec(),
        None => (0..=n)
            .map(|k| previous.speed_at(shift_s + k as f64 * problem.dt_s))
            .collect(),
    };
    speeds[0] = problem.v0_mps();
    speeds[n] = 0.0;
    SpeedProfile::new(problem.dt_s, speeds)
}

/// A held plan: `previous` from `shift_s` seconds on ([`shifted_guess`]), made to
/// satisfy every constraint of `problem` to `tol` without running the SQP — moved onto
/// the distance by [`Problem::shifted_onto_distance`] (O(N)), or if that does not check
/// out by the least-squares projection onto the linear constraints (one QP). `None`
/// when neither is within every constraint (the motor envelope included): the caller
/// then re-plans.
///
/// By Bellman's principle the tail of an optimal plan is optimal for the problem that
/// starts where the plan says the vehicle is now; the advisor holds only when the
/// vehicle is that close to it.
pub fn held(
    problem: &Problem,
    previous: &SpeedProfile,
    shift_s: f64,
    tol: f64,
) -> Option<SpeedProfile> {
    let guess = shifted_guess(problem, previous, shift_s);
    let ok = |p: &SpeedProfile| problem.constraint_violation(p).is_feasible(tol);
    if let Some(p) = problem.shifted_onto_distance(&guess).filter(|p| ok(p)) {
        return Some(p);
    }
    sqp::project(problem, &guess).filter(|p| ok(p))
}

impl Planner {
    /// A planner with the given SQP settings.
    pub fn new(settings: SqpSettings) -> Self {
        Self {
            sqp: Sqp::new(settings),
            dp: dp::DpWorkspace::default(),
        }
    }

    /// The SQP settings (mutable, e.g. to change the time budget).
    pub fn settings_mut(&mut self) -> &mut SqpSettings {
        &mut self.sqp.settings
    }

    /// Cold start: coarse DPs and pulse-and-glide profiles (hard and soft launches) → each
    /// screened by the SQP on a coarse grid → the best of each of the three families
    /// polished on the problem's grid, with the DP path, a pulse-and-glide seed, (on long
    /// steps, [`DpSettings::glide_resolving`]) a per-step DP on a fine speed grid, and the
    /// two paths of the DP with the distance relaxed by a multiplier
    /// ([`dp::solve_relaxed`]) and the paths of the binned DPs at its multiplier
    /// ([`dp::solve_binned`], [`BINNED_BINS`]) polished there directly, and last the best
    /// unpolished profile on the problem's grid (as a budgeted start's first); the best is kept.
    /// On a grid much finer than the advisor's ([`fine_grid`]) the per-step DP's path, if
    /// there is one, is the only direct DP candidate.
    pub fn plan(&mut self, problem: &Problem) -> Plan {
        self.plan_with_clock(problem, &NoClock)
    }

    /// [`Planner::plan`] with an injected stopwatch (for solve times and budgets).
    ///
    /// With a time budget ([`SqpSettings::time_budget`]) the budget is the whole cold
    /// plan's, not each SQP run's: every seed DP, screen and polish starts only while
    /// time is left and its SQP gets what is left. The better of the
    /// accelerate–cruise–brake profile and the pulse-and-glide profiles on the problem's
    /// grid, unpolished, is the first candidate, so that a plan exists however short the
    /// budget; it and then the two paths of the relaxed DP ([`dp::solve_relaxed`]) are
    /// polished next, each with a quarter of the time left. The DPs stop at the deadline
    /// too (the relaxed DP between its passes, the DPs over speed × distance between
    /// stages: [`dp::solve_relaxed_until`], [`dp::solve_with_until`]; under a budget the
    /// relaxed DP runs first on [`BUDGET_RELAXED_SPEED_STEP_MPS`]). The binned DPs
    /// ([`dp::solve_binned`]), 8–550 ms each at N = 100–300, are left out under a budget. A
    /// plan cut short this way has status
    /// [`SqpStatus::TimeBudget`], whatever the status of the candidate it kept.
    ///
    /// The problem is strongly multimodal on realistic maps (pulse-and-glide optima whose
    /// number and place of pulses are combinatorial), and which DP grid seeds the best
    /// basin varies from case to case; so the planner screens one seed per grid of
    /// [`SEED_GRIDS`] and one per pulse count of [`PULSE_COUNTS`] and launch (hard, and
    /// each of [`SOFT_PULSE_ACCELS`]), and keeps the best.
    pub fn plan_with_clock(&mut self, problem: &Problem, clock: &dyn Stopwatch) -> Plan {
        let t_start = clock.elapsed();
        let budget = self.sqp.settings.time_budget;
        // On a stopwatch that does not advance (replay, simulation) a budget could never
        // run out, and the plan is the one without it. (Taken as a deadline that never
        // passes, it was not: a budgeted cold start leaves out the binned DPs and polishes
        // in another order, so the replay's first plans were not the node's whole plans.)
        let deadline = Deadline(budget.filter(|_| clock.advances()).map(|b| t_start + b));
        let mut cut = false;
        let mut plan = self.plan_multiseed(problem, deadline, &mut cut, clock);
        // With a transient penalty, also continue from the optimum without it: the DP
        // seeds know nothing of the penalty, while the unpenalized optimum is an upper
        // bound `E(v*₀; p)` that a local search from it can only improve.
        if problem.request.penalty.is_active() {
            let mut req = problem.request.clone();
            req.penalty.fraction = 0.0;
            if let Ok(free) = Problem::new(problem.vehicle.clone(), problem.powertrain.clone(), req)
            {
                let base = self.plan_multiseed(&free, deadline, &mut cut, clock);
                let mut iterations = plan.result.iterations + base.result.iterations;
                let mut qp_iterations = plan.result.qp_iterations + base.result.qp_iterations;
                if let Some(cont) = self.polish_until(
                    problem,
                    &base.result.profile,
                    Start::Dp,
                    deadline,
                    &mut cut,
                    clock,
                ) {
                    iterations += cont.result.iterations;
                    qp_iterations += cont.result.qp_iterations;
                    if better(problem, &cont.result, &plan.result) {
                        plan = cont;
                    }
                }
                plan.result.iterations = iterations;
                plan.result.qp_iterations = qp_iterations;
            }
        }
        self.sqp.settings.time_budget = budget;
        if cut {
            plan.result.status = SqpStatus::TimeBudget;
        }
        plan.result.solve_time = clock.elapsed().saturating_sub(t_start);
        plan
    }

    /// [`Planner::polish_with_clock`] with what is left of `deadline` as the SQP's time
    /// budget; `None` (and `cut` set) when nothing is left. `cut` is also set when the
    /// budget stopped the SQP.
    fn polish_until(
        &mut self,
        problem: &Problem,
        guess: &SpeedProfile,
        start: Start,
        deadline: Deadline,
        cut: &mut bool,
        clock: &dyn Stopwatch,
    ) -> Option<Plan> {
        self.polish_warm_until(problem, guess, None, start, deadline, cut, clock)
    }

    /// Polishes `guess` with what is left of `deadline` divided by `div` as the SQP's
    /// time budget; `None` when nothing is left (or there is no deadline).
    fn polish_share(
        &mut self,
        problem: &Problem,
        guess: &SpeedProfile,
        start: Start,
        deadline: Deadline,
        clock: &dyn Stopwatch,
        div: u32,
    ) -> Option<Plan> {
        // Not started when not even one iteration as long as the last one here would fit.
        let estimate = self.sqp.iteration_estimate(problem).unwrap_or_default();
        let share = deadline
            .left(clock)
            .map(|left| left / div)
            .filter(|s| !s.is_zero() && *s > estimate)?;
        // A guess beyond the distance (a relaxed DP's path over it) scaled onto it in
        // O(N) where that keeps it within the linear constraints: its projection, a QP,
        // took 2–7 ms of a 50 ms budget at N = 420. (Scaling every speed by c ≤ 1 scales
        // the distance and every acceleration by c, and keeps a start and end at rest.)
        let linear_ok =
            |p: &SpeedProfile| problem.constraint_violation(p).linear_max() <= LINEAR_TOL;
        let scale = problem.distance_m() / guess.distance_m();
        let moved = (guess.speeds_mps.len() == problem.n_steps + 1
            && scale > 0.0
            && scale <= 1.0
            && !linear_ok(guess))
        .then(|| {
            SpeedProfile::new(
                guess.dt_s,
                guess.speeds_mps.iter().map(|v| v * scale).collect(),
            )
        })
        .filter(linear_ok);
        self.sqp.settings.time_budget = Some(share);
        Some(self.polish_with_clock(problem, moved.as_ref().unwrap_or(guess), None, start, clock))
    }

    /// [`Planner::polish_until`] with multipliers.
    #[allow(clippy::too_many_arguments)]
    fn polish_warm_until(
        &mut self,
        problem: &Problem,
        guess: &SpeedProfile,
        multipliers: Option<Multipliers>,
        start: Start,
        deadline: Deadline,
        cut: &mut bool,
        clock: &dyn Stopwatch,
    ) -> Option<Plan> {
        let left = deadline.left(clock);
        if left == Some(Duration::ZERO) {
            *cut = true;
            return None;
        }
        if left.is_some() {
            self.sqp.settings.time_budget = left;
        }
        let plan = self.polish_with_clock(problem, guess, multipliers, start, clock);
        if plan.result.status == SqpStatus::TimeBudget {
            *cut = true;
        }
        Some(plan)
    }

    fn plan_multiseed(
        &mut self,
        problem: &Problem,
        deadline: Deadline,
        cut: &mut bool,
        clock: &dyn Stopwatch,
    ) -> Plan {
        let t_start = clock.elapsed();
        let coarse_n = coarse_steps(problem);
        let coarse = (coarse_n < problem.n_steps)
            .then(|| on_steps(problem, coarse_n))
            .flatten();
        let stage_problem = coarse.as_ref().unwrap_or(problem);
        let same_grid = coarse.is_none();
        let mut screen = Planner::new(SqpSettings {
            max_iter: SCREEN_ITERATIONS,
            ..self.sqp.settings.clone()
        });
        // SQP and interior-point iterations of every run.
        let mut iterations = (0, 0);
        let mut best: Option<Plan> = None;
        // The optima of the polishes on the problem's grid so far: a later polish that
        // reaches one of them stops there ([`SqpStatus::SameBasin`]).
        let mut known: Vec<KnownOptimum> = Vec::new();
        let keep =
            |p: &Problem, best: &mut Option<Plan>, plan: Plan, iterations: &mut (usize, usize)| {
                iterations.0 += plan.result.iterations;
                iterations.1 += plan.result.qp_iterations;
                if best
                    .as_ref()
                    .is_none_or(|b| better(p, &plan.result, &b.result))
                {
                    *best = Some(plan);
                }
            };
        // Under a budget, first the best unpolished profile ([`raw_candidate`]), as it is
        // (an SQP run with no time: the start point, evaluated), so that the plan never
        // comes out empty; then that profile polished, with half the time left:
        // the seed DPs and screens take most of a second at N = 300 before the first
        // full-grid polish, and without this a budget below that kept the unpolished
        // profile.
        let model = problem.energy_model();
        let raw = deadline
            .0
            .and_then(|_| raw_candidate(problem, deadline, cut, clock));
        if let Some((seed, start)) = raw {
            self.sqp.settings.time_budget = Some(Duration::ZERO);
            let plan = self.polish_with_clock(problem, &seed, None, start, clock);
            keep(problem, &mut best, plan, &mut iterations);
            if let Some(plan) =
                self.polish_share(problem, &seed, start, deadline, clock, RAW_POLISH_DIVISOR)
            {
                keep(problem, &mut best, plan, &mut iterations);
            }
        }
        // The two paths of the DP with the distance relaxed by a multiplier
        // ([`dp::solve_relaxed`]; below, with the other direct candidates): under a
        // budget they come next, each polished with a quarter of the time left, as they
        // take milliseconds to find and often seed the best basin.
        // Without a budget, on a grid much finer than the advisor's ([`fine_grid`]), the
        // direct DP candidates below but the per-step DP are left out, and so is this DP.
        let per_step_only = deadline.0.is_none() && fine_grid(problem);
        let relaxed = (!per_step_only)
            .then(|| relaxed_in_time(problem, deadline, cut, clock))
            .flatten();
        let relaxed_paths = relaxed
            .iter()
            .flat_map(|r| std::iter::once(&r.over).chain(&r.under));
        if deadline.0.is_some() {
            for sol in relaxed_paths.clone() {
                let Some(plan) = self.polish_share(
                    problem,
                    &sol.profile,
                    Start::Dp,
                    deadline,
                    clock,
                    RELAXED_POLISH_DIVISOR,
                ) else {
                    *cut = true;
                    break;
                };
                keep(problem, &mut best, plan, &mut iterations);
            }
        }
        // Three families of seeds, each screened with a short SQP on the stage grid: the
        // DPs of SEED_GRIDS, the pulse-and-glide profiles of PULSE_COUNTS at the hardest
        // launch, and the same at the softer launches of SOFT_PULSE_ACCELS. The best
        // screened seed of each family is polished fully on the problem's grid. (One
        // ranking across both let the pulse-and-glide seeds, which screen well, push out
        // the DP seed that would have won after the full polish; the soft seeds, ranked
        // with the hard ones, pushed out hard winners in 4 of the 120 problems of the
        // peer sweep, by 0.21–0.49 %, so they are a family of their own.)
        let dp_seeds = SEED_GRIDS
            .iter()
            .filter(|_| !deadline.skips(clock, cut))
            .filter_map(|&g| {
                dp::solve_with_until(
                    stage_problem,
                    &seed_settings(stage_problem, g),
                    &mut self.dp,
                    &mut || deadline.passed(clock),
                )
            })
            .map(|sol| sol.profile)
            .collect::<Vec<_>>();
        let pulse_seeds = |accels: &[f64]| {
            PULSE_COUNTS
                .iter()
                .flat_map(|&k| accels.iter().map(move |&f| (k, f)))
                .filter_map(|(k, f)| stage_problem.pulse_and_glide(k, f))
                .collect::<Vec<_>>()
        };
        // The pulse-and-glide families are built only when their turn comes in time.
        let families = [
            (Some(dp_seeds), &[] as &[f64], Start::Dp),
            (None, &[1.0], Start::PulseGlide),
            (None, &SOFT_PULSE_ACCELS, Start::PulseGlide),
        ];
        for (seeds, accels, start) in families {
            if deadline.skips(clock, cut) {
                break;
            }
            let family = seeds.unwrap_or_else(|| pulse_seeds(accels));
            let mut winner: Option<Plan> = None;
            for seed in &family {
                let Some(plan) =
                    screen.polish_until(stage_problem, seed, start, deadline, cut, clock)
                else {
                    break;
                };
                keep(stage_problem, &mut winner, plan, &mut iterations);
            }
            if let Some(cand) = winner {
                let mult = same_grid.then(|| cand.result.multipliers.clone());
                self.sqp.known_optima.clone_from(&known);
                let full = self.polish_warm_until(
                    problem,
                    &cand.result.profile,
                    mult,
                    start,
                    deadline,
                    cut,
                    clock,
                );
                if let Some(full) = full {
                    self.note_known(problem, &full, &mut known);
                    keep(problem, &mut best, full, &mut iterations);
                }
            }
        }
        // More candidates straight on the problem's grid. The coarse DP path resampled
        // to it: the screened seeds are polished on a coarser grid first, and resampling
        // their first step can leave the start a step late (a separate local optimum the
        // full polish cannot leave: vehicle 1 / map type 2, 350 m, N = 100 ended 0.8 %
        // above the optimum that IPOPT and this candidate find).
        //
        // This path is polished without the Hessian's augmentation, which every other
        // candidate has as configured (it was polished with it too, and the per-step
        // DP's path now takes that pass: below). From a raw DP path, a staircase
        // far above the optimum (vehicle 1 / map type 2 / 350 m, N = 300: 510.8 kWs
        // against 313.9), the augmentation's terms at the path's many kinks keep the
        // model pessimistic (actual decrease 1.0–1.4 × the predicted for 20 iterations,
        // steps 0.05–0.3 m/s inside a 1 m/s trust region), and the two polishes end in
        // different basins. On the 120 problems of the peer sweep, the unaugmented one
        // ended lower in 5 (by 0.40–1.62 %) and higher in 2 (0.14 %, 0.70 %).
        //
        // Where the problem's grid is at least three times finer than the coarse DP's
        // stages (N = 300 in the sweep, long trips at the advisor's 0.5 s), the augmented
        // pass starts instead from a DP with one stage per step
        // ([`DpSettings::per_step`]): on the 60 sweep problems at N = 300 it ended lower
        // than every other candidate in 7 (by 0.37–1.59 %, vehicle 2 / map type 5 at 700
        // and 2100 m among them), and the coarse path's augmented pass it replaces was
        // never needed there. At N = 100 (1.4–2.3 steps per coarse stage) it was not
        // better and lost 0.7 % on vehicle 1 / map type 5 / 210 m, so there the coarse
        // path kept both passes (until the measurement below: its augmented passes are
        // no longer needed where there is no per-step DP either).
        //
        // Which of these polishes run is measured (*Which direct polishes run* in
        // `docs/optimizer.md`): every polish of the cold start logged on the peer sweep's
        // 120 problems (both QP solvers) and the 56 plans at Δt = 0.5 s, the ones left
        // out below were never needed — without them the best of the others was as low,
        // to 10⁻⁵ relative, in every one of the 296 plans. So on a grid much finer than
        // the advisor's ([`fine_grid`]: N = 300 at 210–700 m and N = 100 at 210 m in the
        // sweep) only the per-step DP's path is polished, where there is one (not on
        // 210 m at N = 100, which then has no direct candidate); elsewhere the coarse path is polished without
        // the augmentation only, the glide-resolving path and the relaxed DP's paths and
        // the finer binned DP's with one kink weight each (below).
        let mut dp_in_time = |p: &Problem, settings: &DpSettings| {
            (!deadline.skips(clock, cut))
                .then(|| {
                    let stop = &mut || deadline.passed(clock);
                    dp::solve_with_until(p, settings, &mut self.dp, stop)
                })
                .flatten()
        };
        let coarse_sol = (!per_step_only)
            .then(|| dp_in_time(problem, &DpSettings::coarse(problem)))
            .flatten();
        let augment = self.sqp.settings.hessian_augment;
        let per_step_sol = (augment && 3 * DpSettings::coarse(problem).stages <= problem.n_steps)
            .then(|| dp_in_time(problem, &DpSettings::per_step(problem)))
            .flatten();
        let glide_sol = DpSettings::glide_resolving(problem)
            .filter(|_| !per_step_only)
            .and_then(|s| dp_in_time(problem, &s));
        // At the relaxed DP's multiplier, the DPs over speed × distance in coarse bins
        // ([`dp::solve_binned`], [`BINNED_BINS`]), whose paths end within a bin of the
        // distance the relaxation jumps over (left out under a budget: 8–550 ms each).
        // Each bin count's search starts at the slack at which the one before found its
        // path ([`dp::solve_binned_from`]: the same path, without the rounds that fail).
        let binned: Vec<(usize, dp::DpSolution)> = match (&relaxed, deadline.0) {
            (Some(r), None) => {
                let lambda = r.multiplier_j_per_m;
                let mut doublings = 0;
                BINNED_BINS
                    .iter()
                    .filter_map(|&bins| {
                        let step = dp::RELAXED_SPEED_STEP_MPS;
                        let b = dp::solve_binned_from(problem, step, bins, lambda, doublings)?;
                        doublings = b.doublings;
                        Some((bins, b.solution))
                    })
                    .collect()
            }
            _ => Vec::new(),
        };
        // (DP path, Hessian augmentation, kink weight, polished on a fresh QP workspace,
        // second polish of the path before)
        use KinkWeight::{AllSteps, OwnStep};
        let mut polishes = Vec::with_capacity(8 + binned.len());
        if let Some(sol) = per_step_sol.as_ref() {
            polishes.push((sol, true, AllSteps, false, false));
            polishes.push((sol, true, OwnStep, true, true));
        }
        if let Some(sol) = coarse_sol.as_ref() {
            polishes.push((sol, false, AllSteps, false, false));
        }
        // And a per-step DP on a speed grid fine enough for a glide, where the steps are
        // long ([`DpSettings::glide_resolving`]: the peer sweep's misses at N = 100),
        // polished with the Hessian's augmentation as configured.
        if let Some(sol) = glide_sol.as_ref() {
            polishes.push((sol, augment, AllSteps, false, false));
        }
        // And the two paths that bracket the distance in the DP with the distance
        // relaxed by a multiplier ([`dp::solve_relaxed`]: one stage per step, Δv =
        // 0.1 m/s, 12–13 backward passes in 20–60 ms at N = 300). On the 120 problems of
        // the peer sweep they ended lower than every other candidate in 14 (by 0.16–
        // 2.69 %: 2100 m at N = 300 on maps type 1, 2, 3 and 5, and 700 m and 2100 m at
        // N = 100) and higher in none. (Without the per-step DP above, no sweep plan moved
        // by more than 0.04 %, in 6.6 % less time; but five of the study's plans at
        // Δt = 0.5 s, N = 200–420, rose by 0.01–0.68 %, so it stays. With the binned
        // DPs too, again no sweep plan moved, in 10.3 % less time, and three study plans
        // rose by 0.06–0.68 % in no less time.)
        // And the binned DPs' paths (see BINNED_BINS).
        //
        // The relaxed and binned paths are polished each on a fresh QP workspace. A
        // reused workspace's QP steps agree with a fresh one's only to the QP tolerance
        // (see `sqp::workspace_tests`), and from these paths that was enough to end in
        // another basin: vehicle 1 / map type 5 / 700 m at 7 m/s, N = 300, ended at
        // 178.62 kWs after the polishes before it and at 177.37 on a fresh workspace
        // (the peers' best: 178.12). On the 120 problems of the peer sweep this lowered
        // that plan and raised one by 0.10 % (vehicle 1 / type 3 / 2100 m, N = 300), in
        // the same time; fresh workspaces for all the direct candidates raised three
        // more by 0.12–0.13 %. In the study (Δt = 0.5 s) it moved five plans on map type
        // 5 by more than 0.01 %: three lower (0.19 %, 0.08 %, 0.05 %), two higher
        // (0.38 % at 700 m, N = 200; 0.07 %); fresh workspaces for the binned paths only
        // raised two (0.15 %, 0.27 %) and lowered two. Which basin a polish ends in is a
        // matter of the QP's rounding here, and the choice is measured, not derived.
        //
        // With the augmentation, the relaxed paths and the finer binned DP's (X/100) are
        // polished with the own-step kink weight only, the coarser binned DP's with both
        // (see below).
        let one_kink = if augment { OwnStep } else { AllSteps };
        if deadline.0.is_none() {
            polishes.extend(relaxed_paths.map(|sol| (sol, augment, one_kink, true, false)));
            for (bins, sol) in &binned {
                if *bins == BINNED_BINS[0] {
                    polishes.push((sol, augment, AllSteps, true, false));
                    if augment {
                        polishes.push((sol, true, OwnStep, true, true));
                    }
                } else {
                    polishes.push((sol, augment, one_kink, true, false));
                }
            }
        }
        // A polish on a fresh workspace depends on nothing but its start and settings, so
        // a path equal to one already polished that way would end where it ended: the
        // relaxed and binned DPs often return the same path (on the peer sweep's 120
        // problems, skipping the repeats saved 2 199 of 89 470 SQP iterations, 2.5 %,
        // and changed no plan).
        //
        // The per-step and the coarser binned DP's paths are polished a second time, on a
        // fresh workspace, with the kink term weighted by each step's own curvature
        // ([`KinkWeight::OwnStep`]) instead of also by the largest of all steps (every
        // path polished with the augmentation was, until the measurement above). The
        // weight shapes the QP where both branches of eq. 10 are active, and the two
        // polishes of one path end in different local optima often enough to matter: on
        // the 120 problems of the peer sweep this lowered 5 plans by 0.01–0.48 % with
        // Clarabel, each below every solver's best before (vehicle 2 / map type 5 /
        // 700 m at 7 m/s, N = 300: 263.27 → 262.01 kWs), and 11 by 0.001–0.72 % with the
        // reduced solver (116 → 119 within 0.1 % of the best before), raising none (a
        // fresh workspace leaves the others' runs as they were), for 25 % more SQP
        // iterations. In the study (Δt = 0.5 s) it lowered seven cells by 0.01–0.88 %;
        // the three with a transient penalty rose by 0.07–0.09 %, through the
        // continuation from the (now lower) unpenalized optimum in `plan_with_clock`.
        // Weighting every polish this way instead left 2 of the 120 problems above
        // 0.1 % with Clarabel.
        //
        // The second polish is skipped when the first of the same path stopped as
        // [`SqpStatus::Outclassed`] (projected to end more than 1 % above the best plan so
        // far): on the peer sweep's 120 problems no such second polish had been needed —
        // every plan came out the same without them (119 to the last digit with Clarabel,
        // the 120th 1.5·10⁻⁸ lower; 120 with the reduced solver; 56 at the advisor's
        // Δt = 0.5 s), for 3.2 % fewer SQP iterations (Clarabel 99 462 → 96 276).
        let mut polished_fresh: Vec<(&[f64], bool, KinkWeight)> = Vec::new();
        // Whether the polish just before stopped as outclassed.
        let mut twin_outclassed = false;
        for (sol, pass, kink_weight, fresh, second) in polishes {
            if std::mem::take(&mut twin_outclassed) && second {
                continue;
            }
            if fresh {
                let start = (sol.profile.speeds_mps.as_slice(), pass, kink_weight);
                if polished_fresh.contains(&start) {
                    continue;
                }
                polished_fresh.push(start);
            }
            let mut own;
            let planner = if fresh {
                own = Planner::new(SqpSettings {
                    hessian_augment: pass,
                    kink_weight,
                    ..self.sqp.settings.clone()
                });
                &mut own
            } else {
                self.sqp.settings.hessian_augment = pass;
                &mut *self
            };
            planner.sqp.known_optima.clone_from(&known);
            if let Some(direct) =
                planner.polish_until(problem, &sol.profile, Start::Dp, deadline, cut, clock)
            {
                planner.note_known(problem, &direct, &mut known);
                twin_outclassed = direct.result.status == SqpStatus::Outclassed;
                keep(problem, &mut best, direct, &mut iterations);
            }
        }
        self.sqp.settings.hessian_augment = augment;
        // And the pulse-and-glide seed of least energy on the problem's grid, where its
        // pulses and glides are exact rather than resampled.
        let in_time = !deadline.skips(clock, cut);
        let pg = PULSE_COUNTS
            .iter()
            .filter(|_| in_time)
            .filter_map(|&k| problem.pulse_and_glide(k, 1.0))
            .map(|p| (model.evaluate(&p).total_j, p))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, seed)) = pg {
            self.sqp.known_optima.clone_from(&known);
            if let Some(direct) =
                self.polish_until(problem, &seed, Start::PulseGlide, deadline, cut, clock)
            {
                keep(problem, &mut best, direct, &mut iterations);
            }
        }
        // Without a budget, last, the budgeted start's first candidate
        // ([`raw_candidate`]), polished on a fresh workspace (so that every other run is
        // as it was): the best of the soft and hard launches on the problem's own grid,
        // where the pulse-and-glide families above are screened on the coarse grid and the
        // direct seed before is the best hard launch. On the FTP-75 replay's leg of
        // 447.7 m at 8.45 m/s (vehicle 1 / map type 2, Δt = 0.5 s) it polished to
        // 398.58 kWs in 4 SQP iterations; every other candidate ended at 401.32 or above.
        if deadline.0.is_none() {
            if let Some((seed, start)) = raw_candidate(problem, deadline, cut, clock) {
                let mut own = Planner::new(self.sqp.settings.clone());
                own.sqp.known_optima.clone_from(&known);
                if let Some(plan) = own.polish_until(problem, &seed, start, deadline, cut, clock) {
                    keep(problem, &mut best, plan, &mut iterations);
                }
            }
        }
        self.sqp.known_optima.clear();
        let mut plan = match best {
            Some(b) => b,
            None => {
                let plan = self.polish_with_clock(
                    problem,
                    &feasible_seed(problem),
                    None,
                    Start::Fallback,
                    clock,
                );
                iterations.0 += plan.result.iterations;
                iterations.1 += plan.result.qp_iterations;
                plan
            }
        };
        (plan.result.iterations, plan.result.qp_iterations) = iterations;
        plan.result.solve_time = clock.elapsed().saturating_sub(t_start);
        plan
    }

    /// Adds `plan` to `known` if its run ended at an optimum (not cut short by the time
    /// budget, a failed QP, or a known optimum).
    fn note_known(&self, problem: &Problem, plan: &Plan, known: &mut Vec<KnownOptimum>) {
        use SqpStatus::*;
        if matches!(
            plan.result.status,
            Solved | Stalled | Stagnated | MaxIterations
        ) {
            known.push(
                self.sqp
                    .known_optimum(problem, &plan.result.profile.speeds_mps),
            );
        }
    }

    /// Polishes any guess (resampled to the problem's grid and projected) with the SQP.
    pub fn polish(&mut self, problem: &Problem, guess: &SpeedProfile) -> Plan {
        self.polish_with_clock(problem, guess, None, Start::Warm, &NoClock)
    }

    /// Warm start from a previous plan shifted by `shift_s` seconds: its profile from
    /// `t = shift_s` on ([`shifted_guess`]), moved onto the new distance by
    /// [`Problem::shifted_onto_distance`] when it is off it (or else projected), with its
    /// multipliers.
    pub fn replan(
        &mut self,
        problem: &Problem,
        previous: &SqpResult,
        shift_s: f64,
        clock: &dyn Stopwatch,
    ) -> Plan {
        let old = &previous.profile;
        let n = problem.n_steps;
        let dt = problem.dt_s;
        let guess = shifted_guess(problem, old, shift_s);
        // The shifted plan is usually off the new distance by centimetres only: moving
        // its free nodes onto it (O(N)) spares the projection QP that would otherwise
        // precede the SQP.
        let report = problem.constraint_violation(&guess);
        let guess = if report.linear_max() <= LINEAR_TOL {
            guess
        } else {
            problem
                .shifted_onto_distance(&guess)
                .filter(|g| {
                    let r = problem.constraint_violation(g);
                    r.linear_max() <= LINEAR_TOL && r.envelope <= report.envelope
                })
                .unwrap_or(guess)
        };
        let mult = previous
            .multipliers
            .shifted(shift_s / old.dt_s, old.dt_s, dt, n);
        self.polish_with_clock(problem, &guess, Some(mult), Start::Warm, clock)
    }

    fn polish_with_clock(
        &mut self,
        problem: &Problem,
        guess: &SpeedProfile,
        multipliers: Option<Multipliers>,
        start: Start,
        clock: &dyn Stopwatch,
    ) -> Plan {
        // A guess already on the grid and within the linear constraints is used as it is
        // (so a polish can only improve it); anything else is projected first, on the
        // polish's time budget (a projection at N = 420 takes 2–7 ms).
        let t0 = clock.elapsed();
        let on_grid = guess.speeds_mps.len() == problem.n_steps + 1
            && (guess.dt_s - problem.dt_s).abs() <= 1e-12 * problem.dt_s;
        let linear_ok = on_grid && problem.constraint_violation(guess).linear_max() <= LINEAR_TOL;
        let projected = if linear_ok {
            guess.clone()
        } else {
            sqp::project(problem, guess)
                .or_else(|| sqp::project(problem, &feasible_seed(problem)))
                .unwrap_or_else(|| feasible_seed(problem))
        };
        let budget = self.sqp.settings.time_budget;
        self.sqp.settings.time_budget =
            budget.map(|b| b.saturating_sub(clock.elapsed().saturating_sub(t0)));
        let result = self.sqp.solve(
            problem,
            &StartPoint {
                profile: projected,
                multipliers,
            },
            clock,
        );
        self.sqp.settings.time_budget = budget;
        Plan { result, start }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Powertrain;
    use crate::problem::Request;
    use crate::Vehicle;

    fn trip(distance_m: f64, avg_speed_mps: f64, n: usize) -> Problem {
        let car = Vehicle::load("type1").unwrap();
        let pt = Powertrain::load("type2", &car.motor).unwrap();
        let req = Request::stop_to_stop(distance_m, avg_speed_mps).with_steps(n);
        Problem::new(car, pt, req).unwrap()
    }

    /// A grid is fine where it has at least 1.5 times as many steps as the advisor's:
    /// 350 m at 7 m/s lasts 50 s, 100 steps of 0.5 s.
    #[test]
    fn a_fine_grid_has_half_again_the_advisors_steps() {
        assert!(fine_grid(&trip(350.0, 7.0, 300)));
        assert!(fine_grid(&trip(350.0, 7.0, 150)));
        assert!(!fine_grid(&trip(350.0, 7.0, 149)));
        assert!(!fine_grid(&trip(350.0, 7.0, 100)));
        // 210 m lasts 30 s: 60 steps of 0.5 s against 100 of 0.3 s.
        assert!(fine_grid(&trip(210.0, 7.0, 100)));
        // 2100 m at 7 m/s on 300 steps of 1 s: coarser than 0.5 s already.
        assert!(!fine_grid(&trip(2100.0, 7.0, 300)));
        // A trip of under 5 s has no grid of 10 steps of 0.5 s (8 m at 2 m/s: 4 s).
        assert!(!fine_grid(&trip(8.0, 2.0, 100)));
    }
}
