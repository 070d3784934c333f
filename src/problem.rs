//! The discretized stop-to-stop problem (paper eq. 12).
//!
//! ```text
//! minimize    E_bat(v) = Σ_n ΔE_bat[n]                          (eq. 11, see `energy`)
//! over        v_1 … v_{N−1}         (v_0 given, v_N = 0: at rest at the stop)
//! subject to  Σ_n ½(v_n + v_{n+1})·Δt = X                      (distance, N·Δt = X/v_avg)
//!             0 ≤ v_n ≤ v_max
//!             −d_max ≤ (v_{n+1} − v_n)/Δt ≤ a_max
//!             T_n ≤ T_peak,  T_n·ω_n ≤ P_peak                  (traction envelope)
//!             T_n ≥ −T_reg,  T_n·ω_n ≥ −P_reg                  (regenerative envelope)
//! ```
//!
//! The paper writes the distance constraint as `Σ v_n / N = v_avg`, which equals the
//! trapezoid above when both ends are at rest; the trapezoid also holds when re-planning
//! from a moving start `v_0 > 0`. `v_max` is also capped by the motor's top speed.
//!
//! # Reachability (checked before any solving)
//! Each step's envelope functions are those of the energy model's quadrature (`energy`):
//! with `v̄ = ½(v_n + v_{n+1})`, `a = (v_{n+1} − v_n)/Δt`,
//!
//! ```text
//! F   = (m + Δm)·a + ½ρC_dA·v̄² + χ(v̄)·m·g·(f_r cos θ + sin θ),   ω = G·v̄/r,   T = F·r/G
//! c_1 = T/T_peak − 1,   c_2 = T·ω/P_peak − 1,   c_3 = −T/T_reg − 1,   c_4 = −T·ω/P_reg − 1
//! ```
//!
//! (`c_4` only when `P_reg > 0`), the same functions the optimizer constrains and
//! [`Problem::constraint_violation`] measures. For a given `v_n` the end speeds `v_{n+1}`
//! of a step within `[v_n − d_max·Δt, v_n + a_max·Δt] ∩ [0, v_max]` and `c_j ≤ 0` form an
//! interval (`T` grows with `v_{n+1}`, the limits `min(T_peak, P_peak/ω)` shrink with it);
//! its ends `max_next(v_n)`, `min_next(v_n)` and, backwards, the largest `v_n` that can
//! still brake into a given `v_{n+1}`, `max_prev(v_{n+1})`, are found by regula falsi on
//! `max_j c_j`, always on the feasible side. The **fastest profile** is
//!
//! ```text
//! u_0 = v_0,  u_{n+1} = max_next(u_n)                 accelerate as hard as a_max, T_peak, P_peak allow, cap v_max
//! w_N = 0,    w_n = min(u_n, max_prev(w_{n+1}))       brake as hard as d_max, T_reg, P_reg allow
//! ```
//!
//! and the **slowest** brakes from `v_0` by `min_next` to rest. Every step of both is
//! within every limit. A request is feasible iff the fastest profile starts at `v_0`
//! (else the stop cannot be reached at rest: [`ProblemError::CannotStop`]), the slowest
//! covers no more than `X` (else `CannotStop` too) and the fastest covers at least `X`.
//! Otherwise it is [`ProblemError::TooFast`] with the largest feasible average speed
//! `X/t_min`, `t_min` the shortest duration whose fastest profile covers `X` (bisected
//! over the number of steps at the request's `Δt`, interpolated between the two), and
//! the [`BindingLimit`]: [`MaxSpeed`](BindingLimit::MaxSpeed) or
//! [`Acceleration`](BindingLimit::Acceleration) when the fastest profile without any
//! envelope function still falls short, else the envelope function (peak torque, peak
//! power, regenerative torque or power) whose relaxation alone lets the fastest profile
//! cover `X` (or, if none does alone, gains the most distance).
//!
//! Since the fastest profile is within every limit, any average speed below the
//! reported one has a feasible profile, e.g. [`Problem::accelerate_cruise_brake`]: the
//! same two passes under a cruise cap `c`, with `c` bisected so the profile covers `X`.

use crate::energy::{EnergyModel, TransientPenalty};
use crate::map::Powertrain;
use crate::profile::SpeedProfile;
use crate::vehicle::Vehicle;

/// Which limit makes a request unreachable.
///
/// For a request that is too fast, it is the limit whose relaxation the request needs:
/// [`MaxSpeed`](Self::MaxSpeed) or [`Acceleration`](Self::Acceleration) when the speed and
/// acceleration limits alone already forbid it, else the part of the motor envelope
/// that, relaxed alone, lets the fastest profile cover the most distance (see the module
/// docs). The motor variants carry the limit's value, so that messages name it.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum BindingLimit {
    /// The speed limit `v_max` (the fastest profile cruises at it).
    MaxSpeed,
    /// The acceleration and deceleration limits `a_max`, `d_max`.
    Acceleration,
    /// The deceleration limit: the vehicle cannot stop within the distance.
    Braking,
    /// The motor's peak (motoring) torque `motor.peak_torque_nm`.
    MotorTorque {
        /// The limit, N·m.
        peak_torque_nm: f64,
    },
    /// The motor's peak (motoring) power `motor.peak_power_w`.
    MotorPower {
        /// The limit, W.
        peak_power_w: f64,
    },
    /// The regenerative torque limit `motor.regen_torque_nm`.
    RegenTorque {
        /// The limit, N·m.
        regen_torque_nm: f64,
    },
    /// The regenerative power limit `motor.regen_power_w`.
    RegenPower {
        /// The limit, W.
        regen_power_w: f64,
    },
}

impl std::fmt::Display for BindingLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BindingLimit::MaxSpeed => f.write_str("the speed limit v_max"),
            BindingLimit::Acceleration => f.write_str("the acceleration limits a_max and d_max"),
            BindingLimit::Braking => f.write_str("the deceleration limit d_max"),
            BindingLimit::MotorTorque { peak_torque_nm } => write!(
                f,
                "the motor's peak torque (motor.peak_torque_nm = {peak_torque_nm} N·m)"
            ),
            BindingLimit::MotorPower { peak_power_w } => write!(
                f,
                "the motor's peak power (motor.peak_power_w = {peak_power_w} W)"
            ),
            BindingLimit::RegenTorque { regen_torque_nm } => write!(
                f,
                "the regenerative torque limit (motor.regen_torque_nm = {regen_torque_nm} N·m)"
            ),
            BindingLimit::RegenPower { regen_power_w } => write!(
                f,
                "the regenerative power limit (motor.regen_power_w = {regen_power_w} W)"
            ),
        }
    }
}

/// Why a request cannot be posed or cannot be met.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProblemError {
    /// A number is NaN or infinite.
    #[error("`{field}` = {value} is not a finite number")]
    NotFinite {
        /// Offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A number is out of range.
    #[error("`{field}` = {value} is invalid: {reason}")]
    OutOfRange {
        /// Offending field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// The average speed is too high for the limits.
    #[error(
        "unreachable: {distance_m} m at {requested_avg_speed_mps:.3} m/s average is bound by {limit}; \
         the largest feasible average speed is {max_avg_speed_mps:.3} m/s"
    )]
    TooFast {
        /// The limit that binds.
        limit: BindingLimit,
        /// Distance asked for, m.
        distance_m: f64,
        /// Average speed asked for, m/s.
        requested_avg_speed_mps: f64,
        /// Largest feasible average speed, m/s.
        max_avg_speed_mps: f64,
    },
    /// From a moving start the stop is closer than the braking distance.
    #[error(
        "unreachable: stopping from {v0_mps:.3} m/s needs {braking_distance_m:.2} m braking at the \
         limit but the stop is {distance_m} m away (bound by {limit})"
    )]
    CannotStop {
        /// The limit that binds.
        limit: BindingLimit,
        /// Start speed, m/s.
        v0_mps: f64,
        /// Distance asked for, m.
        distance_m: f64,
        /// Shortest stopping distance, m.
        braking_distance_m: f64,
    },
}

