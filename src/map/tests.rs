//! Tests of the maps, the loaders and the loss model.

use super::*;
use crate::vehicle::Vehicle;
use proptest::prelude::*;

const EXAMPLE_CSV: &str = include_str!("../../config/maps/example-measured.csv");

fn motor() -> MotorLimits {
    Vehicle::load("type1").unwrap().motor
}

fn map(spec: &str) -> EfficiencyMap {
    match Powertrain::load(spec, &motor()).unwrap() {
        Powertrain::Efficiency(m) => m,
        Powertrain::Loss(_) => panic!("{spec} is a loss model"),
    }
}

fn loss_leaf() -> LossModel {
    match Powertrain::load("loss-leaf", &motor()).unwrap() {
        Powertrain::Loss(l) => l,
        Powertrain::Efficiency(_) => panic!("loss-leaf is a map"),
    }
}

fn example_grid() -> EfficiencyMap {
    EfficiencyMap::from_csv(EXAMPLE_CSV, "example", &motor()).unwrap()
}

/// All efficiency maps under test.
fn all_maps() -> Vec<EfficiencyMap> {
    let mut v: Vec<EfficiencyMap> = ["type1", "type2", "type3", "type4", "type5", "constant"]
        .iter()
        .map(|s| map(s))
        .collect();
    v.push(map("constant:0.85"));
    v.push(example_grid());
    v
}

fn csv_err(text: &str) -> MapError {
    EfficiencyMap::from_csv(text, "t", &motor()).unwrap_err()
}

/// Checks the analytic gradient against central differences at normalized `(x, y)`,
/// in normalized units (η per full axis).
fn check_map_gradient(m: &EfficiencyMap, x: f64, y: f64) -> Result<(), TestCaseError> {
    let (wm, tm) = (m.omega_max(), m.torque_max());
    let (w, t) = (x * wm, y * tm);
    let e = m.eval(w, t);
    let h = 1e-7;
    let num_w = (m.eval(w + h * wm, t).eta - m.eval(w - h * wm, t).eta) / (2.0 * h);
    let num_t = (m.eval(w, t + h * tm).eta - m.eval(w, t - h * tm).eta) / (2.0 * h);
    let (gw, gt) = (e.d_omega * wm, e.d_torque * tm);
    prop_assert!(
        (gw - num_w).abs() <= 1e-5 * (1.0 + gw.abs()),
        "{}: dη/dω at ({}, {}): analytic {} vs numeric {}",
        m.name(),
        w,
        t,
        gw,
        num_w
    );
    prop_assert!(
        (gt - num_t).abs() <= 1e-5 * (1.0 + gt.abs()),
        "{}: dη/dT at ({}, {}): analytic {} vs numeric {}",
        m.name(),
        w,
        t,
        gt,
        num_t
    );
    Ok(())
}

