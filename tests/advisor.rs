//! The receding-horizon advisor through its public API: closed-loop drives, the first
//! plan against a direct solve, every bad input's status, recovery, and no jitter.

use speed_advisor::advisor::{
    Advice, AdviceStatus, Advisor, AdvisorConfig, StopTarget, VehicleState,
};
use speed_advisor::map::Powertrain;
use speed_advisor::planner::Planner;
use speed_advisor::problem::{Problem, Request};
use speed_advisor::sqp::NoClock;
use speed_advisor::Vehicle;

fn advisor(map: &str) -> Advisor {
    let car = Vehicle::load("type1").unwrap();
    let pt = Powertrain::load(map, &car.motor).unwrap();
    Advisor::new(car, pt, AdvisorConfig::default()).unwrap()
}

fn target(stamp: f64, id: u32, distance: f64, avg: f64) -> StopTarget {
    StopTarget {
        stamp_s: stamp,
        stop_id: id,
        distance_m: distance,
        avg_speed_mps: avg,
        arrival_time_s: 0.0,
        speed_limit_mps: 20.0,
    }
}

fn state(stamp: f64, v: f64, odo: f64) -> VehicleState {
    VehicleState {
        stamp_s: stamp,
        speed_mps: v,
        accel_mps2: 0.0,
        odometer_m: odo,
    }
}

fn assert_finite(a: &Advice) {
    assert!(
        a.advised_speed_mps.is_finite()
            && a.predicted_energy_j.is_finite()
            && a.used_energy_j.is_finite()
    );
    assert!(
        a.speeds_mps
            .iter()
            .chain(&a.distances_to_go_m)
            .all(|x| x.is_finite()),
        "{a:?}"
    );
}

/// Drives a stop-to-stop segment following the advice exactly (10 Hz states); returns
/// the arrival time and every advice.
fn drive(adv: &mut Advisor, distance: f64, avg: f64, noise: f64) -> (Option<f64>, Vec<Advice>) {
    let mut out = Vec::new();
    let (mut v, mut odo) = (0.0f64, 0.0f64);
    let _ = adv.on_vehicle_state(0.0, &state(0.0, 0.0, 0.0), &NoClock);
    if let Some(a) = adv.on_stop_target(0.0, &target(0.0, 7, distance, avg), &NoClock) {
        out.push(a);
    }
    let mut plan: Option<Advice> = out.last().cloned();
    let dt = 0.1;
    for k in 1..=((distance / avg) * 10.0 * 1.5) as usize {
        let t = k as f64 * dt;
        let next = match &plan {
            Some(p) if !p.speeds_mps.is_empty() => {
                let prof = speed_advisor::SpeedProfile::new(p.dt_s, p.speeds_mps.clone());
                prof.speed_at(t - p.stamp_s)
            }
            _ => v,
        };
        odo += 0.5 * (v + next) * dt;
        v = next;
        let wobble = noise * ((k as f64) * 1.7).sin();
        if let Some(a) = adv.on_vehicle_state(t, &state(t, (v + wobble).max(0.0), odo), &NoClock) {
            assert_finite(&a);
            if a.status == AdviceStatus::Arrived {
                out.push(a);
                return (Some(t), out);
            }
            if a.status.has_plan() {
                plan = Some(a.clone());
            }
            out.push(a);
        }
    }
    (None, out)
}

