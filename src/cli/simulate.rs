//! `simulate`: a closed-loop drive of a route of stops, the advisor re-planning from the
//! simulated vehicle; optionally recorded as a rosbag2 that `replay` accepts.

use super::replay::{interrupt_flag, render, Recorder, RunArgs};
use super::{emit, load_cycle, load_settings};
use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use speed_advisor::bag::{self, definitions};
use speed_advisor::map::Powertrain;
use speed_advisor::sim::{LegOutcome, Route, SimConfig, SimEvent, Simulator};
use speed_advisor::Vehicle;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

/// Arguments of `simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// A route CSV `distance_m,avg_speed_mps[,dwell_s]` (instead of --cycle).
    #[arg(long, value_name = "FILE", conflicts_with = "cycle")]
    route: Option<PathBuf>,
    /// Drive the stop-to-stop segments of a cycle: `ftp75` (default), `udds`, `hwfet`, or
    /// a CSV file `time_seconds,speed_meters_per_second`.
    #[arg(long, value_name = "NAME")]
    cycle: Option<String>,
    /// Only the first N legs of the route.
    #[arg(long, value_name = "N")]
    legs: Option<usize>,
    /// Seed of the driver's tracking noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Driver reaction lag, s.
    #[arg(long, value_name = "S", default_value_t = 0.7)]
    reaction: f64,
    /// Standard deviation of the driver's acceleration noise, m/s².
    #[arg(long, value_name = "M/S2", default_value_t = 0.05)]
    noise: f64,
    /// Vehicle (overrides the parameter `vehicle`).
    #[arg(long)]
    vehicle: Option<String>,
    /// Powertrain map (overrides the parameter `map`).
    #[arg(long)]
    map: Option<String>,
    /// Record the drive (inputs and advice) as a rosbag2: a directory, or a bare file
    /// ending in .mcap.
    #[arg(short, long, value_name = "BAG")]
    output: Option<PathBuf>,
    #[command(flatten)]
    run: RunArgs,
    /// `--ros-args` followed by `-p name:=value` etc.
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "ROS_ARGS"
    )]
    ros_args: Vec<String>,
}

#[derive(Debug, Serialize)]
struct LegJson {
    stop_id: u32,
    distance_m: f64,
    avg_speed_mps: f64,
    target_duration_s: f64,
    duration_s: f64,
    driven_kws: f64,
    open_loop_optimum_kws: f64,
    typical_kws: f64,
    saving_vs_typical_pct: f64,
    gap_to_optimum_pct: f64,
    outcome: &'static str,
}

#[derive(Debug, Serialize)]
struct SimJson {
    route: String,
    vehicle: String,
    map: String,
    seed: u64,
    legs: Vec<LegJson>,
    total_driven_kws: f64,
    total_open_loop_optimum_kws: f64,
    total_typical_kws: f64,
    saving_vs_typical_pct: f64,
    gap_to_optimum_pct: f64,
    arrived: usize,
    run: super::replay::RunSummary,
}

