//! The command-line shell: argument parsing, file I/O, the wall clock and printing.
//! All planning goes through the library ([`speed_advisor`]).

mod bench_solve;
mod display;
mod evaluate;
mod export;
mod node;
mod plot;
mod replay;
mod simulate;
mod solve;
mod study;
mod worker;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use serde::Serialize;
use speed_advisor::cycle::DriveCycle;
use speed_advisor::energy::EnergyBreakdown;
use speed_advisor::problem::{Grid, Problem};
use speed_advisor::sqp::Stopwatch;
use speed_advisor::study::Case;
use std::time::{Duration, Instant};

/// Energy-optimal stop-to-stop speed profiles for electric vehicles (Ahmadi & Bauer,
/// EVS33, 2020). Energies are battery energies in kWs (= kJ), as in the paper.
#[derive(Debug, Parser)]
#[command(name = "speed-advisor", version)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Plan one stop-to-stop trip and compare it with the typical (FTP-75) baseline.
    Solve(solve::SolveArgs),
    /// Run every case of the paper's Tables II–VII and compare with the paper.
    Study(study::StudyArgs),
    /// Battery energy of a given speed profile (CSV `time_s,speed_mps`).
    Evaluate(evaluate::EvaluateArgs),
    /// Write the discretized problem as JSON (stdout), for independent solvers.
    Export(export::ExportArgs),
    /// Solve one problem with the project's solvers, timed in process, and print the
    /// problem, the common initial guess and every solution as JSON (for `benches/peers/`).
    BenchSolve(bench_solve::BenchSolveArgs),
    /// Run the ROS 2 node: listen to the stop target and the vehicle state, publish the
    /// advised speed profile and the energy prediction.
    Node(node::NodeArgs),
    /// Replay a recorded rosbag2 (MCAP or sqlite3) through the advisor in recorded time;
    /// write every input message and the advice to a new MCAP bag.
    Replay(replay::ReplayArgs),
    /// Drive a route of stops in closed loop with a simulated vehicle and driver; report
    /// energy against the typical profile and the open-loop optimum, optionally record
    /// a bag.
    Simulate(simulate::SimulateArgs),
    /// Draw a static report of a recorded, replayed or simulated drive: speed and advice
    /// with the stops, energy against the typical profile, operating points on the
    /// efficiency map and a per-segment table (`-o report.html`, or `-o report.svg` for
    /// the figure only).
    Plot(plot::PlotArgs),
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Solve(a) => solve::run(&a),
        Command::Study(a) => study::run(&a),
        Command::Evaluate(a) => evaluate::run(&a),
        Command::Export(a) => export::run(&a),
        Command::BenchSolve(a) => bench_solve::run(&a),
        Command::Node(a) => node::run(&a),
        Command::Replay(a) => replay::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Plot(a) => plot::run(&a),
    }
}

/// Collapses a multi-line message (clap's usage errors, error chains) into one line,
/// dropping clap's usage and help hints.
pub fn one_line(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines().map(str::trim) {
        if line.starts_with("Usage:") || line.starts_with("For more information") {
            break;
        }
        if line.is_empty() {
            continue;
        }
        if !out.is_empty() {
            out.push_str(if out.ends_with(':') { " " } else { "; " });
        }
        out.push_str(line);
    }
    out
}

/// The wall clock, started at construction (the library never reads clocks itself).
pub struct WallClock(Instant);

impl WallClock {
    /// A stopwatch started now.
    pub fn start() -> Self {
        Self(Instant::now())
    }
}

impl Stopwatch for WallClock {
    fn elapsed(&self) -> Duration {
        self.0.elapsed()
    }
}

/// The advisor's settings from an optional parameters file and `--ros-args` (whose
/// `--params-file`s are read too; `-p` wins over files).
pub fn load_settings(
    params: Option<&std::path::Path>,
    ros_args: &[String],
) -> Result<speed_advisor::settings::NodeSettings> {
    let mut ros = speed_advisor::params::RosArgs::parse(ros_args).context("parsing --ros-args")?;
    let mut files: Vec<String> = params.iter().map(|p| p.display().to_string()).collect();
    files.extend(ros.params_files.clone());
    let node_name = ros
        .node_name
        .clone()
        .unwrap_or_else(|| "speed_advisor".into());
    for f in files {
        let text =
            std::fs::read_to_string(&f).with_context(|| format!("reading parameters file {f}"))?;
        ros.merge_file(&text, &f, &node_name, true)?;
    }
    Ok(speed_advisor::settings::NodeSettings::from_args(&ros)?)
}

/// The `q` quantile (0…1, nearest rank) of `sorted` values; 0 when empty.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Vehicle, powertrain and transient penalty.
#[derive(Debug, Clone, Args)]
pub struct ModelArgs {
    /// Vehicle: preset `type1` (Nissan Leaf-like), `type2` (Tesla Model S-like; Table I)
    /// or a YAML file.
    #[arg(long, value_name = "VEHICLE", default_value = "type1")]
    pub vehicle: String,
    /// Powertrain map: `type1`…`type5` (the paper's), `constant`, `constant:<η>`,
    /// `loss-leaf`, or a `.csv` grid / `.yaml` file.
    #[arg(long, value_name = "MAP", default_value = "type2")]
    pub map: String,
    /// Additional transient penalty as a fraction (0.15 = 15 % more drawn energy for 1 s
    /// after each torque increase; paper section 4).
    #[arg(
        long,
        value_name = "P",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub penalty: f64,
}

