//! The paper's study: every case of Tables II–VII, solved and compared with the paper.
//!
//! A [`Case`] is a vehicle, a powertrain map, a stop-to-stop trip (`X`, `v_avg`) and a
//! transient-penalty fraction `p`. [`run_case`] poses it as the discretized problem of
//! eq. 12 ([`Problem`]), builds the FTP-75 typical baseline on the same grid
//! ([`TypicalProfile`]), plans the optimum ([`Planner`]) and compares the two:
//!
//! ```text
//! E_typ = E_bat(v_typ),   E_opt = E_bat(v_opt),   saving = 1 − E_opt / E_typ
//! ```
//!
//! Both energies come from the problem's own [`EnergyModel`](crate::energy::EnergyModel)
//! (the single source of truth), *including* the transient penalty when `p > 0`, as the
//! paper's Table VII does (its typical energy grows with `p`).
//!
//! [`PAPER`] holds every cell of Tables II–VII as printed; [`markdown`] and [`csv`] put
//! each computed cell beside the paper's value and the difference. Energies are in kWs
//! (= kJ), as in the paper; savings in %, their differences in percentage points.
//!
//! The paper does not state its time step; [`run_case`] takes `Δt` as a parameter (the
//! command-line default is 0.5 s). Nothing here reads files or clocks: the stopwatch is
//! injected.

use crate::cycle::DriveCycle;
use crate::energy::{EnergyBreakdown, TransientPenalty};
use crate::map::{MapError, Powertrain};
use crate::planner::{Plan, Planner, Start};
use crate::problem::{ConstraintReport, Grid, Problem, ProblemError, Request};
use crate::sqp::{SqpStatus, Stopwatch};
use crate::typical::{TypicalError, TypicalProfile};
use crate::vehicle::{Vehicle, VehicleError};
use std::fmt::Write as _;
use std::time::Duration;

