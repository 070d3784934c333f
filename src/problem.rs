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
//! A request is checked before any solving: it is feasible iff the braking-only profile
//! covers no more than `X` and the fastest profile (accelerate at the limit, cruise at
//! `v_max`, brake at the limit) covers at least `X`. Otherwise [`ProblemError`] says which
//! limit binds and the largest (or smallest) feasible average speed.

use crate::energy::{EnergyModel, TransientPenalty};
use crate::map::Powertrain;
use crate::profile::SpeedProfile;
use crate::vehicle::Vehicle;

/// Which limit makes a request unreachable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BindingLimit {
    /// The speed limit `v_max` (the fastest profile cruises at it).
    MaxSpeed,
    /// The acceleration and deceleration limits (and the motor envelope).
    Acceleration,
    /// The deceleration limit: the vehicle cannot stop within the distance.
    Braking,
}

impl std::fmt::Display for BindingLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BindingLimit::MaxSpeed => "the speed limit v_max",
            BindingLimit::Acceleration => "the acceleration limits (a_max, d_max, motor envelope)",
            BindingLimit::Braking => "the deceleration limit d_max",
        })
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
        "unreachable: stopping from {v0_mps:.3} m/s needs {braking_distance_m:.2} m at d_max but the \
         stop is {distance_m} m away (bound by {limit})"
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

    /// Largest acceleration the motor envelope allows at speed `v` (flat road), m/s².
    fn envelope_accel(&self, v: f64) -> f64 {
        let veh = &self.vehicle;
        let model = self.energy_model();
        let omega = veh.motor_speed(v);
        let f_max = model.traction_torque_limit(omega) * veh.gear_ratio / veh.wheel_radius_m;
        let resist = veh.drag_coefficient() * v * v + veh.road_load_n(self.request.grade_rad);
        ((f_max - resist) / veh.effective_mass_kg()).max(0.0)
    }

    /// Largest deceleration the regenerative envelope allows at speed `v`, m/s².
    fn envelope_decel(&self, v: f64) -> f64 {
        let veh = &self.vehicle;
        let model = self.energy_model();
        let omega = veh.motor_speed(v);
        let f_reg = model.regen_torque_limit(omega) * veh.gear_ratio / veh.wheel_radius_m;
        let resist = veh.drag_coefficient() * v * v + veh.road_load_n(self.request.grade_rad);
        ((f_reg + resist) / veh.effective_mass_kg()).max(1e-3)
    }

    /// The fastest profile on `n` steps of `dt`: accelerate at the limit, cruise at
    /// `v_max`, brake at the limit to rest at the last node. Returns it and whether it
    /// reaches `v_max`.
    pub(crate) fn fastest_profile(&self, n: usize, dt: f64) -> (SpeedProfile, bool) {
        let a_max = self.vehicle.max_accel_mps2;
        let d_max = self.vehicle.max_decel_mps2;
        let mut up = vec![0.0; n + 1];
        up[0] = self.v0_mps();
        for k in 0..n {
            let v = up[k];
            // Accelerate by the step's limit, evaluated conservatively at the step's end speed.
            let mut next = (v + a_max * dt).min(self.v_max_mps);
            for _ in 0..3 {
                let a = a_max.min(self.envelope_accel(0.5 * (v + next)));
                next = (v + a * dt).min(self.v_max_mps);
            }
            up[k + 1] = next;
        }
        let mut down = vec![0.0; n + 1];
        for k in (0..n).rev() {
            let v = down[k + 1];
            let mut prev = v + d_max * dt;
            for _ in 0..3 {
                let d = d_max.min(self.envelope_decel(0.5 * (v + prev)));
                prev = v + d * dt;
            }
            down[k] = prev;
        }
        let speeds: Vec<f64> = up.iter().zip(&down).map(|(a, b)| a.min(*b)).collect();
        let reaches = speeds.iter().any(|&v| v >= self.v_max_mps - 1e-9);
        (SpeedProfile::new(dt, speeds), reaches)
    }

    /// The slowest profile: brake at the limit from `v_0`, then wait at rest.
    pub(crate) fn slowest_profile(&self, n: usize, dt: f64) -> SpeedProfile {
        let d_max = self.vehicle.max_decel_mps2;
        let mut speeds = vec![0.0; n + 1];
        speeds[0] = self.v0_mps();
        for k in 0..n {
            let v = speeds[k];
            let d = d_max.min(self.envelope_decel(v));
            speeds[k + 1] = (v - d * dt).max(0.0);
        }
        speeds[n] = 0.0;
        SpeedProfile::new(dt, speeds)
    }

    fn check_reachable(&self) -> Result<(), ProblemError> {
        let x = self.distance_m();
        let (fast, at_vmax) = self.fastest_profile(self.n_steps, self.dt_s);
        if fast.speeds_mps[0] < self.v0_mps() - 1e-9 {
            // Cannot even stop within the duration.
            let brake = self.slowest_profile(self.n_steps, self.dt_s);
            return Err(ProblemError::CannotStop {
                limit: BindingLimit::Braking,
                v0_mps: self.v0_mps(),
                distance_m: x,
                braking_distance_m: brake.distance_m(),
            });
        }
        let slow = self.slowest_profile(self.n_steps, self.dt_s);
        if slow.distance_m() > x * (1.0 + 1e-9) {
            return Err(ProblemError::CannotStop {
                limit: BindingLimit::Braking,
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
                limit: if at_vmax {
                    BindingLimit::MaxSpeed
                } else {
                    BindingLimit::Acceleration
                },
                distance_m: x,
                requested_avg_speed_mps: x / self.duration_s(),
                max_avg_speed_mps: x / t_min,
            });
        }
        Ok(())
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
        let model = self.energy_model();
        let veh = &self.vehicle;
        for w in v.windows(2) {
            let dv = w[1] - w[0];
            rep.accel = rep
                .accel
                .max((dv - hi) / self.dt_s)
                .max((lo - dv) / self.dt_s);
            let kin = model.kinematics(w[0], w[1], self.dt_s);
            let m = &veh.motor;
            rep.envelope = rep
                .envelope
                .max(kin.torque / m.peak_torque_nm - 1.0)
                .max(kin.torque * kin.omega / m.peak_power_w - 1.0)
                .max(-kin.torque / m.regen_torque_nm - 1.0);
            if m.regen_power_w > 0.0 {
                rep.envelope = rep
                    .envelope
                    .max(-kin.torque * kin.omega / m.regen_power_w - 1.0);
            }
        }
        rep
    }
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
        if self.shape || self.non_finite {
            return f64::INFINITY;
        }
        [
            self.start,
            self.end,
            self.distance,
            self.speed,
            self.accel,
            self.envelope,
        ]
        .into_iter()
        .fold(0.0, f64::max)
    }

    /// True when every violation is within `tol`.
    pub fn is_feasible(&self, tol: f64) -> bool {
        self.max() <= tol
    }
}
