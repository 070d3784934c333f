//! The reachability check through the public API: the largest feasible average speed it
//! reports is achievable within every constraint (motor envelope included) and tight,
//! the binding limit it names is the one the request needs relaxed, and the profiles it
//! hands out (`accelerate_cruise_brake`, `feasible_near`) are within every limit.

use proptest::prelude::*;
use speed_advisor::map::Powertrain;
use speed_advisor::planner::{feasible_seed, Planner};
use speed_advisor::problem::{BindingLimit, Grid, Problem, ProblemError, Request};
use speed_advisor::{SpeedProfile, Vehicle};

fn car(name: &str) -> (Vehicle, Powertrain) {
    let car = Vehicle::load(name).unwrap();
    let pt = Powertrain::load("type2", &car.motor).unwrap();
    (car, pt)
}

fn request(x: f64, avg: f64, v0: f64, v_max: f64) -> Request {
    Request {
        v0_mps: v0,
        v_max_mps: v_max,
        ..Request::stop_to_stop(x, avg)
    }
}

fn too_fast(err: ProblemError) -> (BindingLimit, f64) {
    match err {
        ProblemError::TooFast {
            limit,
            max_avg_speed_mps,
            ..
        } => (limit, max_avg_speed_mps),
        e => panic!("expected TooFast: {e}"),
    }
}

/// `car` with the motor limits listed in `which` (0: peak torque, 1: peak power,
/// 2: regenerative torque, 3: regenerative power) made 1000 times larger.
fn relaxed(car: &Vehicle, which: &[usize]) -> Vehicle {
    let mut c = car.clone();
    let m = &mut c.motor;
    for &j in which {
        match j {
            0 => m.peak_torque_nm *= 1e3,
            1 => m.peak_power_w *= 1e3,
            2 => m.regen_torque_nm *= 1e3,
            _ => m.regen_power_w *= 1e3,
        }
    }
    c
}

/// The index of a motor limit as in [`relaxed`].
fn motor_index(limit: BindingLimit) -> Option<usize> {
    match limit {
        BindingLimit::MotorTorque { .. } => Some(0),
        BindingLimit::MotorPower { .. } => Some(1),
        BindingLimit::RegenTorque { .. } => Some(2),
        BindingLimit::RegenPower { .. } => Some(3),
        _ => None,
    }
}

#[test]
fn reported_max_average_speed_is_feasible_and_tight() {
    // (vehicle, X m, v0, v_max, an average speed that is too fast, the limit 1 % above
    // the largest feasible average speed hits, if pinned)
    let power = BindingLimit::MotorPower {
        peak_power_w: 80_000.0,
    };
    let cases = [
        // The FTP-75's 3.2 km leg: bound by the speed limit.
        (
            "type1",
            3154.857,
            0.0,
            20.0,
            19.5,
            Some(BindingLimit::MaxSpeed),
        ),
        // 1 km with a 40 m/s limit: above 11.4 m/s type 1 accelerates at 80 kW, not a_max.
        ("type1", 1000.0, 0.0, 40.0, 24.0, Some(power)),
        // A short hop: a_max and d_max alone forbid it.
        (
            "type1",
            50.0,
            0.0,
            40.0,
            12.0,
            Some(BindingLimit::Acceleration),
        ),
        // Moving starts, and the other vehicle (whose 80 kW of regeneration brake it far
        // below d_max from high speed).
        ("type1", 2000.0, 15.0, 40.0, 32.0, None),
        ("type2", 2000.0, 0.0, 55.0, 45.0, None),
        ("type2", 600.0, 10.0, 30.0, 25.0, None),
    ];
    for (name, x, v0, v_max, avg, expect) in cases {
        let (car, pt) = car(name);
        let case = format!("{name} {x} m from {v0} m/s, v_max {v_max}");
        let err =
            Problem::new(car.clone(), pt.clone(), request(x, avg, v0, v_max)).expect_err(&case);
        let (_, max_avg) = too_fast(err);
        // 99 % of the reported speed: a problem, and a profile within every constraint.
        let p = Problem::new(
            car.clone(),
            pt.clone(),
            request(x, 0.99 * max_avg, v0, v_max),
        )
        .unwrap_or_else(|e| panic!("{case} at 99 %: {e}"));
        let acb = p
            .accelerate_cruise_brake()
            .unwrap_or_else(|| panic!("{case}: no accelerate-cruise-brake profile"));
        let r = p.constraint_violation(&acb);
        assert!(r.is_feasible(1e-9), "{case}: accelerate_cruise_brake {r:?}");
        let r = p.constraint_violation(&feasible_seed(&p));
        assert!(r.is_feasible(1e-6), "{case}: feasible_seed {r:?}");
        // 101 %: too fast, with the same largest feasible speed.
        let fast = request(x, 1.01 * max_avg, v0, v_max);
        let err = Problem::new(car.clone(), pt.clone(), fast.clone())
            .expect_err(&format!("{case} at 101 %"));
        let (limit, max_again) = too_fast(err);
        assert!(
            (max_again - max_avg).abs() < 0.005 * max_avg,
            "{case}: {max_again} vs {max_avg}"
        );
        if let Some(e) = expect {
            assert_eq!(limit, e, "{case}");
        }
        // The limit named is one the request needs relaxed: a motor limit exactly when
        // the speed and acceleration limits alone would allow it, and then the one whose
        // relaxation alone allows it (when any does).
        let feasible_with =
            |which: &[usize]| Problem::new(relaxed(&car, which), pt.clone(), fast.clone()).is_ok();
        let kinematic_ok = feasible_with(&[0, 1, 2, 3]);
        match motor_index(limit) {
            None => assert!(!kinematic_ok, "{case}: {limit} named, but the motor binds"),
            Some(j) => {
                assert!(kinematic_ok, "{case}: {limit} named, but kinematics bind");
                if (0..4).any(|i| feasible_with(&[i])) {
                    assert!(
                        feasible_with(&[j]),
                        "{case}: relaxing {limit} is not enough"
                    );
                }
            }
        }
    }
}

