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
    starts_from_the_iterate(7.0, Grid::Steps(100), |p, cold| {
        let mut req = p.request.clone();
        req.distance_m -= cold.profile.cumulative_distance_m()[1];
        req.duration_s -= p.dt_s;
        req.v0_mps = cold.profile.speeds_mps[1];
        req.grid = Grid::Steps(p.n_steps - 1);
        (req, p.dt_s)
    });
    // Clarabel keeps no iterate (it cannot start from one).
    let p = problem("type1", "type2", 350.0, 7.0, 100);
    assert!(Planner::default().plan(&p).result.multipliers.qp.is_none());
}

/// The advisor's re-plan on a real clock: the stop's time is not a whole number of Δt
/// (350 m at 7.03 m/s, steps of 0.498 s for Δt = 0.5 s) and the timer fires 2 ms late.
/// The grid is still the old one a step on, re-timed by a fraction of a step: the guess
/// is the plan's tail node by node, and the first QP starts from the plan's iterate, as
/// on an aligned grid.
#[test]
fn replan_a_fraction_of_a_step_off_the_grid_starts_from_the_plan_before() {
    let late = 0.002;
    starts_from_the_iterate(7.03, Grid::Step(0.5), |p, cold| {
        let shift = p.dt_s + late;
        let fine = cold.profile.resample(p.n_steps * 100);
        let k = (shift / fine.dt_s).round() as usize;
        let mut req = p.request.clone();
        req.distance_m -= fine.cumulative_distance_m()[k];
        req.duration_s -= k as f64 * fine.dt_s;
        req.v0_mps = fine.speeds_mps[k];
        req.grid = Grid::Step(0.5);
        let p2 = Problem::new(p.vehicle.clone(), p.powertrain.clone(), req.clone()).unwrap();
        assert_eq!(p2.n_steps, p.n_steps - 1);
        assert!(
            (p2.dt_s - 0.5).abs() > 1e-3,
            "the grid is not Δt: {}",
            p2.dt_s
        );
        let guess = speed_advisor::planner::shifted_guess(&p2, &cold.profile, shift);
        assert_eq!(guess.speeds_mps[1..], cold.profile.speeds_mps[2..]);
        (req, shift)
    });
}

/// A cold plan with the reduced solver on every map and vehicle (350 m at `avg_speed`
/// on `grid`), then the re-plan `next` gives (request, shift) from it and from it
/// without its QP iterate: the same plan to 1e-6, at most 60 % of the cold start's
/// interior-point iterations over all, never more than [`WARM_MAX_ITER`] above in one.
/// At most one of the 14 cold plans may carry no iterate.
fn starts_from_the_iterate(
    avg_speed: f64,
    grid: Grid,
    next: impl Fn(&Problem, &speed_advisor::sqp::SqpResult) -> (speed_advisor::problem::Request, f64),
) {
    use speed_advisor::qp::WARM_MAX_ITER;
    use speed_advisor::sqp::{QpSolver, SqpSettings};
    let (mut from_iterate, mut from_cold, mut without_iterate) = (0, 0, 0);
    for veh in VEHICLES {
        for map in MAPS {
            let p = problem(veh, map, 350.0, avg_speed, 100);
            let mut req = p.request.clone();
            req.grid = grid;
            let p = Problem::new(p.vehicle.clone(), p.powertrain.clone(), req).unwrap();
            let mut planner = Planner::new(SqpSettings {
                qp_solver: QpSolver::Reduced,
                ..SqpSettings::default()
            });
            let cold = planner.plan(&p).result;
            if cold.multipliers.qp.is_none() {
                // The plan's last QP ended on its fallback (the last iterate within
                // 10⁴ × the tolerance after a numerical failure), which is no start point.
                eprintln!("{veh}/{map}: no QP iterate");
                without_iterate += 1;
                continue;
            }
            let (req, shift) = next(&p, &cold);
            let p2 = Problem::new(p.vehicle.clone(), p.powertrain.clone(), req).unwrap();
            let warm = planner.replan(&p2, &cold, shift, &NoClock).result;
            let mut without = cold.clone();
            without.multipliers.qp = None;
            let plain = planner.replan(&p2, &without, shift, &NoClock).result;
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
    assert!(
        without_iterate <= 1,
        "{without_iterate} plans without a QP iterate"
    );
}
