//! `replay`: feed a recorded rosbag2 to the advisor in recorded time and write a new bag
//! with every input message and the advisor's outputs.
//!
//! A shell: bag I/O here and in [`speed_advisor::bag`], the advisor behind
//! [`speed_advisor::replay::Replayer`].

use super::display::{DisplayArgs, DisplayFeed, FrameBuilder};
use super::{emit, load_settings};
use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use speed_advisor::bag::{self, definitions, BagWriter, Qos};
use speed_advisor::map::Powertrain;
use speed_advisor::replay::{LastInput, Replayer, SegmentReport};
use speed_advisor::settings::NodeSettings;
use speed_advisor::Vehicle;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Arguments of `replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recorded bag: a directory with metadata.yaml, or a .mcap / .db3 file.
    input: PathBuf,
    /// The output bag (a directory, or a bare file if it ends in .mcap).
    #[arg(short, long, value_name = "OUTPUT_BAG")]
    output: PathBuf,
    #[command(flatten)]
    run: RunArgs,
    /// `--ros-args` followed by `-r from:=to`, `-p name:=value`, `--params-file FILE`.
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "ROS_ARGS"
    )]
    ros_args: Vec<String>,
}

/// The options `replay` and `simulate` share.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Replace the output if it exists.
    #[arg(long)]
    pub overwrite: bool,
    /// The node's parameters file (topics, vehicle, map, advisor settings).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Also write the summary as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    #[command(flatten)]
    pub display: DisplayArgs,
    /// Pace the run at RATE × real time (default with --display: 1; without: as fast as
    /// the CPU allows).
    #[arg(long, value_name = "RATE")]
    pub rate: Option<f64>,
}

impl RunArgs {
    /// Wall seconds per recorded second (0: no pacing).
    pub fn pace(&self) -> Result<f64> {
        pace(self.rate, self.display.display.is_some())
    }
}

/// Solve-time percentiles, ms.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50_ms: f64,
    /// 99th percentile.
    pub p99_ms: f64,
    /// Maximum.
    pub max_ms: f64,
}

fn percentiles(times_s: &[f64]) -> Percentiles {
    let mut v = times_s.to_vec();
    v.sort_by(f64::total_cmp);
    Percentiles {
        p50_ms: 1e3 * super::percentile(&v, 0.5),
        p99_ms: 1e3 * super::percentile(&v, 0.99),
        max_ms: 1e3 * super::percentile(&v, 1.0),
    }
}

/// One segment in the JSON summary.
#[derive(Debug, Clone, Serialize)]
pub struct SegmentJson {
    stop_id: u32,
    distance_m: f64,
    avg_speed_mps: f64,
    duration_s: f64,
    driven_kws: f64,
    first_plan_kws: f64,
    typical_kws: f64,
    plans: u64,
    held: u64,
    fallbacks: u64,
    outcome: &'static str,
}

impl SegmentJson {
    /// Stop id.
    pub fn stop_id(&self) -> u32 {
        self.stop_id
    }
    /// The first plan's energy, kWs.
    pub fn first_plan_kws(&self) -> f64 {
        self.first_plan_kws
    }
    /// The typical energy, kWs.
    pub fn typical_kws(&self) -> f64 {
        self.typical_kws
    }
}

impl From<&SegmentReport> for SegmentJson {
    fn from(s: &SegmentReport) -> Self {
        Self {
            stop_id: s.stop_id,
            distance_m: s.distance_m,
            avg_speed_mps: s.avg_speed_mps,
            duration_s: s.end_s - s.start_s,
            driven_kws: s.driven_j / 1e3,
            first_plan_kws: s.first_plan_j / 1e3,
            typical_kws: s.typical_j / 1e3,
            plans: s.plans,
            held: s.held,
            fallbacks: s.fallbacks,
            outcome: s.outcome.as_str(),
        }
    }
}

/// The JSON summary of `replay` and `simulate`.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    input_messages: u64,
    output_messages: u64,
    advice: u64,
    plans: u64,
    /// Plans held without a solve.
    held: u64,
    fallbacks: u64,
    status_counts: std::collections::BTreeMap<String, u64>,
    solve_time: Percentiles,
    wall_time_s: f64,
    recorded_duration_s: f64,
    /// Warnings.
    pub warnings: Vec<String>,
    /// Segments.
    pub segments: Vec<SegmentJson>,
    interrupted: bool,
}

/// Runs the advisor over a stream of input messages and writes inputs and outputs to a
/// bag; shared by `replay` and `simulate`.
pub struct Recorder {
    /// The engine.
    pub replayer: Replayer,
    writer: Option<BagWriter>,
    out_topics: Vec<usize>,
    in_topics: std::collections::BTreeMap<String, usize>,
    solve_times: Vec<f64>,
    inputs: u64,
    outputs: u64,
    first_ns: Option<u64>,
    last_ns: u64,
    started: Instant,
    /// Warnings so far.
    pub warnings: Vec<String>,
    display: Option<DisplayFeed>,
    /// Wall seconds per recorded second (0: no pacing).
    pace: f64,
}

/// Pacing from `--rate` and `--display`: wall seconds per recorded second (0: none).
pub fn pace(rate: Option<f64>, display: bool) -> Result<f64> {
    match rate {
        Some(r) if !(r.is_finite() && r > 0.0) => {
            anyhow::bail!("--rate {r} is invalid: must be a finite number > 0")
        }
        Some(r) => Ok(1.0 / r),
        None if display => Ok(1.0),
        None => Ok(0.0),
    }
}

impl Recorder {
    /// A recorder with the node's settings, writing to `output` when given.
    pub fn new(
        settings: &NodeSettings,
        output: Option<&Path>,
        overwrite: bool,
        display: &DisplayArgs,
        pace: f64,
    ) -> Result<Self> {
        let vehicle = Vehicle::load(&settings.vehicle)
            .with_context(|| format!("parameter `vehicle` = {}", settings.vehicle))?;
        let powertrain = Powertrain::load(&settings.map, &vehicle.motor)
            .with_context(|| format!("parameter `map` = {}", settings.map))?;
        let display = display.start()?.map(|h| {
            let builder = FrameBuilder::new(vehicle.clone(), powertrain.clone(), &settings.advisor);
            DisplayFeed::new(h, builder)
        });
        let replayer = Replayer::new(settings, vehicle, powertrain)?;
        let mut writer = match output {
            Some(p) => Some(BagWriter::create(p, overwrite)?),
            None => None,
        };
        let mut out_topics = Vec::new();
        if let Some(w) = writer.as_mut() {
            for t in replayer.output_topics() {
                let qos = if t.latched {
                    Qos::LATCHED
                } else {
                    Qos::DEFAULT
                };
                out_topics.push(w.add_topic(
                    &t.name,
                    t.type_name,
                    definitions::definition(t.type_name).as_deref(),
                    qos,
                )?);
            }
        }
        Ok(Self {
            replayer,
            writer,
            out_topics,
            in_topics: Default::default(),
            solve_times: Vec::new(),
            inputs: 0,
            outputs: 0,
            first_ns: None,
            last_ns: 0,
            started: Instant::now(),
            warnings: Vec::new(),
            display,
            pace,
        })
    }

    /// Declares an input topic of the output bag. An input on one of the advisor's
    /// output topics (a bag recorded with a node running) is written under
    /// `/recorded<topic>`, so that the recorded and the replayed advice stay apart.
    pub fn add_input_topic(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: Option<&str>,
    ) -> Result<()> {
        let clash = self
            .replayer
            .output_topics()
            .iter()
            .any(|t| t.name == topic);
        let written = if clash {
            let renamed = format!("/recorded/{}", topic.trim_start_matches('/'));
            self.warnings.push(format!(
                "the input has the advisor's output topic {topic}: its recorded messages are written as {renamed}"
            ));
            renamed
        } else {
            topic.to_string()
        };
        if let Some(w) = self.writer.as_mut() {
            let id = w.add_topic(&written, type_name, definition, Qos::DEFAULT)?;
            self.in_topics.insert(topic.to_string(), id);
        }
        Ok(())
    }

    /// Copies one input message to the bag and, if `feed`, gives it to the advisor;
    /// returns the advice it caused.
    pub fn input(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        data: &[u8],
        feed: bool,
    ) -> Result<Vec<speed_advisor::advisor::Advice>> {
        self.inputs += 1;
        let first = *self.first_ns.get_or_insert(log_time_ns);
        if self.pace > 0.0 {
            let due = (log_time_ns.saturating_sub(first)) as f64 * 1e-9 * self.pace;
            let ahead = due - self.started.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(ahead.min(10.0)));
            }
        }
        self.last_ns = self.last_ns.max(log_time_ns);
        if let (Some(w), Some(&id)) = (self.writer.as_mut(), self.in_topics.get(topic)) {
            w.write(id, log_time_ns, data)?;
        }
        if !feed {
            return Ok(Vec::new());
        }
        let t0 = Instant::now();
        let produced = self.replayer.input(topic, log_time_ns, data);
        let elapsed = t0.elapsed().as_secs_f64();
        if let Some(d) = self.display.as_mut() {
            let now = log_time_ns as f64 * 1e-9;
            match self.replayer.last_input() {
                Some(LastInput::StopTarget(t)) => d.on_stop_target(now, &t),
                Some(LastInput::VehicleState(s)) => d.on_vehicle_state(&s),
                None => {}
            }
            for (a, _) in &produced {
                d.on_advice(now, a);
            }
        }
        let mut out = Vec::with_capacity(produced.len());
        for (advice, msgs) in produced {
            if advice.status.has_plan() {
                self.solve_times.push(elapsed);
            }
            for m in msgs {
                self.outputs += 1;
                if let Some(w) = self.writer.as_mut() {
                    w.write(self.out_topics[m.topic], m.log_time_ns, &m.data)?;
                }
            }
            out.push(advice);
        }
        Ok(out)
    }

    /// Finishes the bag and returns the summary.
    pub fn finish(mut self, interrupted: bool) -> Result<RunSummary> {
        if let Some(w) = self.writer.take() {
            w.finish()?;
        }
        for (topic, (n, first)) in self.replayer.decode_errors() {
            self.warnings.push(format!(
                "{n} message(s) on {topic} did not decode and were skipped (first: {first})"
            ));
        }
        let counts = self.replayer.status_counts();
        let get = |k: &str| counts.get(k).copied().unwrap_or(0);
        let segs = self.replayer.segments();
        Ok(RunSummary {
            input_messages: self.inputs,
            output_messages: self.outputs,
            advice: counts.values().sum(),
            plans: segs.iter().map(|s| s.plans).sum(),
            held: segs.iter().map(|s| s.held).sum(),
            fallbacks: get("FALLBACK_PREVIOUS") + get("FALLBACK_DEFAULT"),
            status_counts: counts.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            solve_time: percentiles(&self.solve_times),
            wall_time_s: self.started.elapsed().as_secs_f64(),
            recorded_duration_s: self
                .first_ns
                .map_or(0.0, |f| (self.last_ns - f) as f64 * 1e-9),
            warnings: self.warnings.clone(),
            segments: segs.iter().map(SegmentJson::from).collect(),
            interrupted,
        })
    }
}

/// An interrupt flag set by Ctrl-C, so that the output is finished cleanly.
pub fn interrupt_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    if let Err(e) = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst)) {
        eprintln!("warning: Ctrl-C will not finish the output cleanly: {e}");
    }
    flag
}

/// Text report of a run.
pub fn render(s: &RunSummary, title: &str) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "{title}");
    let _ = writeln!(
        o,
        "{:>5} {:>8} {:>7} {:>8} {:>10} {:>10} {:>10} {:>8} {:>6} {:>5}  outcome",
        "stop",
        "dist m",
        "v m/s",
        "time s",
        "driven kWs",
        "plan kWs",
        "typ kWs",
        "saving%",
        "plans",
        "fallb"
    );
    let (mut d, mut p, mut t) = (0.0, 0.0, 0.0);
    for g in &s.segments {
        let saving = 100.0 * (1.0 - g.driven_kws / g.typical_kws);
        let _ = writeln!(
            o,
            "{:>5} {:>8.1} {:>7.2} {:>8.1} {:>10.2} {:>10.2} {:>10.2} {:>8.1} {:>6} {:>5}  {}",
            g.stop_id,
            g.distance_m,
            g.avg_speed_mps,
            g.duration_s,
            g.driven_kws,
            g.first_plan_kws,
            g.typical_kws,
            saving,
            g.plans,
            g.fallbacks,
            g.outcome
        );
        if g.first_plan_kws.is_finite() && g.typical_kws > 0.0 {
            d += g.driven_kws;
            p += g.first_plan_kws;
            t += g.typical_kws;
        }
    }
    let _ = writeln!(
        o,
        "total: driven {d:.1} kWs, advised plans {p:.1} kWs, typical {t:.1} kWs (driven {:.1} % below typical)",
        100.0 * (1.0 - d / t)
    );
    let _ = writeln!(
        o,
        "{} input messages, {} output messages, {} segments, {} plans ({} held without a solve), {} fallbacks",
        s.input_messages,
        s.output_messages,
        s.segments.len(),
        s.plans,
        s.held,
        s.fallbacks
    );
    let counts: Vec<String> = s
        .status_counts
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    let _ = writeln!(o, "statuses: {}", counts.join(", "));
    let _ = writeln!(
        o,
        "solve time p50/p99/max: {:.2}/{:.2}/{:.2} ms; wall {:.2} s for {:.1} s recorded ({:.0}x real time)",
        s.solve_time.p50_ms, s.solve_time.p99_ms, s.solve_time.max_ms, s.wall_time_s,
        s.recorded_duration_s, s.recorded_duration_s / s.wall_time_s.max(1e-9)
    );
    o
}

/// Runs `replay`.
pub fn run(args: &ReplayArgs) -> Result<()> {
    let settings = load_settings(args.run.params.as_deref(), &args.ros_args)?;
    let input =
        bag::read(&args.input).with_context(|| format!("reading {}", args.input.display()))?;
    let mut rec = Recorder::new(
        &settings,
        Some(&args.output),
        args.run.overwrite,
        &args.run.display,
        args.run.pace()?,
    )?;
    rec.warnings.extend(input.warnings.iter().cloned());
    // Which connections feed the advisor.
    let mut feed = vec![false; input.connections.len()];
    for (topic, kind) in rec.replayer.input_topics().to_vec() {
        match input.connections.iter().position(|c| c.topic == topic) {
            None => rec.warnings.push(format!(
                "no messages on {topic} ({}): the advisor cannot plan without it",
                kind.type_name()
            )),
            Some(i) => {
                let got = definitions::full_name(&input.connections[i].type_name);
                if got == kind.type_name() {
                    feed[i] = true;
                } else {
                    rec.warnings.push(format!(
                        "{topic} has type {got}, expected {} (set vehicle_state_type or remap the topic): copied, not used",
                        kind.type_name()
                    ));
                }
            }
        }
    }
    for c in &input.connections {
        if c.encoding != "cdr" {
            rec.warnings.push(format!(
                "{}: serialization format `{}` is not cdr: copied, not used",
                c.topic, c.encoding
            ));
        }
        let def = c
            .definition
            .clone()
            .or_else(|| definitions::definition(&c.type_name));
        if def.is_none() {
            rec.warnings.push(format!(
                "{}: no definition of {} in the bag and none known: written without a schema",
                c.topic, c.type_name
            ));
        }
        rec.add_input_topic(&c.topic, &c.type_name, def.as_deref())?;
    }
    for (i, c) in input.connections.iter().enumerate() {
        if c.encoding != "cdr" {
            feed[i] = false;
        }
    }
    for w in &rec.warnings {
        eprintln!("warning: {w}");
    }
    let stop = interrupt_flag();
    let mut interrupted = false;
    for m in &input.messages {
        if stop.load(Ordering::SeqCst) {
            interrupted = true;
            eprintln!("interrupted: finishing the output bag");
            break;
        }
        let c = &input.connections[m.connection];
        rec.input(&c.topic, m.log_time_ns, &m.data, feed[m.connection])?;
    }
    let n_warn = rec.warnings.len();
    let summary = rec.finish(interrupted)?;
    for w in &summary.warnings[n_warn..] {
        eprintln!("warning: {w}");
    }
    if let Some(p) = &args.run.summary_json {
        super::write_file(p, &serde_json::to_string_pretty(&summary)?)?;
    }
    emit(&render(
        &summary,
        &format!(
            "replay of {} -> {}",
            args.input.display(),
            args.output.display()
        ),
    ))
}