proptest! {
    #[test]
    fn map_gradients_match_central_differences(x in 0.001f64..0.999, y in -0.999f64..0.999) {
        for m in all_maps() {
            check_map_gradient(&m, x, y)?;
        }
    }

    #[test]
    fn mirrored_grid_gradient_matches(x in 0.001f64..0.999, y in -0.999f64..0.999) {
        let m = EfficiencyMap::from_csv(MIRROR_CSV, "mirror", &motor()).unwrap();
        check_map_gradient(&m, x, y)?;
    }

    #[test]
    fn loss_gradient_matches_central_differences(x in 0.001f64..0.999, y in -0.999f64..0.999) {
        let l = loss_leaf();
        let (w, t) = (x * l.omega_max(), y * l.torque_max());
        let e = l.eval(w, t);
        let (hw, ht) = (1e-4 * l.omega_max(), 1e-4 * l.torque_max());
        let num_w = (l.eval(w + hw, t).power_w - l.eval(w - hw, t).power_w) / (2.0 * hw);
        let num_t = (l.eval(w, t + ht).power_w - l.eval(w, t - ht).power_w) / (2.0 * ht);
        prop_assert!((e.d_omega - num_w).abs() <= 1e-5 * (1.0 + e.d_omega.abs()),
            "dP/dω {} vs {}", e.d_omega, num_w);
        prop_assert!((e.d_torque - num_t).abs() <= 1e-5 * (1.0 + e.d_torque.abs()),
            "dP/dT {} vs {}", e.d_torque, num_t);
    }

    #[test]
    fn outside_or_nan_is_finite_and_clamped(
        w in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY), -1e6f64..1e6],
        t in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY), -1e5f64..1e5],
    ) {
        for m in all_maps() {
            let e = m.eval(w, t);
            prop_assert!(e.eta.is_finite() && e.d_omega.is_finite() && e.d_torque.is_finite());
            prop_assert!((ETA_FLOOR..=1.0).contains(&e.eta));
            let wc = if w.is_nan() { 0.0 } else { w.max(0.0).min(m.omega_max()) };
            let tc = if t.is_nan() { 0.0 } else { t.max(-m.torque_max()).min(m.torque_max()) };
            let c = m.eval(wc, tc);
            prop_assert_eq!(e.eta, c.eta);
            if w.is_nan() || w < 0.0 || w > m.omega_max() {
                prop_assert_eq!(e.d_omega, 0.0);
            }
            if t.is_nan() || t.abs() > m.torque_max() {
                prop_assert_eq!(e.d_torque, 0.0);
            }
        }
        let p = Powertrain::Loss(loss_leaf());
        let l = loss_leaf().eval(w, t);
        prop_assert!(l.power_w.is_finite() && l.power_w > 0.0);
        prop_assert!(l.d_omega.is_finite() && l.d_torque.is_finite());
        let eq = p.equivalent_efficiency(w, t);
        prop_assert!(eq.is_finite() && eq > 0.0 && eq <= 1.0);
    }
}

/// A grid with motoring torques only (`T ≥ 0`), used for both directions.
const MIRROR_CSV: &str = "speed_rpm,torque_nm,efficiency
0,0,0.3
0,140,0.6
0,280,0.55
5000,0,0.5
5000,140,0.93
5000,280,0.9
10390,0,0.45
10390,140,0.88
10390,280,0.85
";

#[test]
fn every_preset_loads_and_stays_in_range() {
    let motor = motor();
    for name in MAP_PRESETS {
        let p = Powertrain::load(name, &motor).unwrap();
        assert_eq!(p.name(), *name);
        assert!((p.omega_max() - motor.max_speed_rad_s()).abs() < 1e-9);
        assert_eq!(p.torque_max(), motor.peak_torque_nm);
        for i in 0..=50 {
            for j in 0..=50 {
                let w = p.omega_max() * i as f64 / 50.0;
                let t = p.torque_max() * (j as f64 / 25.0 - 1.0);
                let eta = p.equivalent_efficiency(w, t);
                assert!(eta > 0.0 && eta <= 1.0, "{name} at ({w}, {t}): {eta}");
                if let Powertrain::Efficiency(m) = &p {
                    assert_eq!(m.eval(w, t).eta, eta);
                }
            }
        }
    }
    for m in all_maps() {
        let g = m.sample(41, 37);
        assert_eq!(g.omega_rad_s.len(), 41);
        assert_eq!(g.torque_nm.len(), 37);
        assert_eq!(g.omega_rad_s[40], m.omega_max());
        assert_eq!(g.torque_nm[0], -m.torque_max());
        assert_eq!(g.torque_nm[36], m.torque_max());
        for row in &g.eta {
            assert_eq!(row.len(), 37);
            assert!(row.iter().all(|&e| e > 0.0 && e <= 1.0), "{}", m.name());
        }
    }
}

fn max_of(m: &EfficiencyMap) -> (f64, f64, f64) {
    let g = m.sample(201, 201);
    let mut best = (0.0, 0.0, 0.0);
    for (i, row) in g.eta.iter().enumerate() {
        for (j, &e) in row.iter().enumerate() {
            if e > best.0 {
                best = (e, g.omega_rad_s[i], g.torque_nm[j]);
            }
        }
    }
    best
}

