//! The `speed-advisor` binary: every command through its command line.
//!
//! Solves use Δt = 1 s on short trips so that the whole file runs in seconds.

use assert_cmd::cargo::cargo_bin_cmd;
use serde_json::Value;
use std::path::Path;

/// Runs the binary; returns (exit code, stdout, stderr).
fn run(args: &[&str]) -> (i32, String, String) {
    let out = cargo_bin_cmd!("speed-advisor").args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn ok(args: &[&str]) -> String {
    let (code, out, err) = run(args);
    assert_eq!(code, 0, "{args:?} failed: {err}");
    out
}

/// Asserts failure with a single `error: …` line on stderr containing every `needle`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let (code, out, err) = run(args);
    assert_ne!(code, 0, "{args:?} should fail; stdout: {out}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{args:?}: expected one line, got {err:?}");
    assert!(lines[0].starts_with("error: "), "{args:?}: {err}");
    for n in needles {
        assert!(lines[0].contains(n), "{args:?}: `{n}` not in {err:?}");
    }
}

/// The number before " kWs" on the line starting with `key`.
fn kws(text: &str, key: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("no `{key}` in {text}"));
    let rest = line[key.len()..].trim();
    rest.split_whitespace().next().unwrap().parse().unwrap()
}

const TRIP: &[&str] = &[
    "--vehicle",
    "type1",
    "--map",
    "type2",
    "--distance",
    "210",
    "--avg-speed",
    "7",
    "--dt",
    "1",
];

fn with<'a>(cmd: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![cmd];
    v.extend_from_slice(TRIP);
    v.extend_from_slice(extra);
    v
}

#[test]
fn every_command_has_help() {
    for cmd in [&[][..], &["solve"], &["study"], &["evaluate"], &["export"]] {
        let mut args = cmd.to_vec();
        args.push("--help");
        let out = ok(&args);
        assert!(out.contains("Usage:"), "{args:?}: {out}");
    }
}

#[test]
fn solve_prints_energies_and_segments() {
    let out = ok(&with("solve", &[]));
    for key in [
        "typical energy",
        "optimal energy",
        "saving",
        "iterations",
        "status",
        "solve time",
        "typical segments",
    ] {
        assert!(out.contains(key), "missing {key} in {out}");
    }
    let typical = kws(&out, "typical energy");
    let optimal = kws(&out, "optimal energy");
    assert!(optimal > 0.0 && optimal < typical, "{out}");
    assert!(out.contains("FTP-75 #"), "{out}");
}

#[test]
fn bad_input_is_one_line_naming_the_problem() {
    let base = ["solve", "--distance", "350", "--avg-speed", "7"];
    let mut no_budget = base.to_vec();
    no_budget.extend(["--time-budget-ms", "0"]);
    fails_with(&no_budget, &["--time-budget-ms", "0"]);
    let mut unknown_map = base.to_vec();
    unknown_map.extend(["--map", "type9"]);
    fails_with(&unknown_map, &["type9"]);
    fails_with(
        &["solve", "--distance", "-5", "--avg-speed", "7"],
        &["--distance", "-5"],
    );
    fails_with(
        &["solve", "--distance", "350", "--avg-speed", "NaN"],
        &["--avg-speed", "NaN"],
    );
    fails_with(
        &["solve", "--distance", "350", "--avg-speed", "19"],
        &["unreachable", "largest feasible average speed"],
    );
    fails_with(
        &[
            "solve",
            "--distance",
            "350",
            "--avg-speed",
            "7",
            "--penalty",
            "-0.1",
        ],
        &["--penalty"],
    );
    fails_with(
        &[
            "solve",
            "--distance",
            "350",
            "--avg-speed",
            "7",
            "--vehicle",
            "no-such-car",
        ],
        &["no-such-car"],
    );
    // Usage errors from the parser are one line too.
    fails_with(&["solve", "--avg-speed", "7"], &["--distance"]);
    fails_with(
        &["solve", "--distance", "abc", "--avg-speed", "7"],
        &["abc"],
    );
    fails_with(
        &[
            "solve",
            "--distance",
            "350",
            "--avg-speed",
            "7",
            "--dt",
            "1",
            "--steps",
            "50",
        ],
        &["--steps"],
    );
}

/// `--qp-solver reduced` solves the same trip to the same energy (within the spread of
/// local optima the two QP solvers' paths can end in), says so in the JSON, and an
/// unknown solver is a one-line error naming the value.
#[test]
fn solve_takes_either_qp_solver() {
    let clarabel: Value = serde_json::from_str(&ok(&with("solve", &["--json"]))).unwrap();
    let reduced: Value =
        serde_json::from_str(&ok(&with("solve", &["--json", "--qp-solver", "reduced"]))).unwrap();
    assert_eq!(clarabel["qp_solver"], "clarabel");
    assert_eq!(reduced["qp_solver"], "reduced");
    let (a, b) = (
        clarabel["optimal_energy_kws"].as_f64().unwrap(),
        reduced["optimal_energy_kws"].as_f64().unwrap(),
    );
    assert!(
        (a - b).abs() <= 0.01 * a,
        "Clarabel {a} kWs vs reduced {b} kWs"
    );
    assert!(reduced["constraint_violation"].as_f64().unwrap() <= 1e-6);
    fails_with(
        &with("solve", &["--qp-solver", "osqp"]),
        &["--qp-solver", "osqp"],
    );
}

