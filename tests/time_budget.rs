//! A time budget must not turn a warm re-plan into a fallback.
//!
//! The node's 1 kHz burst (`tests/dds/test_faults.py`) needs re-plans of about 50 ms at
//! N ≈ 400, which only a time budget gives; with one, about one re-plan per burst comes
//! out as `FALLBACK_DEFAULT`. This is that burst without DDS or a wall clock: a
//! stopwatch that advances a fixed step at every reading makes the budget cut each SQP
//! after the same number of iterations, so the run is deterministic.
//!
//! What happens: the vehicle keeps 8 m/s and never follows the plan, so the warm start
//! (the previous plan shifted, its first speed replaced by the vehicle's) violates the
//! motor envelope by about 10 % at the first steps; the SQP starts from the warm trust
//! region (0.05 m/s) and the budget stops it after 3 iterations with the violation not
//! yet removed. The plan is invalid, so is the previous plan shifted, and the advisor
//! publishes the accelerate–cruise–brake profile (about 1.8 times the energy of the
//! plan before); the following re-plans take about 10 periods to come back.
//! Without a budget (20 warm iterations) the same sequence stays valid throughout.
//!
//! Fixed by repairing the warm start onto the envelope before the SQP (`advisor`): every
//! re-plan of the sequence must now be valid and none a fallback.
//!
//! A budget is also the whole cold plan's, not each of its SQP runs' (the multi-seed
//! cold start makes about forty): the planner's tests below.

mod common;
use common::problem;
use speed_advisor::advisor::{AdviceStatus, Advisor, AdvisorConfig, StopTarget, VehicleState};
use speed_advisor::map::Powertrain;
use speed_advisor::planner::{Planner, FEASIBLE_TOL};
use speed_advisor::sqp::{NoClock, SqpSettings, SqpStatus, Stopwatch};
use speed_advisor::Vehicle;
use std::cell::Cell;
use std::time::Duration;

/// Advances `step` at every reading.
struct Ticks(Cell<Duration>, Duration);

impl Stopwatch for Ticks {
    fn elapsed(&self) -> Duration {
        let t = self.0.get();
        self.0.set(t + self.1);
        t
    }
}

#[test]
fn a_budget_cut_re_plan_stays_valid_when_the_vehicle_does_not_follow() {
    let vehicle = Vehicle::load("type1").unwrap();
    let powertrain = Powertrain::load("type2", &vehicle.motor).unwrap();
    let config = AdvisorConfig {
        time_budget: Some(Duration::from_millis(50)),
        ..AdvisorConfig::default()
    };
    let mut advisor = Advisor::new(vehicle, powertrain, config).unwrap();
    // About one SQP iteration at N = 400 on a loaded 2-core machine.
    let clock = Ticks(Cell::new(Duration::ZERO), Duration::from_millis(13));
    let t0 = 40_000.0;
    let state = |t: f64, v: f64, odo: f64| VehicleState {
        stamp_s: t,
        speed_mps: v,
        accel_mps2: 0.0,
        odometer_m: odo,
    };
    advisor.on_vehicle_state(t0, &state(t0, 0.0, 0.0), &clock);
    let target = StopTarget {
        stamp_s: t0,
        stop_id: 500,
        distance_m: 2000.0,
        avg_speed_mps: 10.0,
        arrival_time_s: 0.0,
        speed_limit_mps: 20.0,
    };
    let first = advisor.on_stop_target(t0, &target, &clock).unwrap();
    assert!(first.status.has_plan(), "{:?}", first.status);
    // The burst, as the node's worker sees it: each re-plan takes the latest state,
    // 0.6 s of simulated time after the previous one (the budget plus one iteration at
    // 10x simulated time).
    let mut statuses = Vec::new();
    for k in 0..33 {
        let t = 0.5 + 0.6 * k as f64;
        let a = advisor
            .on_vehicle_state(t0 + t, &state(t0 + t, 8.0, 8.0 * t), &clock)
            .expect("a re-plan period has passed");
        statuses.push((t, a.status, a.detail));
    }
    let bad: Vec<_> = statuses
        .iter()
        .filter(|(_, s, _)| !matches!(s, AdviceStatus::Optimal | AdviceStatus::Converging))
        .collect();
    assert!(bad.is_empty(), "{bad:?}");
}

