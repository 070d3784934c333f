//! Adversarial property test of the advisor: random sequences of `StopTarget`,
//! `VehicleState` and clock ticks with new and repeated stop ids, NaN, ±inf, negative,
//! zero and huge values, and time stamps that repeat, gap, jump ahead and jump back (a
//! looping bag). After every event:
//!
//! - nothing panics and every number in the advice is finite;
//! - every plan satisfies every constraint of the problem it claims to solve (shape,
//!   start speed, rest at the end, speed limit, acceleration limits, motor envelope),
//!   and a plan published as valid (`OPTIMAL`, `CONVERGING`, `FALLBACK_*`) covers the
//!   distance to the stop;
//! - an invalid input gets `INVALID_INPUT` naming the field, time going backwards gets
//!   `TIME_WENT_BACKWARDS`, and a valid input gets neither;
//!
//! and after the sequence a clean segment gets valid plans again.
//!
//! Cases: `PROPTEST_CASES` (default 64, for CI). Outside CI:
//! `PROPTEST_CASES=100000 cargo test --release --test advisor_adversarial`.
//! Planning is kept cheap: stops within 40 m at ≥ 2 m/s and Δt = 1 s (N ≤ 20 steps),
//! except for the huge values, which are rejected or capped before any planning.

use proptest::prelude::*;
use speed_advisor::advisor::{
    Advice, AdviceStatus, Advisor, AdvisorConfig, StopTarget, VehicleState,
};
use speed_advisor::map::Powertrain;
use speed_advisor::problem::{Grid, Problem, Request, MAX_STEPS};
use speed_advisor::sqp::NoClock;
use speed_advisor::{SpeedProfile, Vehicle};

const DEFAULT_LIMIT: f64 = 20.0;

/// A value from `normal` most of the time, else one of the adversarial ones.
fn wild(normal: std::ops::Range<f64>) -> impl Strategy<Value = f64> {
    prop_oneof![
        12 => normal,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => -1e3..-1e-3,
        1 => prop_oneof![Just(1e6), Just(1e12), Just(1e300), Just(f64::MAX)],
    ]
}

/// A time step between events: regular, duplicated, a gap, a jump ahead, a jump back,
/// or a non-finite stamp.
fn time_step() -> impl Strategy<Value = f64> {
    prop_oneof![
        12 => 0.05..1.2,
        2 => Just(0.0),
        2 => 1.5..8.0,
        1 => Just(1e6),
        2 => -300.0..-1e-3,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
    ]
}

#[derive(Debug, Clone)]
enum Event {
    Stop {
        dt: f64,
        id: u32,
        distance: f64,
        avg: f64,
        arrival_in: f64,
        limit: f64,
    },
    State {
        dt: f64,
        speed: f64,
        accel: f64,
        odo_step: f64,
    },
    /// A vehicle state on the last published plan (speed and distance as it predicts
    /// for the new stamp), off it by these amounts: exercises the advisor's holds.
    Follow { dt: f64, dv: f64, dx: f64 },
    /// A clock tick, with the node's `now` off the message stamps by this much.
    Tick { dt: f64 },
}

fn event() -> impl Strategy<Value = Event> {
    let stop = (
        time_step(),
        prop_oneof![3 => 1u32..4, 1 => any::<u32>()],
        wild(0.5..40.0),
        wild(2.0..15.0),
        prop_oneof![4 => Just(0.0), 1 => wild(1.0..30.0)],
        prop_oneof![2 => Just(DEFAULT_LIMIT), 1 => wild(3.0..25.0)],
    )
        .prop_map(|(dt, id, distance, avg, arrival_in, limit)| Event::Stop {
            dt,
            id,
            distance,
            avg,
            arrival_in,
            limit,
        });
    let state = (
        time_step(),
        wild(0.0..15.0),
        wild(-3.0..3.0),
        prop_oneof![6 => 0.0..8.0, 1 => wild(-5.0..50.0)],
    )
        .prop_map(|(dt, speed, accel, odo_step)| Event::State {
            dt,
            speed,
            accel,
            odo_step,
        });
    let follow = (
        time_step(),
        prop_oneof![2 => Just(0.0), 1 => -0.3..0.3],
        prop_oneof![2 => Just(0.0), 1 => -3.0..3.0],
    )
        .prop_map(|(dt, dv, dx)| Event::Follow { dt, dv, dx });
    prop_oneof![
        3 => stop,
        6 => state,
        3 => follow,
        1 => time_step().prop_map(|dt| Event::Tick { dt }),
    ]
}

