use speed_advisor::{map::Powertrain, planner::Planner, problem::{Problem, Request}, sqp::NoClock, Vehicle};
use std::time::Instant;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let veh = args.get(1).map(|s| s.as_str()).unwrap_or("type1");
    let map = args.get(2).map(|s| s.as_str()).unwrap_or("type2");
    let x: f64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(350.0);
    let vavg: f64 = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(7.0);
    let n: usize = args.get(5).map(|s| s.parse().unwrap()).unwrap_or(100);
    let car = Vehicle::load(veh).unwrap();
    let pt = Powertrain::load(map, &car.motor).unwrap();
    let p = Problem::new(car.clone(), pt.clone(), Request::stop_to_stop(x, vavg).with_steps(n)).unwrap();
    let mut pl = Planner::default();
    let t = Instant::now();
    let plan = pl.plan(&p);
    let el = t.elapsed();
    let r = &plan.result;
    println!("plan: {:.3} kJ iters {} status {:?} kkt {:.2e} time {:?} viol {:.2e}", r.energy.total_j/1e3, r.iterations, r.status, r.kkt_residual, el, p.constraint_violation(&r.profile).max());
    let v: Vec<String> = r.profile.speeds_mps.iter().step_by((n/25).max(1)).map(|x| format!("{:.1}", x)).collect();
    println!("{}", v.join(" "));
    // warm: shift 0.1 s
    let sh = 0.1;
    let dist = r.profile.resample(n*10).cumulative_distance_m()[1];
    let mut req = Request::stop_to_stop(x - dist, vavg).with_steps(n);
    req.duration_s = p.duration_s() - sh; req.v0_mps = r.profile.speed_at(sh);
    let p2 = Problem::new(car, pt, req).unwrap();
    let t = Instant::now();
    let w = pl.replan(&p2, r, sh, &NoClock);
    println!("warm: {:.3} kJ iters {} status {:?} time {:?} viol {:.2e}", w.result.energy.total_j/1e3, w.result.iterations, w.result.status, t.elapsed(), p2.constraint_violation(&w.result.profile).max());
}
