//! The two QP solvers of the SQP side by side on the 120 problems of the peer sweep:
//! each problem's cold plan with Clarabel, then with the reduced-KKT interior point
//! (`speed_advisor::qp`), one after the other, timed in process. Energies are compared
//! with the best any solver found in `benches/peers/results/sweep.csv`.
//!
//! Run: `cargo bench --bench qp_solvers` (two worker threads, about 15 min on 2 cores;
//! `-- --quick` for every tenth problem). Writes
//! `benches/peers/results/qp_solvers.csv` and prints the summary the README quotes.

use speed_advisor::map::Powertrain;
use speed_advisor::planner::Planner;
use speed_advisor::problem::{Problem, Request};
use speed_advisor::sqp::{QpSolver, SqpSettings};
use speed_advisor::Vehicle;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::Mutex;
use std::time::Instant;

const SOLVERS: [QpSolver; 2] = [QpSolver::Clarabel, QpSolver::Reduced];

/// One sweep problem: vehicle, map, distance (m), average speed (m/s), N.
type Case = (String, String, String, String, usize);

/// One solve: energy (kWs), SQP iterations, wall time (s), feasible to 1e-6.
type Outcome = (f64, usize, f64, bool);

/// The cold problems of the sweep and the least feasible energy any solver found.
fn sweep_cases(csv: &str) -> BTreeMap<Case, f64> {
    let mut best = BTreeMap::new();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (v, m, d, s, n) = (
        col("vehicle"),
        col("map"),
        col("distance_m"),
        col("avg_speed_mps"),
        col("n_steps"),
    );
    let (problem, energy, violation) = (col("problem"), col("energy_kws"), col("violation"));
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f[problem] != "cold" {
            continue;
        }
        let (Ok(e), Ok(viol)) = (f[energy].parse::<f64>(), f[violation].parse::<f64>()) else {
            continue;
        };
        let key = (
            f[v].to_string(),
            f[m].to_string(),
            f[d].to_string(),
            f[s].to_string(),
            f[n].parse().expect("n_steps"),
        );
        let entry = best.entry(key).or_insert(f64::INFINITY);
        if viol <= 1e-6 {
            *entry = entry.min(e);
        }
    }
    best
}

fn solve(case: &Case, qp_solver: QpSolver) -> Outcome {
    let car = Vehicle::load(&case.0).expect("vehicle preset");
    let pt = Powertrain::load(&case.1, &car.motor).expect("map preset");
    let req =
        Request::stop_to_stop(case.2.parse().unwrap(), case.3.parse().unwrap()).with_steps(case.4);
    let p = Problem::new(car, pt, req).expect("sweep problems are feasible");
    let settings = SqpSettings {
        qp_solver,
        ..SqpSettings::default()
    };
    let t = Instant::now();
    let r = Planner::new(settings).plan(&p).result;
    let secs = t.elapsed().as_secs_f64();
    let feasible = p.constraint_violation(&r.profile).is_feasible(1e-6);
    (r.energy.total_j / 1e3, r.iterations, secs, feasible)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let k = v.len();
    if k % 2 == 1 {
        v[k / 2]
    } else {
        0.5 * (v[k / 2 - 1] + v[k / 2])
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let root = env!("CARGO_MANIFEST_DIR");
    let csv = std::fs::read_to_string(format!("{root}/benches/peers/results/sweep.csv"))
        .expect("benches/peers/results/sweep.csv (run benches/peers/run first)");
    let cases: Vec<(Case, f64)> = sweep_cases(&csv)
        .into_iter()
        .enumerate()
        .filter(|(i, _)| !quick || i % 10 == 0)
        .map(|(_, c)| c)
        .collect();
    let results: Mutex<Vec<Option<[Outcome; 2]>>> = Mutex::new(vec![None; cases.len()]);
    let next = Mutex::new(0usize);
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| loop {
                let i = {
                    let mut k = next.lock().unwrap();
                    *k += 1;
                    *k - 1
                };
                let Some((case, _)) = cases.get(i) else { break };
                let out = SOLVERS.map(|s| solve(case, s));
                eprintln!(
                    "{} {} {} m {} m/s N = {}: done",
                    case.0, case.1, case.2, case.3, case.4
                );
                results.lock().unwrap()[i] = Some(out);
            });
        }
    });
    let results: Vec<[Outcome; 2]> = results
        .into_inner()
        .unwrap()
        .into_iter()
        .map(|r| r.expect("every case ran"))
        .collect();
    let mut table = String::from(
        "vehicle,map,distance_m,avg_speed_mps,n_steps,best_kws,qp_solver,energy_kws,gap_pct,iterations,time_s,feasible\n",
    );
    for ((case, best), out) in cases.iter().zip(&results) {
        for (s, (e, it, t, ok)) in SOLVERS.iter().zip(out) {
            let _ = writeln!(
                table,
                "{},{},{},{},{},{best:.6},{},{e:.6},{:.4},{it},{t:.4},{ok}",
                case.0,
                case.1,
                case.2,
                case.3,
                case.4,
                s.as_str(),
                100.0 * (e - best) / best
            );
        }
    }
    let path = format!("{root}/benches/peers/results/qp_solvers.csv");
    std::fs::write(&path, table).expect("write the table");
    println!("| QP solver | within 0.1 % of best | mean gap | worst gap | feasible to 1e-6 | SQP iterations | total time | median time N = 100 / 300 |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for (k, s) in SOLVERS.iter().enumerate() {
        let gaps: Vec<f64> = cases
            .iter()
            .zip(&results)
            .map(|((_, best), o)| 100.0 * (o[k].0 - best) / best)
            .collect();
        let med = |n: usize| {
            median(
                cases
                    .iter()
                    .zip(&results)
                    .filter(|((c, _), _)| c.4 == n)
                    .map(|(_, o)| o[k].2)
                    .collect(),
            )
        };
        println!(
            "| {} | {} | {:.3} % | {:.2} % | {} | {} | {:.1} s | {:.2} / {:.2} s |",
            s.as_str(),
            gaps.iter().filter(|g| **g <= 0.1).count(),
            gaps.iter().sum::<f64>() / gaps.len() as f64,
            gaps.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            results.iter().filter(|o| o[k].3).count(),
            results.iter().map(|o| o[k].1).sum::<usize>(),
            results.iter().map(|o| o[k].2).sum::<f64>(),
            med(100),
            med(300)
        );
    }
    for n in [100, 300] {
        let ratios: Vec<f64> = cases
            .iter()
            .zip(&results)
            .filter(|((c, _), _)| c.4 == n)
            .map(|(_, o)| o[0].2 / o[1].2)
            .collect();
        if ratios.is_empty() {
            continue;
        }
        println!(
            "N = {n}: Clarabel's time / the reduced solver's, median {:.2} (range {:.2}-{:.2})",
            median(ratios.clone()),
            ratios.iter().copied().fold(f64::INFINITY, f64::min),
            ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        );
    }
    for ((case, _), o) in cases.iter().zip(&results) {
        let d = 100.0 * (o[1].0 - o[0].0) / o[0].0;
        if d.abs() > 0.1 {
            println!(
                "{} / {} / {} m at {} m/s, N = {}: Clarabel {:.2}, reduced {:.2} kWs ({d:+.2} %)",
                case.0, case.1, case.2, case.3, case.4, o[0].0, o[1].0
            );
        }
    }
    println!("table: {path}");
}