fn advisor() -> (Advisor, Vehicle, Powertrain) {
    let car = Vehicle::load("type1").unwrap();
    let pt = Powertrain::load("type2", &car.motor).unwrap();
    let config = AdvisorConfig {
        dt_s: 1.0,
        replan_period_s: 1.0,
        ..AdvisorConfig::default()
    };
    let adv = Advisor::new(car.clone(), pt.clone(), config).unwrap();
    (adv, car, pt)
}

fn finite(a: &Advice) -> bool {
    [
        a.stamp_s,
        a.dt_s,
        a.advised_speed_mps,
        a.predicted_energy_j,
        a.used_energy_j,
        a.typical_energy_j,
        a.solve_time.as_secs_f64(),
    ]
    .iter()
    .chain(&a.speeds_mps)
    .chain(&a.distances_to_go_m)
    .all(|x| x.is_finite())
}

/// Every constraint of the plan's own problem: the profile as given, from its first
/// speed, over its own distance and duration, under `limit`.
fn check_plan(a: &Advice, car: &Vehicle, pt: &Powertrain, limit: f64) -> Result<(), String> {
    let v = &a.speeds_mps;
    let d = &a.distances_to_go_m;
    if v.len() < 2 || v.len() != d.len() || a.dt_s.is_nan() || a.dt_s <= 0.0 {
        return Err(format!(
            "shape: {} speeds, {} distances, dt {}",
            v.len(),
            d.len(),
            a.dt_s
        ));
    }
    let profile = SpeedProfile::new(a.dt_s, v.clone());
    let n = v.len() - 1;
    let request = Request {
        distance_m: profile.distance_m(),
        duration_s: a.dt_s * n as f64,
        v0_mps: v[0],
        v_max_mps: limit,
        grid: Grid::Steps(n),
        grade_rad: 0.0,
        penalty: Default::default(),
        initial_torque_nm: 0.0,
    };
    let tol = 1e-6;
    match Problem::new(car.clone(), pt.clone(), request.clone()) {
        Ok(p) => {
            let rep = p.constraint_violation(&profile);
            if !rep.is_feasible(tol) {
                return Err(format!("constraint violation {rep:?}"));
            }
        }
        // A plan braking at exactly d_max from the start can sit on the feasibility
        // boundary; check its bounds by hand.
        Err(e) => {
            let (a_max, d_max) = (car.max_accel_mps2, car.max_decel_mps2);
            let ok_speed = v.iter().all(|&s| s >= -tol && s <= limit + tol);
            let ok_accel = v.windows(2).all(|w| {
                (w[1] - w[0]) / a.dt_s <= a_max + tol && (w[0] - w[1]) / a.dt_s <= d_max + tol
            });
            if !(ok_speed && ok_accel && v[n].abs() <= tol) {
                return Err(format!("no problem ({e}) and bounds violated"));
            }
        }
    }
    if d.windows(2).any(|w| w[1] > w[0] + 1e-9) || d.iter().any(|&x| x < 0.0) {
        return Err(format!(
            "distances to go not non-increasing and >= 0: {d:?}"
        ));
    }
    if matches!(
        a.status,
        AdviceStatus::Optimal
            | AdviceStatus::Converging
            | AdviceStatus::FallbackPrevious
            | AdviceStatus::FallbackDefault
    ) {
        // Covers the distance to the stop (an end-of-stop braking may overshoot by up to
        // the arrival tolerance).
        let short = d[0] - profile.distance_m();
        if !(-2.0 - 1e-6..=1e-3).contains(&short) {
            return Err(format!(
                "{} plan covers {:.3} m of {:.3} m to go",
                a.status.as_str(),
                profile.distance_m(),
                d[0]
            ));
        }
    }
    Ok(())
}

