//! A whole recorded drive read back from a bag, and its static report.
//!
//! [`DriveLog::from_bag`] collects, in seconds since the bag's first message,
//!
//! * the driven speed `v(t)` from the vehicle state topic (`VehicleState` or `Odometry`),
//! * the advised speed (`std_msgs/Float64`) and every advice (`SpeedProfile` with the
//!   `EnergyPrediction` published with it),
//! * the stops: each `StopTarget` whose id differs from the previous one's.
//!
//! The driven energy is recomputed with the single energy model, exactly as the advisor
//! accumulates `used_energy_j`: one step `ΔE_bat = E_bat([v_{i−1}, v_i], t_i − t_{i−1})`
//! per pair of consecutive valid states less than 5 s apart ([`DriveLog::driven_energy`]).
//! The per-segment table ([`DriveLog::segments`]) groups the advice as the replay does:
//! a segment starts with the first advice of a stop id (or after `ARRIVED`,
//! `STOP_PASSED`, `TIME_WENT_BACKWARDS`), its driven energy is the last advice's
//! `used_energy_j` and its first plan's energy `used + predicted` of its first advice
//! with a plan.
//!
//! [`figure`] draws the panels (speed with stops, cumulative energy against the typical
//! and predicted energies, operating points on the efficiency map) and [`html`] wraps
//! them with the table and the bag's warnings in one self-contained page. Nothing here
//! touches files.

use crate::advisor::AdviceStatus;
use crate::bag::{self, Bag};
use crate::energy::{EnergyModel, StepEnergy};
use crate::map::Powertrain;
use crate::msgs::{EnergyPrediction, Float64, Odometry, OdometryTracker, SpeedProfile};
use crate::msgs::{StopTarget, VehicleState};
use crate::report::{
    colour, draw_err, legend, operating_points_panel, padded, time_chart, FigureOptions,
    PointSeries, ReportError, LABEL_FONT,
};
use crate::settings::NodeSettings;
use crate::vehicle::MotorLimits;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Why a bag cannot be reported.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DriveError {
    /// The bag has no (decodable) message on the vehicle state topic.
    #[error("no {type_name} messages on {topic}: nothing to plot (set topics.vehicle_state / vehicle_state_type or remap the topic)")]
    NoVehicleState {
        /// The topic looked for.
        topic: String,
        /// The type expected.
        type_name: &'static str,
    },
}

/// The topics a drive is read from (resolved names).
#[derive(Debug, Clone, PartialEq)]
pub struct DriveTopics {
    /// `StopTarget`.
    pub stop_target: String,
    /// Vehicle state.
    pub vehicle_state: String,
    /// The vehicle state is `nav_msgs/Odometry` (else `VehicleState`).
    pub odometry: bool,
    /// `SpeedProfile`.
    pub speed_profile: String,
    /// `EnergyPrediction`.
    pub energy: String,
    /// The advised speed (`Float64`).
    pub advised_speed: String,
}

impl DriveTopics {
    /// The topics of the node's settings.
    pub fn from_settings(s: &NodeSettings) -> Self {
        Self {
            stop_target: s.resolved(&s.stop_target_topic),
            vehicle_state: s.resolved(&s.vehicle_state_topic),
            odometry: s.odometry_input,
            speed_profile: s.resolved(&s.speed_profile_topic),
            energy: s.resolved(&s.energy_topic),
            advised_speed: s.resolved(&s.advised_speed_topic),
        }
    }
}

/// A stop target that changed the stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopMark {
    /// Time, s since the bag's first message.
    pub t_s: f64,
    /// Stop id.
    pub stop_id: u32,
    /// Distance to the stop, m.
    pub distance_m: f64,
    /// Target average speed, m/s.
    pub avg_speed_mps: f64,
}

/// One advice as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct AdviceRecord {
    /// Time, s since the bag's first message.
    pub t_s: f64,
    /// Stop id (0: no segment).
    pub stop_id: u32,
    /// Status text (`OPTIMAL`, …).
    pub status: String,
    /// Energy used in the segment so far, J (NaN without its `EnergyPrediction`).
    pub used_energy_j: f64,
    /// Predicted energy to the stop, J.
    pub predicted_energy_j: f64,
    /// Typical profile's energy of the segment, J.
    pub typical_energy_j: f64,
}

