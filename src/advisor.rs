//! The receding-horizon advisor: a pure state machine fed messages and a clock.
//!
//! The node, the rosbag replay and the simulator all drive this one type. It never reads
//! a clock (time comes in as `now_s` and through an injected [`Stopwatch`]), never does
//! I/O, never panics on input, and never returns a non-finite number.
//!
//! # Segments
//! A [`StopTarget`] with a new stop id starts a segment: the arrival time is
//! `now + X / v_avg` (or the target's own arrival time when it gives one). Later targets
//! with the same id refine the remaining distance; once the segment has ended (arrived or
//! passed), targets repeating its id are ignored. On each [`VehicleState`] (at most once
//! per `replan_period_s`) the advisor re-plans from the current speed, the remaining
//! distance `X_r = X_target − (odometer − odometer at the target)` and the remaining time
//! `T_r = arrival − now`, warm-starting from the previous plan shifted by the elapsed time.
//!
//! **Re-plans are aligned to the planning grid.** The default re-plan period equals Δt,
//! so when vehicle states arrive regularly the new grid is the old one shifted by one
//! step and the warm start is exactly the tail of the previous plan: by Bellman's
//! principle it is still optimal and the SQP confirms it in one QP. Measured on a 350 m,
//! 7 m/s drive (vehicle type 1, map type 2, 10 Hz states, perfect following): re-planning
//! every 0.2 s on a 0.5 s grid re-optimized the plan's slow first step each time and kept
//! postponing the start — 370 kJ used against the first plan's 318 kJ — while re-planning
//! every 0.5 s used 1 SQP iteration per re-plan and tracked the first plan.
//!
//! **Event-triggered re-planning.** A due re-plan keeps the last solved plan while the
//! vehicle is on it (speed and distance to go within `hold_speed_tol_mps` and
//! `hold_distance_tol_m` of the plan's prediction for now, at most `max_hold_s` after
//! the solve): its tail, moved onto the new request and validated like any plan, is
//! published again without running the SQP (`Advice::held`). See
//! `Advisor::held_plan` for why this loses nothing and the measured effect.
//!
//! # Validation and fallbacks
//! Every plan is validated (finite, within every constraint to 1e-6, at rest at the stop)
//! before it leaves. If the solver fails, overruns or returns an invalid plan, the advice
//! is the previous plan shifted (if it is still valid for the new request, or can be
//! repaired onto every constraint by [`Problem::feasible_near`]), else the request's
//! accelerate–cruise–brake profile ([`Problem::accelerate_cruise_brake`], within every
//! limit by construction), and its status says so.
//!
//! **Warm starts within the envelope.** When the vehicle lags behind a plan that
//! accelerates at the motor's limit, the previous plan shifted to the new start asks
//! the first steps for more than the motor gives (within `a_max`, beyond the torque or
//! power limit), and the warm SQP (small trust region, few iterations) used to end
//! outside the envelope. Such a warm start is repaired onto every constraint first
//! ([`Problem::feasible_near`]), so the warm SQP starts feasible; since the repaired
//! plan is no longer the tail of an optimal one, when the shifted plan was more than
//! 0.1 % outside the envelope the request's accelerate–cruise–brake profile is polished
//! too and the better valid plan kept.
//!
//! # Statuses
//! See [`AdviceStatus`]: every abnormal input gets its own status and a one-line detail
//! for the log.
//!
//! # No jitter
//! The advised speed shown to the driver has a dead band: it changes only when the plan's
//! speed one second ahead moves by more than `dead_band_mps` (default 0.3 m/s ≈ 1 km/h)
//! from the speed currently shown. Small input noise therefore leaves it unchanged. Below
//! 0.1 m/s it shows 0: at the end of a leg a plan that arrives early creeps the last
//! metres at a few cm/s, which moved the shown speed by steps of 0.03 m/s.

use crate::cycle::DriveCycle;
use crate::energy::TransientPenalty;
use crate::map::Powertrain;
use crate::planner::{feasible_seed, Planner};
use crate::problem::{Grid, Problem, ProblemError, Request};
use crate::profile::SpeedProfile;
use crate::sqp::{Multipliers, QpSolver, SqpResult, SqpSettings, SqpStatus, Stopwatch};
use crate::typical::TypicalProfile;
use crate::vehicle::Vehicle;
use std::time::Duration;

/// The upcoming stop (mirrors `speed_advisor_msgs/StopTarget`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopTarget {
    /// Message time stamp, s.
    pub stamp_s: f64,
    /// Stop identifier; a new one starts a segment.
    pub stop_id: u32,
    /// Distance from the vehicle to the stop, m.
    pub distance_m: f64,
    /// Target average speed for the segment, m/s (≤ 0: use `arrival_time_s`).
    pub avg_speed_mps: f64,
    /// Target arrival time, s on the same clock as `stamp_s` (≤ 0 or NaN: use the speed).
    pub arrival_time_s: f64,
    /// Speed limit, m/s (≤ 0 or NaN: the configured default).
    pub speed_limit_mps: f64,
}

/// The vehicle's state (mirrors `speed_advisor_msgs/VehicleState`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Message time stamp, s.
    pub stamp_s: f64,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Acceleration, m/s².
    pub accel_mps2: f64,
    /// Odometer, m.
    pub odometer_m: f64,
}

