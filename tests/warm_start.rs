//! Receding-horizon re-planning: a warm start from the previous plan shifted by 0.1 s
//! converges in far fewer SQP iterations than a cold start, to a plan as good.

mod common;
use common::*;
use speed_advisor::planner::Planner;
use speed_advisor::problem::{Grid, Problem};
use speed_advisor::sqp::NoClock;

#[test]
fn warm_replan_needs_far_fewer_iterations() {
    warm_replans(false);
}

// (Ignored from the third cold-start candidate until the adaptive convexification of the
// SQP: on vehicle 1 / map type 5 at 350 m the 0.1 s-shifted warm re-plan had ended 1.0 %
// above the rest of the cold plan.)
#[test]
fn warm_replan_is_as_good_as_the_rest_of_the_plan() {
    warm_replans(true);
}

/// Cold plan, then a re-plan 0.1 s later on every map and vehicle. Always checks
/// feasibility, the merit record and the iteration ratio; with `check_rest`, also that
/// the warm plan is as good as the rest of the cold plan.
fn warm_replans(check_rest: bool) {
    let shift = 0.1;
    let mut ratios = Vec::new();
    for veh in VEHICLES {
        for map in MAPS {
            let p = problem(veh, map, 350.0, 7.0, 100);
            let mut planner = Planner::default();
            let cold = planner.plan(&p).result;
            // The vehicle followed the plan for 0.1 s.
            let fine = cold.profile.resample(p.n_steps * 20);
            let k_shift = (shift / fine.dt_s).round() as usize;
            let travelled: f64 = fine.cumulative_distance_m()[k_shift];
            let mut req = p.request.clone();
            req.distance_m -= travelled;
            req.duration_s -= shift;
            req.v0_mps = cold.profile.speed_at(shift);
            req.grid = Grid::Steps(p.n_steps);
            let p2 = Problem::new(p.vehicle.clone(), p.powertrain.clone(), req).unwrap();
            let cold2 = Planner::default().plan(&p2).result;
            let warm = planner.replan(&p2, &cold, shift, &NoClock).result;
            assert!(p2.constraint_violation(&warm.profile).is_feasible(1e-6));
            // The trust region only ever accepts decreases of the merit.
            let merits: Vec<f64> = warm.record.iter().map(|r| r.merit_kj).collect();
            assert!(
                merits.windows(2).all(|w| w[1] <= w[0] + 1e-12),
                "{veh}/{map}: {merits:?}"
            );
            for (r, next) in warm.record.iter().zip(warm.record.iter().skip(1)) {
                if r.accepted {
                    assert!(
                        (next.merit_kj - (r.merit_kj - r.actual_kj)).abs()
                            < 1e-9 * r.merit_kj.abs().max(1.0)
                    );
                }
            }
            eprintln!(
                "{veh}/{map}: cold {} it {:.2} kJ, warm {} it {:.2} kJ",
                cold2.iterations,
                cold2.energy.total_j / 1e3,
                warm.iterations,
                warm.energy.total_j / 1e3
            );
            // At least as good as the rest of the previous plan (a warm start keeps its
            // basin; a cold re-plan may land in a better or a worse one): the plan from
            // t = shift on, sampled on the new problem's grid, by the same quadrature.
            // (Taking the cold energy minus what its first 0.1 s cost on a finer grid
            // mixes two quadratures, up to 1.6 % apart for a plan that launches hard.)
            let rest = p2
                .energy_model()
                .evaluate(&speed_advisor::planner::shifted_guess(
                    &p2,
                    &cold.profile,
                    shift,
                ))
                .total_j;
            assert!(
                !check_rest || warm.energy.total_j <= rest * 1.002 + 10.0,
                "{veh}/{map}: warm {} J > rest {rest} J",
                warm.energy.total_j
            );
            ratios.push(warm.iterations as f64 / cold2.iterations as f64);
        }
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    eprintln!("warm/cold iteration ratios: {ratios:.2?}");
    assert!(
        median <= 0.25,
        "median warm/cold iteration ratio {median:.2}"
    );
}

/// With the reduced QP solver a plan carries its last QP's iterate, and the re-plan one
/// step later on the same grid (the advisor's) starts its first QP from it: the same
/// plan, to 1e-6 of its energy, on every map and vehicle, in at most 60 % of the
/// interior-point iterations from the cold start over all of them, and never more than
/// a failed warm start's [`WARM_MAX_ITER`] above (a warm start is retried cold).
#[test]
fn aligned_replan_starts_its_qp_from_the_plan_before() {
    use speed_advisor::qp::WARM_MAX_ITER;
    use speed_advisor::sqp::{QpSolver, SqpSettings};
    let (mut from_iterate, mut from_cold) = (0, 0);
    for veh in VEHICLES {
        for map in MAPS {
            let p = problem(veh, map, 350.0, 7.0, 100);
            let mut planner = Planner::new(SqpSettings {
                qp_solver: QpSolver::Reduced,
                ..SqpSettings::default()
            });
            let cold = planner.plan(&p).result;
            assert!(cold.multipliers.qp.is_some(), "{veh}/{map}: no QP iterate");
            let mut req = p.request.clone();
            req.distance_m -= cold.profile.cumulative_distance_m()[1];
            req.duration_s -= p.dt_s;
            req.v0_mps = cold.profile.speeds_mps[1];
            req.grid = Grid::Steps(p.n_steps - 1);
            let p2 = Problem::new(p.vehicle.clone(), p.powertrain.clone(), req).unwrap();
            let warm = planner.replan(&p2, &cold, p.dt_s, &NoClock).result;
            let mut without = cold.clone();
            without.multipliers.qp = None;
            let plain = planner.replan(&p2, &without, p.dt_s, &NoClock).result;
            for r in [&warm, &plain] {
                assert!(p2.constraint_violation(&r.profile).is_feasible(1e-6));
            }
            let (e, e0) = (warm.energy.total_j, plain.energy.total_j);
            assert!(
                (e - e0).abs() <= 1e-6 * e0.abs().max(1e3),
                "{veh}/{map}: {e} J from the iterate, {e0} J without"
            );
            eprintln!(
                "{veh}/{map}: SQP {} / {}, interior point {} / {} (from the iterate / cold)",
                warm.iterations, plain.iterations, warm.qp_iterations, plain.qp_iterations
            );
            assert!(
                warm.qp_iterations <= plain.qp_iterations + WARM_MAX_ITER as usize,
                "{veh}/{map}"
            );
            from_iterate += warm.qp_iterations;
            from_cold += plain.qp_iterations;
        }
    }
    assert!(
        from_iterate as f64 <= 0.6 * from_cold as f64,
        "{from_iterate} interior-point iterations from the iterates, {from_cold} cold"
    );
    // Clarabel keeps no iterate (it cannot start from one).
    let p = problem("type1", "type2", 350.0, 7.0, 100);
    assert!(Planner::default().plan(&p).result.multipliers.qp.is_none());
}