/// The driven energy, step by step.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivenEnergy {
    /// Times of the cumulative energy, s (the valid states).
    pub times_s: Vec<f64>,
    /// Cumulative battery energy at `times_s`, J (first entry 0).
    pub cumulative_j: Vec<f64>,
    /// The energy of each counted step (operating point `ω`, `T`).
    pub steps: Vec<StepEnergy>,
}

impl DrivenEnergy {
    /// Cumulative energy at `t_s` (that of the last state at or before it), J.
    pub fn at(&self, t_s: f64) -> f64 {
        let k = self.times_s.partition_point(|&t| t <= t_s);
        if k == 0 {
            0.0
        } else {
            self.cumulative_j[k - 1]
        }
    }

    /// Total, J.
    pub fn total_j(&self) -> f64 {
        self.cumulative_j.last().copied().unwrap_or(0.0)
    }
}

/// One row of the per-segment table.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentRow {
    /// Stop id.
    pub stop_id: u32,
    /// Distance of the stop target that started it, m (NaN if none was seen).
    pub distance_m: f64,
    /// Its target average speed, m/s.
    pub avg_speed_mps: f64,
    /// Time of the first advice, s since the bag's first message.
    pub start_s: f64,
    /// Time of the last advice, s.
    pub end_s: f64,
    /// Energy used in the segment (the last advice's `used_energy_j`), J.
    pub driven_j: f64,
    /// The first plan's energy `used + predicted`, J (NaN without a plan).
    pub first_plan_j: f64,
    /// Typical energy, J.
    pub typical_j: f64,
    /// Advice count by status.
    pub status_counts: BTreeMap<String, u64>,
    /// The last status.
    pub outcome: String,
}

impl SegmentRow {
    /// Duration, s.
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }

    /// Driven energy below the typical, %.
    pub fn saving_pct(&self) -> f64 {
        100.0 * (1.0 - self.driven_j / self.typical_j)
    }
}

/// A drive read from a bag.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DriveLog {
    /// Log time of the bag's first message, ns (time 0 of every series).
    pub t0_ns: u64,
    /// Valid vehicle states `(t_s, v_mps)`.
    pub speed: Vec<(f64, f64)>,
    /// Advised speed `(t_s, v_mps)`.
    pub advised: Vec<(f64, f64)>,
    /// Stop changes.
    pub stops: Vec<StopMark>,
    /// Every advice.
    pub advice: Vec<AdviceRecord>,
    /// The advice topics read: the advisor's, or the `/recorded/…` copies of a replay's
    /// input.
    pub advice_topics: Vec<String>,
    /// The bag's warnings and what did not decode, one line each.
    pub warnings: Vec<String>,
}

const ALL_STATUSES: [AdviceStatus; 11] = [
    AdviceStatus::Optimal,
    AdviceStatus::Converging,
    AdviceStatus::FallbackPrevious,
    AdviceStatus::FallbackDefault,
    AdviceStatus::Unreachable,
    AdviceStatus::NoTarget,
    AdviceStatus::Stale,
    AdviceStatus::InvalidInput,
    AdviceStatus::StopPassed,
    AdviceStatus::TimeWentBackwards,
    AdviceStatus::Arrived,
];

fn status(name: &str) -> Option<AdviceStatus> {
    ALL_STATUSES.iter().copied().find(|s| s.as_str() == name)
}

/// The messages of `topic` (or, if it has none, of `/recorded<topic>`), with the topic
/// used.
fn messages_of<'a>(bag: &'a Bag, topic: &str) -> (Option<String>, Vec<&'a bag::BagMessage>) {
    let recorded = format!("/recorded/{}", topic.trim_start_matches('/'));
    for t in [topic, recorded.as_str()] {
        if let Some(c) = bag.connection(t) {
            let msgs: Vec<_> = bag.messages.iter().filter(|m| m.connection == c).collect();
            if !msgs.is_empty() {
                return (Some(t.to_string()), msgs);
            }
        }
    }
    (None, Vec::new())
}

