//! `export`: the full discretized problem as JSON, so that an independent solver can
//! solve exactly the problem `solve` solves and check its answer with `evaluate`.

use super::{build_problem, emit, load_cycle, EnergySummary, ModelArgs, TripArgs};
use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use speed_advisor::cycle::DriveCycle;
use speed_advisor::energy::ROAD_LOAD_RAMP_MPS;
use speed_advisor::map::{linspace, LossCoefficients, Powertrain, ETA_FLOOR};
use speed_advisor::problem::Problem;
use speed_advisor::typical::TypicalProfile;
use speed_advisor::vehicle::MotorLimits;
use speed_advisor::Vehicle;

#[derive(Debug, Args)]
pub struct ExportArgs {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    trip: TripArgs,
    /// Drive cycle of the typical baseline: `ftp75` (default), `udds`, `hwfet` or a CSV file.
    #[arg(long, value_name = "FILE.csv")]
    cycle: Option<String>,
    /// Speeds of the sampled map grid (0 … ω_max).
    #[arg(long, value_name = "N", default_value_t = 101)]
    map_speeds: usize,
    /// Torques of the sampled map grid (−T_max … T_max).
    #[arg(long, value_name = "N", default_value_t = 201)]
    map_torques: usize,
    /// Compact JSON on one line instead of pretty-printed.
    #[arg(long)]
    compact: bool,
}

const FORMAT: &str = "speed-advisor/problem/v1";

const PROBLEM_TEXT: &str = "minimize E_bat = sum_n dE_bat[n] over v_1..v_{N-1} (v_0 = v0_mps, v_N = 0), \
subject to sum_n (v_n + v_{n+1})/2*dt = distance_m, 0 <= v_n <= v_max_mps, \
-d_max <= (v_{n+1} - v_n)/dt <= a_max, and the motor envelope for every step n = 0..N-1: \
T_n <= T_peak, T_n*omega_n <= P_peak, T_n >= -T_reg, T_n*omega_n >= -P_reg (every limit > 0). \
This is the paper's eq. 12 with the distance written as a trapezoid (equal to sum v_n/N = v_avg when both ends are at rest).";

const QUADRATURE_TEXT: &str = "Step n goes from node n to node n+1 (n = 0..N-1). vbar_n = (v_n + v_{n+1})/2, \
a_n = (v_{n+1} - v_n)/dt. Distance d_n = vbar_n*dt (trapezoid). \
Force F_n = m_eff*a_n + drag_coefficient*vbar_n^2 + chi(vbar_n)*road_load_n, \
with chi(u) = S(u/road_load_ramp_mps), S(x) = 3x^2 - 2x^3 on [0,1] (0 below, 1 above). \
Wheel energy E_n = F_n*vbar_n*dt = m_eff/2*(v_{n+1}^2 - v_n^2) + drag_coefficient*vbar_n^3*dt + chi*road_load_n*vbar_n*dt \
(the paper's eq. 8 with the resistive terms at the step's mean speed). \
Motor operating point: omega_n = gear_ratio*vbar_n/wheel_radius_m (rad/s), T_n = F_n*wheel_radius_m/gear_ratio (N*m).";

const BATTERY_TEXT_MAP: &str = "Efficiency map eta(omega, T) (eq. 9-10): \
dE_bat[n] = max((1 + p*w_n)*E_n/eta_n, eta_n*E_n) with eta_n = eta(omega_n, T_n); for 0 < eta <= 1 this is \
E/eta when E >= 0 and eta*E when E < 0. eta is evaluated at the point clamped into [0, omega_max] x [-T_max, T_max] \
and kept within [eta_floor, 1]. The sampled grid is the library's C1 map (product of PCHIP splines, or bicubic \
Hermite for measured grids) at the grid nodes; bilinear_max_error_at_cell_centres says how far bilinear \
interpolation of the grid is from the map.";