#[test]
fn closed_loop_drive_arrives_on_time() {
    for map in ["type2", "type4", "loss-leaf"] {
        let mut adv = advisor(map);
        let (arrival, out) = drive(&mut adv, 350.0, 7.0, 0.0);
        let arrival =
            arrival.unwrap_or_else(|| panic!("{map}: never arrived; last {:?}", out.last()));
        assert!(
            (arrival - 50.0).abs() <= 1.0,
            "{map}: arrived at {arrival} s, target 50 s"
        );
        assert!(
            out.iter().filter(|a| a.status.has_plan()).count() > 50,
            "{map}: re-plans"
        );
        let bad: Vec<_> = out
            .iter()
            .filter(|a| {
                !matches!(
                    a.status,
                    AdviceStatus::Optimal | AdviceStatus::Converging | AdviceStatus::Arrived
                )
            })
            .collect();
        assert!(
            bad.is_empty(),
            "{map}: {:?}",
            bad.iter()
                .map(|a| (a.stamp_s, a.status, &a.detail))
                .collect::<Vec<_>>()
        );
        // Energy used plus predicted stays close to the first plan's prediction.
        let used = out.last().unwrap().used_energy_j;
        let first = out[0].predicted_energy_j;
        assert!(
            (used - first).abs() < 0.03 * first,
            "{map}: used {used} J, first plan {first} J"
        );
        // Grid-aligned re-plans are time-consistent: the warm start is already optimal.
        let its: Vec<usize> = out
            .iter()
            .filter(|a| a.status.has_plan())
            .skip(1)
            .map(|a| a.iterations)
            .collect();
        let mut sorted = its.clone();
        sorted.sort();
        assert!(
            sorted[sorted.len() / 2] <= 2,
            "{map}: median warm iterations {its:?}"
        );
    }
}

#[test]
fn first_plan_matches_a_direct_solve() {
    let mut adv = advisor("type2");
    let _ = adv.on_vehicle_state(0.0, &state(0.0, 0.0, 0.0), &NoClock);
    let a = adv
        .on_stop_target(0.0, &target(0.0, 1, 350.0, 7.0), &NoClock)
        .expect("plans at once");
    let car = Vehicle::load("type1").unwrap();
    let pt = Powertrain::load("type2", &car.motor).unwrap();
    let p = Problem::new(car, pt, Request::stop_to_stop(350.0, 7.0)).unwrap();
    let direct = Planner::default().plan(&p).result.energy.total_j;
    assert!(
        (a.predicted_energy_j - direct).abs() <= 0.01 * direct,
        "{} vs {direct}",
        a.predicted_energy_j
    );
    assert!(a.typical_energy_j > a.predicted_energy_j);
}

#[test]
fn bad_inputs_get_their_status_and_the_advisor_recovers() {
    let mut adv = advisor("type2");
    let c = &NoClock;
    // No target yet: states alone give no advice.
    assert!(adv
        .on_vehicle_state(0.0, &state(0.0, 0.0, 0.0), c)
        .is_none());
    let first = adv
        .on_stop_target(0.0, &target(0.0, 1, 350.0, 7.0), c)
        .unwrap();
    assert_eq!(first.status, AdviceStatus::Optimal);
    // NaN speed, infinite odometer: ignored with a status naming the field.
    let a = adv
        .on_vehicle_state(0.5, &state(0.5, f64::NAN, 0.0), c)
        .unwrap();
    assert_eq!(a.status, AdviceStatus::InvalidInput);
    assert!(a.detail.contains("speed_mps"), "{}", a.detail);
    let a = adv
        .on_vehicle_state(0.6, &state(0.6, 1.0, f64::INFINITY), c)
        .unwrap();
    assert!(a.detail.contains("odometer_m"), "{}", a.detail);
    assert_finite(&a);
    // Negative distance and missing speed and arrival.
    let a = adv
        .on_stop_target(0.7, &target(0.7, 1, -3.0, 7.0), c)
        .unwrap();
    assert_eq!(a.status, AdviceStatus::InvalidInput);
    assert!(a.detail.contains("distance_m"));
    let a = adv
        .on_stop_target(0.7, &target(0.7, 1, 300.0, 0.0), c)
        .unwrap();
    assert_eq!(a.status, AdviceStatus::InvalidInput);
    // The segment survived: a valid state re-plans.
    let a = adv.on_vehicle_state(1.0, &state(1.0, 2.0, 1.0), c).unwrap();
    assert!(a.status.has_plan(), "{a:?}");
    // Stale: no state for more than 1 s.
    assert_eq!(adv.on_tick(2.5).unwrap().status, AdviceStatus::Stale);
    assert!(adv.on_tick(2.6).is_none(), "reported once");
    let a = adv.on_vehicle_state(2.7, &state(2.7, 3.0, 4.0), c).unwrap();
    assert!(a.status.has_plan(), "recovers: {a:?}");
    // Time going backwards resets the segment.
    let a = adv.on_vehicle_state(1.5, &state(1.5, 3.0, 4.0), c).unwrap();
    assert_eq!(a.status, AdviceStatus::TimeWentBackwards);
    assert_eq!(adv.stop_id(), None);
    // A new target restarts (once a state is known again); the stop then passed by
    // 10 m ends the segment.
    assert!(
        adv.on_stop_target(2.8, &target(2.8, 2, 100.0, 5.0), c)
            .is_none(),
        "waits for a state"
    );
    let a = adv.on_vehicle_state(3.0, &state(3.0, 3.0, 4.0), c).unwrap();
    assert!(a.status.has_plan());
    let a = adv
        .on_vehicle_state(3.5, &state(3.5, 3.0, 4.0 + 110.0), c)
        .unwrap();
    assert_eq!(a.status, AdviceStatus::StopPassed);
    assert_eq!(adv.stop_id(), None);
    // Unreachable: 350 m at 25 m/s average; the plan arrives as early as it can.
    let a = adv
        .on_stop_target(4.0, &target(4.0, 3, 350.0, 25.0), c)
        .unwrap();
    assert_eq!(a.status, AdviceStatus::Unreachable);
    assert!(
        !a.speeds_mps.is_empty() && a.detail.contains("cannot reach"),
        "{a:?}"
    );
    assert_finite(&a);
}

