//! The SQP's stagnation stop: a run whose merit has stopped falling ends there, as
//! [`SqpStatus::Stagnated`], instead of crawling to the iteration limit; and the
//! same-basin stop, [`SqpStatus::SameBasin`].

mod common;
use common::*;
use speed_advisor::dp;
use speed_advisor::planner::{Planner, PULSE_COUNTS};
use speed_advisor::sqp::{
    self, KnownOptimum, NoClock, Sqp, SqpSettings, SqpStatus, StartPoint, OUTCLASSED_AT_ITERATION,
    OUTCLASSED_CHECKPOINTS, OUTCLASSED_FALL_WINDOW, OUTCLASSED_MARGIN, OUTCLASSED_PROJECTED_MARGIN,
    OUTCLASSED_PROJECTION, SAME_BASIN_MPS,
};

/// Vehicle 1 / map type 5 / 2100 m at 7 m/s, N = 300, polished from the 12-pulse
/// pulse-and-glide seed: without the stop the run crawls (steps of about 2·10⁻⁵ m/s,
/// each lowering the merit by 4·10⁻⁵ kJ) to the 200-iteration limit. With it the run
/// ends within 30 iterations, inside every constraint, at an energy within 10⁻⁴ of where
/// the limit leaves the crawl, and the last window's decrease is below the tolerance.
#[test]
fn a_crawling_polish_stops_stagnated_near_where_the_limit_would_leave_it() {
    let p = problem("type1", "type5", 2100.0, 7.0, 300);
    assert!(PULSE_COUNTS.contains(&12));
    let seed = p.pulse_and_glide(12, 1.0).expect("a 12-pulse seed");
    let settings = SqpSettings::default();
    let stopped = Planner::new(settings.clone()).polish(&p, &seed).result;
    let crawled = Planner::new(SqpSettings {
        stagnation_window: 0,
        ..settings.clone()
    })
    .polish(&p, &seed)
    .result;
    assert_eq!(crawled.status, SqpStatus::MaxIterations);
    assert_eq!(crawled.iterations, settings.max_iter);
    assert_eq!(stopped.status, SqpStatus::Stagnated);
    assert!(
        stopped.iterations <= 30,
        "{} iterations",
        stopped.iterations
    );
    assert!(p.constraint_violation(&stopped.profile).is_feasible(1e-6));
    let (e_stop, e_crawl) = (stopped.energy.total_j, crawled.energy.total_j);
    assert!(e_crawl <= e_stop, "{e_crawl} vs {e_stop}");
    assert!(e_stop - e_crawl <= 1e-4 * e_crawl, "{e_stop} vs {e_crawl}");
    // Both runs are the same up to the stop.
    let k = stopped.record.len();
    for (a, b) in stopped.record.iter().zip(&crawled.record).take(k) {
        assert_eq!(a.merit_kj, b.merit_kj);
    }
    // The window before the stop: its last `w` accepted iterations lowered the merit by
    // less than the tolerance, and the merit after the last step is the plan's.
    let accepted: Vec<_> = stopped.record.iter().filter(|r| r.accepted).collect();
    let w = settings.stagnation_window;
    assert!(accepted.len() >= w);
    let last = accepted.last().unwrap();
    let end_kj = last.merit_kj - last.actual_kj;
    assert!((end_kj - e_stop / 1e3).abs() <= 1e-9 * end_kj);
    let start_kj = accepted[accepted.len() - w].merit_kj;
    assert!(start_kj - end_kj <= settings.tol_stagnation * end_kj);
    assert!(start_kj >= end_kj);
}

/// The same-basin stop: a run that reaches an optimum already found on the problem
/// ([`Sqp::known_optima`]) stops there as [`SqpStatus::SameBasin`], after the same
/// iterations as the run that found it up to the stop, with every node within
/// [`SAME_BASIN_MPS`] of that optimum and no lower merit. An optimum of higher merit than
/// the run reaches never stops it.
#[test]
fn a_polish_that_reaches_a_known_optimum_stops_there() {
    let p = problem("type1", "type2", 350.0, 7.0, 100);
    let seed =
        sqp::project(&p, &p.pulse_and_glide(4, 1.0).expect("a 4-pulse seed")).expect("projected");
    let start = StartPoint {
        profile: seed.clone(),
        multipliers: None,
    };
    let settings = SqpSettings::default();
    let mut first = Sqp::new(settings.clone());
    let found = first.solve(&p, &start, &NoClock);
    assert!(
        matches!(found.status, SqpStatus::Solved | SqpStatus::Stagnated),
        "{:?}",
        found.status
    );
    assert!(found.iterations > 5, "{} iterations", found.iterations);

    let mut second = Sqp::new(settings.clone());
    second.known_optima = vec![first.known_optimum(&p, &found.profile.speeds_mps)];
    let stopped = second.solve(&p, &start, &NoClock);
    assert_eq!(stopped.status, SqpStatus::SameBasin);
    assert!(stopped.iterations < found.iterations);
    for (a, b) in stopped.record.iter().zip(&found.record) {
        assert_eq!(a.merit_kj, b.merit_kj);
    }
    let gap = stopped
        .profile
        .speeds_mps
        .iter()
        .zip(&found.profile.speeds_mps)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(gap <= SAME_BASIN_MPS, "{gap} m/s");
    assert!(stopped.energy.total_j >= found.energy.total_j);
    assert!(p.constraint_violation(&stopped.profile).is_feasible(1e-6));

    // The start point as a "known optimum": every accepted iterate has a lower merit,
    // so the run goes on as the first did.
    let mut third = Sqp::new(settings);
    third.known_optima = vec![first.known_optimum(&p, &seed.speeds_mps)];
    let again = third.solve(&p, &start, &NoClock);
    assert_eq!(again.status, found.status);
    assert_eq!(again.iterations, found.iterations);
    assert_eq!(again.energy.total_j, found.energy.total_j);
}