/// Why a case could not be run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// The vehicle could not be loaded.
    #[error(transparent)]
    Vehicle(#[from] VehicleError),
    /// The map could not be loaded.
    #[error(transparent)]
    Map(#[from] MapError),
    /// The request is invalid or unreachable.
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// The typical baseline could not be built.
    #[error(transparent)]
    Typical(#[from] TypicalError),
}

/// One row of the paper's Tables II–VII, as printed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Table number (roman, as in the paper: `"II"` … `"VII"`).
    pub table: &'static str,
    /// Vehicle preset (`type1`, `type2`; Table I).
    pub vehicle: &'static str,
    /// Map preset (`type1` … `type5`).
    pub map: &'static str,
    /// Average speed `v_avg`, m/s.
    pub avg_speed_mps: f64,
    /// Segment length `X`, m.
    pub distance_m: f64,
    /// Additional transient penalty `p` (fraction: 0.15 for 15 %).
    pub penalty: f64,
    /// Typical energy, kWs.
    pub typical_kws: f64,
    /// Optimal energy, kWs.
    pub optimal_kws: f64,
    /// Energy saved, %.
    pub saving_pct: f64,
}

impl PaperRow {
    /// The saving implied by the row's own energies, `100·(1 − optimal/typical)`, %.
    pub fn implied_saving_pct(&self) -> f64 {
        100.0 * (1.0 - self.optimal_kws / self.typical_kws)
    }

    /// True when the printed saving agrees with the printed energies within `tol_pp`
    /// percentage points.
    pub fn is_self_consistent(&self, tol_pp: f64) -> bool {
        (self.implied_saving_pct() - self.saving_pct).abs() <= tol_pp
    }
}

/// Tolerance (percentage points) within which a paper row counts as self-consistent.
pub const PAPER_CONSISTENCY_TOL_PP: f64 = 0.1;

/// A Table II–VI row: `(v_avg, X)` and `[typical, optimal, saving]` as printed.
const fn row(
    table: &'static str,
    vehicle: &'static str,
    map: &'static str,
    seg: (f64, f64),
    cells: [f64; 3],
) -> PaperRow {
    PaperRow {
        table,
        vehicle,
        map,
        avg_speed_mps: seg.0,
        distance_m: seg.1,
        penalty: 0.0,
        typical_kws: cells[0],
        optimal_kws: cells[1],
        saving_pct: cells[2],
    }
}

const fn row_p(penalty: f64, cells: [f64; 3]) -> PaperRow {
    PaperRow {
        table: "VII",
        vehicle: "type1",
        map: "type2",
        avg_speed_mps: 10.0,
        distance_m: 1000.0,
        penalty,
        typical_kws: cells[0],
        optimal_kws: cells[1],
        saving_pct: cells[2],
    }
}

/// Every cell of the paper's Tables II–VII, transcribed from the paper's source.
///
/// Tables II–VI are maps type 1–5; Table VII is vehicle type 1, map type 2, 1000 m at
/// 10 m/s with penalties 0, 10, 15 and 30 %. Rows whose saving disagrees with their
/// energies are kept as printed (see [`PaperRow::is_self_consistent`]).
#[rustfmt::skip]
pub const PAPER: &[PaperRow] = &[
    // Table II: map type 1.
    row("II", "type1", "type1", (7.0, 210.0), [273.40, 91.62, 66.49]),
    row("II", "type1", "type1", (7.0, 350.0), [362.82, 102.60, 71.72]),
    row("II", "type1", "type1", (7.0, 700.0), [659.03, 162.19, 75.38]),
    row("II", "type1", "type1", (7.0, 2100.0), [1705.06, 401.25, 76.47]),
    row("II", "type1", "type1", (10.0, 2100.0), [2010.41, 577.81, 71.26]),
    row("II", "type2", "type1", (7.0, 210.0), [394.25, 105.02, 73.37]),
    row("II", "type2", "type1", (7.0, 350.0), [612.20, 137.34, 77.57]),
    row("II", "type2", "type1", (7.0, 700.0), [1001.40, 231.02, 76.90]),
    row("II", "type2", "type1", (7.0, 2100.0), [2101.57, 500.58, 76.24]),
    row("II", "type2", "type1", (10.0, 2100.0), [2585.37, 568.15, 75.01]),
    // Table III: map type 2.
    row("III", "type1", "type2", (7.0, 210.0), [375.55, 230.87, 38.53]),
    row("III", "type1", "type2", (7.0, 350.0), [489.96, 272.38, 44.40]),
    row("III", "type1", "type2", (7.0, 700.0), [1304.00, 692.90, 46.86]),
    row("III", "type1", "type2", (7.0, 2100.0), [2104.87, 1079.60, 48.70]),
    row("III", "type1", "type2", (10.0, 2100.0), [2256.70, 1249.22, 44.64]),
    row("III", "type2", "type2", (7.0, 210.0), [623.80, 310.95, 50.15]),
    row("III", "type2", "type2", (7.0, 350.0), [968.75, 448.12, 53.74]),
    row("III", "type2", "type2", (7.0, 700.0), [1679.57, 775.70, 53.81]),
    row("III", "type2", "type2", (7.0, 2100.0), [2780.80, 1192.35, 57.12]),
    row("III", "type2", "type2", (10.0, 2100.0), [3310.62, 1406.60, 57.51]),
    // Table IV: map type 3.
    row("IV", "type1", "type3", (7.0, 210.0), [663.51, 401.79, 39.53]),
    row("IV", "type1", "type3", (7.0, 350.0), [888.30, 518.28, 41.65]),
    row("IV", "type1", "type3", (7.0, 700.0), [1490.84, 748.57, 49.78]),
    row("IV", "type1", "type3", (7.0, 2100.0), [3878.93, 1962.04, 49.42]),
    row("IV", "type1", "type3", (10.0, 2100.0), [4213.02, 2213.48, 47.46]),
    row("IV", "type2", "type3", (7.0, 210.0), [854.22, 466.29, 45.41]),
    row("IV", "type2", "type3", (7.0, 350.0), [1201.15, 568.34, 52.68]),
    row("IV", "type2", "type3", (7.0, 700.0), [1714.88, 817.35, 52.34]),
    row("IV", "type2", "type3", (7.0, 2100.0), [4561.20, 2018.65, 55.74]),
    row("IV", "type2", "type3", (10.0, 2100.0), [4955.32, 2215.01, 55.30]),
    // Table V: map type 4.
    row("V", "type1", "type4", (7.0, 210.0), [101.58, 76.98, 24.21]),
    row("V", "type1", "type4", (7.0, 350.0), [124.68, 93.19, 25.26]),
    row("V", "type1", "type4", (7.0, 700.0), [182.14, 29.59, 49.78]),
    row("V", "type1", "type4", (7.0, 2100.0), [285.30, 196.03, 31.29]),
    row("V", "type1", "type4", (10.0, 2100.0), [365.21, 264.14, 27.67]),
    row("V", "type2", "type4", (7.0, 210.0), [174.35, 122.25, 29.88]),
    row("V", "type2", "type4", (7.0, 350.0), [201.10, 132.14, 34.29]),
    row("V", "type2", "type4", (7.0, 700.0), [256.34, 162.26, 36.70]),
    row("V", "type2", "type4", (7.0, 2100.0), [341.02, 214.29, 37.16]),
    row("V", "type2", "type4", (10.0, 2100.0), [414.80, 285.68, 31.12]),
    // Table VI: map type 5.
    row("VI", "type1", "type5", (7.0, 210.0), [173.90, 99.26, 42.92]),
    row("VI", "type1", "type5", (7.0, 350.0), [239.79, 130.54, 45.56]),
    row("VI", "type1", "type5", (7.0, 700.0), [402.44, 199.24, 50.41]),
    row("VI", "type1", "type5", (7.0, 2100.0), [1150.26, 569.56, 50.48]),
    row("VI", "type1", "type5", (10.0, 2100.0), [1160.01, 580.15, 49.98]),
    row("VI", "type2", "type5", (7.0, 210.0), [210.24, 106.40, 49.39]),
    row("VI", "type2", "type5", (7.0, 350.0), [281.02, 136.95, 51.27]),
    row("VI", "type2", "type5", (7.0, 700.0), [492.30, 237.88, 51.68]),
    row("VI", "type2", "type5", (7.0, 2100.0), [1365.25, 602.03, 55.90]),
    row("VI", "type2", "type5", (10.0, 2100.0), [1384.21, 632.17, 54.33]),
    // Table VII: transient penalty (vehicle type 1, map type 2, 1000 m at 10 m/s).
    row_p(0.0, [1280.29, 692.08, 45.94]),
    row_p(0.10, [1338.89, 927.95, 30.69]),
    row_p(0.15, [1368.19, 1002.52, 26.72]),
    row_p(0.30, [1399.51, 1291.35, 7.72]),
];

/// The segment cases of Tables II–VI: (average speed m/s, distance m).
pub const SEGMENTS: &[(f64, f64)] = &[
    (7.0, 210.0),
    (7.0, 350.0),
    (7.0, 700.0),
    (7.0, 2100.0),
    (10.0, 2100.0),
];

/// The penalties of Table VII (fractions).
pub const TABLE_VII_PENALTIES: &[f64] = &[0.0, 0.10, 0.15, 0.30];

/// One study case.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Vehicle preset name or YAML path (see [`Vehicle::load`]).
    pub vehicle: String,
    /// Map preset name or path (see [`Powertrain::load`]).
    pub map: String,
    /// Distance to the stop `X`, m.
    pub distance_m: f64,
    /// Average speed `v_avg`, m/s.
    pub avg_speed_mps: f64,
    /// Transient-penalty fraction `p` (0.15 for 15 %).
    pub penalty: f64,
}

