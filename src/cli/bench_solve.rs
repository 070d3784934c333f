//! `bench-solve`: one problem solved by the project's own solvers, timed in process, for
//! the benchmark against established solvers (`benches/peers/`).
//!
//! It prints one JSON document: the exported problem (as `export` writes it), the common
//! initial guess every solver of the benchmark starts from, and for each of our solvers
//! its profile, energy, iterations, status and the wall time of every timed run; then the
//! same for the warm re-plan after a shift (the problem that remains once the vehicle has
//! followed the cold plan for `--shift` seconds). The benchmark re-evaluates every profile
//! with `evaluate`, so these energies are only for reference.
//!
//! Solvers on the cold problem:
//! - `sqp-cold`: the planner's cold start (DP seeds + SQP, [`Planner::plan`]), a fresh
//!   planner each run (so the QP is built each time);
//! - `sqp-guess`: the SQP alone from the common initial guess ([`Planner::polish`]);
//! - `dp-fine`: the fine DP ([`DpSettings::fine`]) raw, and `dp-oracle`: it polished by the
//!   SQP (the reference of `tests/planner_vs_dp.rs`; its time is the DP's plus the polish's).
//!
//! On the shifted problem: `sqp-warm`, [`Planner::replan`] from the cold plan with its
//! multipliers, on the planner that made the cold plan (its QP workspace is reused, as
//! the advisor's is).

use super::{build_problem, emit, load_cycle, ModelArgs, TripArgs, WallClock};
use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use serde_json::value::RawValue;
use speed_advisor::dp::{self, DpSettings};
use speed_advisor::planner::{feasible_seed, Plan, Planner};
use speed_advisor::problem::{Grid, Problem};
use speed_advisor::sqp::{self, SqpResult};
use speed_advisor::SpeedProfile;
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct BenchSolveArgs {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    trip: TripArgs,
    /// Timed runs of each solver, at most (the median is reported).
    #[arg(long, value_name = "R", default_value_t = 5)]
    runs: usize,
    /// Stop repeating a solver once its runs took this long in total, s (at least one run).
    #[arg(long, value_name = "S", default_value_t = 3.0)]
    repeat_budget: f64,
    /// Time the vehicle follows the cold plan before the warm re-plan, s.
    #[arg(long, value_name = "S", default_value_t = 0.1)]
    shift: f64,
    /// Leave out the fine-DP reference (`dp-fine`, `dp-oracle`).
    #[arg(long)]
    no_dp: bool,
}

/// A start point shared by every solver of the benchmark.
#[derive(Serialize)]
struct Guess {
    text: &'static str,
    speeds_mps: Vec<f64>,
}

/// One solver's answer and its timed runs.
#[derive(Serialize)]
struct SolverRun {
    solver: &'static str,
    speeds_mps: Vec<f64>,
    energy_j: f64,
    iterations: usize,
    status: String,
    kkt_residual: f64,
    times_s: Vec<f64>,
    median_time_s: f64,
}

/// The re-plan after the shift.
#[derive(Serialize)]
struct Warm {
    shift_s: f64,
    problem: Box<RawValue>,
    initial_guess: Guess,
    solvers: Vec<SolverRun>,
}

/// The document `bench-solve` prints.
#[derive(Serialize)]
struct BenchReport {
    format: &'static str,
    problem: Box<RawValue>,
    initial_guess: Guess,
    solvers: Vec<SolverRun>,
    warm: Warm,
}

const GUESS_TEXT: &str =
    "The planner's coarse DP path (DpSettings::coarse), resampled to the problem's grid \
and projected onto the linear constraints; the fastest/slowest blend if the DP finds no path.";

const WARM_GUESS_TEXT: &str =
    "The cold plan (sqp-cold) from t = shift_s on, on the shifted problem's grid (node by \
node when that grid is the plan's own whole steps on to within 5 % of a step, else resampled in \
time), with v_0 = the plan's speed at shift_s and v_N = 0 (the guess Planner::replan starts from).";

/// Median of a non-empty list.
fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Runs `f` up to `runs` times (fewer once `budget` is spent; at least once) and returns
/// the last result with every run's wall time, s.
fn timed<T>(runs: usize, budget: Duration, mut f: impl FnMut() -> T) -> (T, Vec<f64>) {
    let mut times = Vec::new();
    let mut total = Duration::ZERO;
    loop {
        let t0 = Instant::now();
        let out = f();
        let dt = t0.elapsed();
        total += dt;
        times.push(dt.as_secs_f64());
        if times.len() >= runs.max(1) || total >= budget {
            return (out, times);
        }
    }
}

fn run_of(solver: &'static str, r: &SqpResult, times: Vec<f64>) -> SolverRun {
    SolverRun {
        solver,
        speeds_mps: r.profile.speeds_mps.clone(),
        energy_j: r.energy.total_j,
        iterations: r.iterations,
        status: r.status.as_str().to_string(),
        kkt_residual: r.kkt_residual,
        median_time_s: median(&times),
        times_s: times,
    }
}

/// The common initial guess: the coarse DP path on the problem's grid, projected.
fn initial_guess(problem: &Problem) -> SpeedProfile {
    dp::solve(problem, &DpSettings::coarse(problem))
        .and_then(|s| sqp::project(problem, &s.profile))
        .or_else(|| sqp::project(problem, &feasible_seed(problem)))
        .unwrap_or_else(|| feasible_seed(problem))
}