/// Advisor settings.
#[derive(Debug, Clone, PartialEq)]
pub struct AdvisorConfig {
    /// Planning step Δt, s.
    pub dt_s: f64,
    /// Shortest time between two re-plans, s.
    pub replan_period_s: f64,
    /// Vehicle state older than this makes the advice stale, s.
    pub stale_after_s: f64,
    /// Speed limit when the target gives none, m/s.
    pub default_speed_limit_mps: f64,
    /// Transient penalty of the plans.
    pub penalty: TransientPenalty,
    /// SQP iteration limit of a warm re-plan.
    pub warm_max_iterations: usize,
    /// Wall-time budget of one plan (checked with the injected stopwatch); for a new
    /// segment's cold plan, of the whole multi-seed plan. A plan cut by it is published
    /// as `CONVERGING`.
    pub time_budget: Option<Duration>,
    /// Wall-time budget of one warm re-plan (the smaller of this and `time_budget`
    /// applies). A re-plan cut by it publishes its best valid iterate as `CONVERGING`,
    /// and the next re-plan continues from there.
    pub warm_time_budget: Option<Duration>,
    /// Wall-time budget of a new segment's first plan (the smaller of this and
    /// `time_budget` applies), so that advice follows a new stop at once. A first plan
    /// cut by it is published as `CONVERGING`; the next vehicle state, due or not, then
    /// makes the whole cold plan (under `time_budget` only) for the first plan's request,
    /// and the advisor re-plans from that plan as from any other. Under a stopwatch that
    /// never runs out ([`crate::sqp::NoClock`]: replay, simulation) the first plan is the
    /// whole cold plan and this changes nothing.
    pub first_plan_budget: Option<Duration>,
    /// Dead band of the advised speed, m/s.
    pub dead_band_mps: f64,
    /// Event-triggered re-planning: a due re-plan keeps the last solved plan (its tail,
    /// moved onto the new request; no SQP) while the vehicle's speed is within this
    /// of the plan's speed now, m/s. 0: solve at every re-plan.
    ///
    /// Default 0.2 m/s (below the advised speed's dead band), with 2 m and 5 s. Measured
    /// on the FTP-75 closed loop (vehicle type 1, map type 2, driver seeds 1–4): 80–81 %
    /// of the re-plans held, simulation wall time 33.6 → 15.8 s (median), driven energy
    /// 17 060 → 17 028 kWs (mean; the seeds alone spread it by ±80 kWs).
    pub hold_speed_tol_mps: f64,
    /// … and its distance to go within this of the plan's, m.
    pub hold_distance_tol_m: f64,
    /// Longest time a solved plan is kept this way before the SQP runs again, s.
    pub max_hold_s: f64,
    /// Within this distance and below 0.5 m/s the vehicle has arrived, m.
    pub arrival_tolerance_m: f64,
    /// Beyond this distance past the stop the stop counts as passed, m.
    pub passed_tolerance_m: f64,
    /// An arrival up to this much later than the target is not reported as unreachable
    /// (the optimal plan brakes at the limit at the end, so tracking errors of a few
    /// centimetres make the exact target infeasible), s.
    pub arrival_slack_s: f64,
    /// The solver of the SQP's QPs: [`QpSolver::Reduced`] by default, because a re-plan
    /// must fit its period and the reduced solver is the faster one (2.5× on the peer
    /// sweep's cold plans) and the only one whose re-plan starts its first QP from the
    /// plan before (README, *The optimizer*). The command line's `solve`, `study` and
    /// `bench-solve` keep Clarabel, the reference solver of the README's tables.
    pub qp_solver: QpSolver,
}

impl Default for AdvisorConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.5,
            replan_period_s: 0.5,
            stale_after_s: 1.0,
            default_speed_limit_mps: 20.0,
            penalty: TransientPenalty::default(),
            warm_max_iterations: 20,
            time_budget: None,
            warm_time_budget: None,
            first_plan_budget: None,
            dead_band_mps: 0.3,
            hold_speed_tol_mps: 0.2,
            hold_distance_tol_m: 2.0,
            max_hold_s: 5.0,
            arrival_tolerance_m: 2.0,
            passed_tolerance_m: 5.0,
            arrival_slack_s: 1.0,
            qp_solver: QpSolver::Reduced,
        }
    }
}

/// Invalid advisor settings.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AdvisorError {
    /// A setting is non-finite or out of range.
    #[error("advisor setting `{field}` = {value} is invalid: {reason}")]
    InvalidSetting {
        /// The setting.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
}

/// What the advice is, or why there is none.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum AdviceStatus {
    /// An optimal plan (the SQP converged).
    Optimal,
    /// A valid plan from an SQP that stopped early (iteration or time budget).
    Converging,
    /// The solver failed or overran: the previous plan, shifted.
    FallbackPrevious,
    /// The solver failed and no previous plan fits: an accelerate–cruise–brake profile.
    FallbackDefault,
    /// The target time cannot be met: the plan arrives as early as the limits allow.
    Unreachable,
    /// No stop target yet (or the segment ended).
    NoTarget,
    /// No vehicle state for longer than `stale_after_s`.
    Stale,
    /// An input had a non-finite or out-of-range field; it was ignored.
    InvalidInput,
    /// The vehicle is past the stop; the segment ended.
    StopPassed,
    /// Time went backwards (e.g. a looping bag); the segment was reset.
    TimeWentBackwards,
    /// The vehicle is at rest at the stop; the segment ended.
    Arrived,
}

impl AdviceStatus {
    /// Text for messages and logs.
    pub fn as_str(&self) -> &'static str {
        match self {
            AdviceStatus::Optimal => "OPTIMAL",
            AdviceStatus::Converging => "CONVERGING",
            AdviceStatus::FallbackPrevious => "FALLBACK_PREVIOUS",
            AdviceStatus::FallbackDefault => "FALLBACK_DEFAULT",
            AdviceStatus::Unreachable => "UNREACHABLE",
            AdviceStatus::NoTarget => "NO_TARGET",
            AdviceStatus::Stale => "STALE",
            AdviceStatus::InvalidInput => "INVALID_INPUT",
            AdviceStatus::StopPassed => "STOP_PASSED",
            AdviceStatus::TimeWentBackwards => "TIME_WENT_BACKWARDS",
            AdviceStatus::Arrived => "ARRIVED",
        }
    }

    /// True when the advice carries a plan the driver may follow.
    pub fn has_plan(&self) -> bool {
        matches!(
            self,
            AdviceStatus::Optimal
                | AdviceStatus::Converging
                | AdviceStatus::FallbackPrevious
                | AdviceStatus::FallbackDefault
                | AdviceStatus::Unreachable
        )
    }
}

/// One output of the advisor.
#[derive(Debug, Clone, PartialEq)]
pub struct Advice {
    /// Time of the advice (the `now_s` it was computed at), s.
    pub stamp_s: f64,
    /// The segment's stop id (0 without a segment).
    pub stop_id: u32,
    /// Status.
    pub status: AdviceStatus,
    /// One line for the log.
    pub detail: String,
    /// Step of the setpoints, s.
    pub dt_s: f64,
    /// Speed setpoints from now to the stop, m/s (empty without a plan).
    pub speeds_mps: Vec<f64>,
    /// Distance to go at each setpoint, m.
    pub distances_to_go_m: Vec<f64>,
    /// The advised speed now (dead-banded), m/s.
    pub advised_speed_mps: f64,
    /// Predicted battery energy from now to the stop, J.
    pub predicted_energy_j: f64,
    /// Battery energy used so far in the segment, J.
    pub used_energy_j: f64,
    /// The typical profile's energy for the whole segment, J.
    pub typical_energy_j: f64,
    /// SQP iterations of this plan.
    pub iterations: usize,
    /// Solve time of this plan (by the injected stopwatch).
    pub solve_time: Duration,
    /// The plan is the last solved plan's tail, kept because the vehicle is on it (see
    /// [`AdvisorConfig::hold_speed_tol_mps`]); no SQP ran.
    pub held: bool,
}