/// The advisor's time check, mirrored: `Err(word the detail must contain)` when the
/// event must be rejected for its time.
fn time_verdict(now: f64, stamp: f64, last: &mut f64) -> Option<(AdviceStatus, &'static str)> {
    if !now.is_finite() || !stamp.is_finite() {
        return Some((AdviceStatus::InvalidInput, "time"));
    }
    let back = stamp + 1e-6 < *last;
    *last = stamp;
    back.then_some((AdviceStatus::TimeWentBackwards, "backwards"))
}

/// Runs one sequence and checks every advice; returns how many plans were held.
fn run(events: &[Event]) -> Result<usize, TestCaseError> {
    let (mut adv, car, pt) = advisor();
    let (mut t, mut odo) = (100.0f64, 0.0f64);
    let mut last_stamp = f64::NEG_INFINITY;
    let mut limit = DEFAULT_LIMIT;
    // The last advice with a plan, and the odometer when it came.
    let mut last_plan: Option<(Advice, f64)> = None;
    let mut held = 0usize;
    for (k, ev) in events.iter().enumerate() {
        // A follower's state is an ordinary state (without a plan, one at rest).
        let follow;
        let ev = match *ev {
            Event::Follow { dt, dv, dx } => {
                let (speed, odo_step) = match &last_plan {
                    Some((a, odo_at)) if t.is_finite() => {
                        let p = SpeedProfile::new(a.dt_s, a.speeds_mps.clone());
                        let tau = t + dt - a.stamp_s;
                        (p.speed_at(tau) + dv, odo_at + p.distance_at(tau) + dx - odo)
                    }
                    _ => (0.0, 0.0),
                };
                follow = Event::State {
                    dt,
                    speed,
                    accel: 0.0,
                    odo_step,
                };
                &follow
            }
            _ => ev,
        };
        let step = |t: &mut f64, dt: f64| -> f64 {
            let s = *t + dt;
            if s.is_finite() {
                *t = s;
            }
            s
        };
        let (out, expected) = match *ev {
            Event::Stop {
                dt,
                id,
                distance,
                avg,
                arrival_in,
                limit: lim,
            } => {
                let stamp = step(&mut t, dt);
                let msg = StopTarget {
                    stamp_s: stamp,
                    stop_id: id,
                    distance_m: distance,
                    avg_speed_mps: avg,
                    arrival_time_s: if arrival_in == 0.0 {
                        0.0
                    } else {
                        t + arrival_in
                    },
                    speed_limit_mps: lim,
                };
                let seg_before = adv.stop_id();
                let has_speed = avg.is_finite() && avg > 0.0;
                let has_arrival = msg.arrival_time_s.is_finite() && msg.arrival_time_s > 0.0;
                let expected = time_verdict(stamp, stamp, &mut last_stamp).or(
                    if !distance.is_finite() || distance < 0.0 {
                        Some((AdviceStatus::InvalidInput, "distance_m"))
                    } else if (!has_speed && !has_arrival) || !avg.is_finite() {
                        Some((AdviceStatus::InvalidInput, "avg_speed_mps"))
                    } else {
                        // Too far to plan (MAX_STEPS steps of 1 s): in time for a new
                        // segment, in distance at the speed limit for any.
                        let lim_eff = if lim.is_finite() && lim > 0.0 {
                            lim
                        } else {
                            DEFAULT_LIMIT
                        };
                        let v_fast = lim_eff.min(car.top_speed_mps());
                        let horizon = MAX_STEPS as f64;
                        let dur = if has_arrival {
                            msg.arrival_time_s - stamp
                        } else {
                            distance / avg
                        };
                        let new_seg = seg_before != Some(id);
                        ((new_seg && dur > horizon) || distance / v_fast > 0.5 * horizon)
                            .then_some((AdviceStatus::InvalidInput, "distance_m"))
                    },
                );
                if expected.is_none() {
                    limit = if lim.is_finite() && lim > 0.0 {
                        lim
                    } else {
                        DEFAULT_LIMIT
                    };
                }
                (adv.on_stop_target(stamp, &msg, &NoClock), expected)
            }
            Event::State {
                dt,
                speed,
                accel,
                odo_step,
            } => {
                let stamp = step(&mut t, dt);
                odo += odo_step;
                let msg = VehicleState {
                    stamp_s: stamp,
                    speed_mps: speed,
                    accel_mps2: accel,
                    odometer_m: odo,
                };
                let expected = time_verdict(stamp, stamp, &mut last_stamp).or_else(|| {
                    [
                        ("speed_mps", speed),
                        ("accel_mps2", accel),
                        ("odometer_m", odo),
                    ]
                    .into_iter()
                    .find(|(_, v)| !v.is_finite())
                    .map(|(f, _)| (AdviceStatus::InvalidInput, f))
                    .or((!(-0.5..=100.0).contains(&speed))
                        .then_some((AdviceStatus::InvalidInput, "speed_mps")))
                });
                if !odo.is_finite() {
                    odo = 0.0;
                }
                (adv.on_vehicle_state(stamp, &msg, &NoClock), expected)
            }
            Event::Tick { dt } => {
                let now = t + dt;
                (adv.on_tick(now), None)
            }
            Event::Follow { .. } => unreachable!("mapped to a state above"),
        };
        let ctx = || format!("event {k} {ev:?}");
        match (&out, expected) {
            (Some(a), Some((status, word))) => prop_assert!(
                a.status == status && a.detail.contains(word),
                "{}: expected {} naming `{word}`, got {} `{}`",
                ctx(),
                status.as_str(),
                a.status.as_str(),
                a.detail
            ),
            (None, Some((status, _))) => {
                prop_assert!(
                    false,
                    "{}: expected {}, got nothing",
                    ctx(),
                    status.as_str()
                )
            }
            (Some(a), None) => prop_assert!(
                !matches!(
                    a.status,
                    AdviceStatus::InvalidInput | AdviceStatus::TimeWentBackwards
                ),
                "{}: a valid input got {} `{}`",
                ctx(),
                a.status.as_str(),
                a.detail
            ),
            (None, None) => {}
        }
        if let Some(a) = &out {
            prop_assert!(finite(a), "{}: non-finite advice {a:?}", ctx());
            if a.status.has_plan() {
                if let Err(e) = check_plan(a, &car, &pt, limit) {
                    prop_assert!(false, "{}: {} plan: {e}; {a:?}", ctx(), a.status.as_str());
                }
                held += usize::from(a.held);
                last_plan = Some((a.clone(), odo));
            }
        }
    }

    // Recovery: a clean segment after whatever came before.
    let t0 = t.max(last_stamp).max(0.0) + 10.0;
    let odo0 = if odo.is_finite() { odo } else { 0.0 };
    let first = adv.on_vehicle_state(
        t0,
        &VehicleState {
            stamp_s: t0,
            speed_mps: 0.0,
            accel_mps2: 0.0,
            odometer_m: odo0,
        },
        &NoClock,
    );
    prop_assert!(
        first.as_ref().is_none_or(|a| !matches!(
            a.status,
            AdviceStatus::InvalidInput | AdviceStatus::TimeWentBackwards
        )),
        "recovery state rejected: {first:?}"
    );
    let target = StopTarget {
        stamp_s: t0,
        stop_id: 1_000_000,
        distance_m: 60.0,
        avg_speed_mps: 5.0,
        arrival_time_s: 0.0,
        speed_limit_mps: 20.0,
    };
    let plans = [
        adv.on_stop_target(t0, &target, &NoClock),
        adv.on_vehicle_state(
            t0 + 1.0,
            &VehicleState {
                stamp_s: t0 + 1.0,
                speed_mps: 0.5,
                accel_mps2: 0.5,
                odometer_m: odo0 + 0.25,
            },
            &NoClock,
        ),
    ];
    for p in plans {
        let a = p.ok_or_else(|| TestCaseError::fail("no plan after recovery"))?;
        prop_assert!(
            matches!(a.status, AdviceStatus::Optimal | AdviceStatus::Converging),
            "recovery: {} `{}`",
            a.status.as_str(),
            a.detail
        );
        prop_assert!(finite(&a));
        if let Err(e) = check_plan(&a, &car, &pt, 20.0) {
            prop_assert!(false, "recovery plan: {e}");
        }
    }
    Ok(held)
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(64)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        max_shrink_iters: 2000,
        ..ProptestConfig::default()
    })]

    #[test]
    fn adversarial_event_sequences(events in prop::collection::vec(event(), 1..16)) {
        run(&events)?;
    }
}