const BATTERY_TEXT_LOSS: &str = "Loss model (no efficiency map): P_loss(omega, T) = copper_w_per_nm2*T^2 + \
hysteresis_w_per_rad_s*omega + eddy_w_per_rad_s2*omega^2 + friction_torque_nm*omega + constant_w (W), evaluated at \
the point clamped into [0, omega_max] x [-T_max, T_max]; B_n = E_n + P_loss(omega_n, T_n)*dt; \
dE_bat[n] = max((1 + p*w_n)*B_n, B_n). battery_power_loss_w samples P_loss on the grid; equivalent_efficiency is \
P_mech/P_bat (motoring) or P_bat/P_mech (regenerating), for plots only.";

const REGEN_TEXT: &str = "When evaluating a given profile (e.g. the typical one) a braking step whose torque is below \
-min(T_reg, P_reg/omega) is served by the motor at that limit and the friction brakes take the rest: the battery \
sees the limited torque and proportionally reduced wheel energy. Feasible plans never hit this (it is a constraint).";

const PENALTY_TEXT: &str = "Transient penalty (section 4): sigma_j = S((T_j - T_{j-1})/torque_scale_nm) with \
T_{-1} = initial_torque_nm and S the smoothstep above; w_n = 1 - prod_{j=n-K+1..n} (1 - sigma_j) over the last \
K = window_steps steps (j >= 0); the forward branch of step n is multiplied by (1 + fraction*w_n). \
fraction = 0 disables it.";

#[derive(Serialize)]
struct Export<'a> {
    format: &'static str,
    description: &'static str,
    units: Units,
    vehicle: VehicleOut<'a>,
    trip: Trip,
    constraints: Constraints<'a>,
    quadrature: &'static str,
    regenerative_limit: &'static str,
    road_load_ramp_mps: f64,
    penalty: PenaltyOut,
    powertrain: PowertrainOut,
    typical: TypicalOut<'a>,
}

#[derive(Serialize)]
struct Units {
    energy: &'static str,
    speed: &'static str,
    motor_speed: &'static str,
    torque: &'static str,
    power: &'static str,
}

#[derive(Serialize)]
struct VehicleOut<'a> {
    spec: &'a str,
    #[serde(flatten)]
    parameters: &'a Vehicle,
    effective_mass_kg: f64,
    drag_coefficient_n_per_mps2: f64,
    road_load_n: f64,
    omega_per_speed_rad_per_m: f64,
    top_speed_mps: f64,
}

#[derive(Serialize)]
struct Trip {
    distance_m: f64,
    avg_speed_mps: f64,
    duration_s: f64,
    n_steps: usize,
    dt_s: f64,
    v0_mps: f64,
    v_end_mps: f64,
    grade_rad: f64,
    times_s: Vec<f64>,
}

#[derive(Serialize)]
struct Constraints<'a> {
    text: &'static str,
    v_max_requested_mps: f64,
    v_max_mps: f64,
    a_max_mps2: f64,
    d_max_mps2: f64,
    step_bounds_mps: [f64; 2],
    motor_envelope: &'a MotorLimits,
    motor_max_speed_rad_s: f64,
}

#[derive(Serialize)]
struct PenaltyOut {
    text: &'static str,
    fraction: f64,
    window_s: f64,
    window_steps: usize,
    torque_scale_nm: f64,
    initial_torque_nm: f64,
}

#[derive(Serialize)]
struct PowertrainOut {
    kind: &'static str,
    name: String,
    battery_energy: &'static str,
    omega_max_rad_s: f64,
    torque_max_nm: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    eta_floor: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    loss_coefficients: Option<LossCoefficients>,
    grid: GridOut,
}

#[derive(Serialize)]
struct GridOut {
    layout: &'static str,
    omega_rad_s: Vec<f64>,
    speed_rpm: Vec<f64>,
    torque_nm: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    eta: Option<Vec<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    bilinear_max_error_at_cell_centres: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    battery_power_loss_w: Option<Vec<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    equivalent_efficiency: Option<Vec<Vec<f64>>>,
}

#[derive(Serialize)]
struct TypicalOut<'a> {
    text: &'static str,
    cycle: &'a str,
    segments_used: &'a [usize],
    segment_distances_m: &'a [f64],
    used_fallback: bool,
    dt_s: f64,
    speeds_mps: &'a [f64],
    energy: EnergySummary,
}

