//! Cold and warm solves at N = 100 and N = 300 on every map (vehicle type 1, 350 m at
//! 7 m/s), with each QP solver (Clarabel; `-reduced`: the reduced-KKT interior point of
//! `speed_advisor::qp`). Cold: the full planner (DP seeds + SQP). Warm: re-planning after a 0.1 s
//! shift from the previous plan. Warm-aligned: re-planning one step later on the same
//! grid, as the advisor does; aligned-sequence: 20 such re-plans in a row, each on a new
//! N (time per re-plan), the vehicle on the cold plan; followed-sequence: the same with
//! the vehicle on the latest re-plan, as when the driver follows the advice. Held: the
//! advisor's hold of the plan one step later (`planner::held`), on the plan and 0.5 m
//! ahead of it.
//!
//! Run: `cargo bench --bench solve` (criterion; medians in target/criterion).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode};
use speed_advisor::map::Powertrain;
use speed_advisor::planner::{held, Planner};
use speed_advisor::problem::{Grid, Problem, Request};
use speed_advisor::sqp::{NoClock, QpSolver, SqpResult, SqpSettings};
use speed_advisor::Vehicle;
use std::hint::black_box;
use std::time::{Duration, Instant};

const MAPS: &[&str] = speed_advisor::map::MAP_PRESETS;
/// Re-plans of the `aligned-sequence` bench.
const ALIGNED_SEQUENCE: usize = 20;

fn problem(map: &str, n: usize) -> Problem {
    let car = Vehicle::load("type1").unwrap();
    let pt = Powertrain::load(map, &car.motor).unwrap();
    Problem::new(car, pt, Request::stop_to_stop(350.0, 7.0).with_steps(n)).unwrap()
}

/// The problem one step later on the same grid (the advisor's grid-aligned re-plan).
fn one_step_later(p: &Problem, plan: &speed_advisor::SpeedProfile) -> Problem {
    let mut req = p.request.clone();
    req.distance_m -= plan.cumulative_distance_m()[1];
    req.duration_s -= p.dt_s;
    req.v0_mps = plan.speeds_mps[1];
    req.grid = Grid::Steps(p.n_steps - 1);
    Problem::new(p.vehicle.clone(), p.powertrain.clone(), req).unwrap()
}

/// The problem `k` steps later on the same grid, the vehicle on `plan`.
fn steps_later(p: &Problem, plan: &speed_advisor::SpeedProfile, k: usize) -> Problem {
    let mut req = p.request.clone();
    req.distance_m -= plan.cumulative_distance_m()[k];
    req.duration_s -= k as f64 * p.dt_s;
    req.v0_mps = plan.speeds_mps[k];
    req.grid = Grid::Steps(p.n_steps - k);
    Problem::new(p.vehicle.clone(), p.powertrain.clone(), req).unwrap()
}

/// The problem 0.1 s later, with the vehicle having followed `plan`.
fn shifted(p: &Problem, plan: &speed_advisor::SpeedProfile) -> Problem {
    let shift = 0.1;
    let fine = plan.resample(p.n_steps * 20);
    let mut req = p.request.clone();
    req.distance_m -= fine.cumulative_distance_m()[2];
    req.duration_s -= shift;
    req.v0_mps = plan.speed_at(shift);
    req.grid = Grid::Steps(p.n_steps);
    Problem::new(p.vehicle.clone(), p.powertrain.clone(), req).unwrap()
}

/// Time per re-plan of `iters` passes over `sequence`, each re-plan `dt` after the one
/// before and starting from it, the first from `cold`.
fn per_replan(
    iters: u64,
    planner: &mut Planner,
    cold: &SqpResult,
    sequence: &[Problem],
    dt: f64,
) -> Duration {
    let mut total = Duration::ZERO;
    for _ in 0..iters {
        let mut last = cold.clone();
        let t = Instant::now();
        for pk in sequence {
            last = planner.replan(pk, &last, dt, &NoClock).result;
        }
        total += t.elapsed();
        black_box(&last);
    }
    total / sequence.len() as u32
}

