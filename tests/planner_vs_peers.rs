//! Cases where an established solver (IPOPT via `benches/peers/`) found a lower energy
//! than the planner, kept as regressions once the planner was fixed.

mod common;
use common::*;
use speed_advisor::planner::Planner;

/// Vehicle 1 / map type 2, 350 m at 7 m/s, N = 100: IPOPT from the coarse DP path found
/// 315.57 kWs where the planner ended at 318.00 kWs, in a local optimum that starts one
/// step late (v_1 = 0.07 m/s). The planner now also polishes the coarse DP path on the
/// problem's own grid.
#[test]
fn planner_does_not_start_a_step_late() {
    let p = problem("type1", "type2", 350.0, 7.0, 100);
    let plan = Planner::default().plan(&p).result;
    let e = plan.energy.total_j / 1e3;
    assert!(
        e <= 315.573 * 1.001,
        "planner {e:.3} kWs, IPOPT 315.573 kWs"
    );
    assert!(
        plan.profile.speeds_mps[1] > 1.0,
        "{:?}",
        &plan.profile.speeds_mps[..4]
    );
}

/// Vehicle 2 / map type 1 (efficiency rising with torque), 210 m at 7 m/s, N = 300:
/// IPOPT from the benchmark's common guess found 64.71 kWs, launching at a_max = 8 m/s²
/// and gliding, where the planner ended at 71.53 kWs, launching at 5 m/s² (every DP seed
/// started in that basin: a speed grid cannot represent a glide). The planner now also
/// screens pulse-and-glide seeds, and reaches 61.9 kWs.
#[test]
fn planner_launches_hard_and_glides_on_a_torque_rising_map() {
    let p = problem("type2", "type1", 210.0, 7.0, 300);
    let plan = Planner::default().plan(&p).result;
    let e = plan.energy.total_j / 1e3;
    assert!(e <= 64.714, "planner {e:.3} kWs, IPOPT 64.714 kWs");
    let launch = (plan.profile.speeds_mps[5] - plan.profile.speeds_mps[0]) / (5.0 * p.dt_s);
    assert!(launch > 7.5, "launch {launch:.2} m/s² over the first 0.5 s");
}

/// Vehicle 1 / map type 2, 350 m at 7 m/s, N = 300: IPOPT from the benchmark's common
/// guess found 313.89 kWs where the planner ended at 316.05 kWs. Polished from the raw
/// coarse DP path (510.8 kWs) with the Hessian's augmentation, the SQP crept in steps far
/// inside its trust region into another basin; the planner now also polishes that path
/// without the augmentation, and reaches 314.08 kWs.
#[test]
fn planner_polishes_the_dp_path_without_the_augmentation_too() {
    let p = problem("type1", "type2", 350.0, 7.0, 300);
    let e = Planner::default().plan(&p).result.energy.total_j / 1e3;
    assert!(
        e <= 313.891 * 1.001,
        "planner {e:.3} kWs, IPOPT 313.891 kWs"
    );
}

/// Vehicle 1 / map type 3 (efficiency peaking at moderate torque), 350 m at 7 m/s,
/// N = 300: IPOPT from the benchmark's common guess found 405.06 kWs — one launch to
/// 9.9 m/s and a single glide to the braking — where the planner ended at 408.37 kWs, with
/// a lower peak (9.5 m/s) and a second, short pulse after 8.5 s. Every pulse-and-glide
/// seed launched as hard as the limits allow, and the one-pulse seed polished to
/// 428.6 kWs; launched at 0.65 of that it polishes into IPOPT's basin. The planner now
/// also screens softer launches (`SOFT_PULSE_ACCELS`) as a family of their own.
#[test]
fn planner_screens_softer_launches_on_a_moderate_torque_map() {
    let p = problem("type1", "type3", 350.0, 7.0, 300);
    let plan = Planner::default().plan(&p).result;
    let e = plan.energy.total_j / 1e3;
    assert!(
        e <= 405.060 * 1.001,
        "planner {e:.3} kWs, IPOPT 405.060 kWs"
    );
    // One pulse: after the launch the wheel force never turns positive again.
    let torques: Vec<f64> = plan.energy.steps.iter().map(|s| s.torque_nm).collect();
    let launch_end = torques.iter().position(|&t| t <= 1.0).expect("a glide");
    let later = torques[launch_end..]
        .iter()
        .cloned()
        .fold(f64::MIN, f64::max);
    assert!(
        later <= 1.0,
        "a pulse of {later:.1} N·m after the launch (ends at step {launch_end})"
    );
}