#[test]
fn small_input_noise_does_not_make_the_advice_jump() {
    let mut adv = advisor("type2");
    let (_, out) = drive(&mut adv, 350.0, 7.0, 0.05);
    let shown: Vec<f64> = out
        .iter()
        .filter(|a| a.status.has_plan())
        .map(|a| a.advised_speed_mps)
        .collect();
    // Consecutive advised speeds either stay put or move by more than the dead band
    // (a real change of plan), never by a noise-sized step.
    let jitter = shown
        .windows(2)
        .filter(|w| (w[1] - w[0]).abs() > 0.0 && (w[1] - w[0]).abs() < 0.1)
        .count();
    assert_eq!(jitter, 0, "{shown:?}");
    let changes = shown.windows(2).filter(|w| w[1] != w[0]).count();
    assert!(
        changes < shown.len() / 2,
        "{changes} changes in {} advices",
        shown.len()
    );
}

mod adversarial {
    use super::*;
    use proptest::prelude::*;

    #[derive(Debug, Clone)]
    enum Event {
        Target {
            dt: f64,
            id: u32,
            distance: f64,
            avg: f64,
        },
        State {
            dt: f64,
            v: f64,
            dodo: f64,
        },
        Tick {
            dt: f64,
        },
    }

    fn weird() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => -5.0f64..400.0,
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => Just(f64::NEG_INFINITY),
            1 => Just(0.0),
            1 => Just(1e12),
        ]
    }

    fn event() -> impl Strategy<Value = Event> {
        prop_oneof![
            1 => (-1.0f64..2.0, 0u32..3, weird(), weird()).prop_map(|(dt, id, distance, avg)| Event::Target { dt, id, distance, avg: avg / 20.0 }),
            4 => (-0.5f64..1.0, weird(), weird()).prop_map(|(dt, v, dodo)| Event::State { dt, v: v / 20.0, dodo: dodo / 50.0 }),
            1 => (0.0f64..3.0).prop_map(|dt| Event::Tick { dt }),
        ]
    }

    proptest! {
        // 48 cases in the suite (about 2 s); PROPTEST_CASES raises it (300 cases: 12 s).
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
        /// Random event sequences (NaN, ±inf, negative, huge values, time jumping back):
        /// no panic, every output finite, every plan non-negative and at rest at the end.
        #[test]
        fn no_panic_and_finite_outputs(events in proptest::collection::vec(event(), 1..25)) {
            let mut adv = advisor("type2");
            let (mut t, mut odo) = (0.0f64, 0.0f64);
            for e in events {
                let out = match e {
                    Event::Target { dt, id, distance, avg } => {
                        t += dt;
                        adv.on_stop_target(t, &target(t, id, distance.min(400.0), avg), &NoClock)
                    }
                    Event::State { dt, v, dodo } => {
                        t += dt;
                        odo += dodo;
                        adv.on_vehicle_state(t, &state(t, v, odo), &NoClock)
                    }
                    Event::Tick { dt } => {
                        t += dt;
                        adv.on_tick(t)
                    }
                };
                if let Some(a) = out {
                    assert_finite(&a);
                    if !a.speeds_mps.is_empty() {
                        prop_assert!(a.speeds_mps.iter().all(|&v| v >= 0.0));
                        prop_assert!(a.speeds_mps.last().copied().unwrap_or(0.0).abs() < 1e-6);
                    }
                }
            }
        }
    }
}