#[test]
fn evaluate_reproduces_the_energy_solve_printed() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("plan.csv");
    let svg = dir.path().join("plan.svg");
    let csv_s = csv.to_str().unwrap();
    let out = ok(&with(
        "solve",
        &["--out", csv_s, "--plot", svg.to_str().unwrap()],
    ));
    let printed = kws(&out, "optimal energy");
    let header = std::fs::read_to_string(&csv).unwrap();
    assert!(
        header.starts_with("time_s,speed_mps,distance_m,battery_energy_j_cumulative"),
        "{header}"
    );
    let fig = std::fs::read_to_string(&svg).unwrap();
    assert!(fig.starts_with("<svg") && fig.contains("Torque (N·m)"));

    let text = ok(&["evaluate", "--vehicle", "type1", "--map", "type2", csv_s]);
    assert_eq!(kws(&text, "total energy"), printed, "{text}");

    // Exactly, through the JSON outputs.
    let solved: Value = serde_json::from_str(&ok(&with("solve", &["--json"]))).unwrap();
    let eval: Value = serde_json::from_str(&ok(&[
        "evaluate",
        "--vehicle",
        "type1",
        "--map",
        "type2",
        "--json",
        csv_s,
    ]))
    .unwrap();
    let (a, b) = (
        solved["optimal"]["total_j"].as_f64().unwrap(),
        eval["total_j"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-9 * a.abs(), "{a} vs {b}");
    assert_eq!(eval["n_steps"], solved["n_steps"]);
    assert_eq!(eval["envelope_violations"], 0);
    // The last cumulative energy in the CSV is the total as well.
    let last = header.lines().last().unwrap();
    let cum: f64 = last.split(',').nth(3).unwrap().parse().unwrap();
    assert!((cum - a).abs() <= 1e-6 * a.abs());
}

#[test]
fn evaluate_rejects_bad_profiles_with_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let check =
        |p: &Path, needles: &[&str]| fails_with(&["evaluate", p.to_str().unwrap()], needles);
    check(
        &write("gap.csv", "time_s,speed_mps\n0,0\n1,2\n3,2\n4,0\n"),
        &["line 4", "uniform"],
    );
    check(
        &write("nan.csv", "time_s,speed_mps\n0,0\n1,nan\n2,0\n"),
        &["line 3", "NaN"],
    );
    check(
        &write("neg.csv", "time_s,speed_mps\n0,0\n1,-2\n2,0\n"),
        &["line 3", "negative"],
    );
    check(&dir.path().join("missing.csv"), &["missing.csv"]);
}

