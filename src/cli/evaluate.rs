//! `evaluate`: the battery energy of any speed profile, by the project's energy model.

use super::{emit, EnergySummary, ModelArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use speed_advisor::energy::{EnergyModel, TransientPenalty};
use speed_advisor::map::Powertrain;
use speed_advisor::{SpeedProfile, Vehicle};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct EvaluateArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Speed profile: CSV with a header naming `time_s` and `speed_mps` (other columns
    /// are ignored), uniform time steps, speeds finite and ≥ 0.
    #[arg(value_name = "PROFILE.csv")]
    profile: PathBuf,
    /// Print the result as JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Machine-readable result of `evaluate --json`.
#[derive(Debug, Serialize)]
struct EvaluateReport<'a> {
    vehicle: &'a str,
    map: &'a str,
    penalty_fraction: f64,
    n_steps: usize,
    dt_s: f64,
    #[serde(flatten)]
    energy: EnergySummary,
    max_speed_mps: f64,
    max_accel_mps2: f64,
    max_decel_mps2: f64,
}

pub fn run(a: &EvaluateArgs) -> Result<()> {
    a.model.check()?;
    let text = std::fs::read_to_string(&a.profile)
        .with_context(|| format!("cannot read {}", a.profile.display()))?;
    let profile = parse_profile_csv(&text).with_context(|| a.profile.display().to_string())?;
    let vehicle = Vehicle::load(&a.model.vehicle)?;
    let powertrain = Powertrain::load(&a.model.map, &vehicle.motor)?;
    let mut model = EnergyModel::new(&vehicle, &powertrain);
    model.penalty = TransientPenalty::with_fraction(a.model.penalty);
    let e = model.evaluate(&profile);
    let accel = profile
        .speeds_mps
        .windows(2)
        .map(|w| (w[1] - w[0]) / profile.dt_s);
    let (max_accel, max_decel) = accel.fold((0.0f64, 0.0f64), |(a, d), x| (a.max(x), d.max(-x)));
    let max_speed = profile.speeds_mps.iter().copied().fold(0.0, f64::max);
    if a.json {
        let rep = EvaluateReport {
            vehicle: &a.model.vehicle,
            map: &a.model.map,
            penalty_fraction: a.model.penalty,
            n_steps: profile.steps(),
            dt_s: profile.dt_s,
            energy: (&e).into(),
            max_speed_mps: max_speed,
            max_accel_mps2: max_accel,
            max_decel_mps2: max_decel,
        };
        return emit(&(serde_json::to_string_pretty(&rep)? + "\n"));
    }
    let mut s = String::new();
    let _ = writeln!(s, "vehicle             {}", vehicle.name);
    let _ = writeln!(s, "map                 {}", powertrain.name());
    if model.penalty.is_active() {
        let _ = writeln!(
            s,
            "transient penalty   {} %",
            100.0 * model.penalty.fraction
        );
    }
    let _ = writeln!(
        s,
        "profile             {} samples, Δt = {:.4} s, max speed {:.2} m/s, max accel {:.2} m/s², max decel {:.2} m/s²",
        profile.speeds_mps.len(),
        profile.dt_s,
        max_speed,
        max_accel,
        max_decel
    );
    let _ = writeln!(s, "total energy        {:.2} kWs", e.total_j / 1e3);
    let _ = writeln!(s, "drawn               {:.2} kWs", e.drawn_j / 1e3);
    let _ = writeln!(s, "recovered           {:.2} kWs", e.recovered_j / 1e3);
    if model.penalty.is_active() {
        let _ = writeln!(s, "of drawn, penalty   {:.2} kWs", e.penalty_j / 1e3);
    }
    let _ = writeln!(s, "friction brakes     {:.2} kWs", e.friction_brake_j / 1e3);
    let _ = writeln!(s, "distance            {:.3} m", e.distance_m);
    let _ = writeln!(s, "duration            {:.3} s", e.duration_s);
    let _ = writeln!(s, "envelope violations {} steps", e.envelope_violations);
    emit(&s)
}

/// Relative deviation of a time step from the first one that is still accepted (the
/// times may be printed with few decimals); Δt is then `(t_last − t_first)/N`.
const GRID_TOL: f64 = 1e-2;

/// Parses a speed profile: a header that names `time_s` and `speed_mps`, then one row
/// per sample. Blank lines and lines starting with `#` are skipped. Errors name the
/// 1-based line number.
pub fn parse_profile_csv(text: &str) -> Result<SpeedProfile> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = lines.next() else {
        bail!("empty file: expected a header `time_s,speed_mps`");
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |name: &str| cols.iter().position(|c| *c == name);
    let (Some(it), Some(iv)) = (find("time_s"), find("speed_mps")) else {
        bail!("line {hline}: the header must name the columns `time_s` and `speed_mps`, found `{header}`");
    };
    let mut rows: Vec<(usize, f64, f64)> = Vec::new();
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            bail!(
                "line {line}: expected {} columns as in the header, found {}",
                cols.len(),
                fields.len()
            );
        }
        let num = |i: usize, name: &str| -> Result<f64> {
            let v: f64 = fields[i].parse().map_err(|_| {
                anyhow::anyhow!("line {line}: {name} = `{}` is not a number", fields[i])
            })?;
            if !v.is_finite() {
                bail!("line {line}: {name} = {v} is not a finite number");
            }
            Ok(v)
        };
        let t = num(it, "time_s")?;
        let v = num(iv, "speed_mps")?;
        if v < 0.0 {
            bail!("line {line}: speed_mps = {v} is negative");
        }
        rows.push((line, t, v));
    }
    if rows.len() < 2 {
        bail!("need at least 2 samples, found {}", rows.len());
    }
    let step0 = rows[1].1 - rows[0].1;
    if step0 <= 0.0 {
        bail!(
            "line {}: time_s must increase (from {} to {})",
            rows[1].0,
            rows[0].1,
            rows[1].1
        );
    }
    for w in rows.windows(2) {
        let step = w[1].1 - w[0].1;
        if (step - step0).abs() > GRID_TOL * step0 {
            bail!(
                "line {}: time step {step} s (from time_s = {} to {}) differs from the first step {step0} s; \
                 the time step must be uniform",
                w[1].0,
                w[0].1,
                w[1].1
            );
        }
    }
    let n = rows.len() - 1;
    let dt = (rows[n].1 - rows[0].1) / n as f64;
    Ok(SpeedProfile::new(
        dt,
        rows.into_iter().map(|r| r.2).collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_uniform_profiles_with_extra_columns() {
        let p = parse_profile_csv("# comment\ntime_s,speed_mps,x\n0,0,1\n0.5,2,1\n\n1.0,0,1\n")
            .unwrap();
        assert_eq!(p.speeds_mps, vec![0.0, 2.0, 0.0]);
        assert!((p.dt_s - 0.5).abs() < 1e-12);
        // Columns in another order, times not starting at 0.
        let p = parse_profile_csv("speed_mps,time_s\n1,10\n2,11\n3,12\n").unwrap();
        assert_eq!(p.speeds_mps, vec![1.0, 2.0, 3.0]);
        assert!((p.dt_s - 1.0).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_line() {
        let err = |t: &str| parse_profile_csv(t).unwrap_err().to_string();
        assert!(err("time_s,speed_mps\n0,0\n0.5,1\n1.5,2\n2,0\n").contains("line 4"));
        assert!(err("time_s,speed_mps\n0,0\n0.5,NaN\n1,0\n").contains("line 3: speed_mps = NaN"));
        assert!(err("time_s,speed_mps\n0,0\n0.5,-1\n1,0\n")
            .contains("line 3: speed_mps = -1 is negative"));
        assert!(err("time_s,speed_mps\n0,0\n0.5,abc\n1,0\n").contains("line 3: speed_mps = `abc`"));
        assert!(err("time_s,speed_mps\n0,0\n0.5\n").contains("line 3: expected 2 columns"));
        assert!(err("t,v\n0,0\n").contains("line 1"));
        assert!(err("time_s,speed_mps\n0,0\n").contains("at least 2"));
        assert!(err("time_s,speed_mps\n1,0\n0,0\n").contains("must increase"));
    }
}