#[test]
fn a_plan_at_99_percent_of_a_power_bound_speed_is_within_the_envelope() {
    let (car, pt) = car("type1");
    let (_, max_avg) = too_fast(
        Problem::new(car.clone(), pt.clone(), request(1000.0, 24.0, 0.0, 40.0)).unwrap_err(),
    );
    let p = Problem::new(car, pt, request(1000.0, 0.99 * max_avg, 0.0, 40.0)).unwrap();
    let plan = Planner::default().plan(&p);
    let r = p.constraint_violation(&plan.result.profile);
    assert!(r.is_feasible(1e-6), "{r:?} ({:?})", plan.result.status);
}

#[test]
fn motor_power_binds_where_speed_and_acceleration_limits_allow() {
    let (car, pt) = car("type1");
    let req = request(1000.0, 24.0, 0.0, 40.0);
    let err = Problem::new(car.clone(), pt.clone(), req.clone()).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("peak power") && text.contains("motor.peak_power_w = 80000 W"),
        "{text}"
    );
    // Ten times the power (and regenerative power): the same request is feasible.
    let mut strong = car;
    strong.motor.peak_power_w *= 10.0;
    strong.motor.regen_power_w *= 10.0;
    assert!(Problem::new(strong, pt, req).is_ok());
}

#[test]
fn motor_torque_binds_a_weak_motor() {
    // 150 N·m give 2.5 m/s² (a_max is 4.6) and keep full torque up to 21 m/s.
    let (mut weak, pt) = car("type1");
    weak.motor.peak_torque_nm = 150.0;
    let mut free = weak.clone();
    free.motor.peak_torque_nm = 1e6;
    let max = |v: &Vehicle| {
        too_fast(Problem::new(v.clone(), pt.clone(), request(100.0, 15.0, 0.0, 20.0)).unwrap_err())
    };
    let ((_, weak_max), (free_limit, free_max)) = (max(&weak), max(&free));
    assert_eq!(free_limit, BindingLimit::Acceleration);
    assert!(weak_max < 0.95 * free_max, "{weak_max} vs {free_max}");
    let between = 0.5 * (weak_max + free_max);
    let err = Problem::new(weak, pt, request(100.0, between, 0.0, 20.0)).unwrap_err();
    assert!(
        err.to_string().contains("motor.peak_torque_nm = 150"),
        "{err}"
    );
    assert_eq!(
        too_fast(err).0,
        BindingLimit::MotorTorque {
            peak_torque_nm: 150.0
        }
    );
}

