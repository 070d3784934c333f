//! `plot`: a simulated drive drawn as an HTML report and an SVG figure, its table checked
//! against the simulation's own summary; garbage input fails with one clear line.

use assert_cmd::cargo::cargo_bin_cmd;
use serde_json::Value;

/// Runs the binary; returns (exit code, stdout, stderr).
fn run(args: &[&str]) -> (i32, String, String) {
    let out = cargo_bin_cmd!("speed-advisor").args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

/// The cells of the rows of the per-segment table.
fn table_rows(html: &str) -> Vec<Vec<String>> {
    let start = html
        .find("<table id=\"segments\">")
        .expect("no segment table");
    let body = &html[start..];
    let body = &body[body.find("<tbody>").unwrap()..body.find("</tbody>").unwrap()];
    body.split("<tr>")
        .skip(1)
        .map(|row| {
            row.split("<td")
                .skip(1)
                .map(|c| {
                    let c = &c[c.find('>').unwrap() + 1..];
                    c[..c.find("</td>").unwrap()].to_string()
                })
                .collect()
        })
        .collect()
}

fn close(cell: &str, want: f64, digits: i32, what: &str) {
    let got: f64 = cell.parse().unwrap_or_else(|_| panic!("{what}: `{cell}`"));
    let tol = 0.5 * 10f64.powi(-digits) + 1e-9;
    assert!(
        (got - want).abs() <= tol,
        "{what}: table {got}, summary {want}"
    );
}

#[test]
fn simulated_drive_plots_with_the_summary_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("drive");
    let summary = dir.path().join("summary.json");
    let (code, _, err) = run(&[
        "simulate",
        "--legs",
        "2",
        "-o",
        bag.to_str().unwrap(),
        "--summary-json",
        summary.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "simulate failed: {err}");
    let sim: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let segments = sim["run"]["segments"].as_array().unwrap();
    assert_eq!(segments.len(), 2);

    let html = dir.path().join("report.html");
    let svg = dir.path().join("report.svg");
    for out in [&html, &svg] {
        let (code, _, err) = run(&["plot", bag.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert_eq!(code, 0, "plot -o {} failed: {err}", out.display());
        assert!(out.exists());
    }
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(svg_text.starts_with("<svg") && svg_text.contains("(a) Speed and stops"));
    assert!(!svg_text.contains("<table"));
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains("<svg"));
    assert!(!page.contains("<script") && !page.contains("<link") && !page.contains("src="));

    // Custom topic names come from the parameters: a topic the bag lacks is an error.
    let (code, _, err) = run(&[
        "plot",
        bag.to_str().unwrap(),
        "-o",
        svg.to_str().unwrap(),
        "--ros-args",
        "-p",
        "topics.vehicle_state:=elsewhere",
    ]);
    assert_ne!(code, 0);
    assert!(
        err.starts_with("error: ") && err.contains("/elsewhere"),
        "{err}"
    );

    let rows = table_rows(&page);
    assert_eq!(rows.len(), segments.len(), "one row per segment");
    for (row, seg) in rows.iter().zip(segments) {
        let f = |k: &str| seg[k].as_f64().unwrap();
        assert_eq!(row[0], seg["stop_id"].to_string());
        close(&row[1], f("distance_m"), 1, "distance");
        close(&row[2], f("duration_s"), 1, "duration");
        close(&row[3], f("driven_kws"), 2, "driven kWs");
        close(&row[4], f("first_plan_kws"), 2, "first plan kWs");
        close(&row[5], f("typical_kws"), 2, "typical kWs");
        close(
            &row[6],
            100.0 * (1.0 - f("driven_kws") / f("typical_kws")),
            1,
            "saving %",
        );
        assert!(row[7].contains("OPTIMAL"), "statuses: {}", row[7]);
        assert_eq!(row[8], seg["outcome"].as_str().unwrap());
    }
}

#[test]
fn garbage_input_fails_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"this is not a bag at all").unwrap();
    let out = dir.path().join("r.html");
    let (code, _, err) = run(&["plot", junk.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_ne!(code, 0);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains("junk.mcap"),
        "{err}"
    );
    assert!(!out.exists());
}