/// The peer sweep's polished fine DP oracle (`DpSettings::fine`, polished by the SQP) found
/// lower energies than the planner on long trips: vehicle 1 / map type 5, 2100 m at 7 m/s,
/// N = 300 (1 s steps), 424.60 kWs against the planner's 427.09; vehicle 2 / map type 1,
/// 2100 m at 10 m/s, N = 300, 551.71 against 555.21. Every seed of the planner's speed ×
/// distance DPs was too coarse in speed there to hold the glides, and the fine one is too
/// big to run in a plan (775 MB). The planner now also seeds from the DP with the distance
/// relaxed by a multiplier (`dp::solve_relaxed`, one stage per step, Δv = 0.1 m/s, in tens
/// of milliseconds) and ends at 422.78 and 548.37 kWs.
#[test]
fn planner_seeds_from_the_relaxed_dp_on_long_trips() {
    for (veh, map, v, oracle) in [
        ("type1", "type5", 7.0, 424.595),
        ("type2", "type1", 10.0, 551.710),
    ] {
        let p = problem(veh, map, 2100.0, v, 300);
        let relaxed =
            speed_advisor::dp::solve_relaxed(&p, speed_advisor::dp::RELAXED_SPEED_STEP_MPS)
                .expect("a relaxed DP path");
        assert!(relaxed.over.distance_error_m >= 0.0);
        let e = Planner::default().plan(&p).result.energy.total_j / 1e3;
        assert!(
            e <= oracle,
            "{veh}/{map} 2100 m @ {v}: planner {e:.3} kWs, polished fine oracle {oracle:.3} kWs"
        );
    }
}

/// The polished fine DP oracle found lower energies than the planner on long trips where
/// the relaxed DP's distance jumps over `X` at its multiplier: vehicle 1 / map type 5,
/// 2100 m at 10 m/s, N = 300, 594.80 kWs against the planner's 603.77 (one pulse to
/// 18 m/s and a glide amid short pulses near 9 m/s, where ours pulsed between 9.4 and
/// 11.1 m/s throughout); vehicle 2 / map type 5, 2100 m at 7 m/s, N = 300, 592.60 against
/// 600.10. The relaxed paths are a short one and one of 2210–2800 m, and polished they
/// end in other basins. The planner now also seeds from the DP over speed × distance in
/// coarse bins at the relaxed multiplier (`dp::solve_binned`), whose path ends within a
/// bin of `X`, and ends at 591.11 and 592.11 kWs.
#[test]
fn planner_seeds_from_the_binned_dp_where_the_relaxation_jumps_over_the_distance() {
    for (veh, v, oracle) in [("type1", 10.0, 594.804), ("type2", 7.0, 592.597)] {
        let p = problem(veh, "type5", 2100.0, v, 300);
        let relaxed =
            speed_advisor::dp::solve_relaxed(&p, speed_advisor::dp::RELAXED_SPEED_STEP_MPS)
                .expect("a relaxed DP path");
        let under = relaxed.under.as_ref().expect("a path short of X");
        let jump = relaxed.over.distance_error_m - under.distance_error_m;
        assert!(jump > 100.0, "{veh}: the relaxation jumps {jump:.1} m");
        let binned = speed_advisor::dp::solve_binned(
            &p,
            speed_advisor::dp::RELAXED_SPEED_STEP_MPS,
            speed_advisor::planner::BINNED_BINS[0],
            relaxed.multiplier_j_per_m,
        )
        .expect("a binned DP path");
        assert!(binned.solution.distance_error_m.abs() <= 2100.0 / 50.0);
        let e = Planner::default().plan(&p).result.energy.total_j / 1e3;
        assert!(
            e <= oracle,
            "{veh}/type5 2100 m @ {v}: planner {e:.3} kWs, polished fine oracle {oracle:.3} kWs"
        );
    }
}