/// A planner whose budget is `budget`.
fn budgeted(budget: Duration) -> Planner {
    Planner::new(SqpSettings {
        time_budget: Some(budget),
        ..SqpSettings::default()
    })
}

/// The budget bounds the whole cold plan: on a stopwatch that advances 1 ms at every
/// reading, a 40 ms budget ends the plan within a few readings of it (the SQP checks it
/// once per iteration; each of the plan's forty-odd SQP runs had it to itself before).
/// What comes out is within every constraint and says that it was cut short.
#[test]
fn a_budget_bounds_the_whole_cold_plan() {
    let p = problem("type1", "type3", 350.0, 7.0, 100);
    let step = Duration::from_millis(1);
    let free = Planner::default().plan_with_clock(&p, &Ticks(Cell::new(Duration::ZERO), step));
    let budget = Duration::from_millis(40);
    let plan = budgeted(budget).plan_with_clock(&p, &Ticks(Cell::new(Duration::ZERO), step));
    assert!(
        plan.result.iterations < free.result.iterations / 4,
        "{} SQP iterations against {} without a budget",
        plan.result.iterations,
        free.result.iterations
    );
    assert!(
        plan.result.solve_time <= budget + 10 * step,
        "{:?}",
        plan.result.solve_time
    );
    assert_eq!(plan.result.status, SqpStatus::TimeBudget);
    let violation = p.constraint_violation(&plan.result.profile).max();
    assert!(violation <= FEASIBLE_TOL, "violation {violation:e}");
    assert!(plan.result.energy.total_j >= free.result.energy.total_j * (1.0 - 1e-9));
}

/// However short the budget, a plan comes out: the better of the accelerate–cruise–brake
/// profile and the unpolished pulse-and-glide profiles tried, within every constraint.
#[test]
fn the_shortest_budget_still_gives_a_feasible_plan() {
    for (map, x) in [("type3", 350.0), ("type5", 2100.0), ("constant", 700.0)] {
        let p = problem("type2", map, x, 7.0, 300);
        let plan = budgeted(Duration::from_nanos(1)).plan_with_clock(
            &p,
            &Ticks(Cell::new(Duration::ZERO), Duration::from_millis(1)),
        );
        assert_eq!(plan.result.status, SqpStatus::TimeBudget, "{map}");
        let violation = p.constraint_violation(&plan.result.profile).max();
        assert!(violation <= FEASIBLE_TOL, "{map}: violation {violation:e}");
        let acb = p.accelerate_cruise_brake().expect("a cruise profile");
        let e_acb = p.energy_model().evaluate(&acb).total_j;
        assert!(
            plan.result.energy.total_j <= e_acb,
            "{map}: {} J > accelerate-cruise-brake {e_acb} J",
            plan.result.energy.total_j
        );
    }
}

/// A budget that does not run out loses nothing: every candidate of the plan without
/// a budget is still polished in full (and the budget's own first candidates, the best
/// unpolished profile and its polish, can only add to them). To 10⁻⁹: the budget's
/// candidates are solved first in the same QP workspace, which moves the last digits
/// of the later polishes (measured: 2·10⁻¹¹ relative on vehicle 1 / map type 2).
#[test]
fn a_budget_that_does_not_run_out_loses_nothing() {
    for (veh, map) in [
        ("type1", "type2"),
        ("type2", "type5"),
        ("type1", "loss-leaf"),
    ] {
        let p = problem(veh, map, 350.0, 7.0, 60);
        let clock = || Ticks(Cell::new(Duration::ZERO), Duration::from_micros(1));
        let free = Planner::default().plan_with_clock(&p, &clock());
        let plan = budgeted(Duration::from_secs(3600)).plan_with_clock(&p, &clock());
        assert_ne!(plan.result.status, SqpStatus::TimeBudget, "{veh}/{map}");
        assert!(
            plan.result.energy.total_j <= free.result.energy.total_j * (1.0 + 1e-9),
            "{veh}/{map}: {} J with the budget, {} J without",
            plan.result.energy.total_j,
            free.result.energy.total_j
        );
    }
}