#[test]
fn regenerative_power_binds_the_braking_distance() {
    // From 20 m/s at d_max = 2 m/s² the trapezoid stops in exactly 100 m; 50 kW of
    // regeneration allow only 1.84 m/s² at 20 m/s (d_max again below ≈ 18 m/s), so it
    // takes a little more.
    let (car, pt) = car("type1");
    let stop = |x: f64| {
        Problem::new(
            car.clone(),
            pt.clone(),
            Request {
                duration_s: 40.0,
                ..request(x, 1.0, 20.0, 20.0)
            },
        )
        .unwrap_err()
    };
    let braking = |e: &ProblemError| match e {
        ProblemError::CannotStop {
            limit,
            braking_distance_m,
            ..
        } => (*limit, *braking_distance_m),
        e => panic!("expected CannotStop: {e}"),
    };
    let (limit, d) = braking(&stop(50.0));
    assert_eq!(limit, BindingLimit::Braking);
    assert!(d > 100.05, "braking distance {d} m");
    let err = stop(0.5 * (100.0 + d));
    assert_eq!(
        braking(&err).0,
        BindingLimit::RegenPower {
            regen_power_w: 50_000.0
        },
        "{err}"
    );
    assert!(
        err.to_string().contains("motor.regen_power_w = 50000 W"),
        "{err}"
    );
    assert_eq!(braking(&stop(99.9)).0, BindingLimit::Braking);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    /// Any request that passes the check has an accelerate-cruise-brake profile within
    /// every constraint, and any guess on its grid repairs onto every constraint.
    #[test]
    fn profiles_for_any_feasible_request_are_within_every_limit(
        vi in 0usize..2,
        x in 20.0f64..3000.0,
        avg in 2.0f64..40.0,
        v0 in 0.0f64..25.0,
        v_max in 8.0f64..45.0,
        grade in -0.08f64..0.1,
        dt in prop::sample::select(vec![0.2, 0.5, 1.0]),
        wobble in 0.0f64..6.0,
    ) {
        let (car, pt) = car(["type1", "type2"][vi]);
        let req = Request {
            grade_rad: grade,
            grid: Grid::Step(dt),
            ..request(x, avg, v0.min(v_max), v_max)
        };
        let p = Problem::new(car, pt, req);
        prop_assume!(p.is_ok());
        let p = p.unwrap();
        let acb = p.accelerate_cruise_brake();
        prop_assert!(acb.is_some());
        let acb = acb.unwrap();
        let r = p.constraint_violation(&acb);
        prop_assert!(r.is_feasible(1e-9), "accelerate_cruise_brake: {:?}", r);
        // A guess that ignores every limit: the profile plus a large wobble.
        let n = p.n_steps;
        let guess: Vec<f64> = acb
            .speeds_mps
            .iter()
            .enumerate()
            .map(|(k, v)| (v + wobble * (k as f64 * 0.37).sin()).max(0.0))
            .collect();
        if let Some(fixed) = p.feasible_near(&SpeedProfile::new(p.dt_s, guess)) {
            let r = p.constraint_violation(&fixed);
            prop_assert!(r.is_feasible(1e-9), "feasible_near: {:?}", r);
            prop_assert_eq!(fixed.speeds_mps.len(), n + 1);
        }
    }
}

/// On a steep descent the regenerative limits bind while braking: the planner's fallback
/// seed must respect them too. (A blend of the fastest and slowest profiles did not: for
/// vehicle 2, 200 m at 11 m/s from 19.5 m/s on a 15 % descent it asked 9.3 % more
/// regenerative power than the motor gives.)
#[test]
fn feasible_seed_respects_the_regenerative_limits_on_descents() {
    let mut planned = 0;
    for name in ["type1", "type2"] {
        let (car, pt) = car(name);
        for x in [100.0, 200.0, 400.0, 800.0, 1600.0] {
            for avg in [3.0, 5.0, 8.0, 11.0, 14.0, 17.0] {
                for v0 in [0.0, 10.0, 19.5] {
                    for grade in [-0.04, -0.08, -0.15] {
                        let req = Request {
                            grade_rad: grade,
                            ..request(x, avg, v0, 20.0)
                        };
                        // Some of these are too fast or too short: not this test's subject.
                        let Ok(p) = Problem::new(car.clone(), pt.clone(), req) else {
                            continue;
                        };
                        planned += 1;
                        let r = p.constraint_violation(&feasible_seed(&p));
                        assert!(
                            r.is_feasible(1e-6),
                            "{name}: {x} m at {avg} m/s from {v0} m/s, grade {grade}: {r:?}"
                        );
                    }
                }
            }
        }
    }
    // The grid must exercise the seed, not skip it.
    assert!(
        planned > 300,
        "only {planned} of 540 requests were problems"
    );
}