#[test]
fn type1_depends_on_torque_only() {
    let m = map("type1");
    let (wm, tm) = (m.omega_max(), m.torque_max());
    for j in 0..=40 {
        let t = tm * (j as f64 / 20.0 - 1.0);
        let e0 = m.eval(0.0, t);
        for i in 1..=20 {
            let e = m.eval(wm * i as f64 / 20.0, t);
            assert_eq!(e.eta, e0.eta);
            assert_eq!(e.d_omega, 0.0);
        }
    }
    assert!((m.eval(100.0, 0.0).eta - 0.25).abs() < 0.02);
    for y in [-1.0, -0.7, -0.4, 0.4, 0.55, 1.0] {
        assert!(
            (m.eval(100.0, y * tm).eta - 0.95).abs() < 0.01,
            "T = {y}·T_max"
        );
    }
    // rising in between
    let mut prev = 0.0;
    for k in 0..=40 {
        let e = m.eval(100.0, 0.4 * tm * k as f64 / 40.0).eta;
        assert!(e >= prev);
        prev = e;
    }
}

#[test]
fn type2_has_a_mid_speed_high_torque_island() {
    let m = map("type2");
    let (eta, w, t) = max_of(&m);
    assert!((eta - 0.45).abs() < 0.02, "peak {eta}");
    let x = w / m.omega_max();
    let y = t.abs() / m.torque_max();
    assert!((0.3..=0.5).contains(&x), "peak at ω = {x}·ω_max");
    assert!((0.5..=0.8).contains(&y), "peak at |T| = {y}·T_max");
    let low = m.eval(0.02 * m.omega_max(), 0.05 * m.torque_max()).eta;
    assert!(low < 0.3 * eta, "low speed, low torque: {low}");
    let high_speed = m.eval(m.omega_max(), 0.65 * m.torque_max()).eta;
    assert!(high_speed < 0.75 * eta, "very high speed: {high_speed}");
}

#[test]
fn type3_peaks_near_0_35() {
    let m = map("type3");
    let (eta, w, t) = max_of(&m);
    assert!((eta - 0.35).abs() < 0.05, "peak {eta}");
    assert!((0.3..=0.5).contains(&(w / m.omega_max())));
    assert!((0.5..=0.8).contains(&(t.abs() / m.torque_max())));
}

#[test]
fn type4_depends_on_speed_only() {
    let m = map("type4");
    let (wm, tm) = (m.omega_max(), m.torque_max());
    for i in 0..=40 {
        let w = wm * i as f64 / 40.0;
        let e0 = m.eval(w, 0.0);
        for j in 0..=20 {
            let e = m.eval(w, tm * (j as f64 / 10.0 - 1.0));
            assert_eq!(e.eta, e0.eta);
            assert_eq!(e.d_torque, 0.0);
        }
    }
    // Poor at standstill, rising monotonically to its 0.9 peak at 0.45 ω_max.
    assert!(m.eval(0.0, 10.0).eta < 0.15);
    let mut prev = 0.0;
    for i in 0..=45 {
        let e = m.eval(wm * i as f64 / 100.0, 0.0).eta;
        assert!(e >= prev);
        prev = e;
    }
    assert!((m.eval(0.45 * wm, 10.0).eta - 0.9).abs() < 0.02);
    for i in 45..=100 {
        assert!(m.eval(wm * i as f64 / 100.0, 0.0).eta > 0.85);
    }
}

#[test]
fn type5_has_two_separated_maxima_along_speed() {
    let m = map("type5");
    let t = 0.5 * m.torque_max();
    let n = 1001;
    let eta: Vec<f64> = (0..n)
        .map(|i| m.eval(m.omega_max() * i as f64 / (n - 1) as f64, t).eta)
        .collect();
    let peaks: Vec<usize> = (1..n - 1)
        .filter(|&i| eta[i] > eta[i - 1] && eta[i] >= eta[i + 1])
        .collect();
    assert_eq!(peaks.len(), 2, "local maxima at {peaks:?}");
    let (a, b) = (peaks[0], peaks[1]);
    let xa = a as f64 / (n - 1) as f64;
    let xb = b as f64 / (n - 1) as f64;
    assert!(
        (xa - 0.15).abs() < 0.03 && (xb - 0.45).abs() < 0.03,
        "{xa} {xb}"
    );
    assert!(eta[a] > 0.9 && eta[b] > 0.9, "{} {}", eta[a], eta[b]);
    let valley = eta[a..=b].iter().cloned().fold(f64::INFINITY, f64::min);
    assert!((valley - 0.6).abs() < 0.08, "valley {valley}");
    // mildly torque-dependent, lowest near T = 0
    let w = 0.15 * m.omega_max();
    let e0 = m.eval(w, 0.0).eta;
    assert!(e0 < m.eval(w, 0.5 * m.torque_max()).eta);
    assert!(e0 > 0.4, "{e0}");
}

