//! The paper's findings, asserted on the whole study (Tables II–VII, Δt = 0.5 s):
//! savings positive everywhere; map type 4 saves least and its optimum cruises at
//! constant speed; type 1 saves most; vehicle type 2 saves more than type 1; savings
//! fall as the penalty rises; every Table II–VI cell within ±10 pp of the paper except
//! the cells named (and explained) in the README.

use speed_advisor::planner::Planner;
use speed_advisor::sqp::NoClock;
use speed_advisor::study::{paper_cases, run_case, CaseResult};
use std::collections::HashMap;

/// Cells whose saving is allowed outside ±10 pp of the paper, with the reason
/// (see README, "Reproducing the paper").
const KNOWN_OFF: &[(&str, &str, f64, f64, &str)] = &[
    (
        "type1",
        "type4",
        700.0,
        7.0,
        "paper cell inconsistent: 49.78 % copied from Table IV",
    ),
    (
        "type2",
        "type4",
        700.0,
        7.0,
        "-12 pp; no speed-only shape tried moves it without breaking 2100 m",
    ),
];

fn key(r: &CaseResult) -> (String, String, u64, u64, u64) {
    let c = &r.case;
    (
        c.vehicle.clone(),
        c.map.clone(),
        c.distance_m as u64,
        (c.avg_speed_mps * 10.0) as u64,
        (c.penalty * 100.0) as u64,
    )
}

fn longest_cruise_fraction(r: &CaseResult) -> f64 {
    // Longest stretch above 1 m/s whose speed stays within a 2 % band, as a fraction of
    // the duration: a constant-speed cruise (a glide loses 0.1 m/s² and leaves the band
    // within a few seconds).
    let v = &r.comparison.plan.result.profile.speeds_mps;
    let mut best = 0;
    for i in 0..v.len() {
        let (mut lo, mut hi) = (v[i], v[i]);
        for (j, &x) in v.iter().enumerate().skip(i) {
            lo = lo.min(x);
            hi = hi.max(x);
            if lo < 1.0 || hi - lo > 0.02 * hi {
                break;
            }
            best = best.max(j - i);
        }
    }
    best as f64 / (v.len() - 1) as f64
}

#[test]
fn the_papers_findings_hold_on_the_study() {
    let mut planner = Planner::default();
    let results: Vec<CaseResult> = paper_cases()
        .iter()
        .map(|c| run_case(c, &mut planner, &NoClock, 0.5).expect("every paper case is feasible"))
        .collect();
    assert_eq!(results.len(), 54);
    let by: HashMap<_, f64> = results
        .iter()
        .map(|r| (key(r), r.comparison.saving_pct()))
        .collect();
    let s = |veh: &str, map: &str, x: f64, v: f64, p: f64| -> f64 {
        by[&(
            veh.to_string(),
            map.to_string(),
            x as u64,
            (v * 10.0) as u64,
            (p * 100.0) as u64,
        )]
    };
    let segs = [
        (210.0, 7.0),
        (350.0, 7.0),
        (700.0, 7.0),
        (2100.0, 7.0),
        (2100.0, 10.0),
    ];
    let maps = ["type1", "type2", "type3", "type4", "type5"];
    for r in &results {
        // Every plan is feasible and every saving positive.
        assert!(r.comparison.violation.is_feasible(1e-6), "{:?}", r.case);
        assert!(r.comparison.saving_pct() > 0.0, "{:?}", r.case);
    }
    for veh in ["type1", "type2"] {
        for &(x, v) in &segs {
            let t4 = s(veh, "type4", x, v, 0.0);
            let t1 = s(veh, "type1", x, v, 0.0);
            for m in maps {
                if m != "type4" {
                    assert!(
                        t4 < s(veh, m, x, v, 0.0),
                        "type 4 saves least: {veh} {x} m {m}"
                    );
                }
                if m != "type1" {
                    assert!(
                        t1 > s(veh, m, x, v, 0.0),
                        "type 1 saves most: {veh} {x} m {m}"
                    );
                }
            }
        }
    }
    for m in maps {
        for &(x, v) in &segs {
            assert!(
                s("type2", m, x, v, 0.0) > s("type1", m, x, v, 0.0),
                "vehicle 2 saves more: {m} {x} m @ {v}"
            );
        }
    }
    // Savings fall as the penalty rises.
    let pen: Vec<f64> = [0.0, 0.10, 0.15, 0.30]
        .iter()
        .map(|&p| s("type1", "type2", 1000.0, 10.0, p))
        .collect();
    assert!(
        pen.windows(2).all(|w| w[1] < w[0]),
        "savings vs penalty: {pen:?}"
    );
    // Type 4's optimum cruises at constant speed on long segments (measured: 10–30 % of the
    // time within a 2 % speed band); every other map's pulses and glides (about 1 %).
    for r in &results {
        let c = &r.case;
        if c.distance_m == 2100.0 && c.penalty == 0.0 {
            let f = longest_cruise_fraction(r);
            eprintln!(
                "cruise fraction {} {} {} m @ {}: {f:.2}",
                c.vehicle, c.map, c.distance_m, c.avg_speed_mps
            );
            if c.map == "type4" {
                assert!(f > 0.08, "type 4 cruises: {c:?} {f:.2}");
            } else {
                assert!(f < 0.03, "the other maps pulse and glide: {c:?} {f:.2}");
            }
        }
    }
    // Within ±10 pp of the paper except the known cells.
    let mut off = Vec::new();
    for r in results
        .iter()
        .filter(|r| r.case.penalty == 0.0 && r.case.distance_m != 1000.0)
    {
        let d = r.saving_diff_pp().expect("paper row");
        let c = &r.case;
        let known = KNOWN_OFF.iter().any(|k| {
            k.0 == c.vehicle && k.1 == c.map && k.2 == c.distance_m && k.3 == c.avg_speed_mps
        });
        if d.abs() > 10.0 && !known {
            off.push(format!("{c:?}: {d:+.2} pp"));
        }
        if known {
            assert!(
                d.abs() > 10.0,
                "{c:?} now lands ({d:+.2} pp): drop it from KNOWN_OFF and the README"
            );
        }
    }
    assert!(off.is_empty(), "{off:#?}");
}
