//! The planner against DP references, raw and polished by the SQP:
//!
//! - the per-step DP ([`DpSettings::per_step`]: one stage per step, Δv = 0.2 m/s, 800
//!   distance nodes) at N = 50, where it is *not* one of the planner's seeds (the planner
//!   seeds from it only on grids at least three times finer than its coarse DP's stages);
//! - the fine DP oracle ([`DpSettings::fine`]: Δv = 0.1 m/s, 1600 distance nodes), twice
//!   as fine again, never a seed of the planner (its glide-resolving seed,
//!   [`DpSettings::glide_resolving`], has the same speed step on 200 distance nodes, and
//!   its relaxed DP, [`dp::solve_relaxed`], the same speed step and no distance nodes,
//!   and its binned DPs, [`dp::solve_binned`], the same speed step on 50 and 100
//!   distance bins compared at the relaxed multiplier).
//!
//! The planner must be no worse than the polished reference + 0.1 % and never above the
//! raw fine DP path.

mod common;
use common::*;
use speed_advisor::dp::{self, DpSettings};
use speed_advisor::planner::Planner;
use speed_advisor::problem::Problem;

fn compare(x: f64, v: f64, n: usize, reference: fn(&Problem) -> DpSettings) {
    let mut failures = Vec::new();
    for veh in VEHICLES {
        for map in MAPS {
            let p = problem(veh, map, x, v, n);
            let mut planner = Planner::default();
            let plan = planner.plan(&p).result.energy.total_j;
            let dp = dp::solve(&p, &reference(&p)).expect("the reference DP finds a path");
            let polished = planner.polish(&p, &dp.profile).result.energy.total_j;
            eprintln!(
                "{veh}/{map} {x} m: planner {:.2} kJ, DP {:.2} kJ, polished {:.2} kJ",
                plan / 1e3,
                dp.energy_j / 1e3,
                polished / 1e3
            );
            if plan > polished * 1.001 || plan > dp.energy_j {
                failures.push(format!(
                    "{veh}/{map}: planner {plan:.0} J, DP {:.0} J, polished {polished:.0} J",
                    dp.energy_j
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn planner_matches_per_step_dp_350m() {
    compare(350.0, 7.0, 50, DpSettings::per_step);
}

/// The planner against the fine oracle at 350 m (N = 50) and 2100 m (N = 300) on every
/// map and both vehicles: within 0.1 % of the polished oracle and never above the raw
/// one. Ignored until the binned DP seeds (`dp::solve_binned`, after `9d1373a`): the
/// planner was 0.72 % above on vehicle 1 / map type 5 at 350 m (at `281d64a`) and
/// 0.16–1.27 % above at 2100 m on vehicle 1 / maps type 2 and 3 and vehicle 2 / map
/// type 5 (at `1c50706`). About 2.5 min.
#[test]
fn planner_matches_fine_oracle() {
    compare(350.0, 7.0, 50, DpSettings::fine);
    compare(2100.0, 7.0, 300, DpSettings::fine);
}

/// Where the planner seeds from a glide-resolving DP (N = 100, steps of 1–3 s), it is
/// within 0.1 % of the polished fine oracle on three problems where it had been 0.38–1.2 %
/// above the best any solver of the peer sweep found (vehicle 1 / map type 2 / 2100 m at
/// 7 m/s, type 3 / 2100 m at 10 m/s, type 5 / 700 m at 7 m/s).
#[test]
fn planner_matches_fine_oracle_on_long_steps() {
    let mut failures = Vec::new();
    for (map, x, v) in [
        ("type2", 2100.0, 7.0),
        ("type3", 2100.0, 10.0),
        ("type5", 700.0, 7.0),
    ] {
        let p = problem("type1", map, x, v, 100);
        assert!(DpSettings::glide_resolving(&p).is_some());
        let mut planner = Planner::default();
        let plan = planner.plan(&p).result.energy.total_j;
        let dp = dp::solve(&p, &DpSettings::fine(&p)).expect("the fine DP finds a path");
        let polished = planner.polish(&p, &dp.profile).result.energy.total_j;
        eprintln!("type1/{map} {x} m @ {v}: planner {plan:.0} J, polished oracle {polished:.0} J");
        if plan > polished * 1.001 {
            failures.push(format!(
                "type1/{map} {x} m: planner {plan:.0} J, polished {polished:.0} J"
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// What does hold: the planner is never above the raw fine DP path, on every map and
/// both vehicles.
#[test]
fn planner_never_above_raw_fine_dp() {
    for veh in VEHICLES {
        for map in MAPS {
            let p = problem(veh, map, 350.0, 7.0, 50);
            let plan = Planner::default().plan(&p).result.energy.total_j;
            let fine = dp::solve(&p, &DpSettings::fine(&p)).expect("fine DP finds a path");
            assert!(
                plan <= fine.energy_j,
                "{veh}/{map}: planner {plan:.0} J > DP {:.0} J",
                fine.energy_j
            );
        }
    }
}