impl Advice {
    /// Expected saving of the whole segment against the typical profile, %.
    pub fn saving_pct(&self) -> f64 {
        if self.typical_energy_j > 0.0 {
            100.0 * (1.0 - (self.used_energy_j + self.predicted_energy_j) / self.typical_energy_j)
        } else {
            0.0
        }
    }
}

#[derive(Debug, Clone)]
struct Segment {
    stop_id: u32,
    arrival_s: f64,
    /// Distance to the stop at the last target, and the odometer then.
    target_distance_m: f64,
    target_odometer_m: Option<f64>,
    speed_limit_mps: f64,
    typical_energy_j: f64,
    used_energy_j: f64,
    /// Previous solved plan and when it was made.
    last: Option<(SqpResult, f64)>,
    /// The previous solved plan was `OPTIMAL`, for this speed limit: it may be held.
    holdable: Option<f64>,
    last_plan_s: f64,
    /// The request of a first plan cut by `first_plan_budget`, and when it was made: the
    /// next vehicle state makes its whole cold plan.
    refine: Option<(Problem, f64)>,
}

/// The advisor.
#[derive(Debug)]
pub struct Advisor {
    vehicle: Vehicle,
    powertrain: Powertrain,
    config: AdvisorConfig,
    planner: Planner,
    cycle: DriveCycle,
    segment: Option<Segment>,
    last_state: Option<(VehicleState, f64)>,
    last_stamp_s: f64,
    shown_speed_mps: f64,
    stale_reported: bool,
    /// The stop id of the segment that ended last (arrived or passed): targets repeating
    /// it are not a new segment.
    ended_stop_id: Option<u32>,
}

fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    reason: &'static str,
) -> Result<(), AdvisorError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(AdvisorError::InvalidSetting {
            field,
            value,
            reason,
        })
    }
}

/// Braking from `v0` to rest at the constant deceleration `decel` on steps of `dt`
/// (the last step shorter in speed, not in time); at rest already, one step at rest.
fn braking_profile(v0: f64, decel: f64, dt: f64) -> SpeedProfile {
    let d = decel * dt;
    let mut speeds = vec![v0];
    while let Some(&v) = speeds.last() {
        if v <= 0.0 || speeds.len() > 100_000 {
            break;
        }
        speeds.push((v - d).max(0.0));
    }
    if speeds.len() < 2 {
        speeds.push(0.0);
    }
    SpeedProfile::new(dt, speeds)
}

/// A plan's speed below which the advised speed shows 0, m/s.
const CREEP_MPS: f64 = 0.1;

/// Largest constraint violation of a plan the advisor publishes (m/s, m, m/s² or a
/// fraction of an envelope limit).
const VALID_TOL: f64 = crate::planner::FEASIBLE_TOL;

/// Envelope violation (fraction of the limit) of a shifted previous plan above which
/// the accelerate–cruise–brake profile is polished too ([`polish_repaired`]). Measured
/// on the FTP-75 closed loop (vehicle type 1, map type 2): of 247 repaired warm starts,
/// 211 were below 1 % (power-limited pulses shifted by a few centimetres), and there the
/// second start never gave the better plan; of the 36 above 1 % (the lagged start of a
/// leg) it did 4 times.
const SECOND_START_VIOLATION: f64 = 1e-3;

/// The warm start for a previous plan that, shifted onto the new problem (and projected
/// onto its linear constraints, as the planner does), leaves the motor envelope: the
/// same guess repaired onto every constraint ([`Problem::feasible_near`]), on the new
/// grid, with the previous multipliers shifted alike, and the shifted plan's envelope
/// violation. `None` when the shifted plan is within every constraint already (the
/// planner's own warm start is used), or when it cannot be repaired.
///
/// This happens when the vehicle lags behind a plan that accelerates at the envelope:
/// the shifted plan then asks the first steps for an acceleration within `a_max` but
/// beyond the motor's torque, and the warm SQP (small trust region, few iterations)
/// ended on a plan still 1.4 % outside the envelope (7 default fallbacks on the FTP-75
/// closed loop, vehicle type 1, map type 2).
fn repaired_warm_start(
    problem: &Problem,
    previous: &SqpResult,
    shift_s: f64,
) -> Option<(SqpResult, f64)> {
    let guess = crate::planner::shifted_guess(problem, &previous.profile, shift_s);
    let r = problem.constraint_violation(&guess);
    // Screened without the projection (a QP the planner then solves again): a shifted
    // plan inside the envelope is left to the planner as it is.
    if r.envelope <= VALID_TOL {
        return None;
    }
    let linear_ok = [r.start, r.end, r.distance, r.speed, r.accel]
        .iter()
        .all(|&x| x <= 1e-9);
    let guess = if linear_ok {
        guess
    } else {
        crate::sqp::project(problem, &guess)?
    };
    let violation = problem.constraint_violation(&guess);
    if violation.is_feasible(VALID_TOL) {
        return None;
    }
    let profile = problem.feasible_near(&guess)?;
    let old_dt = previous.profile.dt_s;
    let multipliers =
        previous
            .multipliers
            .shifted(shift_s / old_dt, old_dt, problem.dt_s, problem.n_steps);
    Some((
        SqpResult {
            profile,
            multipliers,
            ..previous.clone()
        },
        violation.envelope,
    ))
}

