//! `study`: every case of the paper's Tables II–VII.

use super::{emit, write_file, WallClock};
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use speed_advisor::planner::Planner;
use speed_advisor::report;
use speed_advisor::study::{self, CaseResult};
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct StudyArgs {
    /// Directory for study.md, study.csv and one SVG figure per case.
    #[arg(long, value_name = "DIR", default_value = "study-out")]
    out_dir: PathBuf,
    /// Time step Δt, s (the paper does not state one).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.5,
        allow_negative_numbers = true
    )]
    dt: f64,
    /// Skip the SVG figures.
    #[arg(long)]
    no_figures: bool,
}

pub fn run(a: &StudyArgs) -> Result<()> {
    if !(a.dt.is_finite() && a.dt > 0.0) {
        bail!("--dt {} is invalid: must be a finite number > 0 s", a.dt);
    }
    std::fs::create_dir_all(&a.out_dir)
        .with_context(|| format!("cannot create {}", a.out_dir.display()))?;
    let cases = study::paper_cases();
    let bar = ProgressBar::new(cases.len() as u64);
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {pos}/{len} [{elapsed}] {msg}",
    )?);
    let mut results: Vec<CaseResult> = Vec::new();
    let mut failures: Vec<String> = Vec::new();
    for case in &cases {
        bar.set_message(case.label());
        // A fresh planner and clock per case: every case is solved as `solve` would.
        let clock = WallClock::start();
        match study::run_case(case, &mut Planner::default(), &clock, a.dt) {
            Ok(r) => {
                if !a.no_figures {
                    let heading = format!(
                        "Table {}: {} / map {}",
                        r.paper.map_or("–", |p| p.table),
                        r.comparison.problem.vehicle.name,
                        case.map
                    );
                    let svg = report::comparison_figure(&r.comparison, &heading)?;
                    write_file(&a.out_dir.join(case.figure_file_name()), &svg)?;
                }
                results.push(r);
            }
            Err(e) => failures.push(format!("{}: {e}", case.label())),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let md = study::markdown(&results);
    write_file(&a.out_dir.join("study.md"), &md)?;
    write_file(&a.out_dir.join("study.csv"), &study::csv(&results))?;
    emit(&md)?;
    eprintln!(
        "wrote {} and {}{}",
        a.out_dir.join("study.md").display(),
        a.out_dir.join("study.csv").display(),
        if a.no_figures {
            String::new()
        } else {
            format!(" and {} figures", results.len())
        }
    );
    if !failures.is_empty() {
        for f in &failures {
            eprintln!("failed: {f}");
        }
        bail!(
            "{} of {} cases failed (first: {})",
            failures.len(),
            cases.len(),
            failures[0]
        );
    }
    Ok(())
}
