//! Each malformed input gets its typed error, naming the field and value, and no panic.

use speed_advisor::map::{EfficiencyMap, Powertrain};
use speed_advisor::problem::{BindingLimit, Grid, Problem, ProblemError, Request};
use speed_advisor::Vehicle;

fn leaf() -> (Vehicle, Powertrain) {
    let car = Vehicle::load("type1").unwrap();
    let pt = Powertrain::Efficiency(EfficiencyMap::constant(0.9, &car.motor));
    (car, pt)
}

#[test]
fn non_finite_and_non_positive_requests() {
    let (car, pt) = leaf();
    let cases: Vec<(Request, &str)> = vec![
        (Request::stop_to_stop(f64::NAN, 7.0), "distance_m"),
        (Request::stop_to_stop(-5.0, 7.0), "distance_m"),
        (Request::stop_to_stop(0.0, 7.0), "distance_m"),
        (Request::stop_to_stop(350.0, f64::INFINITY), "duration_s"),
        (Request::stop_to_stop(350.0, -7.0), "duration_s"),
        (
            Request {
                v0_mps: f64::NAN,
                ..Request::stop_to_stop(350.0, 7.0)
            },
            "v0_mps",
        ),
        (
            Request {
                v0_mps: -1.0,
                ..Request::stop_to_stop(350.0, 7.0)
            },
            "v0_mps",
        ),
        (
            Request {
                v_max_mps: 0.0,
                ..Request::stop_to_stop(350.0, 7.0)
            },
            "v_max_mps",
        ),
        (
            Request {
                grid: Grid::Step(0.0),
                ..Request::stop_to_stop(350.0, 7.0)
            },
            "dt_s",
        ),
        (
            Request {
                grid: Grid::Step(f64::NAN),
                ..Request::stop_to_stop(350.0, 7.0)
            },
            "dt_s",
        ),
        (
            Request {
                grid: Grid::Steps(1),
                ..Request::stop_to_stop(350.0, 7.0)
            },
            "n_steps",
        ),
        (
            Request {
                grade_rad: 1.0,
                ..Request::stop_to_stop(350.0, 7.0)
            },
            "grade_rad",
        ),
    ];
    for (req, field) in cases {
        let err = Problem::new(car.clone(), pt.clone(), req).unwrap_err();
        assert!(err.to_string().contains(field), "{field}: {err}");
    }
}

#[test]
fn too_fast_names_the_limit_and_the_largest_feasible_speed() {
    let (car, pt) = leaf();
    // 350 m cannot be covered at 19 m/s average with a 20 m/s speed limit.
    let err =
        Problem::new(car.clone(), pt.clone(), Request::stop_to_stop(350.0, 19.0)).unwrap_err();
    let ProblemError::TooFast {
        limit,
        max_avg_speed_mps,
        ..
    } = err.clone()
    else {
        panic!("{err}")
    };
    assert_eq!(limit, BindingLimit::MaxSpeed);
    // The reported speed is feasible and a little more is not.
    assert!(Problem::new(
        car.clone(),
        pt.clone(),
        Request::stop_to_stop(350.0, max_avg_speed_mps * 0.99)
    )
    .is_ok());
    assert!(Problem::new(
        car.clone(),
        pt.clone(),
        Request::stop_to_stop(350.0, max_avg_speed_mps * 1.02)
    )
    .is_err());
    // A short hop is bound by the acceleration limits instead.
    let err = Problem::new(
        car.clone(),
        pt.clone(),
        Request {
            v_max_mps: 40.0,
            ..Request::stop_to_stop(50.0, 12.0)
        },
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            ProblemError::TooFast {
                limit: BindingLimit::Acceleration,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("largest feasible average speed"));
}

#[test]
fn cannot_stop_from_speed() {
    let (car, pt) = leaf();
    // 15 m/s needs 56 m at 2 m/s²: a stop 20 m ahead cannot be reached at rest.
    let req = Request {
        v0_mps: 15.0,
        ..Request::stop_to_stop(20.0, 2.0)
    };
    let err = Problem::new(car, pt, req).unwrap_err();
    assert!(matches!(err, ProblemError::CannotStop { .. }), "{err}");
}

#[test]
fn bad_vehicle_and_map_files() {
    let dir = tempfile::tempdir().unwrap();
    let v = dir.path().join("car.yaml");
    std::fs::write(&v, "name: x\nmass_kg: -1\n").unwrap();
    let e = Vehicle::load(v.to_str().unwrap()).unwrap_err();
    assert!(e.to_string().contains("car.yaml"), "{e}");
    assert!(Vehicle::load("no-such-vehicle").is_err());
    let car = Vehicle::load("type1").unwrap();
    let m = dir.path().join("map.csv");
    std::fs::write(
        &m,
        "speed_rpm,torque_nm,efficiency\n0,0,0.5\n0,10,1.5\n100,0,0.5\n100,10,0.5\n",
    )
    .unwrap();
    let e = Powertrain::load(m.to_str().unwrap(), &car.motor).unwrap_err();
    assert!(e.to_string().contains('3'), "row number expected: {e}");
    assert!(Powertrain::load("type9", &car.motor).is_err());
}
