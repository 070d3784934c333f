use speed_advisor::{dp, map::{EfficiencyMap, Powertrain}, planner::Planner, problem::{Problem, Request}, Vehicle};
use std::time::Instant;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let veh = args.get(1).map(|s| s.as_str()).unwrap_or("type1");
    let x: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(350.0);
    let vavg: f64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(7.0);
    let n: usize = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(100);
    let car = Vehicle::load(veh).unwrap();
    let pt = Powertrain::Efficiency(EfficiencyMap::constant(0.9, &car.motor));
    let p = Problem::new(car, pt, Request::stop_to_stop(x, vavg).with_steps(n)).unwrap();
    let mut pl = Planner::default();
    let t = Instant::now();
    let d = dp::solve(&p, &dp::DpSettings::coarse(&p)).unwrap();
    println!("coarse dp: {:.1} kJ, dist err {:.2}, {:?}", d.energy_j/1e3, d.distance_error_m, t.elapsed());
    let t = Instant::now();
    let plan = pl.plan(&p);
    let el = t.elapsed();
    let r = &plan.result;
    println!("plan: {:.3} kJ iters {} status {:?} kkt {:.2e} time {:?} viol {:.2e}", r.energy.total_j/1e3, r.iterations, r.status, r.kkt_residual, el, p.constraint_violation(&r.profile).max());
    let v: Vec<String> = r.profile.speeds_mps.iter().step_by((n/25).max(1)).map(|x| format!("{:.1}", x)).collect();
    println!("{}", v.join(" "));
}