/// A warm re-plan from a start repaired from far outside the envelope
/// ([`repaired_warm_start`], [`SECOND_START_VIOLATION`]). The repaired plan is no
/// longer the tail of an optimal one (the vehicle is behind it), so the SQP
/// also polishes the request's accelerate–cruise–brake profile from a cold start,
/// within what is left of the time budget, and the better valid plan is kept.
///
/// Measured on the FTP-75 closed loop (vehicle type 1, map type 2, 3.2 km legs): the
/// repaired start alone ended in a basin 5–6 % above the one the accelerate–cruise–brake
/// start reaches, +4 % driven energy on those legs; with both, +0.3 % against the old
/// default fallbacks (mean of four driver seeds) and no fallback.
fn polish_repaired(
    planner: &mut Planner,
    budget: Option<Duration>,
    problem: &Problem,
    start: &SqpResult,
    clock: &dyn Stopwatch,
) -> crate::planner::Plan {
    let mut plan = planner.replan(problem, start, 0.0, clock);
    let Some(profile) = problem.accelerate_cruise_brake() else {
        return plan;
    };
    let left = budget.map(|b| b.saturating_sub(plan.result.solve_time));
    if left.is_some_and(|l| l.is_zero()) {
        return plan;
    }
    planner.settings_mut().time_budget = left;
    let cold = SqpResult {
        profile,
        multipliers: Multipliers::default(),
        ..start.clone()
    };
    let other = planner.replan(problem, &cold, 0.0, clock);
    planner.settings_mut().time_budget = budget;
    let valid = |r: &SqpResult| valid_result(problem, r);
    let (iterations, time) = (
        plan.result.iterations + other.result.iterations,
        plan.result.solve_time + other.result.solve_time,
    );
    let better = valid(&other.result)
        && (!valid(&plan.result) || other.result.energy.total_j < plan.result.energy.total_j);
    if better {
        plan = other;
    }
    plan.result.iterations = iterations;
    plan.result.solve_time = time;
    plan
}

/// A plan on its way out ([`Advisor::publish`]).
struct Published {
    status: AdviceStatus,
    detail: String,
    plan: Outcome,
}

/// Where a published plan came from.
enum Outcome {
    /// The SQP's plan (or a fallback in its place, with the SQP's iterations and time):
    /// the reference of the next warm start and hold.
    Solved(Box<SqpResult>),
    /// The last solved plan's tail, held without a solve.
    Held {
        profile: SpeedProfile,
        energy_j: f64,
        solve_time: Duration,
    },
}

/// A profile the advisor may publish for `problem`: finite, and within every constraint to
/// [`VALID_TOL`].
fn valid_profile(problem: &Problem, p: &SpeedProfile) -> bool {
    p.speeds_mps.iter().all(|v| v.is_finite())
        && problem.constraint_violation(p).is_feasible(VALID_TOL)
}