/// The one problem of the peer sweep where a peer still found less energy than the cold
/// planner, vehicle 1 / map type 5 / 700 m at 7 m/s, N = 300: 178.62 kWs against the
/// polished fine oracle's 178.12. A binned DP path polished on a fresh planner ends at
/// 177.37; polished after the candidates before it, on their QP workspace, whose steps
/// agree with a fresh one's only to the QP tolerance, it ended in another basin. The
/// relaxed and binned paths are now each polished on a fresh workspace. (At N = 300,
/// a grid much finer than the advisor's, `planner::fine_grid`, they are no longer
/// polished at all; the plan, 175.00 kWs, is the same, found by the polish of the best
/// unpolished profile.)
#[test]
fn planner_reaches_the_fresh_workspace_optimum_of_type1_type5_700m() {
    let p = problem("type1", "type5", 700.0, 7.0, 300);
    let e = Planner::default().plan(&p).result.energy.total_j / 1e3;
    assert!(
        e <= 178.12,
        "type1/type5 700 m @ 7: planner {e:.3} kWs, polished fine oracle 178.12 kWs"
    );
}

/// The cold start skips a relaxed or binned path equal to one it already polished on a
/// fresh workspace, on the premise that such a polish depends on nothing but its start:
/// two fresh planners polishing the same pulse-and-glide seed end bit for bit alike.
#[test]
fn a_polish_on_a_fresh_planner_depends_only_on_its_start() {
    let p = problem("type1", "type5", 350.0, 7.0, 100);
    let seed = p.pulse_and_glide(3, 1.0).expect("a 3-pulse seed");
    let a = Planner::default().polish(&p, &seed).result;
    let b = Planner::default().polish(&p, &seed).result;
    assert!(a.iterations > 1, "{} SQP iterations", a.iterations);
    assert_eq!(a.iterations, b.iterations);
    assert_eq!(a.profile.speeds_mps, b.profile.speeds_mps);
    assert_eq!(a.energy.total_j.to_bits(), b.energy.total_j.to_bits());
}

#[test]
fn planner_polishes_the_direct_paths_with_both_kink_weights() {
    // Vehicle 2 / map type 5 / 700 m at 7 m/s, N = 300: 263.27 kWs with one kink weight
    // (every solver of the peer sweep at 5743c41 above that); the per-step DP's path
    // polished with the kink term on each step's own curvature ends at 262.01. On
    // this grid, much finer than the advisor's (`planner::fine_grid`), that path is the
    // only direct DP candidate; polished on the 0.5 s grid with the others instead,
    // the plan ended at 262.92 (reduced QP solver).
    let p = problem("type2", "type5", 700.0, 7.0, 300);
    let plan = Planner::default().plan(&p).result;
    let e = plan.energy.total_j / 1e3;
    assert!(e <= 262.1, "planner {e:.3} kWs, one kink weight 263.27 kWs");
    assert!(p.constraint_violation(&plan.profile).is_feasible(1e-6));
}

/// Found by the planner itself, not a peer: on a leg of the FTP-75 replay (vehicle 1 /
/// map type 2, 447.7 m at 8.45 m/s, Δt = 0.5 s: N = 106) the budgeted cold start, whose
/// first candidate is the best unpolished profile on the problem's own grid (soft and hard
/// launches), reached 398.58 kWs in 4 SQP iterations, where the whole cold start ended at
/// 401.32 kWs (0.69 % above). The whole cold start now polishes that candidate too.
#[test]
fn planner_polishes_the_best_raw_profile_on_the_problems_grid() {
    let p = problem("type1", "type2", 447.7, 8.45, 106);
    let plan = Planner::default().plan(&p).result;
    let e = plan.energy.total_j / 1e3;
    assert!(
        e <= 398.58 * 1.001,
        "planner {e:.3} kWs, the raw candidate polished 398.58 kWs"
    );
    assert!(p.constraint_violation(&plan.profile).is_feasible(1e-6));
}