/// Where the outclassed stop ([`SqpStatus::Outclassed`]) ends a run whose merit at the
/// start of iteration `k + 1` is `merits[k]`, given a best known optimum of merit
/// `best`: the rule of [`OUTCLASSED_CHECKPOINTS`] and [`OUTCLASSED_AT_ITERATION`], written
/// out from their documentation.
fn outclassed_at(merits: &[f64], max_iter: usize, best: f64) -> Option<usize> {
    let mut before: Option<(usize, f64)> = None;
    let mut falls = Vec::new();
    for &at in OUTCLASSED_CHECKPOINTS
        .iter()
        .take_while(|&&at| at < merits.len())
    {
        let phi = merits[at];
        let gap = phi - best;
        if let Some((prev_at, prev)) = before {
            falls.push(((prev - phi) / (at - prev_at) as f64).max(0.0));
        }
        if falls.len() >= OUTCLASSED_FALL_WINDOW {
            let rate = falls[falls.len() - OUTCLASSED_FALL_WINDOW..]
                .iter()
                .copied()
                .fold(0.0, f64::max);
            let projected = phi - OUTCLASSED_PROJECTION * rate * (max_iter - at) as f64;
            if projected - best > OUTCLASSED_PROJECTED_MARGIN * best.abs() {
                return Some(at);
            }
        }
        if at == OUTCLASSED_AT_ITERATION && gap > OUTCLASSED_MARGIN * best.abs() {
            return Some(at);
        }
        before = Some((at, phi));
    }
    None
}

/// A run given known optima stops as [`SqpStatus::Outclassed`] where its merit, projected
/// to the iteration limit from its recent fall between checkpoints, stays above the best of
/// them by more than the margin, or where it is still more than [`OUTCLASSED_MARGIN`]
/// above after [`OUTCLASSED_AT_ITERATION`] iterations; up to the stop it makes the same
/// iterations as the run without them, and a run that never meets the rule runs on as it
/// would have. The start: the relaxed DP's path on vehicle 1 / map type 1 / 350 m at N =
/// 300, which crawls to the iteration limit at about 111 kWs (the cold plan: 65.5 kWs).
#[test]
fn a_polish_that_cannot_reach_a_known_optimum_is_given_up() {
    let p = problem("type1", "type1", 350.0, 7.0, 300);
    let relaxed = dp::solve_relaxed(&p, dp::RELAXED_SPEED_STEP_MPS).expect("a relaxed DP path");
    let start = StartPoint {
        profile: sqp::project(&p, &relaxed.over.profile).expect("projected"),
        multipliers: None,
    };
    let settings = SqpSettings::default();
    let free = Sqp::new(settings.clone()).solve(&p, &start, &NoClock);
    assert!(
        free.iterations > OUTCLASSED_AT_ITERATION,
        "{} iterations ({:?}): the start no longer crawls",
        free.iterations,
        free.status
    );
    let merits: Vec<f64> = free.record.iter().map(|r| r.merit_kj).collect();
    let last = *merits.last().expect("iterations");
    // Far from this run's iterates, so the same-basin stop cannot enter.
    let elsewhere = sqp::project(&p, &p.pulse_and_glide(1, 1.0).expect("a 1-pulse seed"))
        .expect("projected")
        .speeds_mps;
    let known = |merit_kj: f64| KnownOptimum {
        speeds_mps: elsewhere.clone(),
        merit_kj,
    };
    // Far below (the cold plan's optimum, 40 % below), just out of reach, near, and at
    // the run's own end.
    let mut stops = Vec::new();
    for best in [0.6 * last, 0.97 * last, 0.995 * last, last] {
        let expected = outclassed_at(&merits, settings.max_iter, best);
        let mut sqp = Sqp::new(settings.clone());
        sqp.known_optima = vec![known(best)];
        let run = sqp.solve(&p, &start, &NoClock);
        match expected {
            Some(at) => {
                assert_eq!(run.status, SqpStatus::Outclassed, "best {best} kJ");
                assert_eq!(run.iterations, at, "best {best} kJ");
                for (a, b) in run.record.iter().zip(&free.record) {
                    assert_eq!(a.merit_kj, b.merit_kj);
                }
                assert!(run.energy.total_j >= free.energy.total_j);
                assert!(p.constraint_violation(&run.profile).is_feasible(1e-6));
            }
            None => {
                assert_eq!(run.status, free.status, "best {best} kJ");
                assert_eq!(run.iterations, free.iterations);
                assert_eq!(run.energy.total_j, free.energy.total_j);
            }
        }
        stops.push(expected);
    }
    // The projection gives up the run far below well before the late check, and the run
    // is not given up against its own end.
    assert!(
        stops[0].is_some_and(|at| at < OUTCLASSED_AT_ITERATION),
        "{stops:?}"
    );
    assert_eq!(stops[3], None, "{stops:?}");
}