#[test]
fn a_stop_reached_is_not_restarted_by_targets_repeating_its_id() {
    let mut adv = advisor("type4");
    let (arrived, _) = drive(&mut adv, 150.0, 6.0, 0.0);
    let t = arrived.expect("arrives");
    // The ADAS keeps announcing stop 7 (1 m to go) while the car stands at it.
    let again = adv.on_stop_target(t + 0.5, &target(t + 0.5, 7, 1.0, 6.0), &NoClock);
    assert!(again.is_none(), "{again:?}");
    let odo = 150.0;
    let idle = adv.on_vehicle_state(t + 1.0, &state(t + 1.0, 0.0, odo), &NoClock);
    assert!(idle.is_none(), "no segment, no advice: {idle:?}");
    assert_eq!(adv.stop_id(), None);
    // The next stop starts a segment and gets a plan.
    let next = adv
        .on_stop_target(t + 2.0, &target(t + 2.0, 8, 200.0, 7.0), &NoClock)
        .expect("a plan for the next stop");
    assert!(next.status.has_plan() && next.stop_id == 8, "{next:?}");
}

/// Drives `route` in closed loop with the simulator's lagging driver (0.7 s) and returns
/// every advice with the leg results.
fn simulate(
    mut adv: Advisor,
    car: &Vehicle,
    map: &str,
    route: &str,
) -> (Vec<Advice>, Vec<speed_advisor::sim::LegResult>) {
    use speed_advisor::sim::{Route, SimConfig, SimEvent, Simulator};
    let pt = Powertrain::load(map, &car.motor).unwrap();
    let route = Route::from_csv_str(route, "test").unwrap();
    let mut sim = Simulator::new(car.clone(), pt, route, SimConfig::default()).unwrap();
    let mut out = Vec::new();
    while let Some((t, ev)) = sim.next_event() {
        let a = match &ev {
            SimEvent::StopTarget(m) => adv.on_stop_target(t, &m.to_advisor(), &NoClock),
            SimEvent::VehicleState(m) => adv.on_vehicle_state(t, &m.to_advisor(), &NoClock),
        };
        if let Some(a) = a {
            assert_finite(&a);
            sim.on_advice(&a);
            out.push(a);
        }
    }
    (out, sim.results().to_vec())
}

/// The largest violation of any constraint by an advised plan, on the problem it solves:
/// from its first speed over its distance to go, in its duration, at the speed limit.
///
/// The braking profile published when the stop is closer than the braking distance
/// (no problem can be posed) is checked against `d_max` only.
fn plan_violation(car: &Vehicle, map: &str, a: &Advice, v_max: f64) -> f64 {
    let pt = Powertrain::load(map, &car.motor).unwrap();
    let n = a.speeds_mps.len() - 1;
    if a.detail.contains("braking at d_max") {
        return a
            .speeds_mps
            .windows(2)
            .map(|w| (w[0] - w[1]) / a.dt_s - car.max_decel_mps2)
            .fold(0.0, f64::max);
    }
    let req = Request {
        distance_m: a.distances_to_go_m[0],
        duration_s: n as f64 * a.dt_s,
        v0_mps: a.speeds_mps[0],
        v_max_mps: v_max,
        grid: speed_advisor::problem::Grid::Steps(n),
        ..Request::stop_to_stop(1.0, 1.0)
    };
    // A plan within every constraint makes its own problem pass the reachability check
    // (the fastest profile is the largest feasible speed at every node).
    let p = Problem::new(car.clone(), pt, req)
        .unwrap_or_else(|e| panic!("{} at {} s: {e}", a.status.as_str(), a.stamp_s));
    let profile = speed_advisor::SpeedProfile::new(a.dt_s, a.speeds_mps.clone());
    p.constraint_violation(&profile).max()
}