/// Decodes every message, counting failures into `warnings`.
fn decode_all<T: serde::de::DeserializeOwned>(
    msgs: &[&bag::BagMessage],
    topic: &str,
    warnings: &mut Vec<String>,
) -> Vec<(u64, T)> {
    let mut out = Vec::with_capacity(msgs.len());
    let mut bad: Option<(usize, String)> = None;
    for m in msgs {
        match bag::decode::<T>(&m.data) {
            Ok(v) => out.push((m.log_time_ns, v)),
            Err(e) => bad.get_or_insert((0, e.to_string())).0 += 1,
        }
    }
    if let Some((n, first)) = bad {
        warnings.push(format!(
            "{n} message(s) on {topic} did not decode and were skipped (first: {first})"
        ));
    }
    out
}

impl DriveLog {
    /// Reads the drive from `bag`; fails only without any vehicle state.
    pub fn from_bag(bag: &Bag, topics: &DriveTopics) -> Result<Self, DriveError> {
        let t0_ns = bag.messages.first().map_or(0, |m| m.log_time_ns);
        let t = |ns: u64| (ns as f64 - t0_ns as f64) * 1e-9;
        let mut log = DriveLog {
            t0_ns,
            warnings: bag.warnings.clone(),
            ..Default::default()
        };
        // Vehicle states.
        let state_type = if topics.odometry {
            "nav_msgs/msg/Odometry"
        } else {
            "speed_advisor_msgs/msg/VehicleState"
        };
        let state_msgs: Vec<_> = bag
            .connection(&topics.vehicle_state)
            .map(|c| bag.messages.iter().filter(|m| m.connection == c).collect())
            .unwrap_or_default();
        if topics.odometry {
            let mut tracker = OdometryTracker::default();
            for (ns, m) in
                decode_all::<Odometry>(&state_msgs, &topics.vehicle_state, &mut log.warnings)
            {
                let s = tracker.to_advisor(&m);
                log.speed.push((t(ns), s.speed_mps));
            }
        } else {
            for (ns, m) in
                decode_all::<VehicleState>(&state_msgs, &topics.vehicle_state, &mut log.warnings)
            {
                log.speed.push((t(ns), m.speed_mps));
            }
        }
        // As the advisor: non-finite or out-of-range speeds are ignored.
        log.speed
            .retain(|&(_, v)| v.is_finite() && (0.0..=100.0).contains(&v));
        if log.speed.is_empty() {
            return Err(DriveError::NoVehicleState {
                topic: topics.vehicle_state.clone(),
                type_name: state_type,
            });
        }
        // Stops.
        let stop_msgs: Vec<_> = bag
            .connection(&topics.stop_target)
            .map(|c| bag.messages.iter().filter(|m| m.connection == c).collect())
            .unwrap_or_default();
        let mut last_id = None;
        for (ns, m) in decode_all::<StopTarget>(&stop_msgs, &topics.stop_target, &mut log.warnings)
        {
            if last_id != Some(m.stop_id) {
                log.stops.push(StopMark {
                    t_s: t(ns),
                    stop_id: m.stop_id,
                    distance_m: m.distance_m,
                    avg_speed_mps: m.avg_speed_mps,
                });
                last_id = Some(m.stop_id);
            }
        }
        // Advice.
        let (adv_topic, adv) = messages_of(bag, &topics.advised_speed);
        if let Some(tp) = adv_topic {
            log.advised = decode_all::<Float64>(&adv, &tp, &mut log.warnings)
                .into_iter()
                .map(|(ns, m)| (t(ns), m.data))
                .collect();
            log.advice_topics.push(tp);
        }
        let (sp_topic, sp) = messages_of(bag, &topics.speed_profile);
        let (ep_topic, ep) = messages_of(bag, &topics.energy);
        let profiles = match &sp_topic {
            Some(tp) => decode_all::<SpeedProfile>(&sp, tp, &mut log.warnings),
            None => {
                log.warnings.push(format!(
                    "no advice on {}: the per-segment table is empty",
                    topics.speed_profile
                ));
                Vec::new()
            }
        };
        let energies = match &ep_topic {
            Some(tp) => decode_all::<EnergyPrediction>(&ep, tp, &mut log.warnings),
            None => Vec::new(),
        };
        log.advice_topics.extend(sp_topic);
        log.advice_topics.extend(ep_topic);
        // Each SpeedProfile with the EnergyPrediction of the same advice (same log time
        // and stop id, published in the same order).
        let mut k = 0;
        for (ns, p) in profiles {
            while k < energies.len() && energies[k].0 < ns {
                k += 1;
            }
            let used = match energies.get(k) {
                Some((ens, e)) if *ens == ns && e.stop_id == p.stop_id => {
                    k += 1;
                    e.used_energy_j
                }
                _ => f64::NAN,
            };
            log.advice.push(AdviceRecord {
                t_s: t(ns),
                stop_id: p.stop_id,
                status: p.status,
                used_energy_j: used,
                predicted_energy_j: p.predicted_energy_j,
                typical_energy_j: p.typical_energy_j,
            });
        }
        Ok(log)
    }