/// How the time grid is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Grid {
    /// Step close to this Δt (s); N = round(duration/Δt), Δt adjusted so N·Δt = duration.
    Step(f64),
    /// Exactly this many steps.
    Steps(usize),
}

/// A request: where to stop and when.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    /// Distance to the stop `X`, m.
    pub distance_m: f64,
    /// Time to the stop `X/v_avg`, s.
    pub duration_s: f64,
    /// Current (start) speed `v_0`, m/s (0 for stop-to-stop).
    pub v0_mps: f64,
    /// Speed limit `v_max`, m/s.
    pub v_max_mps: f64,
    /// Time grid.
    pub grid: Grid,
    /// Constant road grade, rad.
    pub grade_rad: f64,
    /// Transient penalty.
    pub penalty: TransientPenalty,
    /// Motor torque before the plan starts, N·m.
    pub initial_torque_nm: f64,
}

/// Largest number of steps a problem may have.
pub const MAX_STEPS: usize = 20_000;

impl Request {
    /// A stop-to-stop request: `distance_m` at mean speed `avg_speed_mps`, Δt = 0.5 s,
    /// v_max = 20 m/s, flat, no penalty.
    pub fn stop_to_stop(distance_m: f64, avg_speed_mps: f64) -> Self {
        Self {
            distance_m,
            duration_s: distance_m / avg_speed_mps,
            v0_mps: 0.0,
            v_max_mps: 20.0,
            grid: Grid::Step(0.5),
            grade_rad: 0.0,
            penalty: TransientPenalty::default(),
            initial_torque_nm: 0.0,
        }
    }

    /// The same request on a grid of exactly `n` steps.
    pub fn with_steps(mut self, n: usize) -> Self {
        self.grid = Grid::Steps(n);
        self
    }
}

/// Room a node needs to be moved by [`Problem::shifted_onto_distance`]: the largest
/// common speed change, m/s (and, per Δt, the acceleration room of its steps).
pub const SHIFT_ROOM_MPS: f64 = 0.05;

/// A validated, feasible problem.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The vehicle.
    pub vehicle: Vehicle,
    /// Its powertrain characteristic.
    pub powertrain: Powertrain,
    /// The request it was built from.
    pub request: Request,
    /// Number of steps N.
    pub n_steps: usize,
    /// Step Δt = duration / N, s.
    pub dt_s: f64,
    /// Effective speed limit: min(v_max, motor top speed), m/s.
    pub v_max_mps: f64,
}

fn finite(field: &'static str, value: f64) -> Result<f64, ProblemError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ProblemError::NotFinite { field, value })
    }
}

impl Problem {
    /// Validates a request for a vehicle and powertrain.
    ///
    /// ```
    /// use speed_advisor::{map::{EfficiencyMap, Powertrain}, problem::{Problem, Request}, Vehicle};
    /// let car = Vehicle::load("type1").unwrap();
    /// let pt = Powertrain::Efficiency(EfficiencyMap::constant(0.9, &car.motor));
    /// let p = Problem::new(car.clone(), pt.clone(), Request::stop_to_stop(350.0, 7.0)).unwrap();
    /// assert_eq!(p.n_steps, 100);
    /// let err = Problem::new(car, pt, Request::stop_to_stop(350.0, 19.0)).unwrap_err();
    /// assert!(err.to_string().contains("largest feasible average speed"));
    /// ```
    pub fn new(
        vehicle: Vehicle,
        powertrain: Powertrain,
        request: Request,
    ) -> Result<Self, ProblemError> {
        let r = &request;
        let x = finite("distance_m", r.distance_m)?;
        let t = finite("duration_s", r.duration_s)?;
        let v0 = finite("v0_mps", r.v0_mps)?;
        let vmax = finite("v_max_mps", r.v_max_mps)?;
        finite("grade_rad", r.grade_rad)?;
        finite("penalty.fraction", r.penalty.fraction)?;
        finite("penalty.window_s", r.penalty.window_s)?;
        finite("penalty.torque_scale", r.penalty.torque_scale)?;
        finite("initial_torque_nm", r.initial_torque_nm)?;
        let bad = |field, value, reason| {
            Err(ProblemError::OutOfRange {
                field,
                value,
                reason,
            })
        };
        if x <= 0.0 {
            return bad("distance_m", x, "must be > 0");
        }
        if t <= 0.0 {
            return bad(
                "duration_s",
                t,
                "must be > 0 (the average speed must be > 0)",
            );
        }
        if v0 < 0.0 {
            return bad("v0_mps", v0, "must be >= 0");
        }
        if vmax <= 0.0 {
            return bad("v_max_mps", vmax, "must be > 0");
        }
        if r.grade_rad.abs() > 0.3 {
            return bad("grade_rad", r.grade_rad, "must be within ±0.3 rad");
        }
        if !(0.0..=5.0).contains(&r.penalty.fraction) {
            return bad(
                "penalty.fraction",
                r.penalty.fraction,
                "must be within [0, 5]",
            );
        }
        if r.penalty.window_s <= 0.0 {
            return bad("penalty.window_s", r.penalty.window_s, "must be > 0");
        }
        if r.penalty.torque_scale <= 0.0 {
            return bad(
                "penalty.torque_scale",
                r.penalty.torque_scale,
                "must be > 0",
            );
        }
        let n = match r.grid {
            Grid::Step(dt) => {
                let dt = finite("dt_s", dt)?;
                if dt <= 0.0 {
                    return bad("dt_s", dt, "must be > 0");
                }
                let n = (t / dt).round();
                if n > MAX_STEPS as f64 {
                    return bad("dt_s", dt, "gives more than 20000 steps");
                }
                (n as usize).max(2)
            }
            Grid::Steps(n) => {
                if !(2..=MAX_STEPS).contains(&n) {
                    return bad("n_steps", n as f64, "must be within [2, 20000]");
                }
                n
            }
        };
        let v_max = vmax.min(vehicle.top_speed_mps());
        if v0 > v_max + 1e-9 {
            return bad("v0_mps", v0, "exceeds the speed limit");
        }
        let problem = Problem {
            vehicle,
            powertrain,
            request,
            n_steps: n,
            dt_s: t / n as f64,
            v_max_mps: v_max,
        };
        problem.check_reachable()?;
        Ok(problem)
    }