/// The follower events do reach the advisor's holds: a stop, then states on its plan
/// (some of them off it by more than the tolerances).
#[test]
fn follower_states_exercise_the_holds() {
    let mut events = vec![
        Event::State {
            dt: 0.1,
            speed: 0.0,
            accel: 0.0,
            odo_step: 0.0,
        },
        Event::Stop {
            dt: 0.1,
            id: 1,
            distance: 38.0,
            avg: 3.0,
            arrival_in: 0.0,
            limit: DEFAULT_LIMIT,
        },
    ];
    for k in 0..12 {
        let (dv, dx) = if k % 4 == 3 { (0.25, 0.0) } else { (0.0, 0.0) };
        events.push(Event::Follow { dt: 1.0, dv, dx });
    }
    let held = run(&events).unwrap();
    assert!(held >= 5, "{held} plans held");
}

/// Regression cases found by the property test, kept as plain tests.
#[test]
fn huge_distance_is_not_planned_as_a_valid_plan() {
    let (mut adv, _, _) = advisor();
    let _ = adv.on_vehicle_state(
        1.0,
        &VehicleState {
            stamp_s: 1.0,
            speed_mps: 3.0,
            accel_mps2: 0.0,
            odometer_m: 0.0,
        },
        &NoClock,
    );
    for d in [1e6, 1e12, 1e300, f64::MAX] {
        let a = adv.on_stop_target(
            2.0,
            &StopTarget {
                stamp_s: 2.0,
                stop_id: d.log10() as u32,
                distance_m: d,
                avg_speed_mps: 7.0,
                arrival_time_s: 0.0,
                speed_limit_mps: 20.0,
            },
            &NoClock,
        );
        let a = a.expect("advice");
        assert!(finite(&a), "{a:?}");
        assert_eq!(a.status, AdviceStatus::InvalidInput, "{d}: {}", a.detail);
        assert!(
            a.detail.contains("distance_m") && a.detail.contains("too far"),
            "{}",
            a.detail
        );
    }
}