impl Case {
    /// A case without transient penalty.
    ///
    /// ```
    /// let c = speed_advisor::study::Case::new("type1", "type2", 350.0, 7.0);
    /// assert_eq!(c.figure_file_name(), "fig_type1_type2_350_7.svg");
    /// assert_eq!(c.paper().unwrap().optimal_kws, 272.38);
    /// ```
    pub fn new(vehicle: &str, map: &str, distance_m: f64, avg_speed_mps: f64) -> Self {
        Self {
            vehicle: vehicle.to_string(),
            map: map.to_string(),
            distance_m,
            avg_speed_mps,
            penalty: 0.0,
        }
    }

    /// The same case with penalty fraction `p`.
    pub fn with_penalty(mut self, penalty: f64) -> Self {
        self.penalty = penalty;
        self
    }

    /// The paper's row for this case, if the paper has one.
    pub fn paper(&self) -> Option<&'static PaperRow> {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
        PAPER.iter().find(|r| {
            r.vehicle == self.vehicle
                && r.map == self.map
                && close(r.distance_m, self.distance_m)
                && close(r.avg_speed_mps, self.avg_speed_mps)
                && close(r.penalty, self.penalty)
        })
    }

    /// A short label: `type1/type2 350 m @ 7 m/s` (and ` p=15%`).
    pub fn label(&self) -> String {
        let mut s = format!(
            "vehicle {} / map {} {} m @ {} m/s",
            self.vehicle, self.map, self.distance_m, self.avg_speed_mps
        );
        if self.penalty > 0.0 {
            let _ = write!(s, " p={}%", round_to(100.0 * self.penalty, 6));
        }
        s
    }

    /// `fig_<vehicle>_<map>_<distance>_<speed>[_p<penalty>].svg` (names reduced to
    /// file-safe characters).
    pub fn figure_file_name(&self) -> String {
        let mut s = format!(
            "fig_{}_{}_{}_{}",
            file_safe(&self.vehicle),
            file_safe(&self.map),
            self.distance_m,
            self.avg_speed_mps
        );
        if self.penalty > 0.0 {
            let _ = write!(s, "_p{}", round_to(self.penalty, 9));
        }
        s.push_str(".svg");
        s
    }

    /// The stop-to-stop request of this case on `grid`, with the speed limit
    /// `v_max_mps` or else [`Request::stop_to_stop`]'s default (20 m/s; the paper does
    /// not state one).
    pub fn request(&self, grid: Grid, v_max_mps: Option<f64>) -> Request {
        let mut r = Request::stop_to_stop(self.distance_m, self.avg_speed_mps);
        r.grid = grid;
        if let Some(v) = v_max_mps {
            r.v_max_mps = v;
        }
        r.penalty = TransientPenalty::with_fraction(self.penalty);
        r
    }

    /// Loads the vehicle and map and validates the problem (see [`Case::request`]).
    pub fn problem(&self, grid: Grid, v_max_mps: Option<f64>) -> Result<Problem, StudyError> {
        let vehicle = Vehicle::load(&self.vehicle)?;
        let powertrain = Powertrain::load(&self.map, &vehicle.motor)?;
        Ok(Problem::new(
            vehicle,
            powertrain,
            self.request(grid, v_max_mps),
        )?)
    }
}