/// An SQP result the advisor may publish for `problem`: no failed QP, a valid profile.
fn valid_result(problem: &Problem, r: &SqpResult) -> bool {
    r.status != SqpStatus::QpFailed && valid_profile(problem, &r.profile)
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

impl Advisor {
    /// An advisor for a vehicle and powertrain.
    pub fn new(
        vehicle: Vehicle,
        powertrain: Powertrain,
        config: AdvisorConfig,
    ) -> Result<Self, AdvisorError> {
        let c = &config;
        check(
            "dt_s",
            c.dt_s,
            c.dt_s > 0.0 && c.dt_s <= 10.0,
            "must be in (0, 10]",
        )?;
        check(
            "replan_period_s",
            c.replan_period_s,
            c.replan_period_s >= 0.0,
            "must be >= 0",
        )?;
        check(
            "stale_after_s",
            c.stale_after_s,
            c.stale_after_s > 0.0,
            "must be > 0",
        )?;
        check(
            "default_speed_limit_mps",
            c.default_speed_limit_mps,
            c.default_speed_limit_mps > 0.0,
            "must be > 0",
        )?;
        check(
            "dead_band_mps",
            c.dead_band_mps,
            c.dead_band_mps >= 0.0,
            "must be >= 0",
        )?;
        check(
            "hold_speed_tol_mps",
            c.hold_speed_tol_mps,
            c.hold_speed_tol_mps >= 0.0,
            "must be >= 0",
        )?;
        check(
            "hold_distance_tol_m",
            c.hold_distance_tol_m,
            c.hold_distance_tol_m >= 0.0,
            "must be >= 0",
        )?;
        check(
            "max_hold_s",
            c.max_hold_s,
            c.max_hold_s >= 0.0,
            "must be >= 0",
        )?;
        check(
            "arrival_tolerance_m",
            c.arrival_tolerance_m,
            c.arrival_tolerance_m > 0.0,
            "must be > 0",
        )?;
        check(
            "arrival_slack_s",
            c.arrival_slack_s,
            c.arrival_slack_s >= 0.0,
            "must be >= 0",
        )?;
        check(
            "passed_tolerance_m",
            c.passed_tolerance_m,
            c.passed_tolerance_m > 0.0,
            "must be > 0",
        )?;
        check(
            "penalty.fraction",
            c.penalty.fraction,
            (0.0..=5.0).contains(&c.penalty.fraction),
            "must be in [0, 5]",
        )?;
        let qp_solver = config.qp_solver;
        Ok(Self {
            vehicle,
            powertrain,
            config,
            planner: Planner::new(SqpSettings {
                qp_solver,
                ..SqpSettings::default()
            }),
            cycle: DriveCycle::ftp75(),
            segment: None,
            last_state: None,
            last_stamp_s: f64::NEG_INFINITY,
            shown_speed_mps: 0.0,
            stale_reported: false,
            ended_stop_id: None,
        })
    }

    /// The settings.
    pub fn config(&self) -> &AdvisorConfig {
        &self.config
    }

    /// The current segment's stop id, if any.
    pub fn stop_id(&self) -> Option<u32> {
        self.segment.as_ref().map(|s| s.stop_id)
    }

    fn status_only(&self, now_s: f64, status: AdviceStatus, detail: String) -> Advice {
        let seg = self.segment.as_ref();
        Advice {
            stamp_s: finite_or_zero(now_s),
            stop_id: seg.map_or(0, |s| s.stop_id),
            status,
            detail,
            dt_s: self.config.dt_s,
            speeds_mps: Vec::new(),
            distances_to_go_m: Vec::new(),
            advised_speed_mps: finite_or_zero(self.shown_speed_mps),
            predicted_energy_j: 0.0,
            used_energy_j: seg.map_or(0.0, |s| s.used_energy_j),
            typical_energy_j: seg.map_or(0.0, |s| s.typical_energy_j),
            iterations: 0,
            solve_time: Duration::ZERO,
            held: false,
        }
    }

    /// Checks a stamp against the last one; on time going backwards resets the segment.
    fn check_time(&mut self, now_s: f64, stamp_s: f64) -> Option<Advice> {
        if !now_s.is_finite() || !stamp_s.is_finite() {
            return Some(self.status_only(
                now_s,
                AdviceStatus::InvalidInput,
                format!("non-finite time: now {now_s}, stamp {stamp_s}"),
            ));
        }
        if stamp_s + 1e-6 < self.last_stamp_s {
            let detail = format!(
                "time went backwards from {:.3} s to {stamp_s:.3} s: segment reset",
                self.last_stamp_s
            );
            self.segment = None;
            self.last_state = None;
            self.ended_stop_id = None;
            self.last_stamp_s = stamp_s;
            return Some(self.status_only(now_s, AdviceStatus::TimeWentBackwards, detail));
        }
        self.last_stamp_s = stamp_s;
        None
    }

    /// Feeds a stop target received at `now_s`. Returns advice when it changes anything
    /// the driver sees (a new plan, or a status).
    pub fn on_stop_target(
        &mut self,
        now_s: f64,
        msg: &StopTarget,
        clock: &dyn Stopwatch,
    ) -> Option<Advice> {
        if let Some(a) = self.check_time(now_s, msg.stamp_s) {
            return Some(a);
        }
        if !msg.distance_m.is_finite() || msg.distance_m < 0.0 {
            return Some(self.status_only(
                now_s,
                AdviceStatus::InvalidInput,
                format!(
                    "StopTarget.distance_m = {} must be finite and >= 0",
                    msg.distance_m
                ),
            ));
        }
        let has_speed = msg.avg_speed_mps.is_finite() && msg.avg_speed_mps > 0.0;
        let has_arrival = msg.arrival_time_s.is_finite() && msg.arrival_time_s > 0.0;
        if !has_speed && !has_arrival {
            return Some(self.status_only(
                now_s,
                AdviceStatus::InvalidInput,
                format!(
                    "StopTarget needs avg_speed_mps > 0 or arrival_time_s > 0 (got {}, {})",
                    msg.avg_speed_mps, msg.arrival_time_s
                ),
            ));
        }
        if msg.avg_speed_mps.is_nan() || msg.avg_speed_mps.is_infinite() {
            return Some(self.status_only(
                now_s,
                AdviceStatus::InvalidInput,
                format!(
                    "StopTarget.avg_speed_mps = {} is not finite",
                    msg.avg_speed_mps
                ),
            ));
        }
        let limit = if msg.speed_limit_mps.is_finite() && msg.speed_limit_mps > 0.0 {
            msg.speed_limit_mps
        } else {
            self.config.default_speed_limit_mps
        };
        let same = self.segment.as_ref().filter(|s| s.stop_id == msg.stop_id);
        let arrival_s = match same {
            Some(seg) => seg.arrival_s,
            None if has_arrival => msg.arrival_time_s,
            None => now_s + msg.distance_m / msg.avg_speed_mps,
        };
        // A plan has at most MAX_STEPS steps: a stop further away in time, or in distance
        // at the speed limit (with room for the slower average), cannot be planned.
        let horizon_s = crate::problem::MAX_STEPS as f64 * self.config.dt_s;
        let v_fast = limit.min(self.vehicle.top_speed_mps());
        if arrival_s - now_s > horizon_s || msg.distance_m / v_fast > 0.5 * horizon_s {
            return Some(self.status_only(
                now_s,
                AdviceStatus::InvalidInput,
                format!(
                    "StopTarget.distance_m = {} (stop {}, arrival in {:.0} s) is too far to plan: more than {} steps of {} s",
                    msg.distance_m,
                    msg.stop_id,
                    arrival_s - now_s,
                    crate::problem::MAX_STEPS,
                    self.config.dt_s
                ),
            ));
        }
        if self.segment.is_none() && self.ended_stop_id == Some(msg.stop_id) {
            // The ADAS keeps announcing the stop the vehicle has reached (or passed): that
            // segment is over; only a new stop id starts the next one.
            return None;
        }
        let odometer = self.last_state.map(|(s, _)| s.odometer_m);
        match self.segment.as_mut() {
            Some(seg) if seg.stop_id == msg.stop_id => {
                seg.target_distance_m = msg.distance_m;
                seg.target_odometer_m = odometer;
                seg.speed_limit_mps = limit;
                None
            }
            _ => {
                let avg = msg.distance_m / (arrival_s - now_s).max(1e-3);
                let typical_energy_j = self.typical_energy(msg.distance_m, avg, limit);
                self.segment = Some(Segment {
                    stop_id: msg.stop_id,
                    arrival_s,
                    target_distance_m: msg.distance_m,
                    target_odometer_m: odometer,
                    speed_limit_mps: limit,
                    typical_energy_j,
                    used_energy_j: 0.0,
                    last: None,
                    holdable: None,
                    last_plan_s: f64::NEG_INFINITY,
                    refine: None,
                });
                self.shown_speed_mps = self.last_state.map_or(0.0, |(s, _)| s.speed_mps);
                // Plan at once if the vehicle's state is known.
                self.last_state.map(|(_, _)| self.replan(now_s, clock))
            }
        }
    }

    fn typical_energy(&self, distance_m: f64, avg_speed_mps: f64, limit: f64) -> f64 {
        // Capped like a plan (a segment of 1e12 m must not allocate 1e12 steps): beyond
        // MAX_STEPS the typical profile is evaluated on a coarser grid.
        let n = ((distance_m / avg_speed_mps / self.config.dt_s).round() as usize)
            .clamp(2, crate::problem::MAX_STEPS);
        let Ok(t) = TypicalProfile::build(
            &self.cycle,
            distance_m.max(1.0),
            avg_speed_mps.clamp(0.1, limit),
            n,
        ) else {
            return 0.0;
        };
        let model = crate::energy::EnergyModel {
            penalty: self.config.penalty,
            ..crate::energy::EnergyModel::new(&self.vehicle, &self.powertrain)
        };
        finite_or_zero(model.evaluate(&t.profile).total_j)
    }

    /// Feeds a vehicle state received at `now_s`. Re-plans (rate-limited) and returns the
    /// advice, or a status.
    pub fn on_vehicle_state(
        &mut self,
        now_s: f64,
        msg: &VehicleState,
        clock: &dyn Stopwatch,
    ) -> Option<Advice> {
        if let Some(a) = self.check_time(now_s, msg.stamp_s) {
            return Some(a);
        }
        for (field, v) in [
            ("speed_mps", msg.speed_mps),
            ("accel_mps2", msg.accel_mps2),
            ("odometer_m", msg.odometer_m),
        ] {
            if !v.is_finite() {
                return Some(self.status_only(
                    now_s,
                    AdviceStatus::InvalidInput,
                    format!("VehicleState.{field} = {v} is not finite"),
                ));
            }
        }
        if msg.speed_mps < -0.5 || msg.speed_mps > 100.0 {
            return Some(self.status_only(
                now_s,
                AdviceStatus::InvalidInput,
                format!(
                    "VehicleState.speed_mps = {} is outside [0, 100]",
                    msg.speed_mps
                ),
            ));
        }
        let state = VehicleState {
            speed_mps: msg.speed_mps.max(0.0),
            ..*msg
        };
        // Energy used since the previous state, by the same energy model.
        if let (Some((prev, prev_now)), Some(seg)) = (self.last_state, self.segment.as_mut()) {
            let dt = now_s - prev_now;
            if dt > 0.0 && dt < 5.0 {
                let model = crate::energy::EnergyModel::new(&self.vehicle, &self.powertrain);
                let e = model
                    .evaluate(&SpeedProfile::new(
                        dt,
                        vec![prev.speed_mps, state.speed_mps],
                    ))
                    .total_j;
                seg.used_energy_j += finite_or_zero(e);
            }
        }
        self.last_state = Some((state, now_s));
        self.stale_reported = false;
        let seg = self.segment.as_mut()?;
        if seg.target_odometer_m.is_none() {
            seg.target_odometer_m = Some(state.odometer_m);
        }
        // A small tolerance so that states on a regular grid (t = k·0.1 s, summed in floating
        // point) re-plan on every period, not one state late.
        if now_s - seg.last_plan_s < self.config.replan_period_s - 1e-6 && seg.refine.is_none() {
            return None;
        }
        Some(self.replan(now_s, clock))
    }

    /// Call periodically: reports `Stale` once when the vehicle state is older than
    /// `stale_after_s`.
    pub fn on_tick(&mut self, now_s: f64) -> Option<Advice> {
        let seg_active = self.segment.is_some();
        let (_, last_now) = self.last_state?;
        if seg_active && !self.stale_reported && now_s - last_now > self.config.stale_after_s {
            self.stale_reported = true;
            return Some(self.status_only(
                now_s,
                AdviceStatus::Stale,
                format!("no VehicleState for {:.2} s", now_s - last_now),
            ));
        }
        None
    }

    /// Event-triggered re-planning: the last solved plan, kept when the vehicle is on it.
    ///
    /// By Bellman's principle the tail of an optimal plan is optimal for the problem that
    /// starts where the plan says the vehicle is now. So while the measured speed and
    /// distance to go are within `hold_speed_tol_mps` and `hold_distance_tol_m` of the
    /// plan's (and the plan was `OPTIMAL`, for the same speed limit and arrival time, at
    /// most `max_hold_s` ago), its tail, moved onto the new request
    /// ([`crate::planner::held`]: O(N), or one small QP, instead of the SQP) and checked
    /// against every constraint, is published again. The deviation is always measured against the
    /// solved plan, not the held one, so it cannot accumulate.
    fn held_plan(
        &self,
        problem: &Problem,
        now_s: f64,
        v0: f64,
        x_r: f64,
        clock: &dyn Stopwatch,
    ) -> Option<Published> {
        let c = &self.config;
        let seg = self.segment.as_ref()?;
        let (plan, at) = seg.last.as_ref()?;
        let tau = now_s - at;
        let on = c.hold_speed_tol_mps > 0.0
            && c.hold_distance_tol_m > 0.0
            && seg.holdable == Some(seg.speed_limit_mps)
            && tau > 0.0
            && tau <= c.max_hold_s + 1e-6;
        if !on {
            return None;
        }
        let p = &plan.profile;
        let t_left = p.duration_s() - tau;
        if (problem.duration_s() - t_left).abs() > 1e-6 * p.duration_s().max(1.0) {
            return None;
        }
        let dv = v0 - p.speed_at(tau);
        let dx = x_r - (p.distance_m() - p.distance_at(tau));
        if dv.abs() > c.hold_speed_tol_mps || dx.abs() > c.hold_distance_tol_m {
            return None;
        }
        let t0 = clock.elapsed();
        let profile = crate::planner::held(problem, p, tau, VALID_TOL)?;
        let energy_j = problem.energy_model().evaluate(&profile).total_j;
        Some(Published {
            status: AdviceStatus::Optimal,
            detail: format!("held: {dv:+.3} m/s, {dx:+.2} m off the plan of {tau:.1} s ago"),
            plan: Outcome::Held {
                profile,
                energy_j,
                solve_time: clock.elapsed().saturating_sub(t0),
            },
        })
    }

    /// A re-plan: first, if the segment's first plan was cut by `first_plan_budget`, the
    /// whole cold plan of that plan's request, which becomes the plan to continue from
    /// (dated when the first plan was made); then [`Advisor::plan_now`].
    fn replan(&mut self, now_s: f64, clock: &dyn Stopwatch) -> Advice {
        let Some((first, at)) = self.segment.as_mut().and_then(|s| s.refine.take()) else {
            return self.plan_now(now_s, clock);
        };
        let settings = self.planner.settings_mut();
        settings.time_budget = self.config.time_budget;
        settings.max_iter = SqpSettings::default().max_iter;
        let full = self.planner.plan_with_clock(&first, clock).result;
        let valid = valid_result(&first, &full);
        let (iterations, solve_time) = (full.iterations, full.solve_time);
        let note = if valid {
            let note = format!(
                "whole first plan {:.2} kWs ({})",
                full.energy.total_j / 1e3,
                full.status.as_str()
            );
            if let Some(seg) = self.segment.as_mut() {
                seg.holdable = (full.status == SqpStatus::Solved).then_some(seg.speed_limit_mps);
                seg.last = Some((full, at));
            }
            note
        } else {
            format!("whole first plan not valid ({})", full.status.as_str())
        };
        let mut advice = self.plan_now(now_s, clock);
        advice.iterations += iterations;
        advice.solve_time += solve_time;
        advice.detail = if advice.detail.is_empty() {
            note
        } else {
            format!("{note}; {}", advice.detail)
        };
        advice
    }

    fn plan_now(&mut self, now_s: f64, clock: &dyn Stopwatch) -> Advice {
        let Some((state, _)) = self.last_state else {
            return self.status_only(now_s, AdviceStatus::NoTarget, "no vehicle state yet".into());
        };
        let Some(seg) = self.segment.as_ref() else {
            return self.status_only(now_s, AdviceStatus::NoTarget, "no stop target".into());
        };
        let travelled = state.odometer_m - seg.target_odometer_m.unwrap_or(state.odometer_m);
        let x_r = seg.target_distance_m - travelled;
        if x_r < -self.config.passed_tolerance_m {
            let detail = format!(
                "stop {} passed by {:.1} m: segment ended",
                seg.stop_id, -x_r
            );
            let a = self.status_only(now_s, AdviceStatus::StopPassed, detail);
            self.ended_stop_id = Some(seg.stop_id);
            self.segment = None;
            return a;
        }
        // At the stop (or just past it) and nearly at rest: arrived.
        if x_r <= self.config.arrival_tolerance_m && state.speed_mps < 0.5
            || x_r <= 0.0 && state.speed_mps < 1.0
        {
            let detail = format!(
                "arrived at stop {} ({:.1} m to go)",
                seg.stop_id,
                x_r.max(0.0)
            );
            let a = self.status_only(now_s, AdviceStatus::Arrived, detail);
            self.ended_stop_id = Some(seg.stop_id);
            self.segment = None;
            return a;
        }
        let x_r = x_r.max(0.1);
        let t_r = seg.arrival_s - now_s;
        let v0 = state
            .speed_mps
            .min(seg.speed_limit_mps.min(self.vehicle.top_speed_mps()));
        // Late or nearly so: leave at least the time to brake to rest, plus two steps.
        let t_brake = v0 / self.vehicle.max_decel_mps2 + 2.0 * self.config.dt_s;
        let mut request = Request {
            distance_m: x_r,
            duration_s: t_r.max(t_brake),
            v0_mps: v0,
            v_max_mps: seg.speed_limit_mps,
            grid: Grid::Step(self.config.dt_s),
            grade_rad: 0.0,
            penalty: self.config.penalty,
            initial_torque_nm: 0.0,
        };
        let mut status = AdviceStatus::Optimal;
        let mut detail = String::new();
        let problem = match Problem::new(
            self.vehicle.clone(),
            self.powertrain.clone(),
            request.clone(),
        ) {
            Ok(p) => Some(p),
            Err(ProblemError::TooFast {
                max_avg_speed_mps,
                limit,
                ..
            }) => {
                request.duration_s = x_r / (0.97 * max_avg_speed_mps);
                let late = request.duration_s - t_r;
                if late > self.config.arrival_slack_s {
                    status = AdviceStatus::Unreachable;
                    detail = format!(
                        "cannot reach stop {} in {:.1} s (bound by {limit}); arriving in {:.1} s instead",
                        seg.stop_id, t_r, request.duration_s
                    );
                } else {
                    detail =
                        format!("arrival {late:.2} s later than the target (within the slack)");
                }
                Problem::new(
                    self.vehicle.clone(),
                    self.powertrain.clone(),
                    request.clone(),
                )
                .ok()
            }
            Err(e) => {
                status = AdviceStatus::Unreachable;
                detail = e.to_string();
                None
            }
        };
        let Some(problem) = problem else {
            // The stop is closer than the braking distance: brake as hard as allowed.
            let dt = self.config.dt_s;
            let d_max = self.vehicle.max_decel_mps2;
            let mut decel = d_max;
            let mut profile = braking_profile(v0, d_max, dt);
            let mut overshoot = profile.distance_m() - x_r;
            // Stopping short by less than the tolerance (the problem's grid and this one
            // differ): brake a little more gently so that the plan ends at the stop.
            if overshoot < 0.0 && -overshoot <= self.config.arrival_tolerance_m && v0 > 0.0 {
                // The distance falls as the deceleration grows (and stays flat once one
                // step brakes to rest): halve until it covers the stop, then bisect.
                let (mut lo, mut hi) = (d_max, d_max);
                while braking_profile(v0, lo, dt).distance_m() < x_r && lo > 1e-3 * d_max {
                    hi = lo;
                    lo *= 0.5;
                }
                if braking_profile(v0, lo, dt).distance_m() >= x_r {
                    for _ in 0..100 {
                        let mid = 0.5 * (lo + hi);
                        if braking_profile(v0, mid, dt).distance_m() >= x_r {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    decel = lo;
                    profile = braking_profile(v0, decel, dt);
                    overshoot = profile.distance_m() - x_r;
                }
            }
            // Within the arrival tolerance this is the end of a normal stop (the optimal
            // plan brakes at the limit, so tracking errors of centimetres land here).
            // (A braking profile that stops short of the stop — the problem failed for
            // another reason, e.g. a stop too far away to plan — is never normal.)
            let status = if overshoot.abs() <= self.config.arrival_tolerance_m {
                AdviceStatus::Converging
            } else {
                AdviceStatus::Unreachable
            };
            let mut a = self.status_only(
                now_s,
                status,
                format!("{detail}; braking at {decel:.2} m/s², {overshoot:.1} m past the stop"),
            );
            a.distances_to_go_m = profile
                .cumulative_distance_m()
                .iter()
                .map(|c| (x_r - c).max(0.0))
                .collect();
            a.speeds_mps = profile.speeds_mps;
            a.advised_speed_mps = a.speeds_mps.get(2).copied().unwrap_or(0.0);
            self.shown_speed_mps = a.advised_speed_mps;
            if let Some(seg) = self.segment.as_mut() {
                seg.last_plan_s = now_s;
            }
            return a;
        };
        if status == AdviceStatus::Optimal {
            if let Some(published) = self.held_plan(&problem, now_s, v0, x_r, clock) {
                return self.publish(now_s, &problem, x_r, published);
            }
        }
        // Plan: warm from the previous plan when there is one.
        let settings = self.planner.settings_mut();
        settings.time_budget = self.config.time_budget;
        let prev = seg.last.clone();
        let warm_budget = match (self.config.time_budget, self.config.warm_time_budget) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        // A new segment's first plan under `first_plan_budget`, when it is the tighter one.
        let first_budget = self
            .config
            .first_plan_budget
            .filter(|b| self.config.time_budget.is_none_or(|t| *b < t));
        let mut cut_first = None;
        let plan = match &prev {
            Some((result, at)) => {
                settings.max_iter = self.config.warm_max_iterations;
                settings.time_budget = warm_budget;
                let shift = (now_s - at).max(0.0);
                match repaired_warm_start(&problem, result, shift) {
                    // Already on the new grid: shifted by nothing.
                    Some((start, violation)) if violation > SECOND_START_VIOLATION => {
                        polish_repaired(&mut self.planner, warm_budget, &problem, &start, clock)
                    }
                    Some((start, _)) => self.planner.replan(&problem, &start, 0.0, clock),
                    None => self.planner.replan(&problem, result, shift, clock),
                }
            }
            None => {
                settings.max_iter = SqpSettings::default().max_iter;
                if let Some(b) = first_budget {
                    settings.time_budget = Some(b);
                }
                let plan = self.planner.plan_with_clock(&problem, clock);
                cut_first = first_budget.filter(|_| plan.result.status == SqpStatus::TimeBudget);
                plan
            }
        };
        let result = plan.result;
        let valid = |p: &SpeedProfile| valid_profile(&problem, p);
        let mut chosen = if valid_result(&problem, &result) {
            if status == AdviceStatus::Optimal && result.status != SqpStatus::Solved {
                status = AdviceStatus::Converging;
                detail = format!("SQP stopped: {}", result.status.as_str());
            }
            Some(result.clone())
        } else {
            None
        };
        if chosen.is_none() {
            // Fallback 1: the previous plan shifted onto the new grid.
            if let Some((prev_result, at)) = &prev {
                let shifted = crate::planner::shifted_guess(
                    &problem,
                    &prev_result.profile,
                    (now_s - at).max(0.0),
                );
                let projected = crate::sqp::project(&problem, &shifted);
                // Within the linear constraints but outside the motor envelope (the
                // vehicle lags behind the plan): repaired onto every constraint.
                let repaired = || {
                    projected
                        .as_ref()
                        .and_then(|p| problem.feasible_near(p))
                        .or_else(|| problem.feasible_near(&shifted))
                };
                let candidate = match projected.clone().filter(|p| valid(p)) {
                    Some(p) => Some((p, "")),
                    None => repaired().map(|p| (p, " and repaired onto the motor envelope")),
                };
                if let Some((p, how)) = candidate {
                    if valid(&p) {
                        status = AdviceStatus::FallbackPrevious;
                        detail = format!(
                            "solver {}: previous plan shifted{how}",
                            result.status.as_str()
                        );
                        chosen = Some(SqpResult {
                            energy: problem.energy_model().evaluate(&p),
                            profile: p,
                            ..result.clone()
                        });
                    }
                }
            }
        }
        let chosen = chosen.unwrap_or_else(|| {
            status = AdviceStatus::FallbackDefault;
            detail = format!(
                "solver {}: accelerate-cruise-brake profile",
                result.status.as_str()
            );
            // Within every limit by construction (the planner's seed, a blend, can
            // leave the power limits on a descent).
            let p = problem
                .accelerate_cruise_brake()
                .unwrap_or_else(|| feasible_seed(&problem));
            SqpResult {
                energy: problem.energy_model().evaluate(&p),
                profile: p,
                ..result.clone()
            }
        });
        if let Some(b) = cut_first {
            if status == AdviceStatus::Converging {
                detail = format!(
                    "first plan within the {} ms first-plan budget; the whole plan follows",
                    b.as_millis()
                );
            }
            if let Some(seg) = self.segment.as_mut() {
                seg.refine = Some((problem.clone(), now_s));
            }
        }
        self.publish(
            now_s,
            &problem,
            x_r,
            Published {
                status,
                detail,
                plan: Outcome::Solved(Box::new(chosen)),
            },
        )
    }

    /// The advice for a plan of `problem` (`x_r` to go), with the dead-banded advised
    /// speed. A plan that was not held becomes the reference of the next warm start and
    /// hold.
    fn publish(&mut self, now_s: f64, problem: &Problem, x_r: f64, p: Published) -> Advice {
        let Published {
            status,
            detail,
            plan,
        } = p;
        let (profile, energy_j, iterations, solve_time, held) = match &plan {
            Outcome::Solved(r) => (
                &r.profile,
                r.energy.total_j,
                r.iterations,
                r.solve_time,
                false,
            ),
            Outcome::Held {
                profile,
                energy_j,
                solve_time,
            } => (profile, *energy_j, 0, *solve_time, true),
        };
        let stop_id = self.segment.as_ref().map_or(0, |s| s.stop_id);
        let (used_energy_j, typical_energy_j) = self
            .segment
            .as_ref()
            .map_or((0.0, 0.0), |s| (s.used_energy_j, s.typical_energy_j));
        // Dead-banded advised speed: the plan's speed one second ahead; a creep below
        // `CREEP_MPS` (a plan that arrives early and idles the last seconds away) is 0.
        let ahead = profile.speed_at(1.0_f64.min(problem.duration_s()));
        let ahead = if ahead < CREEP_MPS { 0.0 } else { ahead };
        if (ahead - self.shown_speed_mps).abs() > self.config.dead_band_mps || ahead == 0.0 {
            self.shown_speed_mps = ahead;
        }
        let cum = profile.cumulative_distance_m();
        let advice = Advice {
            stamp_s: now_s,
            stop_id,
            status,
            detail,
            dt_s: problem.dt_s,
            speeds_mps: profile
                .speeds_mps
                .iter()
                .map(|&v| finite_or_zero(v))
                .collect(),
            distances_to_go_m: cum
                .iter()
                .map(|&c| finite_or_zero((x_r - c).max(0.0)))
                .collect(),
            advised_speed_mps: finite_or_zero(self.shown_speed_mps),
            predicted_energy_j: finite_or_zero(energy_j),
            used_energy_j,
            typical_energy_j,
            iterations,
            solve_time,
            held,
        };
        if let Some(seg) = self.segment.as_mut() {
            if let Outcome::Solved(r) = plan {
                seg.holdable = (status == AdviceStatus::Optimal).then_some(seg.speed_limit_mps);
                seg.last = Some((*r, now_s));
            }
            seg.last_plan_s = now_s;
        }
        advice
    }
}
