//! `plot`: a static report of a recorded, replayed or simulated drive (HTML page or SVG
//! figure). A shell around [`speed_advisor::drive`].

use super::{load_settings, write_file};
use anyhow::{bail, Context, Result};
use clap::Args;
use speed_advisor::bag;
use speed_advisor::drive::{self, DriveLog, DriveTopics, PageInfo};
use speed_advisor::energy::EnergyModel;
use speed_advisor::map::Powertrain;
use speed_advisor::Vehicle;
use std::path::PathBuf;

/// Arguments of `plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The bag: a directory with metadata.yaml, or a .mcap / .db3 file.
    input: PathBuf,
    /// The report: `.html` (a self-contained page with the figure, the per-segment table
    /// and the warnings) or `.svg` (the figure only).
    #[arg(short, long, value_name = "FILE")]
    output: PathBuf,
    /// Vehicle (default: the parameter `vehicle`).
    #[arg(long)]
    vehicle: Option<String>,
    /// Powertrain map (default: the parameter `map`).
    #[arg(long)]
    map: Option<String>,
    /// The node's parameters file (topic names, vehicle, map).
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// `--ros-args` followed by `-r from:=to`, `-p name:=value`, `--params-file FILE`.
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "ROS_ARGS"
    )]
    ros_args: Vec<String>,
}

/// Runs `plot`.
pub fn run(args: &PlotArgs) -> Result<()> {
    let ext = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let as_html = match ext.as_deref() {
        Some("html" | "htm") => true,
        Some("svg") => false,
        _ => bail!(
            "-o {}: the report must end in .html or .svg",
            args.output.display()
        ),
    };
    let mut settings = load_settings(args.params.as_deref(), &args.ros_args)?;
    if let Some(v) = &args.vehicle {
        settings.vehicle = v.clone();
    }
    if let Some(m) = &args.map {
        settings.map = m.clone();
    }
    let vehicle = Vehicle::load(&settings.vehicle)
        .with_context(|| format!("vehicle {}", settings.vehicle))?;
    let powertrain = Powertrain::load(&settings.map, &vehicle.motor)
        .with_context(|| format!("map {}", settings.map))?;
    let input = args.input.display().to_string();
    let bag = bag::read(&args.input).with_context(|| format!("reading {input}"))?;
    let log = DriveLog::from_bag(&bag, &DriveTopics::from_settings(&settings))
        .with_context(|| input.clone())?;
    for w in &log.warnings {
        eprintln!("warning: {w}");
    }
    let energy = log.driven_energy(&EnergyModel::new(&vehicle, &powertrain));
    let segments = log.segments();
    let name = args
        .input
        .file_name()
        .map_or(input.clone(), |n| n.to_string_lossy().into_owned());
    let title = format!(
        "Drive {name}: {} segments, driven {:.1} kWs (vehicle {}, map {})",
        segments.len(),
        energy.total_j() / 1e3,
        settings.vehicle,
        settings.map
    );
    let svg = drive::figure(
        &title,
        &log,
        &energy,
        &segments,
        &powertrain,
        &vehicle.motor,
        &Default::default(),
    )?;
    let text = if as_html {
        let info = PageInfo {
            title: &title,
            source: &input,
            vehicle: &settings.vehicle,
            map: &settings.map,
        };
        drive::html(&info, &log, &energy, &segments, &svg)
    } else {
        svg
    };
    write_file(&args.output, &text)?;
    super::emit(&format!(
        "wrote {} ({} segments, {} warnings)\n",
        args.output.display(),
        segments.len(),
        log.warnings.len()
    ))
}