#[test]
fn regeneration_reads_negative_torque() {
    for name in ["type1", "type2", "type3", "type5"] {
        let m = map(name);
        let w = 0.4 * m.omega_max();
        let t = 0.6 * m.torque_max();
        assert!(
            (m.eval(w, t).eta - m.eval(w, -t).eta).abs() < 1e-12,
            "{name}"
        );
    }
}

#[test]
fn constant_maps() {
    let motor = motor();
    let m = map("constant");
    assert_eq!(m.eval(300.0, -100.0).eta, 0.9);
    assert_eq!(m.name(), "constant");
    let c = map("constant:0.85");
    let e = c.eval(10.0, 10.0);
    assert_eq!((e.eta, e.d_omega, e.d_torque), (0.85, 0.0, 0.0));
    assert_eq!(
        EfficiencyMap::constant(f64::NAN, &motor).eval(1.0, 1.0).eta,
        ETA_FLOOR
    );
    assert_eq!(EfficiencyMap::constant(3.0, &motor).eval(1.0, 1.0).eta, 1.0);
    let err = Powertrain::load("constant:1.5", &motor).unwrap_err();
    assert!(
        err.to_string().contains("constant") && err.to_string().contains("1.5"),
        "{err}"
    );
    let err = Powertrain::load("constant:abc", &motor).unwrap_err();
    assert!(matches!(err, MapError::InvalidSpec { .. }), "{err}");
    assert!(err.to_string().contains("abc"), "{err}");
    assert!(Powertrain::load("constant:0", &motor).is_err());
}

#[test]
fn loading_by_path_and_unknown_specs() {
    let motor = motor();
    let p = Powertrain::load("config/maps/example-measured.csv", &motor).unwrap();
    assert_eq!(p.name(), "example-measured");
    let p = Powertrain::load("config/maps/type2.yaml", &motor).unwrap();
    assert_eq!(p.name(), "type2");
    let p = Powertrain::load("config/maps/loss-leaf.yaml", &motor).unwrap();
    assert!(matches!(p, Powertrain::Loss(_)));
    let e = Powertrain::load("no/such/map.yaml", &motor).unwrap_err();
    assert!(matches!(e, MapError::NotFound { .. }), "{e}");
    let e = Powertrain::load("type9", &motor).unwrap_err();
    assert!(matches!(e, MapError::Unknown { .. }), "{e}");
    let e = Powertrain::load("no-such.csv", &motor).unwrap_err();
    assert!(matches!(e, MapError::NotFound { .. }), "{e}");
}

