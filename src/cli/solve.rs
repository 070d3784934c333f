//! `solve`: one trip, typical baseline vs optimal plan.

use super::{
    build_problem, emit, load_cycle, write_file, EnergySummary, ModelArgs, TripArgs, WallClock,
};
use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use speed_advisor::planner::Planner;
use speed_advisor::report;
use speed_advisor::sqp::{QpSolver, SqpSettings};
use speed_advisor::study::Comparison;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Args)]
pub struct SolveArgs {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    trip: TripArgs,
    /// Drive cycle of the typical baseline: `ftp75` (default, as in the paper), `udds`,
    /// `hwfet`, or a CSV file `time_seconds,speed_meters_per_second`.
    #[arg(long, value_name = "FILE.csv")]
    cycle: Option<String>,
    /// Write both profiles as CSV: `time_s,speed_mps,distance_m,battery_energy_j_cumulative`
    /// then the same for the typical baseline.
    #[arg(long, value_name = "plan.csv")]
    out: Option<PathBuf>,
    /// Write the three-panel figure (speed, cumulative energy, operating points) as SVG.
    #[arg(long, value_name = "plan.svg")]
    plot: Option<PathBuf>,
    /// Print the result as JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Solver of the SQP's QPs: `clarabel`, or `reduced` (an interior-point method on the
    /// reduced KKT system, factored by QDLDL's LDLᵀ; faster, see the README).
    #[arg(long, value_name = "SOLVER", default_value = "clarabel")]
    qp_solver: QpSolver,
    /// Wall-time budget of the whole cold plan, ms: the seeds and polishes that do not fit
    /// are left out and the best plan found in time is kept (status `TimeBudget`).
    #[arg(long, value_name = "MS")]
    time_budget_ms: Option<f64>,
}

/// Machine-readable result of `solve --json`.
#[derive(Debug, Serialize)]
struct SolveReport<'a> {
    vehicle: &'a str,
    map: &'a str,
    distance_m: f64,
    avg_speed_mps: f64,
    duration_s: f64,
    n_steps: usize,
    dt_s: f64,
    v_max_mps: f64,
    penalty_fraction: f64,
    typical_energy_kws: f64,
    optimal_energy_kws: f64,
    saving_pct: f64,
    iterations: usize,
    qp_iterations: usize,
    status: &'a str,
    qp_solver: &'a str,
    start: String,
    solve_time_s: f64,
    kkt_residual: f64,
    constraint_violation: f64,
    typical_cycle: &'a str,
    typical_segments: &'a [usize],
    typical_segment_distances_m: &'a [f64],
    typical_used_fallback: bool,
    typical: EnergySummary,
    optimal: EnergySummary,
    optimal_speeds_mps: &'a [f64],
}

pub fn run(a: &SolveArgs) -> Result<()> {
    let (case, problem) = build_problem(&a.model, &a.trip)?;
    let cycle = load_cycle(a.cycle.as_deref())?;
    let time_budget = match a.time_budget_ms {
        Some(ms) if !(ms.is_finite() && ms > 0.0) => {
            bail!("--time-budget-ms {ms} is invalid: must be a finite number of ms > 0")
        }
        ms => ms.map(|ms| Duration::from_secs_f64(ms / 1e3)),
    };
    let mut planner = Planner::new(SqpSettings {
        qp_solver: a.qp_solver,
        time_budget,
        ..SqpSettings::default()
    });
    let clock = WallClock::start();
    let cmp = Comparison::compute(problem, &cycle, &mut planner, &clock)
        .with_context(|| format!("cannot build the typical baseline from {}", cycle.name))?;
    if let Some(path) = &a.out {
        write_file(path, &profiles_csv(&cmp))?;
    }
    if let Some(path) = &a.plot {
        let heading = format!(
            "{} / map {}",
            cmp.problem.vehicle.name,
            cmp.problem.powertrain.name()
        );
        let svg = report::comparison_figure(&cmp, &heading)?;
        write_file(path, &svg)?;
    }
    if a.json {
        let r = &cmp.plan.result;
        let p = &cmp.problem;
        let rep = SolveReport {
            vehicle: &case.vehicle,
            map: &case.map,
            distance_m: p.distance_m(),
            avg_speed_mps: p.distance_m() / p.duration_s(),
            duration_s: p.duration_s(),
            n_steps: p.n_steps,
            dt_s: p.dt_s,
            v_max_mps: p.v_max_mps,
            penalty_fraction: p.request.penalty.fraction,
            typical_energy_kws: cmp.typical_kws(),
            optimal_energy_kws: cmp.optimal_kws(),
            saving_pct: cmp.saving_pct(),
            iterations: r.iterations,
            qp_iterations: r.qp_iterations,
            status: r.status.as_str(),
            qp_solver: a.qp_solver.as_str(),
            start: format!("{:?}", cmp.start()),
            solve_time_s: cmp.solve_time.as_secs_f64(),
            kkt_residual: r.kkt_residual,
            constraint_violation: cmp.violation.max(),
            typical_cycle: &cmp.typical.cycle_name,
            typical_segments: &cmp.typical.segments_used,
            typical_segment_distances_m: &cmp.typical.segment_distances_m,
            typical_used_fallback: cmp.typical.used_fallback,
            typical: (&cmp.typical_energy).into(),
            optimal: (&r.energy).into(),
            optimal_speeds_mps: &r.profile.speeds_mps,
        };
        emit(&(serde_json::to_string_pretty(&rep)? + "\n"))
    } else {
        emit(&text_report(&cmp))
    }
}