    /// The driven energy by the energy model (see the module docs).
    pub fn driven_energy(&self, model: &EnergyModel<'_>) -> DrivenEnergy {
        let mut out = DrivenEnergy {
            times_s: Vec::with_capacity(self.speed.len()),
            cumulative_j: Vec::with_capacity(self.speed.len()),
            steps: Vec::new(),
        };
        let mut acc = 0.0;
        let mut prev: Option<(f64, f64)> = None;
        for &(t, v) in &self.speed {
            if let Some((t0, v0)) = prev {
                let dt = t - t0;
                if dt > 0.0 && dt < 5.0 {
                    let e = model.evaluate(&crate::SpeedProfile::new(dt, vec![v0, v]));
                    if e.total_j.is_finite() {
                        acc += e.total_j;
                    }
                    out.steps.extend(e.steps);
                }
            }
            out.times_s.push(t);
            out.cumulative_j.push(acc);
            prev = Some((t, v));
        }
        out
    }

    /// The per-segment table (see the module docs).
    pub fn segments(&self) -> Vec<SegmentRow> {
        let mut rows: Vec<SegmentRow> = Vec::new();
        for a in &self.advice {
            if a.stop_id == 0 {
                continue;
            }
            let new = rows.last().is_none_or(|s| {
                s.stop_id != a.stop_id
                    || matches!(
                        status(&s.outcome),
                        Some(
                            AdviceStatus::Arrived
                                | AdviceStatus::StopPassed
                                | AdviceStatus::TimeWentBackwards
                        )
                    )
            });
            if new {
                let mark = self
                    .stops
                    .iter()
                    .rev()
                    .find(|m| m.stop_id == a.stop_id && m.t_s <= a.t_s + 1e-9);
                rows.push(SegmentRow {
                    stop_id: a.stop_id,
                    distance_m: mark.map_or(f64::NAN, |m| m.distance_m),
                    avg_speed_mps: mark.map_or(f64::NAN, |m| m.avg_speed_mps),
                    start_s: a.t_s,
                    end_s: a.t_s,
                    driven_j: 0.0,
                    first_plan_j: f64::NAN,
                    typical_j: a.typical_energy_j,
                    status_counts: BTreeMap::new(),
                    outcome: a.status.clone(),
                });
            }
            let Some(s) = rows.last_mut() else { continue };
            s.end_s = a.t_s;
            if a.used_energy_j.is_finite() {
                s.driven_j = a.used_energy_j;
            }
            s.outcome = a.status.clone();
            *s.status_counts.entry(a.status.clone()).or_insert(0) += 1;
            if s.first_plan_j.is_nan() && status(&a.status).is_some_and(|st| st.has_plan()) {
                s.first_plan_j = a.used_energy_j + a.predicted_energy_j;
            }
        }
        rows
    }

