//! Figures as SVG text: the paper's three panels for one trip (Fig. 2–8).
//!
//! [`three_panels`] draws, side by side,
//!
//! * **(a)** speed `v(t)` (m/s) of every trace over time (s),
//! * **(b)** cumulative battery energy `Σ_{k<n} ΔE_bat[k]` (kWs) over time — the
//!   [`EnergyBreakdown::cumulative_j`] of each trace, i.e. the project's energy model,
//! * **(c)** the operating points `(ω_n, T_n)` of every step (motor speed in rpm, torque in
//!   N·m) over the powertrain's efficiency drawn as filled contour bands, with the motor's
//!   traction and regenerative envelopes `T = min(T_peak, P_peak/ω)`,
//!   `T = −min(T_reg, P_reg/ω)` and a colour bar.
//!
//! For a loss model the map shows [`Powertrain::equivalent_efficiency`]. Nothing here
//! touches files: the functions return the SVG document as a `String`.

use crate::energy::EnergyBreakdown;
use crate::map::Powertrain;
use crate::profile::SpeedProfile;
use crate::study::Comparison;
use crate::vehicle::MotorLimits;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Display;

/// Why a figure could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// There is nothing to draw.
    #[error("figure: no trace to draw")]
    NoTraces,
    /// A trace's energy has not one step per profile step.
    #[error(
        "figure: trace `{label}` has {steps} energy steps for a profile of {profile_steps} steps"
    )]
    Mismatch {
        /// The trace's label.
        label: String,
        /// Steps in its energy breakdown.
        steps: usize,
        /// Steps of its profile.
        profile_steps: usize,
    },
    /// The drawing backend failed.
    #[error("figure: drawing failed: {0}")]
    Draw(String),
}

/// One profile to draw, with its energy by the energy model.
#[derive(Debug, Clone, Copy)]
pub struct Trace<'a> {
    /// Legend text.
    pub label: &'a str,
    /// The speed profile.
    pub profile: &'a SpeedProfile,
    /// Its energy (per step), from [`EnergyModel::evaluate`](crate::energy::EnergyModel::evaluate).
    pub energy: &'a EnergyBreakdown,
}

/// Size and resolution of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureOptions {
    /// Width of the whole figure, px.
    pub width_px: u32,
    /// Height of the whole figure, px.
    pub height_px: u32,
    /// Cells of the efficiency map along the speed axis.
    pub map_cells_speed: usize,
    /// Cells of the efficiency map along the torque axis.
    pub map_cells_torque: usize,
    /// Number of colour bands of the efficiency map.
    pub map_bands: usize,
}

impl Default for FigureOptions {
    fn default() -> Self {
        Self {
            width_px: 1650,
            height_px: 520,
            map_cells_speed: 120,
            map_cells_torque: 100,
            map_bands: 12,
        }
    }
}

pub(crate) const LABEL_FONT: (&str, u32) = ("sans-serif", 12);
pub(crate) const DESC_FONT: (&str, u32) = ("sans-serif", 13);
pub(crate) const LIGHT_GRID: RGBColor = RGBColor(238, 238, 238);

const RPM_PER_RAD_S: f64 = 30.0 / std::f64::consts::PI;

/// Colours of the traces, in order (the first is the typical baseline, the second the
/// optimum).
const TRACE_COLOURS: [RGBColor; 5] = [
    RGBColor(214, 39, 40),
    RGBColor(0, 0, 0),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

pub(crate) fn colour(i: usize) -> RGBColor {
    TRACE_COLOURS[i % TRACE_COLOURS.len()]
}

/// Light (low efficiency) to blue (high efficiency).
fn heat(u: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 4] = [
        (0.0, [255.0, 247.0, 236.0]),
        (0.35, [253.0, 212.0, 158.0]),
        (0.7, [158.0, 202.0, 225.0]),
        (1.0, [49.0, 130.0, 189.0]),
    ];
    let u = if u.is_finite() {
        u.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let k = STOPS
        .iter()
        .position(|s| s.0 >= u)
        .unwrap_or(STOPS.len() - 1)
        .max(1);
    let (a, b) = (STOPS[k - 1], STOPS[k]);
    let f = if b.0 > a.0 {
        (u - a.0) / (b.0 - a.0)
    } else {
        0.0
    };
    let c = |i: usize| (a.1[i] + f * (b.1[i] - a.1[i])).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

pub(crate) fn draw_err<T, E: Display>(r: Result<T, E>) -> Result<T, ReportError> {
    r.map_err(|e| ReportError::Draw(e.to_string()))
}

/// Pads a data range so that a flat series still gets an axis.
pub(crate) fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let span = hi - lo;
    if span <= 1e-12 {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo - frac * span, hi + frac * span)
    }
}