/// Distance covered by `plan` (piecewise-linear speed, so its trapezoid is exact) in the
/// first `t_s` seconds, m.
fn distance_until(plan: &SpeedProfile, t_s: f64) -> f64 {
    let n = plan.steps();
    let u = (t_s / plan.dt_s).clamp(0.0, n as f64);
    let k = (u.floor() as usize).min(n.saturating_sub(1));
    let tau = (u - k as f64) * plan.dt_s;
    let v = &plan.speeds_mps;
    let a = (v[k + 1] - v[k]) / plan.dt_s;
    plan.cumulative_distance_m()[k] + v[k] * tau + 0.5 * a * tau * tau
}

/// The problem left after following `plan` for `shift_s` seconds, on as many steps.
fn shifted(problem: &Problem, plan: &SpeedProfile, shift_s: f64) -> Result<Problem> {
    let mut req = problem.request.clone();
    req.distance_m -= distance_until(plan, shift_s);
    req.duration_s -= shift_s;
    req.v0_mps = plan.speed_at(shift_s);
    req.grid = Grid::Steps(problem.n_steps);
    Problem::new(problem.vehicle.clone(), problem.powertrain.clone(), req)
        .with_context(|| format!("cannot pose the problem {shift_s} s later"))
}

pub fn run(a: &BenchSolveArgs) -> Result<()> {
    if !(a.shift.is_finite() && a.shift > 0.0) {
        bail!("--shift {} is invalid: must be > 0 s", a.shift);
    }
    if !(a.repeat_budget.is_finite() && a.repeat_budget >= 0.0) {
        bail!(
            "--repeat-budget {} is invalid: must be >= 0 s",
            a.repeat_budget
        );
    }
    let (case, problem) = build_problem(&a.model, &a.trip)?;
    if a.shift >= problem.duration_s() {
        bail!(
            "--shift {} is invalid: must be shorter than the trip ({} s)",
            a.shift,
            problem.duration_s()
        );
    }
    let cycle = load_cycle(None)?;
    let budget = Duration::from_secs_f64(a.repeat_budget);
    let guess = initial_guess(&problem);
    let mut solvers = Vec::new();

    let (cold, times) = timed(a.runs, budget, || {
        Planner::default().plan_with_clock(&problem, &WallClock::start())
    });
    solvers.push(run_of("sqp-cold", &cold.result, times));
    let (plan, times) = timed(a.runs, budget, || {
        Planner::default().polish(&problem, &guess)
    });
    solvers.push(run_of("sqp-guess", &plan.result, times));
    if !a.no_dp {
        let (fine, dp_times) = timed(a.runs, budget, || {
            dp::solve(&problem, &DpSettings::fine(&problem))
        });
        let fine = fine.context("the fine DP found no path")?;
        let (oracle, polish_times): (Plan, _) = timed(a.runs, budget, || {
            Planner::default().polish(&problem, &fine.profile)
        });
        let dp_median = median(&dp_times);
        let raw = fine.profile.resample(problem.n_steps);
        solvers.push(SolverRun {
            solver: "dp-fine",
            energy_j: problem.energy_model().evaluate(&raw).total_j,
            speeds_mps: raw.speeds_mps,
            iterations: 0,
            status: "Solved".into(),
            kkt_residual: f64::NAN,
            median_time_s: dp_median,
            times_s: dp_times,
        });
        let times: Vec<f64> = polish_times.iter().map(|t| t + dp_median).collect();
        solvers.push(run_of("dp-oracle", &oracle.result, times));
    }

    // Warm: a planner that holds the cold plan re-plans `shift` later; its QP workspace
    // for this N is built (by a polish of the cold plan, one or two QPs), as the
    // advisor's planner has it built by the cold plan.
    let prev = cold.result;
    let mut planner = Planner::default();
    planner.polish(&problem, &prev.profile);
    let warm_problem = shifted(&problem, &prev.profile, a.shift)?;
    let warm_guess = speed_advisor::planner::shifted_guess(&warm_problem, &prev.profile, a.shift);
    let (replan, times) = timed(a.runs, budget, || {
        planner.replan(&warm_problem, &prev, a.shift, &WallClock::start())
    });
    let warm_solvers = vec![run_of("sqp-warm", &replan.result, times)];

    let raw = |text: String| RawValue::from_string(text).context("exported problem is not JSON");
    let report = BenchReport {
        format: "speed-advisor/bench-solve/v1",
        problem: raw(super::export::problem_json(
            &case.vehicle,
            &problem,
            &cycle,
            101,
            201,
            true,
        )?)?,
        initial_guess: Guess {
            text: GUESS_TEXT,
            speeds_mps: guess.speeds_mps,
        },
        solvers,
        warm: Warm {
            shift_s: a.shift,
            problem: raw(super::export::problem_json(
                &case.vehicle,
                &warm_problem,
                &cycle,
                101,
                201,
                true,
            )?)?,
            initial_guess: Guess {
                text: WARM_GUESS_TEXT,
                speeds_mps: warm_guess.speeds_mps,
            },
            solvers: warm_solvers,
        },
    };
    emit(&(serde_json::to_string(&report)? + "\n"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_until_integrates_the_linear_speed() {
        let p = SpeedProfile::new(1.0, vec![0.0, 2.0, 2.0, 0.0]);
        assert!((distance_until(&p, 0.5) - 0.25).abs() < 1e-12);
        assert!((distance_until(&p, 1.0) - 1.0).abs() < 1e-12);
        assert!((distance_until(&p, 1.5) - 2.0).abs() < 1e-12);
        assert!((distance_until(&p, 3.0) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn median_of_odd_and_even_lists() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