/// Runs `simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let mut settings = load_settings(args.run.params.as_deref(), &args.ros_args)?;
    if let Some(v) = &args.vehicle {
        settings.vehicle = v.clone();
    }
    if let Some(m) = &args.map {
        settings.map = m.clone();
    }
    if settings.odometry_input {
        bail!("simulate publishes speed_advisor_msgs/VehicleState: parameter `vehicle_state_type` must be that type");
    }
    let mut route = match &args.route {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            Route::from_csv_str(&text, &p.display().to_string())?
        }
        None => Route::from_cycle(&load_cycle(args.cycle.as_deref())?)?,
    };
    if let Some(n) = args.legs {
        if n == 0 {
            bail!("--legs 0 is invalid: must be at least 1");
        }
        route.legs.truncate(n);
    }
    let vehicle = Vehicle::load(&settings.vehicle)
        .with_context(|| format!("vehicle {}", settings.vehicle))?;
    let powertrain = Powertrain::load(&settings.map, &vehicle.motor)
        .with_context(|| format!("map {}", settings.map))?;
    let mut config = SimConfig {
        seed: args.seed,
        penalty: settings.advisor.penalty,
        ..SimConfig::default()
    };
    config.driver.reaction_s = args.reaction;
    config.driver.noise_mps2 = args.noise;
    let mut sim = Simulator::new(vehicle, powertrain, route, config)?;
    let mut rec = Recorder::new(
        &settings,
        args.output.as_deref(),
        args.run.overwrite,
        &args.run.display,
        args.run.pace()?,
    )?;
    let topics = rec.replayer.input_topics().to_vec();
    let (stop_topic, state_topic) = (topics[0].0.clone(), topics[1].0.clone());
    for (t, k) in &topics {
        rec.add_input_topic(
            t,
            k.type_name(),
            definitions::definition(k.type_name()).as_deref(),
        )?;
    }
    let stop = interrupt_flag();
    let mut interrupted = false;
    while let Some((t, ev)) = sim.next_event() {
        if stop.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let ns = (t * 1e9).round() as u64;
        let (topic, data) = match &ev {
            SimEvent::StopTarget(m) => (&stop_topic, bag::encode(m)),
            SimEvent::VehicleState(m) => (&state_topic, bag::encode(m)),
        };
        for a in rec.input(topic, ns, &data, true)? {
            sim.on_advice(&a);
        }
    }
    let run = rec.finish(interrupted)?;
    for w in &run.warnings {
        eprintln!("warning: {w}");
    }
    // Per leg: the simulator's driven energy, the advisor's first plan and typical energy.
    let mut legs = Vec::new();
    for r in sim.results() {
        let seg = run.segments.iter().find(|s| s_stop(s) == r.stop_id);
        let (opt, typ) = seg.map_or((f64::NAN, f64::NAN), |s| (s_plan(s), s_typ(s)));
        let driven = r.energy_j / 1e3;
        legs.push(LegJson {
            stop_id: r.stop_id,
            distance_m: r.leg.distance_m,
            avg_speed_mps: r.leg.avg_speed_mps,
            target_duration_s: r.leg.distance_m / r.leg.avg_speed_mps,
            duration_s: r.duration_s,
            driven_kws: driven,
            open_loop_optimum_kws: opt,
            typical_kws: typ,
            saving_vs_typical_pct: 100.0 * (1.0 - driven / typ),
            gap_to_optimum_pct: 100.0 * (driven / opt - 1.0),
            outcome: match r.outcome {
                LegOutcome::Arrived => "arrived",
                LegOutcome::Overshot => "overshot",
                LegOutcome::TimedOut => "timed out",
            },
        });
    }
    let ok: Vec<&LegJson> = legs
        .iter()
        .filter(|l| l.open_loop_optimum_kws.is_finite() && l.typical_kws.is_finite())
        .collect();
    let (d, o, t) = ok.iter().fold((0.0, 0.0, 0.0), |(d, o, t), l| {
        (
            d + l.driven_kws,
            o + l.open_loop_optimum_kws,
            t + l.typical_kws,
        )
    });
    let report = SimJson {
        route: sim.route().name.clone(),
        vehicle: settings.vehicle.clone(),
        map: settings.map.clone(),
        seed: args.seed,
        arrived: legs.iter().filter(|l| l.outcome == "arrived").count(),
        legs,
        total_driven_kws: d,
        total_open_loop_optimum_kws: o,
        total_typical_kws: t,
        saving_vs_typical_pct: 100.0 * (1.0 - d / t),
        gap_to_optimum_pct: 100.0 * (d / o - 1.0),
        run,
    };
    if let Some(p) = &args.run.summary_json {
        super::write_file(p, &serde_json::to_string_pretty(&report)?)?;
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "simulated {} ({} legs, {:.2} km), vehicle {}, map {}, seed {}; energies in kWs (= kJ)",
        report.route,
        report.legs.len(),
        sim.route().distance_m() / 1e3,
        report.vehicle,
        report.map,
        report.seed
    );
    let _ = writeln!(
        s,
        "{:>4} {:>7} {:>6} {:>7} {:>7} {:>8} {:>8} {:>8} {:>8} {:>7}  outcome",
        "leg",
        "dist m",
        "v m/s",
        "T s",
        "took s",
        "driven",
        "optimum",
        "typical",
        "saving%",
        "gap%"
    );
    for l in &report.legs {
        let _ = writeln!(
            s,
            "{:>4} {:>7.1} {:>6.2} {:>7.1} {:>7.1} {:>8.2} {:>8.2} {:>8.2} {:>8.1} {:>7.1}  {}",
            l.stop_id,
            l.distance_m,
            l.avg_speed_mps,
            l.target_duration_s,
            l.duration_s,
            l.driven_kws,
            l.open_loop_optimum_kws,
            l.typical_kws,
            l.saving_vs_typical_pct,
            l.gap_to_optimum_pct,
            l.outcome
        );
    }
    let _ = writeln!(
        s,
        "total: driven {:.1} kWs, open-loop optimum {:.1} kWs, typical {:.1} kWs: {:.1} % below typical, {:.1} % above the optimum; {}/{} legs arrived",
        report.total_driven_kws, report.total_open_loop_optimum_kws, report.total_typical_kws,
        report.saving_vs_typical_pct, report.gap_to_optimum_pct, report.arrived, report.legs.len()
    );
    let run_text = render(&report.run, "advisor:");
    // The advisor's part: everything after its segment table.
    if let Some(i) = run_text.find("total: driven") {
        if let Some(j) = run_text[i..].find('\n') {
            s.push_str(&run_text[i + j + 1..]);
        }
    }
    if let Some(o) = &args.output {
        let _ = writeln!(s, "recorded to {}", o.display());
    }
    if interrupted {
        let _ = writeln!(s, "interrupted: the report covers the legs finished");
    }
    emit(&s)
}

fn s_stop(s: &super::replay::SegmentJson) -> u32 {
    s.stop_id()
}
fn s_plan(s: &super::replay::SegmentJson) -> f64 {
    s.first_plan_kws()
}
fn s_typ(s: &super::replay::SegmentJson) -> f64 {
    s.typical_kws()
}
