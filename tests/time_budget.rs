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

use speed_advisor::advisor::{AdviceStatus, Advisor, AdvisorConfig, StopTarget, VehicleState};
use speed_advisor::map::Powertrain;
use speed_advisor::sqp::Stopwatch;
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