fn round_to(x: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (x * f).round() / f
}

fn file_safe(s: &str) -> String {
    let stem = std::path::Path::new(s)
        .file_stem()
        .and_then(|x| x.to_str())
        .unwrap_or(s);
    stem.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// Every case of the paper: 5 maps × 2 vehicles × 5 segments (Tables II–VI), then
/// the four penalties of Table VII, in table order.
///
/// ```
/// let cases = speed_advisor::study::paper_cases();
/// assert_eq!(cases.len(), 54);
/// assert!(cases.iter().all(|c| c.paper().is_some()));
/// ```
pub fn paper_cases() -> Vec<Case> {
    let mut out = Vec::new();
    for map in ["type1", "type2", "type3", "type4", "type5"] {
        for vehicle in ["type1", "type2"] {
            for &(v, x) in SEGMENTS {
                out.push(Case::new(vehicle, map, x, v));
            }
        }
    }
    for &p in TABLE_VII_PENALTIES {
        out.push(Case::new("type1", "type2", 1000.0, 10.0).with_penalty(p));
    }
    out
}

/// A typical baseline and an optimal plan of one problem, compared by the problem's
/// energy model.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The problem both profiles were evaluated on.
    pub problem: Problem,
    /// The typical baseline on the problem's grid.
    pub typical: TypicalProfile,
    /// Its energy by `problem.energy_model()` (penalty included).
    pub typical_energy: EnergyBreakdown,
    /// How far the typical profile is from the problem's constraints (for information:
    /// the baseline is not required to satisfy them).
    pub typical_violation: ConstraintReport,
    /// The plan (its `result.energy` is by the same model).
    pub plan: Plan,
    /// Time spent planning (the stopwatch's advance over the plan call).
    pub solve_time: Duration,
    /// How far the plan is from the problem's constraints.
    pub violation: ConstraintReport,
}

impl Comparison {
    /// Builds the typical baseline from `cycle` on the problem's grid and plans the
    /// optimum; `clock` times the plan.
    pub fn compute(
        problem: Problem,
        cycle: &DriveCycle,
        planner: &mut Planner,
        clock: &dyn Stopwatch,
    ) -> Result<Self, StudyError> {
        let typical = TypicalProfile::build(
            cycle,
            problem.distance_m(),
            problem.distance_m() / problem.duration_s(),
            problem.n_steps,
        )?;
        let model = problem.energy_model();
        let typical_energy = model.evaluate(&typical.profile);
        let typical_violation = problem.constraint_violation(&typical.profile);
        let plan = planner.plan_with_clock(&problem, clock);
        let solve_time = plan.result.solve_time;
        let violation = problem.constraint_violation(&plan.result.profile);
        Ok(Self {
            problem,
            typical,
            typical_energy,
            typical_violation,
            plan,
            solve_time,
            violation,
        })
    }