/// Largest |bilinear(grid) − f| at the cell centres.
fn bilinear_error(
    omega: &[f64],
    torque: &[f64],
    values: &[Vec<f64>],
    f: impl Fn(f64, f64) -> f64,
) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..omega.len().saturating_sub(1) {
        for j in 0..torque.len().saturating_sub(1) {
            let w = 0.5 * (omega[i] + omega[i + 1]);
            let t = 0.5 * (torque[j] + torque[j + 1]);
            let bil =
                0.25 * (values[i][j] + values[i + 1][j] + values[i][j + 1] + values[i + 1][j + 1]);
            worst = worst.max((bil - f(w, t)).abs());
        }
    }
    worst
}

fn powertrain_out(pt: &Powertrain, n_omega: usize, n_torque: usize) -> PowertrainOut {
    let layout =
        "value[i][j] is at (omega_rad_s[i], torque_nm[j]); speed_rpm[i] = omega_rad_s[i]*30/pi";
    let omega = linspace(0.0, pt.omega_max(), n_omega);
    let torque = linspace(-pt.torque_max(), pt.torque_max(), n_torque);
    let speed_rpm: Vec<f64> = omega
        .iter()
        .map(|w| w * 30.0 / std::f64::consts::PI)
        .collect();
    match pt {
        Powertrain::Efficiency(map) => {
            let g = map.sample(n_omega, n_torque);
            let err = bilinear_error(&g.omega_rad_s, &g.torque_nm, &g.eta, |w, t| {
                map.eval(w, t).eta
            });
            PowertrainOut {
                kind: "efficiency_map",
                name: map.name().to_string(),
                battery_energy: BATTERY_TEXT_MAP,
                omega_max_rad_s: map.omega_max(),
                torque_max_nm: map.torque_max(),
                eta_floor: Some(ETA_FLOOR),
                loss_coefficients: None,
                grid: GridOut {
                    layout,
                    speed_rpm,
                    omega_rad_s: g.omega_rad_s,
                    torque_nm: g.torque_nm,
                    eta: Some(g.eta),
                    bilinear_max_error_at_cell_centres: Some(err),
                    battery_power_loss_w: None,
                    equivalent_efficiency: None,
                },
            }
        }
        Powertrain::Loss(loss) => {
            let sample = |f: &dyn Fn(f64, f64) -> f64| -> Vec<Vec<f64>> {
                omega
                    .iter()
                    .map(|&w| torque.iter().map(|&t| f(w, t)).collect())
                    .collect()
            };
            let p_loss = sample(&|w, t| loss.eval(w, t).power_w);
            let eq = sample(&|w, t| loss.equivalent_efficiency(w, t));
            let err = bilinear_error(&omega, &torque, &p_loss, |w, t| loss.eval(w, t).power_w);
            PowertrainOut {
                kind: "loss_model",
                name: loss.name().to_string(),
                battery_energy: BATTERY_TEXT_LOSS,
                omega_max_rad_s: loss.omega_max(),
                torque_max_nm: loss.torque_max(),
                eta_floor: None,
                loss_coefficients: Some(*loss.coefficients()),
                grid: GridOut {
                    layout,
                    speed_rpm,
                    omega_rad_s: omega,
                    torque_nm: torque,
                    eta: None,
                    bilinear_max_error_at_cell_centres: Some(err),
                    battery_power_loss_w: Some(p_loss),
                    equivalent_efficiency: Some(eq),
                },
            }
        }
    }
}