#[test]
fn yaml_errors_name_field_and_index() {
    let motor = motor();
    // A fixed product-map text (independent of the tuned presets).
    let base = "kind: product\nscale: 0.9\nspeed_knots:\n  - [0.0, 0.35]\n  - [0.1, 0.6]\n  - [0.2, 0.85]\n  - [0.3, 0.97]\n  - [0.4, 1.0]\n  - [0.5, 0.97]\n  - [0.7, 0.85]\n  - [0.85, 0.7]\n  - [1.0, 0.55]\ntorque_knots:\n  - [-1.0, 0.85]\n  - [-0.8, 0.97]\n  - [-0.65, 1.0]\n  - [-0.5, 0.97]\n  - [-0.3, 0.75]\n  - [-0.1, 0.4]\n  - [0.0, 0.25]\n  - [0.1, 0.4]\n  - [0.3, 0.75]\n  - [0.5, 0.97]\n  - [0.65, 1.0]\n  - [0.8, 0.97]\n  - [1.0, 0.85]\n";
    let unknown = format!("{base}\ncolour: red\n");
    let e = Powertrain::from_yaml(&unknown, "x", &motor).unwrap_err();
    assert!(e.to_string().contains("colour"), "{e}");

    let e = Powertrain::from_yaml(&base.replace("kind: product", "kind: spline"), "x", &motor)
        .unwrap_err();
    assert!(e.to_string().contains("spline"), "{e}");

    let e =
        Powertrain::from_yaml(&base.replace("scale: 0.9", "scale: 1.2"), "x", &motor).unwrap_err();
    assert!(
        e.to_string().contains("scale") && e.to_string().contains("1.2"),
        "{e}"
    );

    // speed_knots[3] = [0.3, 0.97] -> not increasing
    let bad = base.replace("[0.3, 0.97]", "[0.1, 0.97]");
    let e = Powertrain::from_yaml(&bad, "x", &motor).unwrap_err();
    match &e {
        MapError::InvalidKnot { field, index, .. } => {
            assert_eq!((*field, *index), ("speed_knots", 3), "{e}")
        }
        _ => panic!("{e}"),
    }
    assert!(e.to_string().contains("speed_knots[3]"), "{e}");

    let bad = base.replace("[0.0, 0.25]", "[0.0, 1.5]");
    let e = Powertrain::from_yaml(&bad, "x", &motor).unwrap_err();
    assert!(
        e.to_string().contains("torque_knots[6]") && e.to_string().contains("1.5"),
        "{e}"
    );

    let bad = base.replace("[0.0, 0.25]", "[0.0, .nan]");
    let e = Powertrain::from_yaml(&bad, "x", &motor).unwrap_err();
    assert!(
        e.to_string().contains("torque_knots[6]") && e.to_string().contains("NaN"),
        "{e}"
    );

    let bad = base.replace("[1.0, 0.55]", "[0.95, 0.55]");
    let e = Powertrain::from_yaml(&bad, "x", &motor).unwrap_err();
    assert!(e.to_string().contains("speed_knots[8]"), "{e}");

    let bad = base.replace("[-1.0, 0.85]", "[-0.9, 0.85]");
    let e = Powertrain::from_yaml(&bad, "x", &motor).unwrap_err();
    assert!(e.to_string().contains("torque_knots[0]"), "{e}");

    let one = "kind: product\nscale: 0.9\nspeed_knots: [[0.0, 1.0]]\ntorque_knots: [[-1.0, 1.0], [1.0, 1.0]]\n";
    let e = Powertrain::from_yaml(one, "x", &motor).unwrap_err();
    assert!(
        matches!(
            e,
            MapError::TooFewKnots {
                field: "speed_knots",
                count: 1
            }
        ),
        "{e}"
    );

    let e = Powertrain::from_yaml("scale: 0.9\n", "x", &motor).unwrap_err();
    assert!(e.to_string().contains("kind"), "{e}");

    let loss = PRESET_FILES[5].1;
    let e = Powertrain::from_yaml(
        &loss.replace("constant_w: 350", "constant_w: -1"),
        "x",
        &motor,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("constant_w") && e.to_string().contains("-1"),
        "{e}"
    );
    let e = Powertrain::from_yaml(&format!("{loss}\nk_x: 1\n"), "x", &motor).unwrap_err();
    assert!(e.to_string().contains("k_x"), "{e}");

    let named = format!("{base}\nname: my map\n");
    assert_eq!(
        Powertrain::from_yaml(&named, "x", &motor).unwrap().name(),
        "my map"
    );
}

#[test]
fn example_csv_loads_and_interpolates_nodes() {
    let m = example_grid();
    for line in EXAMPLE_CSV.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let f: Vec<f64> = line.split(',').map(|s| s.parse().unwrap()).collect();
        let w = f[0] * std::f64::consts::PI / 30.0;
        let e = m.eval(w, f[1]).eta;
        assert!((e - f[2]).abs() < 1e-12, "{line}: {e}");
    }
    let (eta, _, _) = max_of(&m);
    assert!(eta > 0.9 && eta <= 0.96, "{eta}");
}