    /// Typical energy, kWs (= kJ).
    pub fn typical_kws(&self) -> f64 {
        self.typical_energy.total_j / 1e3
    }

    /// Optimal energy, kWs (= kJ).
    pub fn optimal_kws(&self) -> f64 {
        self.plan.result.energy.total_j / 1e3
    }

    /// Energy saved, `100·(1 − E_opt/E_typ)`, %.
    pub fn saving_pct(&self) -> f64 {
        100.0 * (1.0 - self.plan.result.energy.total_j / self.typical_energy.total_j)
    }

    /// SQP iterations.
    pub fn iterations(&self) -> usize {
        self.plan.result.iterations
    }

    /// Why the SQP stopped.
    pub fn status(&self) -> SqpStatus {
        self.plan.result.status
    }

    /// How the plan was initialized.
    pub fn start(&self) -> Start {
        self.plan.start
    }
}

/// The result of one study case.
#[derive(Debug, Clone)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// The paper's row, if any.
    pub paper: Option<PaperRow>,
    /// Typical vs optimal.
    pub comparison: Comparison,
}

impl CaseResult {
    /// Computed minus paper typical energy, kWs.
    pub fn typical_diff_kws(&self) -> Option<f64> {
        self.paper
            .map(|p| self.comparison.typical_kws() - p.typical_kws)
    }

    /// Computed minus paper optimal energy, kWs.
    pub fn optimal_diff_kws(&self) -> Option<f64> {
        self.paper
            .map(|p| self.comparison.optimal_kws() - p.optimal_kws)
    }

    /// Computed minus paper saving, percentage points.
    pub fn saving_diff_pp(&self) -> Option<f64> {
        self.paper
            .map(|p| self.comparison.saving_pct() - p.saving_pct)
    }
}

/// Runs one case on the grid of step `dt_s` (default v_max, FTP-75 baseline).
///
/// `clock` should start at (or before) the call; the reported solve time is its
/// advance over the plan only.
pub fn run_case(
    case: &Case,
    planner: &mut Planner,
    clock: &dyn Stopwatch,
    dt_s: f64,
) -> Result<CaseResult, StudyError> {
    run_case_on(case, planner, clock, Grid::Step(dt_s), &DriveCycle::ftp75())
}

/// [`run_case`] on any grid and baseline cycle.
pub fn run_case_on(
    case: &Case,
    planner: &mut Planner,
    clock: &dyn Stopwatch,
    grid: Grid,
    cycle: &DriveCycle,
) -> Result<CaseResult, StudyError> {
    let problem = case.problem(grid, None)?;
    let comparison = Comparison::compute(problem, cycle, planner, clock)?;
    Ok(CaseResult {
        case: case.clone(),
        paper: case.paper().copied(),
        comparison,
    })
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or_else(|| "–".to_string(), |v| format!("{v:.digits$}"))
}

fn signed(x: Option<f64>, digits: usize) -> String {
    x.map_or_else(|| "–".to_string(), |v| format!("{v:+.digits$}"))
}

fn rel_pct(ours: f64, paper: Option<f64>) -> Option<f64> {
    paper.map(|p| 100.0 * (ours - p) / p)
}

fn segments_text(t: &TypicalProfile) -> String {
    let list: Vec<String> = t
        .segments_used
        .iter()
        .zip(&t.segment_distances_m)
        .map(|(i, d)| format!("#{i} ({d:.0} m)"))
        .collect();
    let mut s = list.join(", ");
    if t.used_fallback {
        s.push_str(" [fallback: none within ±20 %]");
    }
    s
}

fn table_title(table: &str) -> String {
    match table {
        "II" => "Table II — PT efficiency characteristic type 1".into(),
        "III" => "Table III — PT efficiency characteristic type 2".into(),
        "IV" => "Table IV — PT efficiency characteristic type 3".into(),
        "V" => "Table V — PT efficiency characteristic type 4".into(),
        "VI" => "Table VI — PT efficiency characteristic type 5".into(),
        "VII" => "Table VII — additional transient penalty (vehicle type 1, map type 2)".into(),
        other => format!("Table {other}"),
    }
}