/// The paper's three panels (speed, cumulative energy, operating points on the map) of
/// `traces`, side by side in one SVG document under `title`.
///
/// ```
/// use speed_advisor::{energy::EnergyModel, map::Powertrain, report, SpeedProfile, Vehicle};
/// let car = Vehicle::load("type1").unwrap();
/// let pt = Powertrain::load("type2", &car.motor).unwrap();
/// let p = SpeedProfile::new(1.0, vec![0.0, 3.0, 6.0, 6.0, 3.0, 0.0]);
/// let e = EnergyModel::new(&car, &pt).evaluate(&p);
/// let trace = report::Trace { label: "demo", profile: &p, energy: &e };
/// let svg = report::three_panels("demo", &pt, &car.motor, &[trace], &Default::default()).unwrap();
/// assert!(svg.starts_with("<svg") && svg.contains("Torque (N·m)"));
/// ```
pub fn three_panels(
    title: &str,
    powertrain: &Powertrain,
    motor: &MotorLimits,
    traces: &[Trace<'_>],
    options: &FigureOptions,
) -> Result<String, ReportError> {
    if traces.is_empty() {
        return Err(ReportError::NoTraces);
    }
    for t in traces {
        if t.energy.steps.len() != t.profile.steps() {
            return Err(ReportError::Mismatch {
                label: t.label.to_string(),
                steps: t.energy.steps.len(),
                profile_steps: t.profile.steps(),
            });
        }
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (options.width_px, options.height_px))
            .into_drawing_area();
        draw_err(root.fill(&WHITE))?;
        let body = draw_err(root.titled(title, ("sans-serif", 20)))?;
        let panels = body.split_evenly((1, 3));
        speed_panel(&panels[0], traces)?;
        energy_panel(&panels[1], traces)?;
        map_panel(&panels[2], powertrain, motor, traces, options)?;
        draw_err(root.present())?;
    }
    Ok(svg)
}

/// [`three_panels`] of a study comparison: the typical baseline and the optimum, titled
/// with the trip and both energies.
pub fn comparison_figure(c: &Comparison, heading: &str) -> Result<String, ReportError> {
    let p = &c.problem;
    let penalty = if p.request.penalty.is_active() {
        format!(", penalty {} %", 100.0 * p.request.penalty.fraction)
    } else {
        String::new()
    };
    let title = format!(
        "{heading}: {} m in {:.1} s (v_avg {:.2} m/s{penalty}), typical {:.2} kWs, optimal {:.2} kWs, saving {:.2} %",
        p.distance_m(),
        p.duration_s(),
        p.distance_m() / p.duration_s(),
        c.typical_kws(),
        c.optimal_kws(),
        c.saving_pct()
    );
    let typical_label = format!("typical ({})", c.typical.cycle_name);
    let traces = [
        Trace {
            label: &typical_label,
            profile: &c.typical.profile,
            energy: &c.typical_energy,
        },
        Trace {
            label: "optimal",
            profile: &c.plan.result.profile,
            energy: &c.plan.result.energy,
        },
    ];
    three_panels(
        &title,
        &p.powertrain,
        &p.vehicle.motor,
        &traces,
        &FigureOptions::default(),
    )
}

/// Draws the series labels of `chart` at `position`, in the style of every legend of
/// the project's figures (here and in [`crate::drive`]).
pub(crate) fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    position: SeriesLabelPosition,
) -> Result<(), ReportError> {
    draw_err(
        chart
            .configure_series_labels()
            .position(position)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(LABEL_FONT)
            .draw(),
    )
}

fn line_style(i: usize) -> ShapeStyle {
    colour(i).stroke_width(2)
}

/// A titled chart of time (s, 0 … `t_max`) against `y_desc` over `y`, in the style of
/// every time panel of the project's figures (here and in [`crate::drive`]); the y labels
/// get `y_decimals` decimals and `y_label_area` pixels.
pub(crate) fn time_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    t_max: f64,
    y: (f64, f64),
    y_label_area: u32,
    y_desc: &str,
    y_decimals: usize,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, ReportError> {
    let mut chart = draw_err(
        ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(y_label_area)
            .build_cartesian_2d(0.0..t_max, y.0..y.1),
    )?;
    let y_fmt = |v: &f64| format!("{v:.y_decimals$}");
    draw_err(
        chart
            .configure_mesh()
            .label_style(LABEL_FONT)
            .axis_desc_style(DESC_FONT)
            .light_line_style(LIGHT_GRID)
            .max_light_lines(2)
            .x_desc("Time (s)")
            .y_desc(y_desc)
            .y_label_formatter(&y_fmt)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .draw(),
    )?;
    Ok(chart)
}