#[test]
fn mirrored_grid_serves_regeneration() {
    let m = EfficiencyMap::from_csv(MIRROR_CSV, "mirror", &motor()).unwrap();
    let w = 5000.0 * std::f64::consts::PI / 30.0;
    assert!((m.eval(w, 140.0).eta - 0.93).abs() < 1e-12);
    assert!((m.eval(w, -140.0).eta - 0.93).abs() < 1e-12);
    let a = m.eval(w, 50.0);
    let b = m.eval(w, -50.0);
    assert_eq!(a.eta, b.eta);
    assert_eq!(a.d_torque, -b.d_torque);
    assert_eq!(m.eval(w, 0.0).d_torque, 0.0);
}

const GOOD: &str = "speed_rpm,torque_nm,efficiency
0,-100,0.5
0,100,0.6
1000,-100,0.7
1000,100,0.8
";

fn row_of(e: &MapError) -> usize {
    match e {
        MapError::CsvHeader { row, .. }
        | MapError::CsvColumns { row, .. }
        | MapError::CsvValue { row, .. }
        | MapError::CsvDuplicate { row, .. }
        | MapError::CsvMissingPoint { row, .. } => *row,
        other => panic!("not a CSV row error: {other}"),
    }
}

#[test]
fn csv_errors_report_their_row() {
    assert!(EfficiencyMap::from_csv(GOOD, "good", &motor()).is_ok());
    // rows in any order, comments and blank lines skipped
    let shuffled = "# comment\n\nspeed_rpm, torque_nm, efficiency\n1000,100,0.8\n0,-100,0.5\n\n1000,-100,0.7\n0,100,0.6\n";
    assert!(EfficiencyMap::from_csv(shuffled, "s", &motor()).is_ok());

    // efficiency outside (0, 1]
    for bad in ["1.2", "0", "-0.3"] {
        let e = csv_err(&GOOD.replace("1000,-100,0.7", &format!("1000,-100,{bad}")));
        assert!(
            matches!(
                e,
                MapError::CsvValue {
                    column: "efficiency",
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(row_of(&e), 4, "{e}");
        assert!(
            e.to_string().contains(bad) && e.to_string().contains("row 4"),
            "{e}"
        );
    }
    // NaN and non-numeric fields
    let e = csv_err(&GOOD.replace("0,100,0.6", "0,NaN,0.6"));
    assert!(
        matches!(
            e,
            MapError::CsvValue {
                row: 3,
                column: "torque_nm",
                ..
            }
        ),
        "{e}"
    );
    let e = csv_err(&GOOD.replace("1000,100,0.8", "1000,100,NaN"));
    assert!(
        matches!(
            e,
            MapError::CsvValue {
                row: 5,
                column: "efficiency",
                ..
            }
        ),
        "{e}"
    );
    let e = csv_err(&GOOD.replace("1000,100,0.8", "fast,100,0.8"));
    assert!(
        matches!(
            e,
            MapError::CsvValue {
                row: 5,
                column: "speed_rpm",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("fast"), "{e}");
    let e = csv_err(&GOOD.replace("1000,100,0.8", "1000,,0.8"));
    assert!(
        matches!(
            e,
            MapError::CsvValue {
                row: 5,
                column: "torque_nm",
                ..
            }
        ),
        "{e}"
    );
    let e = csv_err(&GOOD.replace("0,-100,0.5", "-5,-100,0.5"));
    assert!(
        matches!(
            e,
            MapError::CsvValue {
                row: 2,
                column: "speed_rpm",
                ..
            }
        ),
        "{e}"
    );
    // wrong column count
    let e = csv_err(&GOOD.replace("0,100,0.6", "0,100,0.6,7"));
    assert!(
        matches!(e, MapError::CsvColumns { row: 3, found: 4 }),
        "{e}"
    );
    let e = csv_err(&GOOD.replace("1000,-100,0.7", "1000,-100"));
    assert!(
        matches!(e, MapError::CsvColumns { row: 4, found: 2 }),
        "{e}"
    );
    // header
    let e = csv_err(&GOOD.replace("speed_rpm,torque_nm,efficiency", "rpm,nm,eta"));
    assert!(matches!(e, MapError::CsvHeader { row: 1, .. }), "{e}");
    let e = csv_err("");
    assert!(matches!(e, MapError::CsvHeader { .. }), "{e}");
    // duplicate
    let e = csv_err(&format!("{GOOD}0,100,0.65\n"));
    assert!(
        matches!(
            e,
            MapError::CsvDuplicate {
                row: 6,
                first_row: 3,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("row 6") && e.to_string().contains("row 3"),
        "{e}"
    );
    // ragged: a missing point is blamed on the first row of its speed
    let e = csv_err(&GOOD.replace("1000,100,0.8\n", ""));
    assert!(
        matches!(e, MapError::CsvMissingPoint { row: 4, speed_rpm, torque_nm }
            if speed_rpm == 1000.0 && torque_nm == 100.0),
        "{e}"
    );
    // ragged: a stray torque is blamed on its own row
    let e = csv_err(&format!("{GOOD}1000,50,0.75\n"));
    assert!(matches!(e, MapError::CsvMissingPoint { row: 6, .. }), "{e}");
    // ragged: a stray speed is blamed on its own row
    let e = csv_err(&format!("{GOOD}2000,100,0.75\n"));
    assert!(matches!(e, MapError::CsvMissingPoint { row: 6, .. }), "{e}");
    // fewer than two distinct values on an axis
    let e = csv_err("speed_rpm,torque_nm,efficiency\n0,-100,0.5\n0,100,0.6\n");
    assert!(
        matches!(
            e,
            MapError::CsvAxis {
                axis: "speed_rpm",
                count: 1
            }
        ),
        "{e}"
    );
    let e = csv_err("speed_rpm,torque_nm,efficiency\n0,100,0.5\n1000,100,0.6\n");
    assert!(
        matches!(
            e,
            MapError::CsvAxis {
                axis: "torque_nm",
                count: 1
            }
        ),
        "{e}"
    );
    let e = csv_err("speed_rpm,torque_nm,efficiency\n");
    assert!(matches!(e, MapError::CsvAxis { count: 0, .. }), "{e}");
}

#[test]
fn loss_model_has_losses_at_zero_torque() {
    let l = loss_leaf();
    let e = l.eval(300.0, 0.0);
    assert!(e.power_w > 0.0 && e.d_omega > 0.0 && e.d_torque == 0.0);
    assert!(l.eval(0.0, 0.0).power_w > 0.0);
    // P_bat = T·ω + P_loss both ways
    let (w, t) = (400.0, -100.0);
    assert!((l.battery_power_w(w, t) - (t * w + l.eval(w, t).power_w)).abs() < 1e-9);
    let p = Powertrain::Loss(l.clone());
    assert_eq!(p.equivalent_efficiency(300.0, 0.0), ETA_FLOOR);
    let motoring = p.equivalent_efficiency(400.0, 100.0);
    let regen = p.equivalent_efficiency(400.0, -100.0);
    assert!(regen < motoring && motoring < 1.0 && regen > 0.5);
}

#[test]
fn loss_leaf_efficiency_is_plausible() {
    let l = loss_leaf();
    let motor = motor();
    let p = Powertrain::Loss(l.clone());
    let mut best: f64 = 0.0;
    for i in 1..=400 {
        let w = l.omega_max() * i as f64 / 400.0;
        for j in 1..=280 {
            let t = l.torque_max() * j as f64 / 280.0;
            if t * w <= motor.peak_power_w {
                best = best.max(p.equivalent_efficiency(w, t));
            }
        }
    }
    assert!((best - 0.955).abs() < 0.01, "peak {best}");
    let w = 3000.0 * std::f64::consts::PI / 30.0;
    let ten_percent = p.equivalent_efficiency(w, 28.0);
    assert!((0.8..0.92).contains(&ten_percent), "{ten_percent}");
}

#[test]
fn invalid_motor_is_rejected() {
    let mut m = motor();
    m.max_speed_rpm = 0.0;
    let e = Powertrain::load("type2", &m).unwrap_err();
    assert!(e.to_string().contains("max_speed_rpm"), "{e}");
    let mut m = motor();
    m.peak_torque_nm = f64::NAN;
    assert!(Powertrain::load("loss-leaf", &m).is_err());
    assert!(EfficiencyMap::from_csv(GOOD, "g", &m).is_err());
    // the constant map does not need the range and never panics
    let c = EfficiencyMap::constant(0.8, &m);
    assert_eq!(c.eval(f64::NAN, 1.0).eta, 0.8);
}