#[test]
fn export_writes_the_whole_problem() {
    let doc: Value = serde_json::from_str(&ok(&with("export", &["--penalty", "0.15"]))).unwrap();
    let n = doc["trip"]["n_steps"].as_u64().unwrap() as usize;
    assert_eq!(n, 30);
    assert_eq!(doc["trip"]["dt_s"].as_f64().unwrap(), 1.0);
    assert_eq!(doc["trip"]["distance_m"].as_f64().unwrap(), 210.0);
    assert_eq!(doc["trip"]["duration_s"].as_f64().unwrap(), 30.0);
    assert_eq!(doc["trip"]["v0_mps"].as_f64().unwrap(), 0.0);
    assert_eq!(doc["vehicle"]["mass_kg"].as_f64().unwrap(), 1525.0);
    assert_eq!(doc["vehicle"]["drag_area_m2"].as_f64().unwrap(), 0.6583);
    assert_eq!(doc["constraints"]["a_max_mps2"].as_f64().unwrap(), 4.6);
    assert_eq!(doc["constraints"]["d_max_mps2"].as_f64().unwrap(), 2.0);
    assert_eq!(doc["constraints"]["v_max_mps"].as_f64().unwrap(), 20.0);
    assert!(doc["constraints"]["motor_envelope"]["peak_power_w"].is_number());
    assert!(doc["quadrature"].as_str().unwrap().contains("trapezoid"));
    assert_eq!(doc["penalty"]["fraction"].as_f64().unwrap(), 0.15);
    assert_eq!(doc["penalty"]["window_steps"].as_u64().unwrap(), 1);
    let grid = &doc["powertrain"]["grid"];
    assert_eq!(doc["powertrain"]["kind"], "efficiency_map");
    assert_eq!(grid["omega_rad_s"].as_array().unwrap().len(), 101);
    assert_eq!(grid["speed_rpm"].as_array().unwrap().len(), 101);
    assert_eq!(grid["torque_nm"].as_array().unwrap().len(), 201);
    let eta = grid["eta"].as_array().unwrap();
    assert_eq!(eta.len(), 101);
    assert!(eta.iter().all(|row| row.as_array().unwrap().len() == 201));
    assert_eq!(
        doc["typical"]["speeds_mps"].as_array().unwrap().len(),
        n + 1
    );
    assert_eq!(doc["typical"]["cycle"], "FTP-75");

    // The exported typical energy is the one `solve` compares with.
    let solved: Value =
        serde_json::from_str(&ok(&with("solve", &["--penalty", "0.15", "--json"]))).unwrap();
    let (a, b) = (
        doc["typical"]["energy"]["total_j"].as_f64().unwrap(),
        solved["typical"]["total_j"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-9 * a.abs(), "{a} vs {b}");

    // The loss model exports its coefficients and a loss-power grid.
    let loss: Value = serde_json::from_str(&ok(&[
        "export",
        "--map",
        "loss-leaf",
        "--distance",
        "210",
        "--avg-speed",
        "7",
        "--compact",
    ]))
    .unwrap();
    assert_eq!(loss["powertrain"]["kind"], "loss_model");
    assert!(loss["powertrain"]["loss_coefficients"]["copper_w_per_nm2"].is_number());
    assert_eq!(
        loss["powertrain"]["grid"]["battery_power_loss_w"]
            .as_array()
            .unwrap()
            .len(),
        101
    );
}

#[test]
fn bench_solve_prints_the_problem_the_guess_and_our_timed_solutions() {
    let doc: Value = serde_json::from_str(&ok(&with(
        "bench-solve",
        &["--runs", "2", "--repeat-budget", "10"],
    )))
    .unwrap();
    assert_eq!(doc["format"], "speed-advisor/bench-solve/v1");
    // The embedded problem is the one `export` writes.
    let exported: Value = serde_json::from_str(&ok(&with("export", &["--compact"]))).unwrap();
    assert_eq!(doc["problem"], exported);
    let n = exported["trip"]["n_steps"].as_u64().unwrap() as usize;
    let guess = doc["initial_guess"]["speeds_mps"].as_array().unwrap();
    assert_eq!(guess.len(), n + 1);
    let names: Vec<&str> = doc["solvers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["solver"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["sqp-cold", "sqp-guess", "dp-fine", "dp-oracle"]);
    let solved: Value = serde_json::from_str(&ok(&with("solve", &["--json"]))).unwrap();
    for s in doc["solvers"].as_array().unwrap() {
        assert_eq!(s["speeds_mps"].as_array().unwrap().len(), n + 1, "{s}");
        let times = s["times_s"].as_array().unwrap();
        assert_eq!(times.len(), 2, "{s}");
        assert!(s["median_time_s"].as_f64().unwrap() > 0.0);
    }
    // The cold plan is the one `solve` makes.
    let cold = doc["solvers"][0]["energy_j"].as_f64().unwrap();
    let planned = solved["optimal"]["total_j"].as_f64().unwrap();
    assert!(
        (cold - planned).abs() <= 1e-9 * planned,
        "{cold} vs {planned}"
    );
    // The warm problem: 0.1 s later, at the cold plan's speed, the rest of the distance.
    let warm = &doc["warm"];
    assert_eq!(warm["shift_s"].as_f64().unwrap(), 0.1);
    let trip = &warm["problem"]["trip"];
    assert!((trip["duration_s"].as_f64().unwrap() - 29.9).abs() < 1e-9);
    assert!(trip["distance_m"].as_f64().unwrap() < 210.0);
    let v0 = trip["v0_mps"].as_f64().unwrap();
    let guess = warm["initial_guess"]["speeds_mps"].as_array().unwrap();
    assert_eq!(guess[0].as_f64().unwrap(), v0);
    assert_eq!(warm["solvers"][0]["solver"], "sqp-warm");
    assert_eq!(warm["solvers"][0]["speeds_mps"][0].as_f64().unwrap(), v0);

    fails_with(
        &with("bench-solve", &["--shift", "0"]),
        &["--shift 0", "must be > 0"],
    );
}

/// `solve --time-budget-ms` cuts the cold plan short and says so in the status; the plan
/// is within every constraint and still saves energy. (That the budget bounds the plan
/// is checked on a deterministic stopwatch in `tests/time_budget.rs`.)
#[test]
fn solve_within_a_time_budget() {
    let out = ok(&[
        "solve",
        "--distance",
        "350",
        "--avg-speed",
        "7",
        "--steps",
        "300",
        "--time-budget-ms",
        "40",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["status"], "TimeBudget", "{out}");
    assert!(v["constraint_violation"].as_f64().unwrap() <= 1e-6, "{out}");
    assert!(v["saving_pct"].as_f64().unwrap() > 0.0, "{out}");
}