fn speed_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    traces: &[Trace<'_>],
) -> Result<(), ReportError> {
    let t_max = traces
        .iter()
        .map(|t| t.profile.duration_s())
        .fold(0.0, f64::max);
    let v_max = traces
        .iter()
        .flat_map(|t| t.profile.speeds_mps.iter().copied())
        .fold(0.0, f64::max);
    let (_, v_hi) = padded(0.0, v_max, 0.08);
    let mut chart = time_chart(
        area,
        "(a) Speed profiles",
        t_max.max(1e-9),
        (0.0, v_hi),
        50,
        "Speed (m/s)",
        1,
    )?;
    for (i, t) in traces.iter().enumerate() {
        let dt = t.profile.dt_s;
        let pts = t
            .profile
            .speeds_mps
            .iter()
            .enumerate()
            .map(|(k, &v)| (k as f64 * dt, v));
        let style = line_style(i);
        draw_err(chart.draw_series(LineSeries::new(pts, style)))?
            .label(t.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

fn energy_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    traces: &[Trace<'_>],
) -> Result<(), ReportError> {
    let t_max = traces
        .iter()
        .map(|t| t.profile.duration_s())
        .fold(0.0, f64::max);
    let cums: Vec<Vec<f64>> = traces
        .iter()
        .map(|t| t.energy.cumulative_j().iter().map(|e| e / 1e3).collect())
        .collect();
    let lo = cums.iter().flatten().copied().fold(0.0, f64::min);
    let hi = cums.iter().flatten().copied().fold(0.0, f64::max);
    let (y_lo, y_hi) = padded(lo, hi, 0.06);
    let mut chart = time_chart(
        area,
        "(b) Cumulative battery energy",
        t_max.max(1e-9),
        (y_lo, y_hi),
        60,
        "Battery energy (kWs)",
        0,
    )?;
    for (i, (t, cum)) in traces.iter().zip(&cums).enumerate() {
        let dt = t.profile.dt_s;
        let pts = cum.iter().enumerate().map(|(k, &e)| (k as f64 * dt, e));
        let style = line_style(i);
        let label = format!("{} ({:.2} kWs)", t.label, t.energy.total_j / 1e3);
        draw_err(chart.draw_series(LineSeries::new(pts, style)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

/// Efficiency sampled at cell centres and merged into runs of equal band along speed:
/// `(rpm_lo, rpm_hi, t_lo, t_hi, band)`.
struct Bands {
    runs: Vec<(f64, f64, f64, f64, usize)>,
    eta_lo: f64,
    eta_hi: f64,
    n: usize,
}

fn map_bands(pt: &Powertrain, omega_hi: f64, t_max: f64, opts: &FigureOptions) -> Bands {
    let (nw, nt) = (opts.map_cells_speed.max(1), opts.map_cells_torque.max(1));
    let n = opts.map_bands.max(1);
    let dw = omega_hi / nw as f64;
    let dtq = 2.0 * t_max / nt as f64;
    let eta: Vec<Vec<f64>> = (0..nt)
        .map(|j| {
            let t = -t_max + (j as f64 + 0.5) * dtq;
            (0..nw)
                .map(|i| pt.equivalent_efficiency((i as f64 + 0.5) * dw, t))
                .collect()
        })
        .collect();
    let eta_lo = eta.iter().flatten().copied().fold(f64::INFINITY, f64::min);
    let eta_hi = eta
        .iter()
        .flatten()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let band = |e: f64| {
        if eta_hi - eta_lo <= 1e-12 {
            n - 1
        } else {
            (((e - eta_lo) / (eta_hi - eta_lo) * n as f64).floor() as usize).min(n - 1)
        }
    };
    let mut runs = Vec::new();
    for (j, row) in eta.iter().enumerate() {
        let t0 = -t_max + j as f64 * dtq;
        let mut start = 0;
        while start < nw {
            let b = band(row[start]);
            let mut end = start + 1;
            while end < nw && band(row[end]) == b {
                end += 1;
            }
            runs.push((
                start as f64 * dw * RPM_PER_RAD_S,
                end as f64 * dw * RPM_PER_RAD_S,
                t0,
                t0 + dtq,
                b,
            ));
            start = end;
        }
    }
    Bands {
        runs,
        eta_lo,
        eta_hi,
        n,
    }
}

impl Bands {
    fn colour(&self, b: usize) -> RGBColor {
        heat(if self.n > 1 {
            b as f64 / (self.n - 1) as f64
        } else {
            1.0
        })
    }
}

fn map_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pt: &Powertrain,
    motor: &MotorLimits,
    traces: &[Trace<'_>],
    opts: &FigureOptions,
) -> Result<(), ReportError> {
    let series: Vec<PointSeries<'_>> = traces
        .iter()
        .map(|t| PointSeries {
            label: t.label,
            points: t
                .energy
                .steps
                .iter()
                .map(|s| (s.omega_rad_s, s.torque_nm))
                .collect(),
        })
        .collect();
    let caption = format!("(c) Operating points on map {}", pt.name());
    operating_points_panel(area, &caption, pt, motor, &series, opts)
}

/// Operating points `(ω, T)` (rad/s, N·m) of one series for [`operating_points_panel`].
pub(crate) struct PointSeries<'a> {
    /// Legend text.
    pub label: &'a str,
    /// `(ω_n, T_n)` per step.
    pub points: Vec<(f64, f64)>,
}

/// The operating points of `series` (the i-th in [`colour`]`(i)`) over the banded
/// efficiency map, the motor envelopes and a colour bar, captioned `caption`.
pub(crate) fn operating_points_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    pt: &Powertrain,
    motor: &MotorLimits,
    series: &[PointSeries<'_>],
    opts: &FigureOptions,
) -> Result<(), ReportError> {
    let (main, bar) = area.split_horizontally(area.dim_in_pixel().0.saturating_sub(80));
    let omega_max = pt.omega_max();
    let t_max = pt.torque_max();
    let seen = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .filter(|w| w.is_finite())
        .fold(0.0, f64::max);
    // Zoom to the speeds the traces use (at least 30 % of the range).
    let omega_hi = (1.25 * seen).max(0.3 * omega_max).min(omega_max);
    let bands = map_bands(pt, omega_hi, t_max, opts);
    let rpm_hi = omega_hi * RPM_PER_RAD_S;
    let mut chart = draw_err(
        ChartBuilder::on(&main)
            .caption(caption, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..rpm_hi, -t_max..t_max),
    )?;
    draw_err(
        chart.draw_series(bands.runs.iter().map(|&(x0, x1, y0, y1, b)| {
            Rectangle::new([(x0, y0), (x1, y1)], bands.colour(b).filled())
        })),
    )?;
    draw_err(
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style(LABEL_FONT)
            .axis_desc_style(DESC_FONT)
            .x_desc("Motor speed (rpm)")
            .y_desc("Torque (N·m)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw(),
    )?;
    // Envelopes.
    let env: Vec<f64> = (0..=200).map(|k| omega_hi * k as f64 / 200.0).collect();
    let trac = |w: f64| {
        if w > 0.0 {
            motor.peak_torque_nm.min(motor.peak_power_w / w)
        } else {
            motor.peak_torque_nm
        }
    };
    let regen = |w: f64| {
        if w > 0.0 {
            motor.regen_torque_nm.min(motor.regen_power_w / w)
        } else {
            motor.regen_torque_nm
        }
    };
    let grey = RGBColor(90, 90, 90).stroke_width(1);
    draw_err(chart.draw_series(LineSeries::new(
        env.iter().map(|&w| (w * RPM_PER_RAD_S, trac(w).min(t_max))),
        grey,
    )))?
    .label("motor envelope")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
    draw_err(
        chart.draw_series(LineSeries::new(
            env.iter()
                .map(|&w| (w * RPM_PER_RAD_S, -regen(w).min(t_max))),
            grey,
        )),
    )?;
    for (i, t) in series.iter().enumerate() {
        let c = colour(i);
        let pts: Vec<(f64, f64)> = t
            .points
            .iter()
            .filter(|(w, tq)| w.is_finite() && tq.is_finite())
            .map(|&(w, tq)| {
                (
                    (w * RPM_PER_RAD_S).clamp(0.0, rpm_hi),
                    tq.clamp(-t_max, t_max),
                )
            })
            .collect();
        let style = c.filled();
        draw_err(chart.draw_series(pts.iter().map(|&p| Circle::new(p, 2, style))))?
            .label(t.label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, style));
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    colour_bar(&bar, &bands)
}

fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    bands: &Bands,
) -> Result<(), ReportError> {
    let (lo, hi) = if bands.eta_hi - bands.eta_lo > 1e-12 {
        (bands.eta_lo, bands.eta_hi)
    } else {
        (bands.eta_lo - 0.01, bands.eta_hi + 0.01)
    };
    let mut chart = draw_err(
        ChartBuilder::on(area)
            .margin_top(40)
            .margin_bottom(52)
            .margin_right(8)
            .y_label_area_size(42)
            .build_cartesian_2d(0.0..1.0, lo..hi),
    )?;
    let n = bands.n;
    let step = (hi - lo) / n as f64;
    draw_err(chart.draw_series((0..n).map(|b| {
        let y0 = lo + b as f64 * step;
        Rectangle::new([(0.0, y0), (1.0, y0 + step)], bands.colour(b).filled())
    })))?;
    draw_err(
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(0)
            .y_labels(6)
            .label_style(LABEL_FONT)
            .axis_desc_style(DESC_FONT)
            .y_desc("Efficiency η")
            .y_label_formatter(&|v| format!("{v:.2}"))
            .draw(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::energy::EnergyModel;
    use crate::vehicle::Vehicle;

    #[test]
    fn three_panels_have_titles_axes_and_points() {
        let car = Vehicle::load("type1").unwrap();
        let pt = Powertrain::load("type3", &car.motor).unwrap();
        let model = EnergyModel::new(&car, &pt);
        let a = SpeedProfile::new(1.0, vec![0.0, 2.0, 4.0, 6.0, 6.0, 4.0, 2.0, 0.0]);
        let b = SpeedProfile::new(1.0, vec![0.0, 4.0, 6.0, 5.0, 5.0, 4.0, 2.0, 0.0]);
        let (ea, eb) = (model.evaluate(&a), model.evaluate(&b));
        let traces = [
            Trace {
                label: "typical",
                profile: &a,
                energy: &ea,
            },
            Trace {
                label: "optimal",
                profile: &b,
                energy: &eb,
            },
        ];
        let svg = three_panels(
            "My title",
            &pt,
            &car.motor,
            &traces,
            &FigureOptions::default(),
        )
        .unwrap();
        for s in [
            "My title",
            "(a) Speed profiles",
            "(b) Cumulative battery energy",
            "(c) Operating points on map type3",
            "Time (s)",
            "Speed (m/s)",
            "Battery energy (kWs)",
            "Motor speed (rpm)",
            "Torque (N·m)",
            "Efficiency η",
            "typical",
            "optimal",
        ] {
            assert!(svg.contains(s), "missing {s}");
        }
        assert!(svg.matches("<circle").count() >= 14);
        assert!(svg.trim_end().ends_with("</svg>"));
        // Banded map: far fewer rectangles than cells.
        assert!(svg.matches("<rect").count() < 120 * 100 / 4);
    }

    #[test]
    fn constant_and_loss_maps_draw() {
        let car = Vehicle::load("type2").unwrap();
        for name in ["constant", "loss-leaf"] {
            let pt = Powertrain::load(name, &car.motor).unwrap();
            let p = SpeedProfile::new(0.5, vec![0.0, 1.0, 2.0, 1.0, 0.0]);
            let e = EnergyModel::new(&car, &pt).evaluate(&p);
            let t = [Trace {
                label: "x",
                profile: &p,
                energy: &e,
            }];
            let svg = three_panels(name, &pt, &car.motor, &t, &FigureOptions::default()).unwrap();
            assert!(svg.contains("</svg>"));
        }
    }

    #[test]
    fn rejects_empty_and_mismatched_traces() {
        let car = Vehicle::load("type1").unwrap();
        let pt = Powertrain::load("constant", &car.motor).unwrap();
        let e = three_panels("x", &pt, &car.motor, &[], &FigureOptions::default()).unwrap_err();
        assert_eq!(e, ReportError::NoTraces);
        let p = SpeedProfile::new(1.0, vec![0.0, 1.0, 0.0]);
        let q = SpeedProfile::new(1.0, vec![0.0, 1.0, 1.0, 0.0]);
        let eq = EnergyModel::new(&car, &pt).evaluate(&q);
        let t = [Trace {
            label: "bad",
            profile: &p,
            energy: &eq,
        }];
        let e = three_panels("x", &pt, &car.motor, &t, &FigureOptions::default()).unwrap_err();
        assert!(e.to_string().contains("bad"), "{e}");
    }
}