fn bench(c: &mut Criterion) {
    for n in [100usize, 300] {
        let mut group = c.benchmark_group(format!("N={n}"));
        // Flat sampling: every sample the same number of iterations (1 for a cold plan),
        // so 10 samples of a 3 s cold start take 30 s, not the 165 s of criterion's
        // linear 1, 2, …, 10 iterations.
        group
            .sample_size(10)
            .sampling_mode(SamplingMode::Flat)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(3));
        for map in MAPS {
            let p = problem(map, n);
            let mut prev = None;
            for qp_solver in [QpSolver::Clarabel, QpSolver::Reduced] {
                let settings = SqpSettings {
                    qp_solver,
                    ..SqpSettings::default()
                };
                // Clarabel keeps the names of earlier runs; the reduced solver is suffixed.
                let name = |what: &str| match qp_solver {
                    QpSolver::Clarabel => what.to_string(),
                    other => format!("{what}-{}", other.as_str()),
                };
                group.bench_with_input(BenchmarkId::new(name("cold"), map), &p, |b, p| {
                    b.iter(|| {
                        black_box(Planner::new(settings.clone()).plan(p).result.energy.total_j)
                    })
                });
                let mut planner = Planner::new(settings.clone());
                let cold = planner.plan(&p).result;
                let p2 = shifted(&p, &cold.profile);
                group.bench_with_input(BenchmarkId::new(name("warm"), map), &p2, |b, p2| {
                    b.iter(|| {
                        black_box(
                            planner
                                .replan(p2, &cold, 0.1, &NoClock)
                                .result
                                .energy
                                .total_j,
                        )
                    })
                });
                let p3 = one_step_later(&p, &cold.profile);
                let dt = p.dt_s;
                group.bench_with_input(
                    BenchmarkId::new(name("warm-aligned"), map),
                    &p3,
                    |b, p3| {
                        b.iter(|| {
                            black_box(
                                planner
                                    .replan(p3, &cold, dt, &NoClock)
                                    .result
                                    .energy
                                    .total_j,
                            )
                        })
                    },
                );
                // The advisor's case: re-plans one step apart along the plan, each on a
                // new N (so each also builds its QP workspace, which `warm-aligned`,
                // re-planning the same problem, does not); time per re-plan.
                let sequence: Vec<Problem> = (1..=ALIGNED_SEQUENCE)
                    .map(|k| steps_later(&p, &cold.profile, k))
                    .collect();
                group.bench_function(BenchmarkId::new(name("aligned-sequence"), map), |b| {
                    b.iter_custom(|iters| per_replan(iters, &mut planner, &cold, &sequence, dt))
                });
                // The same with the vehicle on the latest re-plan: each problem is one step
                // later along the plan before it (found once; the re-plans are
                // deterministic, so every timed pass meets the same problems).
                let mut followed = Vec::with_capacity(ALIGNED_SEQUENCE);
                let mut last = cold.clone();
                let mut pk = p.clone();
                for _ in 0..ALIGNED_SEQUENCE {
                    pk = one_step_later(&pk, &last.profile);
                    last = planner.replan(&pk, &last, dt, &NoClock).result;
                    followed.push(pk.clone());
                }
                group.bench_function(BenchmarkId::new(name("followed-sequence"), map), |b| {
                    b.iter_custom(|iters| per_replan(iters, &mut planner, &cold, &followed, dt))
                });
                prev.get_or_insert(cold);
            }
            let prev = prev.expect("planned");
            let p3 = one_step_later(&p, &prev.profile);
            let dt = p.dt_s;
            // The advisor's hold of the same plan one step later, on it and 0.5 m ahead
            // of it: no SQP, the tail moved onto the distance and checked.
            for (name, ahead) in [("held", 0.0), ("held-0.5m", 0.5)] {
                let mut req = p3.request.clone();
                req.distance_m -= ahead;
                let p4 = Problem::new(p.vehicle.clone(), p.powertrain.clone(), req).unwrap();
                assert!(
                    held(&p4, &prev.profile, dt, 1e-6).is_some(),
                    "{map}: {name}"
                );
                group.bench_with_input(BenchmarkId::new(name, map), &p4, |b, p4| {
                    b.iter(|| black_box(held(p4, &prev.profile, dt, 1e-6)))
                });
            }
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