/// The human-readable result.
fn text_report(c: &Comparison) -> String {
    let p = &c.problem;
    let r = &c.plan.result;
    let mut s = String::new();
    let _ = writeln!(s, "vehicle           {}", p.vehicle.name);
    let _ = writeln!(s, "map               {}", p.powertrain.name());
    let _ = writeln!(
        s,
        "trip              {} m at {} m/s average ({:.2} s), N = {} steps of {:.4} s, v_max {} m/s",
        p.distance_m(),
        p.distance_m() / p.duration_s(),
        p.duration_s(),
        p.n_steps,
        p.dt_s,
        p.v_max_mps
    );
    if p.request.penalty.is_active() {
        let _ = writeln!(
            s,
            "transient penalty {} % for {} s after each torque increase",
            100.0 * p.request.penalty.fraction,
            p.request.penalty.window_s
        );
    }
    let t = &c.typical;
    let segs: Vec<String> = t
        .segments_used
        .iter()
        .zip(&t.segment_distances_m)
        .map(|(i, d)| format!("#{i} ({d:.1} m)"))
        .collect();
    let _ = writeln!(s, "typical segments  {} {}", t.cycle_name, segs.join(", "));
    if t.used_fallback {
        let _ = writeln!(
            s,
            "note              no {} segment is within ±20 % of {} m: the {} nearest were averaged (fallback)",
            t.cycle_name,
            p.distance_m(),
            t.segments_used.len()
        );
    }
    let _ = writeln!(s, "typical energy    {:.2} kWs", c.typical_kws());
    let _ = writeln!(s, "optimal energy    {:.2} kWs", c.optimal_kws());
    let _ = writeln!(s, "saving            {:.2} %", c.saving_pct());
    let _ = writeln!(
        s,
        "optimal breakdown drawn {:.2} kWs, recovered {:.2} kWs, penalty {:.2} kWs, friction brakes {:.2} kWs",
        r.energy.drawn_j / 1e3,
        r.energy.recovered_j / 1e3,
        r.energy.penalty_j / 1e3,
        r.energy.friction_brake_j / 1e3
    );
    if c.typical_energy.friction_brake_j > 0.0 {
        let _ = writeln!(
            s,
            "note              the typical profile brakes beyond the regenerative limit: {:.2} kWs go to the friction brakes",
            c.typical_energy.friction_brake_j / 1e3
        );
    }
    let _ = writeln!(s, "iterations        {}", r.iterations);
    let _ = writeln!(
        s,
        "status            {} (start: {:?}, KKT residual {:.1e})",
        r.status.as_str(),
        c.start(),
        r.kkt_residual
    );
    let _ = writeln!(s, "solve time        {:.3} s", c.solve_time.as_secs_f64());
    let _ = writeln!(s, "max violation     {:.1e}", c.violation.max());
    s
}

/// Both profiles on the problem's grid, at full precision.
fn profiles_csv(c: &Comparison) -> String {
    let opt = &c.plan.result;
    let (x_o, e_o) = (
        opt.profile.cumulative_distance_m(),
        opt.energy.cumulative_j(),
    );
    let typ = &c.typical.profile;
    let (x_t, e_t) = (typ.cumulative_distance_m(), c.typical_energy.cumulative_j());
    let mut s = String::from(
        "time_s,speed_mps,distance_m,battery_energy_j_cumulative,\
         typical_speed_mps,typical_distance_m,typical_battery_energy_j_cumulative\n",
    );
    for k in 0..opt.profile.speeds_mps.len() {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            k as f64 * opt.profile.dt_s,
            opt.profile.speeds_mps[k],
            x_o[k],
            e_o[k],
            typ.speeds_mps[k],
            x_t[k],
            e_t[k]
        );
    }
    s
}