    /// Duration from the first to the last message read, s.
    pub fn duration_s(&self) -> f64 {
        let last = |v: &[(f64, f64)]| v.last().map_or(0.0, |p| p.0);
        last(&self.speed)
            .max(last(&self.advised))
            .max(self.advice.last().map_or(0.0, |a| a.t_s))
    }
}

/// Size of the drive figure.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveFigureOptions {
    /// Width, px.
    pub width_px: u32,
    /// Height, px (the speed panel on top, energy and map below).
    pub height_px: u32,
    /// The efficiency map's resolution and bands.
    pub map: FigureOptions,
}

impl Default for DriveFigureOptions {
    fn default() -> Self {
        Self {
            width_px: 1400,
            height_px: 900,
            map: FigureOptions::default(),
        }
    }
}

/// The drive's panels in one SVG document: (a) driven and advised speed with the stops,
/// (b) cumulative driven energy with each segment's typical and predicted totals, (c) the
/// driven operating points on the efficiency map.
///
/// ```
/// use speed_advisor::{drive, energy::EnergyModel, map::Powertrain, Vehicle};
/// let car = Vehicle::load("type1").unwrap();
/// let pt = Powertrain::load("type2", &car.motor).unwrap();
/// let log = drive::DriveLog {
///     speed: vec![(0.0, 0.0), (1.0, 2.0), (2.0, 4.0), (3.0, 2.0), (4.0, 0.0)],
///     ..Default::default()
/// };
/// let e = log.driven_energy(&EnergyModel::new(&car, &pt));
/// let svg = drive::figure("demo", &log, &e, &[], &pt, &car.motor, &Default::default()).unwrap();
/// assert!(svg.starts_with("<svg") && svg.contains("Torque (N·m)"));
/// ```
pub fn figure(
    title: &str,
    log: &DriveLog,
    energy: &DrivenEnergy,
    segments: &[SegmentRow],
    powertrain: &Powertrain,
    motor: &MotorLimits,
    options: &DriveFigureOptions,
) -> Result<String, ReportError> {
    if log.speed.is_empty() {
        return Err(ReportError::NoTraces);
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (options.width_px, options.height_px))
            .into_drawing_area();
        draw_err(root.fill(&WHITE))?;
        let body = draw_err(root.titled(title, ("sans-serif", 20)))?;
        let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 * 9 / 20);
        speed_panel(&top, log)?;
        let halves = bottom.split_evenly((1, 2));
        energy_panel(&halves[0], log, energy, segments)?;
        let points = PointSeries {
            label: "driven",
            points: energy
                .steps
                .iter()
                .map(|s| (s.omega_rad_s, s.torque_nm))
                .collect(),
        };
        operating_points_panel(
            &halves[1],
            &format!("(c) Operating points on map {}", powertrain.name()),
            powertrain,
            motor,
            &[points],
            &options.map,
        )?;
        draw_err(root.present())?;
    }
    Ok(svg)
}

fn speed_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    log: &DriveLog,
) -> Result<(), ReportError> {
    let t_max = log.duration_s().max(1e-9);
    let v_max = log
        .speed
        .iter()
        .chain(&log.advised)
        .map(|p| p.1)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let (_, v_hi) = padded(0.0, v_max, 0.12);
    let mut chart = time_chart(
        area,
        "(a) Speed and stops",
        t_max,
        (0.0, v_hi),
        50,
        "Speed (m/s)",
        1,
    )?;
    let stop_style = RGBColor(120, 120, 120).stroke_width(1);
    for m in &log.stops {
        draw_err(chart.draw_series(std::iter::once(PathElement::new(
            vec![(m.t_s, 0.0), (m.t_s, v_hi)],
            stop_style,
        ))))?;
        draw_err(chart.draw_series(std::iter::once(Text::new(
            format!("stop {}", m.stop_id),
            (m.t_s, v_hi),
            LABEL_FONT.into_font().color(&RGBColor(90, 90, 90)),
        ))))?;
    }
    let driven = colour(1).stroke_width(2);
    draw_err(chart.draw_series(LineSeries::new(log.speed.iter().copied(), driven)))?
        .label("vehicle speed")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], driven));
    if !log.advised.is_empty() {
        let advised = colour(2).stroke_width(2);
        // One line per run of advice; gaps over 2 s (no segment) are not bridged.
        let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
        for &p in log.advised.iter().filter(|p| p.1.is_finite()) {
            match runs.last_mut() {
                Some(r) if r.last().is_some_and(|q| p.0 - q.0 <= 2.0) => r.push(p),
                _ => runs.push(vec![p]),
            }
        }
        for (i, r) in runs.into_iter().enumerate() {
            let s = draw_err(chart.draw_series(LineSeries::new(r, advised)))?;
            if i == 0 {
                s.label("advised speed")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], advised));
            }
        }
    }
    if !log.stops.is_empty() {
        draw_err(chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>()))?
            .label("new stop target")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x + 10, y - 6), (x + 10, y + 6)], stop_style)
            });
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