impl ModelArgs {
    /// Checks the penalty flag.
    pub fn check(&self) -> Result<()> {
        check_finite("--penalty", self.penalty)?;
        if !(0.0..=5.0).contains(&self.penalty) {
            bail!(
                "--penalty {} is invalid: must be within [0, 5] (a fraction: 0.15 = 15 %)",
                self.penalty
            );
        }
        Ok(())
    }
}

/// A stop-to-stop trip and its time grid.
#[derive(Debug, Clone, Args)]
pub struct TripArgs {
    /// Distance to the stop X, m.
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub distance: f64,
    /// Average speed v_avg, m/s (the trip lasts X / v_avg).
    #[arg(long, value_name = "M/S", allow_negative_numbers = true)]
    pub avg_speed: f64,
    /// Time step Δt, s (adjusted so that N·Δt = X / v_avg; the paper does not state one).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.5,
        conflicts_with = "steps",
        allow_negative_numbers = true
    )]
    pub dt: f64,
    /// Number of time steps N (instead of --dt).
    #[arg(long, value_name = "N")]
    pub steps: Option<usize>,
    /// Speed limit v_max, m/s (also capped by the motor's top speed).
    #[arg(
        long,
        value_name = "M/S",
        default_value_t = 20.0,
        allow_negative_numbers = true
    )]
    pub v_max: f64,
}

/// Fails with a message naming `flag` unless `value` is finite.
fn check_finite(flag: &str, value: f64) -> Result<()> {
    if !value.is_finite() {
        bail!("{flag} {value} is not a finite number");
    }
    Ok(())
}

/// Fails with a message naming `flag` unless `value` is finite and `> 0`.
fn check_positive(flag: &str, value: f64, unit: &str) -> Result<()> {
    check_finite(flag, value)?;
    if value <= 0.0 {
        bail!("{flag} {value} is invalid: must be > 0 {unit}");
    }
    Ok(())
}

impl TripArgs {
    /// The time grid.
    pub fn grid(&self) -> Grid {
        match self.steps {
            Some(n) => Grid::Steps(n),
            None => Grid::Step(self.dt),
        }
    }

    /// Checks the flags before any model is built, naming the flag at fault.
    pub fn check(&self) -> Result<()> {
        check_positive("--distance", self.distance, "m")?;
        check_positive("--avg-speed", self.avg_speed, "m/s")?;
        check_positive("--dt", self.dt, "s")?;
        check_positive("--v-max", self.v_max, "m/s")?;
        if let Some(n) = self.steps {
            if n < 2 {
                bail!("--steps {n} is invalid: must be at least 2");
            }
        }
        Ok(())
    }
}

/// The case and problem of a `solve`/`export` command line.
pub fn build_problem(model: &ModelArgs, trip: &TripArgs) -> Result<(Case, Problem)> {
    model.check()?;
    trip.check()?;
    let case = Case::new(&model.vehicle, &model.map, trip.distance, trip.avg_speed)
        .with_penalty(model.penalty);
    let problem = case
        .problem(trip.grid(), Some(trip.v_max))
        .with_context(|| {
            format!(
                "cannot pose {} m at {} m/s (vehicle {}, map {})",
                trip.distance, trip.avg_speed, model.vehicle, model.map
            )
        })?;
    Ok((case, problem))
}

/// The baseline drive cycle: FTP-75 unless `spec` names another (`udds`, `hwfet`, a CSV).
pub fn load_cycle(spec: Option<&str>) -> Result<DriveCycle> {
    match spec {
        None => Ok(DriveCycle::ftp75()),
        Some(s) => DriveCycle::load(s).with_context(|| format!("--cycle {s}")),
    }
}

/// The totals of an [`EnergyBreakdown`], for JSON.
#[derive(Debug, Clone, Serialize)]
pub struct EnergySummary {
    /// Total battery energy, J.
    pub total_j: f64,
    /// Total battery energy, kWs (= kJ).
    pub total_kws: f64,
    /// Drawn from the battery, J.
    pub drawn_j: f64,
    /// Recovered into the battery, J.
    pub recovered_j: f64,
    /// Of `drawn_j`, the transient penalty, J.
    pub penalty_j: f64,
    /// Dissipated in the friction brakes, J.
    pub friction_brake_j: f64,
    /// Distance, m.
    pub distance_m: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Steps beyond the motor's traction envelope.
    pub envelope_violations: usize,
}

impl From<&EnergyBreakdown> for EnergySummary {
    fn from(e: &EnergyBreakdown) -> Self {
        Self {
            total_j: e.total_j,
            total_kws: e.total_j / 1e3,
            drawn_j: e.drawn_j,
            recovered_j: e.recovered_j,
            penalty_j: e.penalty_j,
            friction_brake_j: e.friction_brake_j,
            distance_m: e.distance_m,
            duration_s: e.duration_s,
            envelope_violations: e.envelope_violations,
        }
    }
}

/// Prints `text` on stdout; a closed pipe (`… | head`) ends the output quietly.
pub fn emit(text: &str) -> Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(e).context("cannot write to stdout")
        }
        _ => Ok(()),
    }
}

/// Writes `text` to `path`, naming the path on failure.
pub fn write_file(path: &std::path::Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_joins_clap_errors() {
        let text = "error: the following required arguments were not provided:\n  --distance <M>\n\n\
                    Usage: speed-advisor solve --distance <M>\n\nFor more information, try '--help'.\n";
        assert_eq!(
            one_line(text),
            "error: the following required arguments were not provided: --distance <M>"
        );
        assert_eq!(one_line("a\nb"), "a; b");
    }

    #[test]
    fn cli_definition_is_valid() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