#[test]
fn a_leg_just_beyond_the_motor_power_is_unreachable_not_a_fallback() {
    // 2 km at a 30 m/s speed limit: the fastest profile within a_max, d_max and v_max
    // averages 25.83 m/s, within type 1's 80 kW (and 50 kW of regeneration) 25.48 m/s.
    // The leg asks 25.45 m/s: feasible at the start, but the driver's 0.7 s lag makes the
    // remaining time infeasible, because of the motor only.
    let car = Vehicle::load("type1").unwrap();
    let pt = Powertrain::load("type2", &car.motor).unwrap();
    let v_max = 30.0;
    let req = |avg: f64| Request {
        v_max_mps: v_max,
        ..Request::stop_to_stop(2000.0, avg)
    };
    let limit = match Problem::new(car.clone(), pt.clone(), req(25.6)) {
        Err(speed_advisor::problem::ProblemError::TooFast { limit, .. }) => limit,
        other => panic!("{other:?}"),
    };
    assert!(limit.to_string().contains("peak_power_w"), "{limit}");
    assert!(Problem::new(car.clone(), pt, req(25.45)).is_ok());
    let config = AdvisorConfig {
        default_speed_limit_mps: v_max,
        ..AdvisorConfig::default()
    };
    let adv = Advisor::new(
        car.clone(),
        Powertrain::load("type2", &car.motor).unwrap(),
        config,
    )
    .unwrap();
    let (out, legs) = simulate(adv, &car, "type2", "2000,25.45,5\n");
    assert_eq!(legs.len(), 1);
    assert_eq!(
        legs[0].outcome,
        speed_advisor::sim::LegOutcome::Arrived,
        "{legs:?}"
    );
    let plans: Vec<&Advice> = out.iter().filter(|a| a.status.has_plan()).collect();
    assert!(plans.len() > 100, "{} plans", plans.len());
    for a in &plans {
        assert!(
            matches!(
                a.status,
                AdviceStatus::Optimal | AdviceStatus::Converging | AdviceStatus::Unreachable
            ),
            "{} at {} s: {}",
            a.status.as_str(),
            a.stamp_s,
            a.detail
        );
        let viol = plan_violation(&car, "type2", a, v_max);
        assert!(
            viol <= 1e-6,
            "{} at {} s violates a constraint by {viol}",
            a.status.as_str(),
            a.stamp_s
        );
    }
    // The lag made it unreachable, and the advice says which limit.
    let unreachable: Vec<&&Advice> = plans
        .iter()
        .filter(|a| a.status == AdviceStatus::Unreachable)
        .collect();
    assert!(!unreachable.is_empty());
    assert!(
        unreachable
            .iter()
            .any(|a| a.detail.contains("motor.peak_power_w = 80000 W")),
        "{:?}",
        unreachable.iter().map(|a| &a.detail).collect::<Vec<_>>()
    );
}

#[test]
fn the_ftp75_long_leg_re_plans_within_the_envelope_after_the_drivers_lag() {
    // The FTP-75's 3.2 km leg at 18.56 m/s (type 1, map type 2): the first plan
    // accelerates at the torque limit; the driver starts 0.7 s late, and the plan shifted
    // to their speed asks for more than 280 N·m. Those warm re-plans used to end 1.4 %
    // outside the envelope and fall back to the default profile.
    let car = Vehicle::load("type1").unwrap();
    let adv = advisor("type2");
    let (out, legs) = simulate(adv, &car, "type2", "3154.857,18.558,5\n");
    assert_eq!(legs[0].outcome, speed_advisor::sim::LegOutcome::Arrived);
    for a in out.iter().filter(|a| a.status.has_plan()) {
        assert!(
            !matches!(
                a.status,
                AdviceStatus::FallbackDefault | AdviceStatus::FallbackPrevious
            ),
            "{} at {} s: {}",
            a.status.as_str(),
            a.stamp_s,
            a.detail
        );
        let viol = plan_violation(&car, "type2", a, 20.0);
        assert!(
            viol <= 1e-6,
            "{} at {} s: {viol}",
            a.status.as_str(),
            a.stamp_s
        );
    }
}