/// Found by 10⁵ cases: a stop a millimetre beyond the braking distance on the problem's
/// grid but not on the braking plan's. The plan used to brake at d_max and stop 2 mm
/// short; it must end at the stop.
#[test]
fn braking_plan_just_short_of_the_stop_ends_at_it() {
    let events = [
        Event::State {
            dt: 0.05,
            speed: 8.033067595341773,
            accel: 0.0,
            odo_step: 0.0,
        },
        Event::Stop {
            dt: 0.05,
            id: 1,
            distance: 16.151403892340152,
            avg: 2.0,
            arrival_in: 0.0,
            limit: 20.0,
        },
    ];
    run(&events).unwrap();
}

/// Found after 91 826 cases: a stop half a step of braking away, where one step already
/// brakes to rest at half of d_max, so a gentler braking must be searched below it.
#[test]
fn braking_plan_of_one_step_short_of_the_stop_ends_at_it() {
    let events = [
        Event::Stop {
            dt: 0.05,
            id: 1,
            distance: 0.5,
            avg: 1000000.0,
            arrival_in: 0.0,
            limit: 20.0,
        },
        Event::State {
            dt: 0.05,
            speed: 0.9891256250250383,
            accel: 0.0,
            odo_step: 0.0,
        },
    ];
    run(&events).unwrap();
}