/// The results as Markdown: one table per paper table (cases without a paper row
/// last), every computed cell beside the paper's value and the difference.
///
/// Energies in kWs (= kJ); Δ is computed − paper (kWs, and % of the paper's value);
/// savings in %, their Δ in percentage points. A † marks paper rows whose printed
/// saving disagrees with their own energies by more than
/// [`PAPER_CONSISTENCY_TOL_PP`].
pub fn markdown(results: &[CaseResult]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "## Reproduction of Tables II–VII");
    let _ = writeln!(out);
    if let Some(r) = results.first() {
        let _ = writeln!(
            out,
            "Δt ≈ {:.3} s (N = duration/Δt rounded), v_max = {} m/s, typical baseline from {}. \
             Energies in kWs (= kJ); Δ = computed − paper (kWs, and % of the paper's value); \
             savings in %, Δ in percentage points (pp). † = the paper's saving disagrees with its \
             own energies by more than {} pp.",
            r.comparison.problem.dt_s,
            r.comparison.problem.v_max_mps,
            r.comparison.typical.cycle_name,
            PAPER_CONSISTENCY_TOL_PP
        );
        let _ = writeln!(out);
    }
    let mut groups: Vec<String> = Vec::new();
    for r in results {
        let key = r
            .paper
            .map_or_else(|| "other".to_string(), |p| p.table.to_string());
        if !groups.contains(&key) {
            groups.push(key);
        }
    }
    for g in &groups {
        let rows: Vec<&CaseResult> = results
            .iter()
            .filter(|r| r.paper.map_or("other", |p| p.table) == g.as_str())
            .collect();
        let penalty_col = g == "VII" || rows.iter().any(|r| r.case.penalty > 0.0);
        let title = if g == "other" {
            "Cases not in the paper".to_string()
        } else {
            table_title(g)
        };
        let _ = writeln!(out, "### {title}");
        let _ = writeln!(out);
        let mut head = String::from("| Vehicle | Map | v_avg (m/s) | X (m) |");
        let mut rule = String::from("|---|---|---:|---:|");
        if penalty_col {
            head.push_str(" Penalty (%) |");
            rule.push_str("---:|");
        }
        head.push_str(
            " N | Typical (kWs) | paper | Δ | Optimal (kWs) | paper | Δ | Saving (%) | paper | Δ (pp) \
             | Iter | Status | Solve time (s) | Violation | Typical segments (FTP-75 #) |",
        );
        rule.push_str("---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---|");
        let _ = writeln!(out, "{head}");
        let _ = writeln!(out, "{rule}");
        for r in rows {
            let c = &r.comparison;
            let p = r.paper;
            let mut line = format!(
                "| {} | {} | {} | {} |",
                r.case.vehicle, r.case.map, r.case.avg_speed_mps, r.case.distance_m
            );
            if penalty_col {
                let _ = write!(line, " {} |", round_to(100.0 * r.case.penalty, 6));
            }
            let dagger = match p {
                Some(row) if !row.is_self_consistent(PAPER_CONSISTENCY_TOL_PP) => " †",
                _ => "",
            };
            let diff_cell = |ours: f64, paper: Option<f64>| match paper {
                Some(pv) => format!(
                    "{:+.2} ({:+.1} %)",
                    ours - pv,
                    rel_pct(ours, Some(pv)).unwrap_or(f64::NAN)
                ),
                None => "–".to_string(),
            };
            let _ = write!(
                line,
                " {} | {:.2} | {} | {} | {:.2} | {} | {} | {:.2} | {}{} | {} | {} | {} | {:.3} | {:.1e} | {} |",
                c.problem.n_steps,
                c.typical_kws(),
                opt(p.map(|x| x.typical_kws), 2),
                diff_cell(c.typical_kws(), p.map(|x| x.typical_kws)),
                c.optimal_kws(),
                opt(p.map(|x| x.optimal_kws), 2),
                diff_cell(c.optimal_kws(), p.map(|x| x.optimal_kws)),
                c.saving_pct(),
                opt(p.map(|x| x.saving_pct), 2),
                dagger,
                signed(r.saving_diff_pp(), 2),
                c.iterations(),
                c.status().as_str(),
                c.solve_time.as_secs_f64(),
                c.violation.max(),
                segments_text(&c.typical),
            );
            let _ = writeln!(out, "{line}");
        }
        let _ = writeln!(out);
    }
    let diffs: Vec<f64> = results
        .iter()
        .filter_map(CaseResult::saving_diff_pp)
        .collect();
    if !diffs.is_empty() {
        let mut abs: Vec<f64> = diffs.iter().map(|d| d.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let median = abs[abs.len() / 2];
        let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
        let _ = writeln!(
            out,
            "Saving vs paper over {} cases: mean Δ {:+.2} pp, median |Δ| {:.2} pp, max |Δ| {:.2} pp.",
            diffs.len(),
            mean,
            median,
            abs[abs.len() - 1]
        );
    }
    out
}