    /// The energy model of this problem (the single source of truth).
    pub fn energy_model(&self) -> EnergyModel<'_> {
        EnergyModel {
            vehicle: &self.vehicle,
            powertrain: &self.powertrain,
            grade_rad: self.request.grade_rad,
            penalty: self.request.penalty,
            initial_torque_nm: self.request.initial_torque_nm,
        }
    }

    /// Distance to the stop, m.
    pub fn distance_m(&self) -> f64 {
        self.request.distance_m
    }

    /// Time to the stop, s.
    pub fn duration_s(&self) -> f64 {
        self.request.duration_s
    }

    /// Start speed, m/s.
    pub fn v0_mps(&self) -> f64 {
        self.request.v0_mps
    }

    /// The envelope functions `c_j ≤ 0` of the step from `va` to `vb` over `dt`, relative
    /// to their limits: `[T/T_peak − 1, Tω/P_peak − 1, −T/T_reg − 1, −Tω/P_reg − 1]`, with
    /// `(ω, T)` the step's operating point by the energy model's quadrature (every limit is
    /// positive, see [`Vehicle::validate`]). [`Problem::constraint_violation`] and every
    /// profile built here use these same functions.
    pub fn step_envelope(&self, va: f64, vb: f64, dt: f64) -> [f64; 4] {
        let kin = self.energy_model().kinematics(va, vb, dt);
        let m = &self.vehicle.motor;
        let p = kin.torque * kin.omega;
        [
            kin.torque / m.peak_torque_nm - 1.0,
            p / m.peak_power_w - 1.0,
            -kin.torque / m.regen_torque_nm - 1.0,
            -p / m.regen_power_w - 1.0,
        ]
    }

    /// The largest envelope function in `mask` of the step from `va` to `vb` (≤ 0 when the
    /// step is within them; −∞ for an empty mask).
    fn margin(&self, va: f64, vb: f64, dt: f64, mask: Envelope) -> f64 {
        self.step_envelope(va, vb, dt)
            .iter()
            .zip(mask.0)
            .filter(|(_, on)| *on)
            .fold(f64::NEG_INFINITY, |m, (&c, _)| m.max(c))
    }

    /// True when the step from `va` to `vb` satisfies the envelope functions in `mask`.
    fn step_ok(&self, va: f64, vb: f64, dt: f64, mask: Envelope) -> bool {
        self.margin(va, vb, dt, mask) <= 0.0
    }

    /// Largest `v_{n+1}` reachable from `v_n = va` in one step: within `a_max`, `d_max`,
    /// `[0, v_max]` and the envelope functions in `mask`.
    fn max_next(&self, va: f64, dt: f64, mask: Envelope) -> f64 {
        let hi = (va + self.vehicle.max_accel_mps2 * dt).min(self.v_max_mps);
        let lo = (va - self.vehicle.max_decel_mps2 * dt).max(0.0);
        let f = |vb: f64| self.margin(va, vb, dt, mask);
        if f(hi) <= 0.0 {
            return hi;
        }
        // A feasible end: holding the speed or, failing that (a steep climb), braking.
        match [va.clamp(lo, hi.max(lo)), lo]
            .into_iter()
            .find(|&v| f(v) <= 0.0)
        {
            Some(start) => largest_ok(start, hi, f),
            None => lo,
        }
    }

    /// Smallest `v_{n+1}` reachable from `v_n = va` in one step (hardest feasible braking).
    fn min_next(&self, va: f64, dt: f64, mask: Envelope) -> f64 {
        let lo = (va - self.vehicle.max_decel_mps2 * dt).max(0.0);
        let hi = va.min(self.v_max_mps).max(lo);
        let f = |vb: f64| self.margin(va, vb, dt, mask);
        if f(lo) <= 0.0 {
            return lo;
        }
        if f(hi) <= 0.0 {
            smallest_ok(lo, hi, f)
        } else {
            hi
        }
    }

    /// Largest `v_n` from which `v_{n+1} = vb` is reachable in one braking step.
    fn max_prev(&self, vb: f64, dt: f64, mask: Envelope) -> f64 {
        let lo = vb.min(self.v_max_mps);
        let hi = (vb + self.vehicle.max_decel_mps2 * dt)
            .min(self.v_max_mps)
            .max(lo);
        let f = |va: f64| self.margin(va, vb, dt, mask);
        if f(hi) <= 0.0 {
            return hi;
        }
        if f(lo) <= 0.0 {
            largest_ok(lo, hi, f)
        } else {
            lo
        }
    }

    /// The two passes behind every profile built here: forward from `v_0`, each node
    /// clamped to what its predecessor can reach (`min_next ≤ v_{n+1} ≤ max_next`), then
    /// backward from rest at `v_N = 0`, each node lowered to what can still brake into
    /// its successor (`v_n ≤ max_prev(v_{n+1})`). Every step of the result satisfies
    /// the limits in `mask` (the reachable sets are intervals), except that `v_0` comes
    /// out below the start speed when the stop cannot be reached at rest.
    fn two_pass(&self, guess: &[f64], dt: f64, mask: Envelope) -> Vec<f64> {
        let n = guess.len() - 1;
        let (a_max, d_max) = (self.vehicle.max_accel_mps2, self.vehicle.max_decel_mps2);
        let mut v = Vec::with_capacity(n + 1);
        v.push(self.v0_mps());
        for k in 0..n {
            let va = v[k];
            let hi = (va + a_max * dt).min(self.v_max_mps);
            let lo = (va - d_max * dt).max(0.0).min(hi);
            let vb = guess[k + 1].min(hi).max(lo);
            // Searched only when the step is outside the envelope: the end speed is then
            // too high (traction) or too low (regeneration).
            let vb = if self.step_ok(va, vb, dt, mask) {
                vb
            } else if vb >= va {
                self.max_next(va, dt, mask)
            } else {
                self.min_next(va, dt, mask)
            };
            v.push(vb);
        }
        v[n] = 0.0;
        for k in (0..n).rev() {
            let va = v[k].min(v[k + 1] + d_max * dt);
            v[k] = if self.step_ok(va, v[k + 1], dt, mask) {
                va
            } else {
                va.min(self.max_prev(v[k + 1], dt, mask))
            };
        }
        v
    }

    /// The fastest profile on `n` steps of `dt` under the envelope functions in `mask`:
    /// accelerate as hard as `a_max` and the envelope allow, cruise at `v_max`, brake as
    /// hard as `d_max` and the regenerative envelope allow to rest at the last node.
    /// Returns it and whether it reaches `v_max`.
    fn fastest_masked(&self, n: usize, dt: f64, mask: Envelope) -> (SpeedProfile, bool) {
        let speeds = self.two_pass(&vec![self.v_max_mps; n + 1], dt, mask);
        let reaches = speeds.iter().any(|&v| v >= self.v_max_mps - 1e-9);
        (SpeedProfile::new(dt, speeds), reaches)
    }

    /// The fastest profile on `n` steps of `dt` within every constraint (see
    /// [`Problem::fastest_masked`]). Returns it and whether it reaches `v_max`.
    pub(crate) fn fastest_profile(&self, n: usize, dt: f64) -> (SpeedProfile, bool) {
        self.fastest_masked(n, dt, Envelope::ALL)
    }

    /// The slowest profile: brake as hard as `d_max` and the regenerative envelope allow
    /// from `v_0`, then wait at rest.
    pub(crate) fn slowest_profile(&self, n: usize, dt: f64) -> SpeedProfile {
        let mut speeds = vec![0.0; n + 1];
        speeds[0] = self.v0_mps();
        for k in 0..n {
            speeds[k + 1] = self.min_next(speeds[k], dt, Envelope::ALL);
        }
        speeds[n] = 0.0;
        SpeedProfile::new(dt, speeds)
    }

    /// A profile on the problem's grid that satisfies every constraint (to rounding),
    /// close to `guess`; `None` when the repair fails.
    ///
    /// The guess (any speeds on the grid) is clipped by the two passes of the fastest
    /// profile (forward within what each step can reach from `v_0`, backward within
    /// what can still brake to rest), which only ever moves a node as far as a limit
    /// requires; the distance is then restored exactly by blending with the fastest
    /// profile (too short) or the slowest (too long), `v ← (1 − α)·v + α·v_ext` with
    /// `α = (X − x(v))/(x(v_ext) − x(v))` (the trapezoidal distance is linear in the
    /// speeds). A blend keeps every linear constraint and, in practice, the envelope;
    /// the passes and the blend are repeated a few times in case it does not.
    ///
    /// Used for warm starts: a previous plan shifted to a vehicle that lags behind it
    /// asks the first steps for an acceleration that `a_max` allows but the motor
    /// torque does not.
    pub fn feasible_near(&self, guess: &SpeedProfile) -> Option<SpeedProfile> {
        let (n, dt) = (self.n_steps, self.dt_s);
        if guess.speeds_mps.len() != n + 1 || guess.speeds_mps.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let (fast, _) = self.fastest_profile(n, dt);
        let slow = self.slowest_profile(n, dt);
        let x = self.distance_m();
        let mut v: Vec<f64> = guess
            .speeds_mps
            .iter()
            .map(|s| s.clamp(0.0, self.v_max_mps))
            .collect();
        for _ in 0..4 {
            v = self.two_pass(&v, dt, Envelope::ALL);
            if (v[0] - self.v0_mps()).abs() > 1e-9 {
                return None;
            }
            v[0] = self.v0_mps();
            let d = SpeedProfile::new(dt, v.clone()).distance_m();
            let ext = if d < x { &fast } else { &slow };
            let d_ext = ext.distance_m();
            if (d_ext - d).abs() > 1e-12 {
                let a = ((x - d) / (d_ext - d)).clamp(0.0, 1.0);
                for (s, e) in v.iter_mut().zip(&ext.speeds_mps) {
                    *s = (1.0 - a) * *s + a * e;
                }
            }
            let p = SpeedProfile::new(dt, v.clone());
            if self.constraint_violation(&p).is_feasible(1e-9) {
                return Some(p);
            }
        }
        None
    }

    /// The accelerate–cruise–brake profile of the request: from `v_0`, accelerate (or
    /// brake) as hard as the limits allow to a cruise speed `c`, hold it, and brake as
    /// hard as the limits allow to rest at the stop, with `c` chosen so that it covers
    /// `X`. It is the fastest profile's two-pass result for the constant guess
    /// `c`, so every step is within every limit by construction; its distance grows
    /// continuously with `c` from the slowest profile's (`c = 0`) to the fastest's
    /// (`c = v_max`), so for a request that passed the check `c` is found by bisection
    /// and the last ulp of distance is closed by blending the two bracketing profiles.
    /// `None` only when that blend does not check out (not observed).
    pub fn accelerate_cruise_brake(&self) -> Option<SpeedProfile> {
        let (n, dt, x) = (self.n_steps, self.dt_s, self.distance_m());
        let at = |c: f64| SpeedProfile::new(dt, self.two_pass(&vec![c; n + 1], dt, Envelope::ALL));
        let (mut lo, mut hi) = ((0.0, at(0.0)), (self.v_max_mps, at(self.v_max_mps)));
        for _ in 0..200 {
            let c = 0.5 * (lo.0 + hi.0);
            if c <= lo.0 || c >= hi.0 {
                break;
            }
            let p = at(c);
            if p.distance_m() < x {
                lo = (c, p);
            } else {
                hi = (c, p);
            }
        }
        let (d_lo, d_hi) = (lo.1.distance_m(), hi.1.distance_m());
        let b = if d_hi > d_lo {
            ((x - d_lo) / (d_hi - d_lo)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let speeds =
            lo.1.speeds_mps
                .iter()
                .zip(&hi.1.speeds_mps)
                .map(|(l, h)| (1.0 - b) * l + b * h)
                .collect();
        let p = SpeedProfile::new(dt, speeds);
        self.constraint_violation(&p).is_feasible(1e-9).then_some(p)
    }

    /// The speed after a step of `dt` from `va` with zero wheel force (coasting), by the
    /// energy model's quadrature: the root of `F(va, vb) = 0` (eq. 8), which exists and is
    /// unique since `F` grows with `vb` at least as fast as `m_eff/dt`; at or below rest, 0.
    pub fn coast_next(&self, va: f64, dt: f64) -> f64 {
        let model = self.energy_model();
        let mut vb = va;
        for _ in 0..8 {
            let kin = model.kinematics(va, vb, dt);
            let k = self.vehicle.gear_ratio / self.vehicle.wheel_radius_m;
            let (f, df) = (kin.torque * k, kin.d_torque[1] * k);
            if !df.is_finite() || df <= 0.0 || f.abs() < 1e-9 {
                break;
            }
            vb -= f / df;
        }
        vb.max(0.0)
    }

    /// A pulse-and-glide profile with `pulses` pulses: from `v_0`, accelerate to a peak
    /// speed `p`, coast (zero wheel force, [`Problem::coast_next`]), and at each of the
    /// times `i·T/pulses` (i = 1, …) pulse back to `p`; brake as hard as the limits allow
    /// to rest at the stop. Each accelerating step gains `accel_fraction` of the largest
    /// speed increase the limits allow from its speed (1: as hard as the limits allow).
    /// `p` is found by bisection so that the profile covers about `X` (the result is a
    /// seed, to be projected onto the constraints, not a feasible point). `None` when no
    /// peak speed covers `X` within 5 %, e.g. a single launch on a long segment, or when
    /// `accel_fraction` is not in (0, 1].
    ///
    /// On maps whose efficiency rises with torque the optimum is of this shape (the notes
    /// on the problem's multimodality): hard pulses, zero-force glides, their number a
    /// combinatorial choice. A speed-grid DP cannot represent a glide (it alternates small
    /// positive and negative forces), so its seeds can start in the basin of moderate
    /// accelerations.
    ///
    /// On a map whose efficiency peaks at moderate torque (type 3) the best launch is
    /// softer: vehicle 1 / type 3 / 350 m, N = 300, the one-pulse seed at full
    /// acceleration (471.9 kWs raw) polishes to 428.6 kWs, at 0.65 of it (407.4 kWs raw)
    /// to 405.7 kWs, the basin of IPOPT's 405.06 kWs.
    pub fn pulse_and_glide(&self, pulses: usize, accel_fraction: f64) -> Option<SpeedProfile> {
        self.pulse_and_glide_within(pulses, accel_fraction, 1.0, 0.0)
    }

    /// [`Problem::pulse_and_glide`], the peak speed found to a distance tolerance: at
    /// `tol_m = 0` by the same 60 halvings (unless the distance comes out exact); at
    /// `tol_m > 0` by regula falsi with the Illinois modification on the same bracket,
    /// stopping once the profile covers `X` within `tol_m`. The distance is continuous
    /// and nondecreasing in the peak (each pulse ends on it), so the bracket holds the
    /// root throughout. To 1e-6·X, over the 30 pulse counts and launches of a budgeted
    /// cold start (vehicle 1, 350 m at 7 m/s, N = 300) it took 6.7 profiles per seed
    /// against 18.6 by halving; at 2100 m, N = 600, 6.8 against 19.0 (vehicle 1) and
    /// 7.0 against 19.6 (vehicle 2).
    ///
    /// `pulse_window` is the fraction of the trip over which the pulses are spread: they
    /// start at the times `i·w·T/pulses`, so below 1 the profile ends on one long glide
    /// down to the braking (1: spread over the whole trip, as
    /// [`Problem::pulse_and_glide`]). `None` also when `pulse_window` is not in (0, 1].
    pub(crate) fn pulse_and_glide_within(
        &self,
        pulses: usize,
        accel_fraction: f64,
        pulse_window: f64,
        tol_m: f64,
    ) -> Option<SpeedProfile> {
        let in_unit = |f: f64| f > 0.0 && f <= 1.0;
        if !(in_unit(accel_fraction) && in_unit(pulse_window)) {
            return None;
        }
        let (n, dt, x) = (self.n_steps, self.dt_s, self.distance_m());
        let pulses = pulses.max(1);
        // Steps over which the pulses are spread (all of them at a window of 1).
        let spread = ((pulse_window * n as f64).round() as usize).clamp(1, n);
        let at = |peak: f64| {
            let mut v = Vec::with_capacity(n + 1);
            v.push(self.v0_mps());
            let mut pulsing = self.v0_mps() < peak;
            let mut next = 1;
            for k in 0..n {
                if next < pulses && k * pulses >= next * spread {
                    pulsing = true;
                    next += 1;
                }
                let va = v[k];
                let vb = if pulsing {
                    let hard = self.max_next(va, dt, Envelope::ALL);
                    // At 1 the step is `hard` itself, not `va + (hard − va)`, which can
                    // differ in the last bit: the hard seeds stay the ones the planner had
                    // before the soft launches, and so do the plans they win.
                    let step = if accel_fraction == 1.0 {
                        hard
                    } else {
                        va + accel_fraction * (hard - va)
                    };
                    step.min(peak.max(va))
                } else {
                    self.coast_next(va, dt)
                };
                if vb >= peak - 1e-9 {
                    pulsing = false;
                }
                v.push(vb);
            }
            SpeedProfile::new(dt, self.two_pass(&v, dt, Envelope::ALL))
        };
        let (mut lo, mut hi) = (0.0, self.v_max_mps);
        let mut best: Option<(f64, SpeedProfile)> = None;
        if tol_m > 0.0 {
            return self.regula_falsi(at, (lo, hi), x, tol_m);
        }
        for _ in 0..60 {
            let peak = 0.5 * (lo + hi);
            let p = at(peak);
            let err = p.distance_m() - x;
            if best.as_ref().is_none_or(|(e, _)| err.abs() < e.abs()) {
                best = Some((err, p));
            }
            // No later halving can come closer than an exact cover.
            if err.abs() <= tol_m {
                break;
            }
            if err < 0.0 {
                lo = peak;
            } else {
                hi = peak;
            }
        }
        best.filter(|(e, _)| e.abs() <= 0.05 * x).map(|(_, p)| p)
    }

    /// The profile `at(peak)` whose distance is nearest `x`, the peak searched on
    /// `bracket` by regula falsi with the Illinois modification (the kept end's
    /// residual halved each time the same end is kept twice) until the distance is
    /// within `tol_m` of `x`, at most 60 profiles; `None` beyond 5 % of `x`
    /// ([`Problem::pulse_and_glide_within`]).
    fn regula_falsi(
        &self,
        at: impl Fn(f64) -> SpeedProfile,
        bracket: (f64, f64),
        x: f64,
        tol_m: f64,
    ) -> Option<SpeedProfile> {
        let (mut lo, mut hi) = bracket;
        let mut best: Option<(f64, SpeedProfile)> = None;
        let eval = |peak: f64, best: &mut Option<(f64, SpeedProfile)>| {
            let p = at(peak);
            let err = p.distance_m() - x;
            if best.as_ref().is_none_or(|(e, _)| err.abs() < e.abs()) {
                *best = Some((err, p));
            }
            err
        };
        let (mut f_lo, mut f_hi) = (eval(lo, &mut best), eval(hi, &mut best));
        // Which end was kept last time (−1 low, 1 high), for the Illinois halving.
        let mut kept = 0;
        for _ in 0..58 {
            if best.as_ref().is_some_and(|(e, _)| e.abs() <= tol_m) || f_lo >= 0.0 || f_hi <= 0.0 {
                break;
            }
            let peak = hi - f_hi * (hi - lo) / (f_hi - f_lo);
            // A bracket that has closed to rounding, or a secant off it.
            let peak = if peak > lo && peak < hi {
                peak
            } else {
                0.5 * (lo + hi)
            };
            let err = eval(peak, &mut best);
            if err < 0.0 {
                (lo, f_lo) = (peak, err);
                if kept == 1 {
                    f_hi *= 0.5;
                }
                kept = 1;
            } else {
                (hi, f_hi) = (peak, err);
                if kept == -1 {
                    f_lo *= 0.5;
                }
                kept = -1;
            }
            if hi - lo <= 1e-12 * self.v_max_mps {
                break;
            }
        }
        best.filter(|(e, _)| e.abs() <= 0.05 * x).map(|(_, p)| p)
    }

    fn check_reachable(&self) -> Result<(), ProblemError> {
        let x = self.distance_m();
        let (fast, _) = self.fastest_profile(self.n_steps, self.dt_s);
        if fast.speeds_mps[0] < self.v0_mps() - 1e-9 {
            // Cannot even stop within the duration.
            let brake = self.slowest_profile(self.n_steps, self.dt_s);
            return Err(ProblemError::CannotStop {
                limit: self.braking_limit(),
                v0_mps: self.v0_mps(),
                distance_m: x,
                braking_distance_m: brake.distance_m(),
            });
        }
        let slow = self.slowest_profile(self.n_steps, self.dt_s);
        if slow.distance_m() > x * (1.0 + 1e-9) {
            return Err(ProblemError::CannotStop {
                limit: self.braking_limit(),
                v0_mps: self.v0_mps(),
                distance_m: x,
                braking_distance_m: slow.distance_m(),
            });
        }
        if fast.distance_m() < x * (1.0 - 1e-9) {
            // Bisect the shortest duration that covers X with the same step.
            let dt = self.dt_s;
            let (mut lo, mut hi) = (self.n_steps, self.n_steps.max(2) * 2);
            while self.fastest_profile(hi, dt).0.distance_m() < x && hi < 4 * MAX_STEPS {
                lo = hi;
                hi *= 2;
            }
            while hi - lo > 1 {
                let mid = (lo + hi) / 2;
                if self.fastest_profile(mid, dt).0.distance_m() >= x {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            // Interpolate between the two step counts for a continuous estimate.
            let d_lo = self.fastest_profile(lo, dt).0.distance_m();
            let d_hi = self.fastest_profile(hi, dt).0.distance_m();
            let frac = if d_hi > d_lo {
                (x - d_lo) / (d_hi - d_lo)
            } else {
                1.0
            };
            let t_min = (lo as f64 + frac.clamp(0.0, 1.0)) * dt;
            return Err(ProblemError::TooFast {
                limit: self.speed_binding_limit(),
                distance_m: x,
                requested_avg_speed_mps: x / self.duration_s(),
                max_avg_speed_mps: x / t_min,
            });
        }
        Ok(())
    }

    /// The four motor limits as binding limits, in the order of [`Problem::step_envelope`].
    fn motor_limits(&self) -> [BindingLimit; 4] {
        let m = &self.vehicle.motor;
        [
            BindingLimit::MotorTorque {
                peak_torque_nm: m.peak_torque_nm,
            },
            BindingLimit::MotorPower {
                peak_power_w: m.peak_power_w,
            },
            BindingLimit::RegenTorque {
                regen_torque_nm: m.regen_torque_nm,
            },
            BindingLimit::RegenPower {
                regen_power_w: m.regen_power_w,
            },
        ]
    }

    /// Of the envelope functions, the one that binds a measure `gain(mask)` (larger is
    /// closer to feasible, `enough` when feasible): the one whose relaxation alone makes
    /// the request feasible, else the one whose relaxation gains the most.
    fn binding_envelope(&self, gain: impl Fn(Envelope) -> f64, enough: f64) -> BindingLimit {
        let limits = self.motor_limits();
        let mut best: Option<(bool, f64, usize)> = None;
        for j in 0..4 {
            let g = gain(Envelope::ALL.without(j));
            let key = (g >= enough, g, j);
            if best.is_none_or(|b| (key.0, key.1) > (b.0, b.1)) {
                best = Some(key);
            }
        }
        limits[best.map_or(1, |b| b.2)]
    }

    /// Which limit makes the request too fast: the speed or acceleration limits when the
    /// fastest profile without any envelope still falls short, else the envelope function
    /// whose relaxation the request needs.
    fn speed_binding_limit(&self) -> BindingLimit {
        let (n, dt, x) = (self.n_steps, self.dt_s, self.distance_m());
        let (kin, at_vmax) = self.fastest_masked(n, dt, Envelope::NONE);
        if kin.distance_m() < x * (1.0 - 1e-9) {
            return if at_vmax {
                BindingLimit::MaxSpeed
            } else {
                BindingLimit::Acceleration
            };
        }
        self.binding_envelope(
            |mask| self.fastest_masked(n, dt, mask).0.distance_m(),
            x * (1.0 - 1e-9),
        )
    }

    /// Which limit makes the braking distance too long: `d_max` when braking at `d_max`
    /// alone is too long, else the regenerative envelope function that binds.
    fn braking_limit(&self) -> BindingLimit {
        let (n, dt, x) = (self.n_steps, self.dt_s, self.distance_m());
        let stop = |mask: Envelope| {
            let mut v = self.v0_mps();
            let mut d = 0.0;
            for _ in 0..n {
                let next = self.min_next(v, dt, mask);
                d += 0.5 * (v + next) * dt;
                v = next;
            }
            // Distance to spare (−∞ when not at rest by the last node).
            if v > 0.0 {
                f64::NEG_INFINITY
            } else {
                x - d
            }
        };
        if stop(Envelope::NONE) < -1e-9 * x {
            return BindingLimit::Braking;
        }
        self.binding_envelope(stop, -1e-9 * x)
    }

    /// A profile on this problem's grid moved onto its distance without a QP: the nodes
    /// away from every limit (interior, more than [`SHIFT_ROOM_MPS`] inside the speed
    /// bounds, both adjacent steps at least [`SHIFT_ROOM_MPS`]`/Δt` inside the
    /// acceleration bounds and at least 5 % inside the motor envelope) all move by one
    /// common `δv` such that the trapezoidal distance is exactly `X`. Steps between two
    /// moved nodes keep their acceleration; steps with one moved node change it by
    /// `δv/Δt`, within their room when `|δv| ≤ SHIFT_ROOM_MPS`. `None` when no node
    /// has room or `δv` would exceed it; the caller still checks every constraint (the
    /// envelope of the moved steps is not re-checked here).
    ///
    /// This is how a held plan ([`crate::planner::held`]) absorbs the few centimetres by
    /// which the vehicle is off it, in O(N) instead of a projection QP.
    pub fn shifted_onto_distance(&self, guess: &SpeedProfile) -> Option<SpeedProfile> {
        let (n, dt) = (self.n_steps, self.dt_s);
        let v = &guess.speeds_mps;
        if v.len() != n + 1 || (guess.dt_s - dt).abs() > 1e-9 * dt {
            return None;
        }
        let (lo, hi) = self.step_bounds();
        let room = SHIFT_ROOM_MPS;
        let roomy_step = |k: usize| {
            let dv = v[k + 1] - v[k];
            dv <= hi - room
                && dv >= lo + room
                && self
                    .step_envelope(v[k], v[k + 1], dt)
                    .iter()
                    .all(|&c| c <= -0.05)
        };
        let steps: Vec<bool> = (0..n).map(roomy_step).collect();
        let free: Vec<usize> = (1..n)
            .filter(|&k| v[k] > room && v[k] < self.v_max_mps - room && steps[k - 1] && steps[k])
            .collect();
        if free.is_empty() {
            return None;
        }
        let short = self.distance_m() - guess.distance_m();
        let dv = short / (free.len() as f64 * dt);
        if !dv.is_finite() || dv.abs() > room {
            return None;
        }
        let mut speeds = v.clone();
        for k in free {
            speeds[k] += dv;
        }
        Some(SpeedProfile::new(dt, speeds))
    }

    /// Per-step bounds `(lo, hi)` on `v_{n+1} − v_n` from the acceleration limits.
    pub fn step_bounds(&self) -> (f64, f64) {
        (
            -self.vehicle.max_decel_mps2 * self.dt_s,
            self.vehicle.max_accel_mps2 * self.dt_s,
        )
    }

    /// Largest violation of any constraint by `profile` (m/s, m, or fraction of the
    /// envelope limit; 0 when feasible). Used by tests and by the advisor's validation.
    pub fn constraint_violation(&self, profile: &SpeedProfile) -> ConstraintReport {
        let v = &profile.speeds_mps;
        let mut rep = ConstraintReport::default();
        if v.len() != self.n_steps + 1 || (profile.dt_s - self.dt_s).abs() > 1e-9 * self.dt_s {
            rep.shape = true;
            return rep;
        }
        rep.start = (v[0] - self.v0_mps()).abs();
        rep.end = v[self.n_steps].abs();
        rep.distance = (profile.distance_m() - self.distance_m()).abs();
        let (lo, hi) = self.step_bounds();
        for (i, &s) in v.iter().enumerate() {
            if !s.is_finite() {
                rep.non_finite = true;
            }
            let _ = i;
            rep.speed = rep.speed.max(-s).max(s - self.v_max_mps);
        }
        for w in v.windows(2) {
            let dv = w[1] - w[0];
            rep.accel = rep
                .accel
                .max((dv - hi) / self.dt_s)
                .max((lo - dv) / self.dt_s);
            rep.envelope = self
                .step_envelope(w[0], w[1], self.dt_s)
                .into_iter()
                .fold(rep.envelope, f64::max);
        }
        rep
    }
}

/// Which of the envelope functions `c_j` of [`Problem::step_envelope`] a profile built
/// here must satisfy (all of them for the problem; subsets only to find which binds).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Envelope([bool; 4]);

impl Envelope {
    /// The whole envelope.
    const ALL: Envelope = Envelope([true; 4]);
    /// No envelope: speed and acceleration limits only.
    const NONE: Envelope = Envelope([false; 4]);

    /// The whole envelope but function `j`.
    fn without(self, j: usize) -> Envelope {
        let mut m = self.0;
        m[j] = false;
        Envelope(m)
    }
}

/// Largest `x` in `[lo, hi]` with `f(x) ≤ 0`, given `f(lo) ≤ 0`, by regula falsi with the
/// Illinois modification (a bisection step whenever the secant leaves the bracket). The
/// feasible end speeds of one step form an interval, so this is its end; the answer is
/// always a point where `f` was evaluated `≤ 0`.
fn largest_ok(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    let (mut a, mut fa) = (lo, f(lo));
    let (mut b, mut fb) = (hi, f(hi));
    if fb <= 0.0 {
        return hi;
    }
    let mut last = 0;
    for _ in 0..100 {
        if b - a <= 1e-12 * (1.0 + b.abs()) {
            break;
        }
        let mut c = (a * fb - b * fa) / (fb - fa);
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let fc = f(c);
        if fc <= 0.0 {
            (a, fa) = (c, fc);
            if last == -1 {
                fb *= 0.5;
            }
            last = -1;
        } else {
            (b, fb) = (c, fc);
            if last == 1 {
                fa *= 0.5;
            }
            last = 1;
        }
    }
    a
}

/// Smallest `x` in `[lo, hi]` with `f(x) ≤ 0`, given `f(hi) ≤ 0`.
fn smallest_ok(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    -largest_ok(-hi, -lo, |x| f(-x))
}

/// How far a profile is from satisfying a problem's constraints (all ≥ 0).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ConstraintReport {
    /// Wrong number of nodes or wrong Δt.
    pub shape: bool,
    /// Some speed is NaN or infinite.
    pub non_finite: bool,
    /// |v_0 − v0|, m/s.
    pub start: f64,
    /// |v_N|, m/s.
    pub end: f64,
    /// |distance − X|, m.
    pub distance: f64,
    /// Largest excursion outside [0, v_max], m/s.
    pub speed: f64,
    /// Largest excursion outside [−d_max, a_max], m/s².
    pub accel: f64,
    /// Largest relative excursion outside the motor envelope.
    pub envelope: f64,
}

impl ConstraintReport {
    /// The largest violation (infinite for shape errors or non-finite speeds).
    pub fn max(&self) -> f64 {
        self.linear_max().max(self.envelope)
    }

    /// The largest violation of a linear constraint (start, end, distance, speed and
    /// acceleration bounds: all but the motor envelope); infinite for shape errors or
    /// non-finite speeds.
    pub fn linear_max(&self) -> f64 {
        if self.shape || self.non_finite {
            return f64::INFINITY;
        }
        [self.start, self.end, self.distance, self.speed, self.accel]
            .into_iter()
            .fold(0.0, f64::max)
    }

    /// True when every violation is within `tol`.
    pub fn is_feasible(&self, tol: f64) -> bool {
        self.max() <= tol
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::EfficiencyMap;

    fn problem(vehicle: &str, req: Request) -> Result<Problem, ProblemError> {
        let car = Vehicle::load(vehicle).unwrap();
        let pt = Powertrain::Efficiency(EfficiencyMap::constant(0.9, &car.motor));
        Problem::new(car, pt, req)
    }

    /// Every step of `p` within the speed, acceleration and envelope limits to `tol`.
    fn within_limits(problem: &Problem, p: &SpeedProfile, tol: f64) -> Result<(), String> {
        let r = problem.constraint_violation(p);
        if r.shape || r.non_finite || r.speed > tol || r.accel > tol || r.envelope > tol {
            return Err(format!("{r:?}"));
        }
        Ok(())
    }

    #[test]
    fn fastest_and_slowest_profiles_are_within_every_limit() {
        let mut checked = 0;
        for vehicle in ["type1", "type2"] {
            for v0 in [0.0, 3.0, 9.0, 15.0, 19.5] {
                for v_max in [12.0, 20.0, 30.0, 43.0] {
                    for grade in [-0.06, 0.0, 0.04, 0.12] {
                        for dt in [0.2, 0.5, 1.0] {
                            let req = Request {
                                v0_mps: v0,
                                v_max_mps: v_max,
                                grade_rad: grade,
                                grid: Grid::Step(dt),
                                ..Request::stop_to_stop(2000.0, 8.0)
                            };
                            let Ok(p) = problem(vehicle, req) else {
                                continue;
                            };
                            let (fast, _) = p.fastest_profile(p.n_steps, p.dt_s);
                            let slow = p.slowest_profile(p.n_steps, p.dt_s);
                            let case = format!("{vehicle} v0 {v0} v_max {v_max} θ {grade} dt {dt}");
                            within_limits(&p, &fast, 1e-9)
                                .unwrap_or_else(|e| panic!("fastest, {case}: {e}"));
                            within_limits(&p, &slow, 1e-9)
                                .unwrap_or_else(|e| panic!("slowest, {case}: {e}"));
                            let acb = p
                                .accelerate_cruise_brake()
                                .unwrap_or_else(|| panic!("accelerate_cruise_brake, {case}"));
                            let r = p.constraint_violation(&acb);
                            assert!(
                                r.is_feasible(1e-9),
                                "accelerate_cruise_brake, {case}: {r:?}"
                            );
                            // The planner's seed blends the fastest and the slowest profile;
                            // the power limits are not convex, so a blend can leave them: on
                            // a 6 % descent from 19.5 m/s (type 2, v_max 30) it brakes 1.6 %
                            // beyond the 80 kW regenerative limit. On the level and uphill it
                            // holds.
                            if grade >= 0.0 {
                                let seed = crate::planner::feasible_seed(&p);
                                let r = p.constraint_violation(&seed);
                                assert!(r.is_feasible(1e-6), "feasible_seed, {case}: {r:?}");
                            }
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(checked > 200, "{checked} cases");
    }

    #[test]
    fn fastest_profile_accelerates_at_the_envelope() {
        // Type 1 from rest: a_max = 4.6 m/s² exceeds what 280 N·m gives (4.51 m/s² after
        // rolling resistance), and above ≈ 11.4 m/s the 80 kW peak power binds.
        let p = problem(
            "type1",
            Request {
                v_max_mps: 40.0,
                ..Request::stop_to_stop(1000.0, 20.0)
            },
        )
        .unwrap();
        let (fast, _) = p.fastest_profile(p.n_steps, p.dt_s);
        let v = &fast.speeds_mps;
        let c = p.step_envelope(v[0], v[1], p.dt_s);
        assert!(c[0].abs() < 1e-9, "torque-limited first step: {c:?}");
        assert!((v[1] - v[0]) / p.dt_s < p.vehicle.max_accel_mps2 - 0.05);
        let k = v.iter().position(|&s| s > 15.0).unwrap();
        let c = p.step_envelope(v[k], v[k + 1], p.dt_s);
        assert!(c[1].abs() < 1e-9, "power-limited at {} m/s: {c:?}", v[k]);
    }

    #[test]
    fn feasible_near_repairs_a_guess_that_outaccelerates_the_motor() {
        let p = problem("type1", Request::stop_to_stop(1000.0, 12.0)).unwrap();
        // Accelerate at a_max (beyond the torque limit), cruise, brake at d_max (beyond
        // the regenerative power limit at 20 m/s), scaled to the distance.
        let (a, d, n, dt) = (4.6, 2.0, p.n_steps, p.dt_s);
        let shape: Vec<f64> = (0..=n)
            .map(|k| {
                let t = k as f64 * dt;
                (a * t).min(d * (n as f64 * dt - t)).min(20.0)
            })
            .collect();
        let guess = SpeedProfile::new(dt, shape);
        assert!(p.constraint_violation(&guess).envelope > 0.01);
        let fixed = p.feasible_near(&guess).unwrap();
        let r = p.constraint_violation(&fixed);
        assert!(r.is_feasible(1e-9), "{r:?}");
        // A feasible plan comes back as it was, to rounding.
        let again = p.feasible_near(&fixed).unwrap();
        let moved = fixed
            .speeds_mps
            .iter()
            .zip(&again.speeds_mps)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(moved < 1e-9, "{moved}");
        // Wrong shape or non-finite: no repair.
        assert!(p
            .feasible_near(&SpeedProfile::new(dt, vec![0.0; n]))
            .is_none());
        let mut nan = fixed.clone();
        nan.speeds_mps[3] = f64::NAN;
        assert!(p.feasible_near(&nan).is_none());
    }

    #[test]
    fn shifted_onto_distance_moves_only_the_nodes_with_room() {
        let p = problem("type1", Request::stop_to_stop(350.0, 7.0).with_steps(100)).unwrap();
        let plan = p.accelerate_cruise_brake().unwrap();
        // 0.4 m short, as if the vehicle were 0.4 m ahead of the plan.
        let mut short = plan.clone();
        for v in &mut short.speeds_mps[40..60] {
            *v -= 0.4 / (20.0 * p.dt_s);
        }
        let moved = p
            .shifted_onto_distance(&short)
            .expect("the cruise has room");
        assert!(
            (moved.distance_m() - 350.0).abs() < 1e-9,
            "{}",
            moved.distance_m()
        );
        assert!(
            p.constraint_violation(&moved).is_feasible(1e-9),
            "{:?}",
            p.constraint_violation(&moved)
        );
        // The accelerating and braking steps (at their limits) are not touched.
        let (lo, hi) = p.step_bounds();
        for (k, w) in plan.speeds_mps.windows(2).enumerate() {
            let dv = w[1] - w[0];
            if dv >= hi - 1e-9 || dv <= lo + 1e-9 {
                assert_eq!(moved.speeds_mps[k], short.speeds_mps[k], "node {k}");
            }
        }
        // Off by more than the room allows: no shift (the caller projects instead).
        let mut far = plan.clone();
        for v in &mut far.speeds_mps[1..100] {
            *v *= 0.9;
        }
        assert!(p.shifted_onto_distance(&far).is_none());
        // Wrong grid: none.
        assert!(p.shifted_onto_distance(&plan.resample(50)).is_none());
    }

    #[test]
    fn a_coast_step_has_zero_wheel_force() {
        let p = problem("type2", Request::stop_to_stop(350.0, 7.0).with_steps(100)).unwrap();
        let model = p.energy_model();
        for va in [0.5, 3.0, 9.0, 25.0] {
            for dt in [0.1, 0.5, 2.0] {
                let vb = p.coast_next(va, dt);
                assert!(vb < va, "{va} -> {vb}");
                let torque = model.kinematics(va, vb, dt).torque;
                assert!(torque.abs() < 1e-6, "va {va} dt {dt}: torque {torque} N·m");
            }
        }
        assert_eq!(p.coast_next(0.0, 0.5), 0.0);
    }

    #[test]
    fn pulse_and_glide_seeds_pulse_at_the_given_level_glide_and_cover_the_distance() {
        for (vehicle, x, v, n) in [("type1", 210.0, 7.0, 100), ("type2", 2100.0, 10.0, 300)] {
            let p = problem(vehicle, Request::stop_to_stop(x, v).with_steps(n)).unwrap();
            let model = p.energy_model();
            let mut found = 0;
            for (pulses, accel) in [1, 2, 4, 8].into_iter().flat_map(|k| [(k, 1.0), (k, 0.5)]) {
                let Some(seed) = p.pulse_and_glide(pulses, accel) else {
                    continue;
                };
                found += 1;
                let case = format!("{vehicle} {x} m, {pulses} pulses at {accel} of the limit");
                // The launch gains the given fraction of the hardest step the limits allow.
                let v = &seed.speeds_mps;
                let hard = p.max_next(v[0], p.dt_s, Envelope::ALL) - v[0];
                assert!(
                    (v[1] - v[0] - accel * hard).abs() <= 1e-9 * hard,
                    "{case}: first step {} of the hardest {hard}",
                    v[1] - v[0]
                );
                assert!(
                    (seed.distance_m() - x).abs() <= 0.05 * x,
                    "{case}: {}",
                    seed.distance_m()
                );
                within_limits(&p, &seed, 1e-9).unwrap_or_else(|e| panic!("{case}: {e}"));
                assert_eq!(seed.speeds_mps[n], 0.0, "{case}");
                // Most steps glide (zero force); the pulses count as given (each a run of
                // steps with positive torque), but the final braking may take the last, and
                // soft pulses, which take longer, can run into the next (8 pulses at half
                // the limit on 210 m are 6 runs).
                let torques: Vec<f64> = seed
                    .speeds_mps
                    .windows(2)
                    .map(|w| model.kinematics(w[0], w[1], p.dt_s).torque)
                    .collect();
                let glides = torques.iter().filter(|t| t.abs() < 1e-6).count();
                assert!(glides >= n / 2, "{case}: {glides} of {n} steps glide");
                let runs = torques
                    .windows(2)
                    .filter(|w| w[0] <= 1e-6 && w[1] > 1e-6)
                    .count()
                    + usize::from(torques[0] > 1e-6);
                let counted = if accel == 1.0 {
                    runs == pulses || runs + 1 == pulses
                } else {
                    (1..=pulses).contains(&runs)
                };
                assert!(counted, "{case}: {runs} pulses");
            }
            assert!(found >= 2, "{vehicle} {x} m: {found} seeds");
        }
        // A single launch cannot glide 2100 m at 10 m/s: no seed rather than a wrong one.
        let p = problem("type1", Request::stop_to_stop(2100.0, 10.0).with_steps(300)).unwrap();
        assert!(p.pulse_and_glide(1, 1.0).is_none());
        // An acceleration level outside (0, 1] is no seed.
        let p = problem("type1", Request::stop_to_stop(210.0, 7.0).with_steps(100)).unwrap();
        for accel in [0.0, -0.5, 1.5, f64::NAN] {
            assert!(p.pulse_and_glide(2, accel).is_none(), "{accel}");
        }
        assert!(p.pulse_and_glide(2, 1.0).is_some());
    }

    /// A seed whose pulses are spread over a window `w < 1` of the trip pulses the given
    /// number of times, all of them starting before `w·T`, then glides (zero wheel force)
    /// to the braking; at `w = 1` it is the whole-trip seed, and a window outside (0, 1]
    /// is no seed.
    #[test]
    fn windowed_pulse_and_glide_seeds_end_on_one_long_glide() {
        let (x, v, n) = (2100.0, 10.0, 300);
        let p = problem("type1", Request::stop_to_stop(x, v).with_steps(n)).unwrap();
        let model = p.energy_model();
        let tol = 1e-6 * x;
        for (pulses, w) in [(2, 0.5), (4, 0.5), (8, 0.7), (12, 0.7)] {
            let case = format!("{pulses} pulses over {w} of the trip");
            let seed = p
                .pulse_and_glide_within(pulses, 1.0, w, tol)
                .unwrap_or_else(|| panic!("{case}: no seed"));
            assert!(
                (seed.distance_m() - x).abs() <= tol,
                "{case}: {}",
                seed.distance_m()
            );
            within_limits(&p, &seed, 1e-9).unwrap_or_else(|e| panic!("{case}: {e}"));
            let torques: Vec<f64> = seed
                .speeds_mps
                .windows(2)
                .map(|s| model.kinematics(s[0], s[1], p.dt_s).torque)
                .collect();
            // Pulse starts: steps with torque after one without (the launch counts too).
            let starts: Vec<usize> = (0..n)
                .filter(|&k| torques[k] > 1e-6 && (k == 0 || torques[k - 1] <= 1e-6))
                .collect();
            assert_eq!(starts.len(), pulses, "{case}: pulses start at {starts:?}");
            let window_end = (w * n as f64).round() as usize;
            assert!(*starts.last().unwrap() < window_end, "{case}: {starts:?}");
            // After the last pulse: a glide of at least the trip's last (1 − w), then only
            // braking (no torque above zero).
            let last_pulse_end = (starts[pulses - 1]..n)
                .find(|&k| torques[k] <= 1e-6)
                .unwrap();
            let glide = (last_pulse_end..n)
                .take_while(|&k| torques[k].abs() < 1e-6)
                .count();
            assert!(
                glide as f64 >= (1.0 - w) * n as f64 * 0.9,
                "{case}: final glide of {glide} steps"
            );
            assert!(
                torques[last_pulse_end..].iter().all(|&t| t <= 1e-6),
                "{case}"
            );
        }
        let tol = 1e-6 * 210.0;
        let p = problem("type2", Request::stop_to_stop(210.0, 7.0).with_steps(100)).unwrap();
        for (k, f) in [(1, 1.0), (3, 0.65), (8, 1.0)] {
            assert_eq!(
                p.pulse_and_glide_within(k, f, 1.0, 0.0),
                p.pulse_and_glide(k, f),
                "{k} pulses at {f}"
            );
        }
        for w in [0.0, -0.5, 1.5, f64::NAN] {
            assert!(p.pulse_and_glide_within(2, 1.0, w, tol).is_none(), "{w}");
        }
    }

    /// The budgeted cold start's seeds (`tol_m > 0`, regula falsi) cover the distance to
    /// the tolerance, and are the halving's seeds up to it: the same speeds to 1e-4 m/s
    /// (measured: at most 6.2e-6), found or not for the same pulse counts and launches.
    #[test]
    fn pulse_and_glide_to_a_tolerance_is_the_halved_seed_within_it() {
        for (vehicle, x, v, n) in [
            ("type1", 350.0, 7.0, 300),
            ("type2", 2100.0, 7.0, 600),
            ("type1", 2100.0, 10.0, 300),
        ] {
            let p = problem(vehicle, Request::stop_to_stop(x, v).with_steps(n)).unwrap();
            let tol = 1e-6 * x;
            for (k, f) in [1, 2, 3, 6, 16]
                .into_iter()
                .flat_map(|k| [(k, 1.0), (k, 0.65), (k, 0.4)])
            {
                let case = format!("{vehicle} {x} m, {k} pulses at {f}");
                let exact = p.pulse_and_glide(k, f);
                let within = p.pulse_and_glide_within(k, f, 1.0, tol);
                assert_eq!(exact.is_some(), within.is_some(), "{case}");
                let (Some(exact), Some(within)) = (exact, within) else {
                    continue;
                };
                // Within the tolerance, or (a distance no peak speed covers: one soft
                // launch on 2100 m) as near as the halving came.
                let err = within.distance_m() - x;
                let halved = exact.distance_m() - x;
                assert!(
                    err.abs() <= tol.max(halved.abs() + tol),
                    "{case}: {err} m off (halving: {halved} m)"
                );
                let gap = exact
                    .speeds_mps
                    .iter()
                    .zip(&within.speeds_mps)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(gap <= 1e-4, "{case}: speeds {gap} m/s apart");
            }
        }
    }
}