/// A new segment's first plan under `first_plan_budget` comes out at once, cut short and
/// within every constraint; the next vehicle state, before the re-plan period, makes the
/// whole cold plan of the same request and continues from it. Under [`NoClock`] (replay,
/// simulation) the first plan is the whole plan and nothing else changes.
#[test]
fn a_cut_first_plan_is_followed_by_the_whole_plan_at_the_next_state() {
    let vehicle = Vehicle::load("type1").unwrap();
    let powertrain = Powertrain::load("type2", &vehicle.motor).unwrap();
    let config = AdvisorConfig {
        first_plan_budget: Some(Duration::from_millis(30)),
        ..AdvisorConfig::default()
    };
    let t0 = 500.0;
    let rest = VehicleState {
        stamp_s: t0,
        speed_mps: 0.0,
        accel_mps2: 0.0,
        odometer_m: 0.0,
    };
    let target = StopTarget {
        stamp_s: t0,
        stop_id: 7,
        distance_m: 350.0,
        avg_speed_mps: 7.0,
        arrival_time_s: 0.0,
        speed_limit_mps: 20.0,
    };
    // The reference: the same advisor on a stopwatch that never runs out.
    let mut free = Advisor::new(vehicle.clone(), powertrain.clone(), config.clone()).unwrap();
    free.on_vehicle_state(t0, &rest, &NoClock);
    let whole = free.on_stop_target(t0, &target, &NoClock).unwrap();
    assert_eq!(whole.status, AdviceStatus::Optimal, "{}", whole.detail);
    assert!(
        free.on_vehicle_state(t0, &rest, &NoClock).is_none(),
        "under NoClock nothing is left to do before the re-plan period"
    );
    // ... and that plan is the one without any budget, bit for bit.
    let unbudgeted = AdvisorConfig {
        first_plan_budget: None,
        ..config.clone()
    };
    let mut plain = Advisor::new(vehicle.clone(), powertrain.clone(), unbudgeted).unwrap();
    plain.on_vehicle_state(t0, &rest, &NoClock);
    let plain = plain.on_stop_target(t0, &target, &NoClock).unwrap();
    assert_eq!(plain.speeds_mps, whole.speeds_mps);
    assert_eq!(plain.iterations, whole.iterations);
    assert_eq!(
        plain.predicted_energy_j.to_bits(),
        whole.predicted_energy_j.to_bits()
    );

    // 1 ms per reading: the 30 ms budget cuts the cold plan after a few SQP runs.
    let clock = Ticks(Cell::new(Duration::ZERO), Duration::from_millis(1));
    let mut advisor = Advisor::new(vehicle, powertrain, config).unwrap();
    advisor.on_vehicle_state(t0, &rest, &clock);
    let first = advisor.on_stop_target(t0, &target, &clock).unwrap();
    assert_eq!(first.status, AdviceStatus::Converging, "{}", first.detail);
    assert!(
        first.detail.contains("first-plan budget"),
        "{}",
        first.detail
    );
    assert!(first.iterations < whole.iterations / 4);
    assert!(first.predicted_energy_j > whole.predicted_energy_j);
    assert_eq!(first.speeds_mps.len(), whole.speeds_mps.len());
    // The same state again (an ADAS repeating its inputs), no time passed: the whole plan.
    let second = advisor
        .on_vehicle_state(t0, &rest, &clock)
        .expect("the whole plan is due at the next state");
    assert!(
        second.detail.starts_with("whole first plan"),
        "{}",
        second.detail
    );
    assert!(second.status.has_plan(), "{:?}", second.status);
    assert!(
        second.iterations >= whole.iterations,
        "{} < {}",
        second.iterations,
        whole.iterations
    );
    let gap = second.predicted_energy_j / whole.predicted_energy_j - 1.0;
    assert!(
        gap.abs() <= 1e-3,
        "whole plan {gap:+e} from the unbudgeted one"
    );
    // From then on the re-plans are due by the period again.
    assert!(advisor.on_vehicle_state(t0 + 0.1, &rest, &clock).is_none());
    let third = advisor
        .on_vehicle_state(t0 + 0.5, &rest, &clock)
        .expect("a re-plan period has passed");
    assert!(
        third.status.has_plan(),
        "{:?}: {}",
        third.status,
        third.detail
    );
}