#[test]
fn re_plans_hold_the_solved_plan_while_the_vehicle_is_on_it() {
    let car = Vehicle::load("type1").unwrap();
    let run = |config: AdvisorConfig| {
        let pt = Powertrain::load("type2", &car.motor).unwrap();
        let mut adv = Advisor::new(car.clone(), pt, config).unwrap();
        drive(&mut adv, 350.0, 7.0, 0.0)
    };
    let (arrival, held_run) = run(AdvisorConfig::default());
    assert!((arrival.expect("arrives") - 50.0).abs() <= 1.0);
    let plans: Vec<&Advice> = held_run.iter().filter(|a| a.status.has_plan()).collect();
    let held: Vec<&&Advice> = plans.iter().filter(|a| a.held).collect();
    // Following the plan exactly, every re-plan holds except one every `max_hold_s`
    // (5 s, i.e. every tenth at 0.5 s) and the ends.
    assert!(
        held.len() * 10 >= plans.len() * 7,
        "{} of {} plans held",
        held.len(),
        plans.len()
    );
    for a in &held {
        assert_eq!(a.iterations, 0, "{a:?}");
        assert_eq!(a.status, AdviceStatus::Optimal);
        assert!(a.detail.starts_with("held"), "{}", a.detail);
    }
    // Held or solved, every published plan is within every constraint.
    for a in &plans {
        let v = plan_violation(&car, "type2", a, 20.0);
        assert!(v <= 1e-6, "{} at {} s: violation {v}", a.detail, a.stamp_s);
    }
    // The same drive solving at every re-plan uses no less energy, to within 0.5 %.
    let (_, solved_run) = run(AdvisorConfig {
        hold_speed_tol_mps: 0.0,
        ..AdvisorConfig::default()
    });
    assert!(solved_run.iter().all(|a| !a.held));
    let used = |r: &[Advice]| r.last().unwrap().used_energy_j;
    let (h, s) = (used(&held_run), used(&solved_run));
    assert!(h <= s * 1.005, "held {h} J, solved {s} J");
}

#[test]
fn a_vehicle_off_its_plan_gets_a_solve_not_a_hold() {
    let mut adv = advisor("type2");
    let _ = adv.on_vehicle_state(0.0, &state(0.0, 0.0, 0.0), &NoClock);
    let first = adv
        .on_stop_target(0.0, &target(0.0, 7, 350.0, 7.0), &NoClock)
        .unwrap();
    let prof = speed_advisor::SpeedProfile::new(first.dt_s, first.speeds_mps.clone());
    // On the plan at 0.5 s: held.
    let on = adv
        .on_vehicle_state(
            0.5,
            &state(0.5, prof.speed_at(0.5), prof.distance_at(0.5)),
            &NoClock,
        )
        .unwrap();
    assert!(on.held && on.iterations == 0, "{on:?}");
    // 0.5 m/s slower than the plan at 1 s: solved again.
    let off = adv
        .on_vehicle_state(
            1.0,
            &state(1.0, prof.speed_at(1.0) - 0.5, prof.distance_at(1.0)),
            &NoClock,
        )
        .unwrap();
    assert!(!off.held && off.iterations >= 1, "{off:?}");
    assert_eq!(off.status, AdviceStatus::Optimal, "{}", off.detail);
    // 3 m behind the new plan at 1.5 s (beyond the 2 m tolerance), at its speed: solved.
    let odo_1 = prof.distance_at(1.0);
    let replanned = speed_advisor::SpeedProfile::new(off.dt_s, off.speeds_mps.clone());
    let odo = odo_1 + replanned.distance_at(0.5) - 3.0;
    let behind = adv
        .on_vehicle_state(1.5, &state(1.5, replanned.speed_at(0.5), odo), &NoClock)
        .unwrap();
    assert!(!behind.held, "{behind:?}");
}