/// The CSV header of [`csv`].
pub const CSV_HEADER: &str =
    "table,vehicle,map,avg_speed_mps,distance_m,penalty_fraction,n_steps,dt_s,\
typical_kws,paper_typical_kws,typical_diff_kws,typical_diff_pct,\
optimal_kws,paper_optimal_kws,optimal_diff_kws,optimal_diff_pct,\
saving_pct,paper_saving_pct,saving_diff_pp,paper_self_consistent,\
iterations,status,start,solve_time_s,kkt_residual,constraint_violation,\
typical_constraint_violation,typical_friction_brake_kws,\
typical_cycle,typical_segments,typical_segment_distances_m,typical_used_fallback";

/// The results as CSV (header [`CSV_HEADER`]; energies in kWs = kJ, savings in %,
/// saving differences in percentage points; empty cells where the paper has no value;
/// lists separated by `;`).
pub fn csv(results: &[CaseResult]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    let num = |x: Option<f64>| x.map_or_else(String::new, |v| format!("{v:.6}"));
    for r in results {
        let c = &r.comparison;
        let p = r.paper;
        let segs: Vec<String> = c
            .typical
            .segments_used
            .iter()
            .map(|i| i.to_string())
            .collect();
        let dists: Vec<String> = c
            .typical
            .segment_distances_m
            .iter()
            .map(|d| format!("{d:.3}"))
            .collect();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{:.6},{:.6},{},{},{},{:.6},{},{},{},{:.6},{},{},{},{},{},{:?},{:.6},{:.3e},{:.3e},{:.3e},{:.6},{},{},{},{}",
            p.map_or("", |x| x.table),
            csv_field(&r.case.vehicle),
            csv_field(&r.case.map),
            r.case.avg_speed_mps,
            r.case.distance_m,
            r.case.penalty,
            c.problem.n_steps,
            c.problem.dt_s,
            c.typical_kws(),
            num(p.map(|x| x.typical_kws)),
            num(r.typical_diff_kws()),
            num(rel_pct(c.typical_kws(), p.map(|x| x.typical_kws))),
            c.optimal_kws(),
            num(p.map(|x| x.optimal_kws)),
            num(r.optimal_diff_kws()),
            num(rel_pct(c.optimal_kws(), p.map(|x| x.optimal_kws))),
            c.saving_pct(),
            num(p.map(|x| x.saving_pct)),
            num(r.saving_diff_pp()),
            p.map_or(String::new(), |x| x.is_self_consistent(PAPER_CONSISTENCY_TOL_PP).to_string()),
            c.iterations(),
            c.status().as_str(),
            c.start(),
            c.solve_time.as_secs_f64(),
            c.plan.result.kkt_residual,
            c.violation.max(),
            c.typical_violation.max(),
            c.typical_energy.friction_brake_j / 1e3,
            csv_field(&c.typical.cycle_name),
            segs.join(";"),
            dists.join(";"),
            c.typical.used_fallback,
        );
    }
    out
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sqp::NoClock;

    /// Paper rows whose printed saving disagrees with their own energies by more than
    /// 0.1 pp: (table, vehicle, v_avg, X).
    const KNOWN_INCONSISTENT: &[(&str, &str, f64, f64)] = &[
        // 1 − 568.15/2585.37 = 78.02 %, printed 75.01 %.
        ("II", "type2", 10.0, 2100.0),
        // 1 − 29.59/182.14 = 83.75 %, printed 49.78 % (= Table IV's cell above it); the
        // optimal energy 29.59 is itself implausible (Table V's other rows save 24–37 %).
        ("V", "type1", 7.0, 700.0),
    ];

    #[test]
    fn paper_rows_are_self_consistent_except_the_known_cells() {
        let mut found = Vec::new();
        for r in PAPER {
            if !r.is_self_consistent(PAPER_CONSISTENCY_TOL_PP) {
                found.push((r.table, r.vehicle, r.avg_speed_mps, r.distance_m));
            }
        }
        assert_eq!(found, KNOWN_INCONSISTENT, "inconsistent paper rows");
    }

    #[test]
    fn paper_table_shape() {
        assert_eq!(PAPER.len(), 54);
        for table in ["II", "III", "IV", "V", "VI"] {
            let rows: Vec<&PaperRow> = PAPER.iter().filter(|r| r.table == table).collect();
            assert_eq!(rows.len(), 10, "table {table}");
            assert!(rows
                .iter()
                .all(|r| r.penalty == 0.0 && r.map == rows[0].map));
            // Optimal below typical, savings between the paper's quoted 24 % and 78 %.
            assert!(rows.iter().all(|r| r.optimal_kws < r.typical_kws));
            assert!(
                rows.iter().all(|r| (24.0..=78.0).contains(&r.saving_pct)),
                "table {table}"
            );
        }
        let vii: Vec<&PaperRow> = PAPER.iter().filter(|r| r.table == "VII").collect();
        assert_eq!(vii.len(), 4);
        // Typical grows and saving falls with the penalty.
        assert!(vii.windows(2).all(|w| w[0].typical_kws < w[1].typical_kws));
        assert!(vii.windows(2).all(|w| w[0].saving_pct > w[1].saving_pct));
        // The text quotes Fig. 2–6 (vehicle type 1, 350 m, 7 m/s) from the tables.
        let quoted = [
            ("type1", 102.60, 71.72),
            ("type2", 272.38, 44.40),
            ("type3", 518.28, 41.65),
            ("type4", 93.19, 25.26),
        ];
        for (map, opt_kws, saving) in quoted {
            let r = Case::new("type1", map, 350.0, 7.0).paper().unwrap();
            assert_eq!((r.optimal_kws, r.saving_pct), (opt_kws, saving));
        }
        assert_eq!(
            Case::new("type1", "type5", 350.0, 7.0)
                .paper()
                .unwrap()
                .saving_pct,
            45.56
        );
    }

    #[test]
    fn paper_cases_cover_every_row_once() {
        let cases = paper_cases();
        assert_eq!(cases.len(), PAPER.len());
        for (c, r) in cases.iter().zip(PAPER) {
            assert_eq!(c.paper(), Some(r), "{}", c.label());
        }
        let mut names: Vec<String> = cases.iter().map(Case::figure_file_name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), cases.len());
        assert!(names.contains(&"fig_type1_type2_1000_10_p0.15.svg".to_string()));
        assert!(names.contains(&"fig_type2_type5_2100_10.svg".to_string()));
        assert!(Case::new("type1", "type2", 351.0, 7.0).paper().is_none());
    }

    #[test]
    fn one_case_end_to_end() {
        let case = Case::new("type1", "constant", 210.0, 7.0);
        let r = run_case(&case, &mut Planner::default(), &NoClock, 1.0).unwrap();
        let c = &r.comparison;
        assert_eq!(c.problem.n_steps, 30);
        assert!(r.paper.is_none());
        // Both energies are from the problem's model.
        let model = c.problem.energy_model();
        assert!(
            (model.evaluate(&c.typical.profile).total_j - c.typical_energy.total_j).abs() < 1e-9
        );
        assert!(
            (model.evaluate(&c.plan.result.profile).total_j - c.plan.result.energy.total_j).abs()
                < 1e-9
        );
        assert!(c.optimal_kws() < c.typical_kws());
        assert!(c.saving_pct() > 0.0 && c.saving_pct() < 100.0);
        assert!(c.violation.max() < 1e-5, "{:?}", c.violation);
        let md = markdown(std::slice::from_ref(&r));
        assert!(
            md.contains("Cases not in the paper") && md.contains("| constant |"),
            "{md}"
        );
        let text = csv(std::slice::from_ref(&r));
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2);
        assert_eq!(
            lines[1].split(',').count(),
            CSV_HEADER.split(',').count(),
            "{}",
            lines[1]
        );
    }

    #[test]
    fn penalty_is_charged_to_the_typical_baseline_too() {
        let base = Case::new("type1", "type2", 210.0, 7.0);
        let mut planner = Planner::default();
        let a = run_case(&base, &mut planner, &NoClock, 1.0).unwrap();
        let b = run_case(
            &base.clone().with_penalty(0.15),
            &mut planner,
            &NoClock,
            1.0,
        )
        .unwrap();
        assert!(b.comparison.typical_energy.total_j > a.comparison.typical_energy.total_j);
        assert!(b.comparison.typical_energy.penalty_j > 0.0);
        assert_eq!(a.comparison.typical.profile, b.comparison.typical.profile);
    }
}
