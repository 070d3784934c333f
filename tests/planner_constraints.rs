//! Every optimizer result satisfies every constraint of eq. 12 to 1e-6, and its reported
//! energy is the energy model's.

mod common;
use common::*;
use proptest::prelude::*;
use speed_advisor::planner::Planner;
use speed_advisor::sqp::{QpSolver, SqpSettings};

fn check(vehicle: &str, map: &str, x: f64, v: f64, n: usize) {
    check_problem(&problem(vehicle, map, x, v, n), vehicle, map, x, v);
}

fn check_problem(p: &speed_advisor::problem::Problem, vehicle: &str, map: &str, x: f64, v: f64) {
    check_with(p, vehicle, map, x, v, SqpSettings::default());
}

fn check_with(
    p: &speed_advisor::problem::Problem,
    vehicle: &str,
    map: &str,
    x: f64,
    v: f64,
    settings: SqpSettings,
) {
    let p = p.clone();
    let plan = Planner::new(settings).plan(&p);
    let r = &plan.result;
    let viol = p.constraint_violation(&r.profile);
    assert!(
        viol.is_feasible(1e-6),
        "{vehicle}/{map} {x} m @ {v}: {viol:?}"
    );
    let again = p.energy_model().evaluate(&r.profile).total_j;
    assert!((again - r.energy.total_j).abs() < 1e-9 * again.abs().max(1.0));
    assert!(r.energy.total_j.is_finite() && r.energy.total_j > 0.0);
    assert_eq!(
        r.energy.friction_brake_j, 0.0,
        "plans brake within the regenerative envelope"
    );
}

#[test]
fn every_map_and_vehicle_350m() {
    for v in VEHICLES {
        for m in MAPS {
            check(v, m, 350.0, 7.0, 70);
        }
    }
}

/// The same with the reduced-KKT QP solver.
#[test]
fn every_map_and_vehicle_350m_reduced_qp() {
    let reduced = SqpSettings {
        qp_solver: QpSolver::Reduced,
        ..SqpSettings::default()
    };
    for v in VEHICLES {
        for m in MAPS {
            check_with(
                &problem(v, m, 350.0, 7.0, 70),
                v,
                m,
                350.0,
                7.0,
                reduced.clone(),
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn random_requests_are_feasible(
        vi in 0usize..2, mi in 0usize..7, x in 150.0f64..1500.0, v in 4.0f64..11.0, n in 30usize..90
    ) {
        // Only feasible requests (short hops at high average speed are not): those are the
        // typed-error tests' business.
        let car = speed_advisor::Vehicle::load(VEHICLES[vi]).unwrap();
        let pt = speed_advisor::map::Powertrain::load(MAPS[mi], &car.motor).unwrap();
        let req = speed_advisor::problem::Request::stop_to_stop(x, v).with_steps(n);
        let p = speed_advisor::problem::Problem::new(car, pt, req);
        prop_assume!(p.is_ok());
        check_problem(&p.unwrap(), VEHICLES[vi], MAPS[mi], x, v);
    }
}