fn energy_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    log: &DriveLog,
    energy: &DrivenEnergy,
    segments: &[SegmentRow],
) -> Result<(), ReportError> {
    let t_max = log.duration_s().max(1e-9);
    let kws = |j: f64| j / 1e3;
    let driven: Vec<(f64, f64)> = energy
        .times_s
        .iter()
        .zip(&energy.cumulative_j)
        .map(|(&t, &e)| (t, kws(e)))
        .collect();
    // Per segment, offset by the driven energy at its start.
    let mut typical = Vec::new();
    let mut predicted = Vec::new();
    for s in segments {
        let base = energy.at(s.start_s);
        if s.typical_j.is_finite() {
            typical.push(vec![
                (s.start_s, kws(base + s.typical_j)),
                (s.end_s, kws(base + s.typical_j)),
            ]);
        }
        let pts: Vec<(f64, f64)> = log
            .advice
            .iter()
            .filter(|a| {
                a.stop_id == s.stop_id
                    && a.t_s >= s.start_s
                    && a.t_s <= s.end_s
                    && status(&a.status).is_some_and(|st| st.has_plan())
            })
            .map(|a| (a.t_s, kws(base + a.used_energy_j + a.predicted_energy_j)))
            .filter(|p| p.1.is_finite())
            .collect();
        predicted.push(pts);
    }
    let all = driven
        .iter()
        .chain(typical.iter().flatten())
        .chain(predicted.iter().flatten())
        .map(|p| p.1);
    let (lo, hi) = all.fold((0.0_f64, 0.0_f64), |(l, h), v| (l.min(v), h.max(v)));
    let (y_lo, y_hi) = padded(lo, hi, 0.06);
    let mut chart = time_chart(
        area,
        "(b) Cumulative battery energy",
        t_max,
        (y_lo, y_hi),
        60,
        "Battery energy (kWs)",
        0,
    )?;
    let typ_style = colour(0).stroke_width(2);
    for (i, seg) in typical.iter().enumerate() {
        let s = draw_err(chart.draw_series(LineSeries::new(seg.iter().copied(), typ_style)))?;
        if i == 0 {
            s.label("typical profile, per segment")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], typ_style));
        }
    }
    let pred_style = colour(3).filled();
    let mut labelled = false;
    for seg in &predicted {
        if seg.is_empty() {
            continue;
        }
        let s = draw_err(chart.draw_series(seg.iter().map(|&p| Circle::new(p, 2, pred_style))))?;
        if !labelled {
            labelled = true;
            s.label("predicted total (used + predicted)")
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, pred_style));
        }
    }
    let drv_style = colour(1).stroke_width(2);
    draw_err(chart.draw_series(LineSeries::new(driven.iter().copied(), drv_style)))?
        .label(format!("driven ({:.2} kWs)", kws(energy.total_j())))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], drv_style));
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

/// Escapes text for HTML.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn num(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "–".into()
    }
}

/// What the page says about the drive besides the figure.
#[derive(Debug, Clone, PartialEq)]
pub struct PageInfo<'a> {
    /// Page title.
    pub title: &'a str,
    /// The input, as the user named it.
    pub source: &'a str,
    /// Vehicle preset or file.
    pub vehicle: &'a str,
    /// Map preset or file.
    pub map: &'a str,
}