fn export<'a>(
    spec: &'a str,
    problem: &'a Problem,
    typical: &'a TypicalProfile,
    typical_energy: EnergySummary,
    n_omega: usize,
    n_torque: usize,
) -> Export<'a> {
    let veh = &problem.vehicle;
    let req = &problem.request;
    let (lo, hi) = problem.step_bounds();
    Export {
        format: FORMAT,
        description: "The discretized stop-to-stop problem solved by `speed-advisor solve` with the same arguments \
                      (Ahmadi & Bauer, EVS33 2020, eq. 12). Check a solution with `speed-advisor evaluate`.",
        units: Units {
            energy: "J (kWs = kJ in the paper's tables)",
            speed: "m/s",
            motor_speed: "rad/s (speed_rpm in rpm)",
            torque: "N*m at the motor shaft",
            power: "W",
        },
        vehicle: VehicleOut {
            spec,
            parameters: veh,
            effective_mass_kg: veh.effective_mass_kg(),
            drag_coefficient_n_per_mps2: veh.drag_coefficient(),
            road_load_n: veh.road_load_n(req.grade_rad),
            omega_per_speed_rad_per_m: veh.gear_ratio / veh.wheel_radius_m,
            top_speed_mps: veh.top_speed_mps(),
        },
        trip: Trip {
            distance_m: problem.distance_m(),
            avg_speed_mps: problem.distance_m() / problem.duration_s(),
            duration_s: problem.duration_s(),
            n_steps: problem.n_steps,
            dt_s: problem.dt_s,
            v0_mps: problem.v0_mps(),
            v_end_mps: 0.0,
            grade_rad: req.grade_rad,
            times_s: (0..=problem.n_steps).map(|k| k as f64 * problem.dt_s).collect(),
        },
        constraints: Constraints {
            text: PROBLEM_TEXT,
            v_max_requested_mps: req.v_max_mps,
            v_max_mps: problem.v_max_mps,
            a_max_mps2: veh.max_accel_mps2,
            d_max_mps2: veh.max_decel_mps2,
            step_bounds_mps: [lo, hi],
            motor_envelope: &veh.motor,
            motor_max_speed_rad_s: veh.motor.max_speed_rad_s(),
        },
        quadrature: QUADRATURE_TEXT,
        regenerative_limit: REGEN_TEXT,
        road_load_ramp_mps: ROAD_LOAD_RAMP_MPS,
        penalty: PenaltyOut {
            text: PENALTY_TEXT,
            fraction: req.penalty.fraction,
            window_s: req.penalty.window_s,
            window_steps: req.penalty.window_steps(problem.dt_s),
            torque_scale_nm: req.penalty.torque_scale * problem.vehicle.motor.peak_torque_nm,
            initial_torque_nm: req.initial_torque_nm,
        },
        powertrain: powertrain_out(&problem.powertrain, n_omega, n_torque),
        typical: TypicalOut {
            text: "The paper's typical baseline: the drive cycle's stop-to-stop segments within +-20 % of the \
                   distance, normalized in time and speed, averaged, scaled to this trip and this grid; its energy \
                   is by the same model (penalty included).",
            cycle: &typical.cycle_name,
            segments_used: &typical.segments_used,
            segment_distances_m: &typical.segment_distances_m,
            used_fallback: typical.used_fallback,
            dt_s: typical.profile.dt_s,
            speeds_mps: &typical.profile.speeds_mps,
            energy: typical_energy,
        },
    }
}

/// The export document of `problem` as JSON text (the document `export` prints), with
/// the map sampled on `n_omega` × `n_torque` nodes and the typical baseline from `cycle`.
pub fn problem_json(
    spec: &str,
    problem: &Problem,
    cycle: &DriveCycle,
    n_omega: usize,
    n_torque: usize,
    compact: bool,
) -> Result<String> {
    let typical = TypicalProfile::build(
        cycle,
        problem.distance_m(),
        problem.distance_m() / problem.duration_s(),
        problem.n_steps,
    )
    .with_context(|| format!("cannot build the typical baseline from {}", cycle.name))?;
    let energy = problem.energy_model().evaluate(&typical.profile);
    let doc = export(spec, problem, &typical, (&energy).into(), n_omega, n_torque);
    Ok(if compact {
        serde_json::to_string(&doc)?
    } else {
        serde_json::to_string_pretty(&doc)?
    })
}

pub fn run(a: &ExportArgs) -> Result<()> {
    if a.map_speeds < 2 || a.map_torques < 2 {
        anyhow::bail!("--map-speeds and --map-torques must be at least 2");
    }
    let (case, problem) = build_problem(&a.model, &a.trip)?;
    let cycle = load_cycle(a.cycle.as_deref())?;
    let text = problem_json(
        &case.vehicle,
        &problem,
        &cycle,
        a.map_speeds,
        a.map_torques,
        a.compact,
    )?;
    emit(&(text + "\n"))
}