/// A self-contained HTML page: the `figure_svg` inline, the per-segment table, the advice
/// counts and the warnings (inline CSS, no script, no external resource).
pub fn html(
    info: &PageInfo<'_>,
    log: &DriveLog,
    energy: &DrivenEnergy,
    segments: &[SegmentRow],
    figure_svg: &str,
) -> String {
    let mut o = String::new();
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>\n\
         body{{font-family:sans-serif;margin:1.5em auto;max-width:1440px;padding:0 1em;color:#222}}\n\
         h1{{font-size:1.4em}} h2{{font-size:1.1em;margin-top:1.5em}}\n\
         svg{{max-width:100%;height:auto;display:block}}\n\
         table{{border-collapse:collapse;font-size:.9em}}\n\
         th,td{{border:1px solid #ccc;padding:.25em .6em;text-align:right}}\n\
         th{{background:#f3f3f3}} td.l,th.l{{text-align:left}}\n\
         tfoot td{{font-weight:bold}} .warn{{color:#a40}} .meta{{color:#555}}\n\
         </style>\n</head>\n<body>\n<h1>{}</h1>\n",
        esc(info.title),
        esc(info.title)
    );
    let _ = writeln!(
        o,
        "<p class=\"meta\">Bag <code>{}</code>; vehicle <code>{}</code>, map <code>{}</code>; {:.1} s, {} vehicle states, {} advice, {} stops. Energies are battery energies in kWs (= kJ); the driven energy is recomputed from the speed trace with the energy model ({:.2} kWs in total).</p>",
        esc(info.source),
        esc(info.vehicle),
        esc(info.map),
        log.duration_s(),
        log.speed.len(),
        log.advice.len(),
        log.stops.len(),
        energy.total_j() / 1e3
    );
    if !log.warnings.is_empty() {
        let _ = writeln!(o, "<h2 class=\"warn\">Warnings</h2>\n<ul class=\"warn\">");
        for w in &log.warnings {
            let _ = writeln!(o, "<li>{}</li>", esc(w));
        }
        let _ = writeln!(o, "</ul>");
    }
    let _ = writeln!(o, "<h2>Figure</h2>\n{}", figure_svg.trim());
    let _ = writeln!(
        o,
        "<h2>Segments</h2>\n<table id=\"segments\">\n<thead><tr><th>stop</th><th>distance m</th><th>duration s</th>\
         <th>driven kWs</th><th>first plan kWs</th><th>typical kWs</th><th>saving %</th><th class=\"l\">statuses</th>\
         <th class=\"l\">outcome</th></tr></thead>\n<tbody>"
    );
    let (mut d, mut p, mut t) = (0.0, 0.0, 0.0);
    for s in segments {
        let counts: Vec<String> = s
            .status_counts
            .iter()
            .map(|(k, v)| format!("{} {v}", esc(k)))
            .collect();
        let _ = writeln!(
            o,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            s.stop_id,
            num(s.distance_m, 1),
            num(s.duration_s(), 1),
            num(s.driven_j / 1e3, 2),
            num(s.first_plan_j / 1e3, 2),
            num(s.typical_j / 1e3, 2),
            num(s.saving_pct(), 1),
            counts.join(", "),
            esc(&s.outcome)
        );
        if s.first_plan_j.is_finite() && s.typical_j > 0.0 {
            d += s.driven_j;
            p += s.first_plan_j;
            t += s.typical_j;
        }
    }
    let _ = writeln!(
        o,
        "</tbody>\n<tfoot><tr><td class=\"l\">total</td><td></td><td></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td></td><td></td></tr></tfoot>\n</table>",
        num(d / 1e3, 2),
        num(p / 1e3, 2),
        num(t / 1e3, 2),
        num(100.0 * (1.0 - d / t), 1)
    );
    let mut all: BTreeMap<&str, u64> = BTreeMap::new();
    for a in &log.advice {
        *all.entry(a.status.as_str()).or_insert(0) += 1;
    }
    let counts: Vec<String> = all.iter().map(|(k, v)| format!("{} {v}", esc(k))).collect();
    let _ = writeln!(
        o,
        "<p class=\"meta\">All advice by status: {}. Advice read from {}.</p>\n</body>\n</html>",
        if counts.is_empty() {
            "none".to_string()
        } else {
            counts.join(", ")
        },
        if log.advice_topics.is_empty() {
            "no topic".to_string()
        } else {
            log.advice_topics
                .iter()
                .map(|t| format!("<code>{}</code>", esc(t)))
                .collect::<Vec<_>>()
                .join(", ")
        }
    );
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Vehicle;

    fn log() -> DriveLog {
        let rec = |t: f64, st: &str, used: f64| AdviceRecord {
            t_s: t,
            stop_id: 7,
            status: st.into(),
            used_energy_j: used,
            predicted_energy_j: 1000.0,
            typical_energy_j: 3000.0,
        };
        DriveLog {
            speed: (0..=20)
                .map(|k| {
                    (
                        k as f64 * 0.5,
                        5.0 * (std::f64::consts::PI * k as f64 / 20.0).sin(),
                    )
                })
                .collect(),
            advised: vec![(0.0, 3.0), (5.0, 4.0)],
            stops: vec![StopMark {
                t_s: 0.0,
                stop_id: 7,
                distance_m: 30.0,
                avg_speed_mps: 3.0,
            }],
            advice: vec![
                rec(0.0, "OPTIMAL", 0.0),
                rec(5.0, "OPTIMAL", 800.0),
                rec(10.0, "ARRIVED", 1500.0),
            ],
            ..Default::default()
        }
    }

    #[test]
    fn segments_group_advice_like_the_replay() {
        let s = log().segments();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].distance_m, 30.0);
        assert!((s[0].duration_s() - 10.0).abs() < 1e-12);
        assert_eq!(s[0].driven_j, 1500.0);
        assert_eq!(s[0].first_plan_j, 1000.0);
        assert_eq!(s[0].status_counts["OPTIMAL"], 2);
        assert_eq!(s[0].outcome, "ARRIVED");
        assert!((s[0].saving_pct() - 50.0).abs() < 1e-9);
    }

    #[test]
    fn driven_energy_is_the_sum_of_pairwise_steps() {
        let car = Vehicle::load("type1").unwrap();
        let pt = Powertrain::load("type2", &car.motor).unwrap();
        let model = EnergyModel::new(&car, &pt);
        let l = log();
        let e = l.driven_energy(&model);
        let whole = model.evaluate(&crate::SpeedProfile::new(
            0.5,
            l.speed.iter().map(|p| p.1).collect(),
        ));
        // A uniform trace: pairwise steps are the steps of the whole profile.
        assert!((e.total_j() - whole.total_j).abs() < 1e-6 * whole.total_j.abs().max(1.0));
        assert_eq!(e.steps.len(), 20);
        assert_eq!(e.at(-1.0), 0.0);
    }

    #[test]
    fn figure_and_page_are_self_contained() {
        let car = Vehicle::load("type1").unwrap();
        let pt = Powertrain::load("type2", &car.motor).unwrap();
        let mut l = log();
        l.warnings.push("truncated <here>".into());
        let e = l.driven_energy(&EnergyModel::new(&car, &pt));
        let segs = l.segments();
        let svg = figure("t", &l, &e, &segs, &pt, &car.motor, &Default::default()).unwrap();
        for s in [
            "(a) Speed and stops",
            "(b) Cumulative battery energy",
            "stop 7",
            "advised speed",
        ] {
            assert!(svg.contains(s), "missing {s}");
        }
        let info = PageInfo {
            title: "t",
            source: "bag",
            vehicle: "type1",
            map: "type2",
        };
        let page = html(&info, &l, &e, &segs, &svg);
        assert!(page.contains("<svg") && page.contains("truncated &lt;here&gt;"));
        assert!(!page.contains("<script") && !page.contains("<link") && !page.contains("src="));
        assert_eq!(page.matches("<tr><td>").count(), 1);
    }
}
