//! The energy model: the single source of truth for every energy the project prints
//! (paper eq. 1, 8–11).
//!
//! # Quadrature (used everywhere: distance, energy, the optimizer and the DP)
//! A profile is `v_0 … v_N` on a uniform grid of step `Δt`. Step `n` (from node `n` to
//! node `n + 1`) has the mean speed `v̄_n = ½(v_n + v_{n+1})` and the acceleration
//! `a_n = (v_{n+1} − v_n)/Δt`, and
//!
//! ```text
//! d_n      = v̄_n·Δt                                      (trapezoidal distance)
//! F_n      = (m + Δm)·a_n + ½ρC_dA·v̄_n² + χ(v̄_n)·m·g·(f_r cos θ + sin θ)
//! E_n      = F_n·d_n = (m+Δm)/2·(v_{n+1}² − v_n²) + ½ρC_dA·v̄_n³·Δt + χ·m·g·f_r·v̄_n·Δt
//! ω_n      = G·v̄_n / r,      T_n = F_n·r / G             (motor operating point)
//! ```
//!
//! `E_n` is the paper's eq. 8 with the resistive terms taken at the step's mean speed
//! `v̄_n` instead of its first node (the kinetic term is identical), so that the energy and
//! the distance use the same (trapezoidal/midpoint) quadrature. The operating point
//! follows from the force, never from `E_n/d_n`, so standstill divides by nothing.
//! `χ(v̄)` is a C¹ ramp from 0 at rest to 1 at 0.1 m/s: a car at rest on its brakes puts
//! no road load on the motor.
//!
//! # Battery energy (eq. 9–11)
//! With `η_n = η(ω_n, T_n)` and the transient weight `w_n ∈ [0, 1]` (below),
//!
//! ```text
//! ΔE_bat[n] = max( (1 + p·w_n)·E_n/η_n ,  η_n·E_n )          (η-maps, eq. 10)
//! ΔE_bat[n] = max( (1 + p·w_n)·B_n ,  B_n ),  B_n = E_n + P_loss(ω_n, T_n)·Δt   (loss model)
//! E_bat     = Σ_n ΔE_bat[n]                                    (eq. 11)
//! ```
//!
//! For `0 < η ≤ 1` the first form is exactly eq. 10: the forward branch `E/η` dominates when
//! `E ≥ 0`, the regenerative branch `ηE` when `E < 0`. The optimizer uses the same two
//! branches in epigraph form, so the kink is treated exactly.
//!
//! **Regenerative limit.** When a braking step asks for more than the motor can recover
//! (`T_n < −min(T_reg, P_reg/ω_n)`), the motor works at that limit and the friction brakes
//! take the rest; the battery sees the limited torque. Plans never brake beyond this limit
//! (it is a constraint of the problem), so the clamp only ever applies to given profiles
//! such as the typical baseline.
//!
//! # Transient penalty (section 4), smooth
//! The paper adds `p` % of the battery energy during the 1 s after any increase of wheel
//! torque. Here an increase at step `j` is the C¹ indicator
//! `σ_j = S((T_j − T_{j−1})/τ)` with the smoothstep `S(u) = 3u² − 2u³` on `[0, 1]`
//! (0 below, 1 above) and a torque scale `τ` (default 30 % of the motor's peak torque:
//! a transient is a sizeable step, not the ripple of cruising), `T_{−1}` the torque before the
//! profile (0 from rest). Step `n` is penalised by the smooth "any increase in the window"
//! `w_n = 1 − Π_{j=n−K+1..n} (1 − σ_j)`, `K = round(1 s/Δt)`, applied to the forward (drawn)
//! energy only. `w_n` is C¹ in the speeds, so the optimizer differentiates it.

use crate::map::Powertrain;
use crate::profile::SpeedProfile;
use crate::vehicle::Vehicle;
use serde::{Deserialize, Serialize};

/// Speed below which the road load fades out (the car rests on its brakes), m/s.
pub const ROAD_LOAD_RAMP_MPS: f64 = 0.1;

/// The transient penalty of section 4.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TransientPenalty {
    /// Additional fraction `p` of the drawn battery energy (0.15 for 15 %).
    pub fraction: f64,
    /// How long after a torque increase the penalty applies, s (the paper: 1 s).
    pub window_s: f64,
    /// Torque rise over which the increase indicator goes from 0 to 1, as a fraction of
    /// the motor's peak torque (0.3: a rise of 30 % of peak torque within one step counts
    /// fully; smaller rises count in proportion, smoothly).
    pub torque_scale: f64,
}

impl Default for TransientPenalty {
    fn default() -> Self {
        Self {
            fraction: 0.0,
            window_s: 1.0,
            torque_scale: 0.3,
        }
    }
}

impl TransientPenalty {
    /// A penalty of `fraction` with the default window and torque scale.
    pub fn with_fraction(fraction: f64) -> Self {
        Self {
            fraction,
            ..Self::default()
        }
    }

    /// Number of steps `K` the penalty lasts on a grid of step `dt_s`.
    pub fn window_steps(&self, dt_s: f64) -> usize {
        ((self.window_s / dt_s).round() as usize).max(1)
    }

    /// True when the penalty is active (`p > 0`).
    pub fn is_active(&self) -> bool {
        self.fraction > 0.0
    }
}

/// Everything the energy of a profile depends on besides the profile itself.
#[derive(Debug, Clone, Copy)]
pub struct EnergyModel<'a> {
    /// The vehicle (eq. 1).
    pub vehicle: &'a Vehicle,
    /// The powertrain characteristic (eq. 9–10).
    pub powertrain: &'a Powertrain,
    /// Constant road grade, rad (positive uphill; the paper: 0).
    pub grade_rad: f64,
    /// Transient penalty (section 4).
    pub penalty: TransientPenalty,
    /// Motor torque before the profile starts, N·m (0 from rest).
    pub initial_torque_nm: f64,
}

/// The energy of one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepEnergy {
    /// Wheel energy `E_n`, J (negative when braking).
    pub wheel_j: f64,
    /// Battery energy `ΔE_bat[n]`, J (negative when recovering).
    pub battery_j: f64,
    /// Motor speed, rad/s.
    pub omega_rad_s: f64,
    /// Motor torque the wheels ask for, N·m.
    pub torque_nm: f64,
    /// Efficiency of the step: `|E|/|ΔE_bat|` motoring, `|ΔE_bat|/|E|` recovering (1 if idle).
    pub efficiency: f64,
    /// Transient weight `w_n`.
    pub penalty_weight: f64,
    /// Energy dissipated by the friction brakes beyond the regenerative limit, J (≥ 0).
    pub friction_brake_j: f64,
}

/// The energy of a whole profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnergyBreakdown {
    /// Total battery energy `E_bat`, J.
    pub total_j: f64,
    /// Battery energy drawn (sum of positive steps), J.
    pub drawn_j: f64,
    /// Battery energy recovered (minus the sum of negative steps), J.
    pub recovered_j: f64,
    /// Of `drawn_j`, the part due to the transient penalty, J.
    pub penalty_j: f64,
    /// Energy lost in the friction brakes, J.
    pub friction_brake_j: f64,
    /// Trapezoidal distance, m.
    pub distance_m: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Steps whose demand exceeds the motor's traction envelope (torque or power).
    pub envelope_violations: usize,
    /// Per-step detail.
    pub steps: Vec<StepEnergy>,
}

impl EnergyBreakdown {
    /// Cumulative battery energy at every node (first entry 0), J.
    pub fn cumulative_j(&self) -> Vec<f64> {
        let mut acc = 0.0;
        std::iter::once(0.0)
            .chain(self.steps.iter().map(|s| {
                acc += s.battery_j;
                acc
            }))
            .collect()
    }
}

/// Kinematics of one step and their derivatives w.r.t. `(v_n, v_{n+1})`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepKin {
    pub wheel_j: f64,
    pub omega: f64,
    pub torque: f64,
    pub d_wheel: [f64; 2],
    pub d_omega: [f64; 2],
    pub d_torque: [f64; 2],
}

/// The two battery branches of a step with their gradients w.r.t. `(v_n, v_{n+1})`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Branches {
    /// Forward (drawn) branch before the transient factor.
    pub fwd: f64,
    pub d_fwd: [f64; 2],
    /// Regenerative branch.
    pub reg: f64,
    pub d_reg: [f64; 2],
}

/// C¹ ramp 0 → 1 on `[0, 1]`: `3u² − 2u³`, and its derivative.
pub(crate) fn smoothstep(u: f64) -> (f64, f64) {
    if u <= 0.0 {
        (0.0, 0.0)
    } else if u >= 1.0 {
        (1.0, 0.0)
    } else {
        (u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u))
    }
}

impl<'a> EnergyModel<'a> {
    /// A flat-road model without transient penalty.
    pub fn new(vehicle: &'a Vehicle, powertrain: &'a Powertrain) -> Self {
        Self {
            vehicle,
            powertrain,
            grade_rad: 0.0,
            penalty: TransientPenalty::default(),
            initial_torque_nm: 0.0,
        }
    }

    /// Kinematics of the step from `va` to `vb` over `dt`.
    pub(crate) fn kinematics(&self, va: f64, vb: f64, dt: f64) -> StepKin {
        let veh = self.vehicle;
        let m = veh.effective_mass_kg();
        let cd = veh.drag_coefficient();
        let road = veh.road_load_n(self.grade_rad);
        let vbar = 0.5 * (va + vb);
        let (chi, dchi) = smoothstep(vbar / ROAD_LOAD_RAMP_MPS);
        let dchi = dchi / ROAD_LOAD_RAMP_MPS;
        let accel = (vb - va) / dt;
        let force = m * accel + cd * vbar * vbar + chi * road;
        // dF/dva, dF/dvb
        let df_dvbar = 2.0 * cd * vbar + dchi * road;
        let d_force = [-m / dt + 0.5 * df_dvbar, m / dt + 0.5 * df_dvbar];
        let wheel_j = force * vbar * dt;
        let d_wheel = [
            dt * (d_force[0] * vbar + 0.5 * force),
            dt * (d_force[1] * vbar + 0.5 * force),
        ];
        let k_omega = veh.gear_ratio / veh.wheel_radius_m;
        let k_torque = 1.0 / k_omega;
        StepKin {
            wheel_j,
            omega: k_omega * vbar,
            torque: k_torque * force,
            d_wheel,
            d_omega: [0.5 * k_omega, 0.5 * k_omega],
            d_torque: [k_torque * d_force[0], k_torque * d_force[1]],
        }
    }

    /// Battery branches for a step with kinematics `kin` (motor working at `kin.torque`).
    pub(crate) fn branches(&self, kin: &StepKin, dt: f64) -> Branches {
        let e = kin.wheel_j;
        let de = kin.d_wheel;
        match self.powertrain {
            Powertrain::Efficiency(map) => {
                let m = map.eval(kin.omega, kin.torque);
                let eta = m.eta;
                let deta = [
                    m.d_omega * kin.d_omega[0] + m.d_torque * kin.d_torque[0],
                    m.d_omega * kin.d_omega[1] + m.d_torque * kin.d_torque[1],
                ];
                let inv = 1.0 / eta;
                Branches {
                    fwd: e * inv,
                    d_fwd: [
                        de[0] * inv - e * deta[0] * inv * inv,
                        de[1] * inv - e * deta[1] * inv * inv,
                    ],
                    reg: eta * e,
                    d_reg: [deta[0] * e + eta * de[0], deta[1] * e + eta * de[1]],
                }
            }
            Powertrain::Loss(loss) => {
                let l = loss.eval(kin.omega, kin.torque);
                let b = e + l.power_w * dt;
                let db = [
                    de[0] + dt * (l.d_omega * kin.d_omega[0] + l.d_torque * kin.d_torque[0]),
                    de[1] + dt * (l.d_omega * kin.d_omega[1] + l.d_torque * kin.d_torque[1]),
                ];
                Branches {
                    fwd: b,
                    d_fwd: db,
                    reg: b,
                    d_reg: db,
                }
            }
        }
    }

    /// Regenerative torque limit magnitude at motor speed `omega`, N·m.
    pub fn regen_torque_limit(&self, omega: f64) -> f64 {
        let m = &self.vehicle.motor;
        if omega > 0.0 {
            m.regen_torque_nm.min(m.regen_power_w / omega)
        } else {
            m.regen_torque_nm
        }
    }

    /// Traction torque limit at motor speed `omega`, N·m.
    pub fn traction_torque_limit(&self, omega: f64) -> f64 {
        let m = &self.vehicle.motor;
        if omega > 0.0 {
            m.peak_torque_nm.min(m.peak_power_w / omega)
        } else {
            m.peak_torque_nm
        }
    }

    /// Transient weights `w_n` for a sequence of step torques (see the module docs).
    pub fn penalty_weights(&self, torques: &[f64], dt: f64) -> Vec<f64> {
        if !self.penalty.is_active() {
            return vec![0.0; torques.len()];
        }
        let k = self.penalty.window_steps(dt);
        let sigma = self.increase_indicators(torques);
        (0..torques.len())
            .map(|n| {
                let lo = (n + 1).saturating_sub(k);
                1.0 - sigma[lo..=n].iter().map(|s| 1.0 - s.0).product::<f64>()
            })
            .collect()
    }

    /// `σ_j` and `dσ_j/d(T_j − T_{j−1})` for every step.
    pub(crate) fn increase_indicators(&self, torques: &[f64]) -> Vec<(f64, f64)> {
        let tau = self.penalty.torque_scale * self.vehicle.motor.peak_torque_nm;
        let mut prev = self.initial_torque_nm;
        torques
            .iter()
            .map(|&t| {
                let (s, ds) = smoothstep((t - prev) / tau);
                prev = t;
                (s, ds / tau)
            })
            .collect()
    }

    /// The battery energy of any speed profile (eq. 11). Every energy the project prints
    /// comes from here.
    ///
    /// ```
    /// use speed_advisor::{energy::EnergyModel, map::{EfficiencyMap, Powertrain}, SpeedProfile, Vehicle};
    /// let car = Vehicle::load("type1").unwrap();
    /// let pt = Powertrain::Efficiency(EfficiencyMap::constant(0.9, &car.motor));
    /// let model = EnergyModel::new(&car, &pt);
    /// // Accelerate 0 → 10 m/s in 5 s, brake back in 5 s.
    /// let p = SpeedProfile::new(5.0, vec![0.0, 10.0, 0.0]);
    /// let e = model.evaluate(&p);
    /// assert!(e.total_j > 0.0 && (e.distance_m - 50.0).abs() < 1e-9);
    /// ```
    pub fn evaluate(&self, profile: &SpeedProfile) -> EnergyBreakdown {
        let dt = profile.dt_s;
        let kins: Vec<StepKin> = profile
            .speeds_mps
            .windows(2)
            .map(|w| self.kinematics(w[0], w[1], dt))
            .collect();
        let torques: Vec<f64> = kins.iter().map(|k| k.torque).collect();
        let weights = self.penalty_weights(&torques, dt);
        let p = self.penalty.fraction;
        let mut out = EnergyBreakdown {
            total_j: 0.0,
            drawn_j: 0.0,
            recovered_j: 0.0,
            penalty_j: 0.0,
            friction_brake_j: 0.0,
            distance_m: profile.distance_m(),
            duration_s: profile.duration_s(),
            envelope_violations: 0,
            steps: Vec::with_capacity(kins.len()),
        };
        for (kin, &w) in kins.iter().zip(&weights) {
            let mut motor = *kin;
            let mut friction = 0.0;
            if kin.wheel_j < 0.0 {
                let limit = self.regen_torque_limit(kin.omega);
                if kin.torque < -limit {
                    let t_m = -limit;
                    let e_m = kin.wheel_j * (t_m / kin.torque);
                    friction = e_m - kin.wheel_j;
                    motor.torque = t_m;
                    motor.wheel_j = e_m;
                }
            } else if kin.torque > self.traction_torque_limit(kin.omega) * (1.0 + 1e-9) {
                out.envelope_violations += 1;
            }
            let b = self.branches(&motor, dt);
            let fwd = (1.0 + p * w) * b.fwd;
            let battery = fwd.max(b.reg);
            if battery > 0.0 {
                out.drawn_j += battery;
                if fwd >= b.reg {
                    out.penalty_j += p * w * b.fwd;
                }
            } else {
                out.recovered_j -= battery;
            }
            out.total_j += battery;
            out.friction_brake_j += friction;
            let e = kin.wheel_j;
            let efficiency = if e > 0.0 && battery > 0.0 {
                (e / battery).min(1.0)
            } else if e < 0.0 && battery < 0.0 {
                (battery / e).min(1.0)
            } else {
                1.0
            };
            out.steps.push(StepEnergy {
                wheel_j: e,
                battery_j: battery,
                omega_rad_s: kin.omega,
                torque_nm: kin.torque,
                efficiency,
                penalty_weight: w,
                friction_brake_j: friction,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::EfficiencyMap;

    fn leaf() -> Vehicle {
        Vehicle::load("type1").unwrap()
    }

    #[test]
    fn hand_calculation_constant_eta() {
        // One acceleration step 2 → 6 m/s in 2 s, then one braking step 6 → 2 m/s in 2 s.
        let car = leaf();
        let pt = Powertrain::Efficiency(EfficiencyMap::constant(0.8, &car.motor));
        let model = EnergyModel::new(&car, &pt);
        let p = SpeedProfile::new(2.0, vec![2.0, 6.0, 2.0]);
        let e = model.evaluate(&p);
        // By hand: v̄ = 4, kinetic 1525/2·(36−4) = 24400 J; drag ½·1.2·0.6583·4³·2 = 50.5536;
        // rolling 1525·9.81·0.01·4·2 = 1196.82 J. Step 1 wheel = 25647.3736 J, step 2 =
        // −24400 + 1247.3736 = −23152.6264 J.
        let drag = 0.5 * 1.2 * 0.6583 * 64.0 * 2.0;
        let roll = 1525.0 * 9.81 * 0.01 * 4.0 * 2.0;
        let e1 = 24400.0 + drag + roll;
        let e2 = -24400.0 + drag + roll;
        assert!((e.steps[0].wheel_j - e1).abs() < 1e-9);
        assert!((e.steps[1].wheel_j - e2).abs() < 1e-9);
        assert!((e.steps[0].battery_j - e1 / 0.8).abs() < 1e-9);
        assert!((e.steps[1].battery_j - e2 * 0.8).abs() < 1e-9);
        assert!((e.total_j - (e1 / 0.8 + 0.8 * e2)).abs() < 1e-9);
        assert!((e.distance_m - 16.0).abs() < 1e-12);
        // Operating point of step 1: ω = G·v̄/r, T = F·r/G with F = m·a + drag + roll force.
        let f = 1525.0 * 2.0 + 0.5 * 1.2 * 0.6583 * 16.0 + 1525.0 * 9.81 * 0.01;
        assert!((e.steps[0].omega_rad_s - 7.94 * 4.0 / 0.316).abs() < 1e-9);
        assert!((e.steps[0].torque_nm - f * 0.316 / 7.94).abs() < 1e-9);
        assert_eq!(e.friction_brake_j, 0.0);
    }

    #[test]
    fn standstill_is_free_and_finite() {
        let car = leaf();
        let pt = Powertrain::Efficiency(EfficiencyMap::constant(0.9, &car.motor));
        let model = EnergyModel::new(&car, &pt);
        let e = model.evaluate(&SpeedProfile::new(0.5, vec![0.0; 11]));
        assert_eq!(e.total_j, 0.0);
        assert!(e
            .steps
            .iter()
            .all(|s| s.torque_nm == 0.0 && s.omega_rad_s == 0.0));
    }

    #[test]
    fn regen_beyond_the_limit_goes_to_friction_brakes() {
        let car = leaf();
        let pt = Powertrain::Efficiency(EfficiencyMap::constant(1.0, &car.motor));
        let model = EnergyModel::new(&car, &pt);
        // 20 → 10 m/s in 0.5 s is 20 m/s²: far beyond 50 kW of regeneration.
        let e = model.evaluate(&SpeedProfile::new(0.5, vec![20.0, 10.0]));
        let wheel = e.steps[0].wheel_j;
        assert!(e.friction_brake_j > 0.0);
        assert!((e.total_j - (wheel + e.friction_brake_j)).abs() < 1e-6);
        // Recovered power equals the 50 kW limit (ω·T_lim = P_reg above base speed).
        assert!((-e.total_j / 0.5 - 50_000.0).abs() < 1e-6, "{}", e.total_j);
    }

    #[test]
    fn penalty_charges_the_second_after_a_torque_rise() {
        let car = leaf();
        let pt = Powertrain::Efficiency(EfficiencyMap::constant(0.9, &car.motor));
        let mut model = EnergyModel::new(&car, &pt);
        let p = SpeedProfile::new(0.5, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let base = model.evaluate(&p);
        model.penalty = TransientPenalty::with_fraction(0.15);
        let pen = model.evaluate(&p);
        // The torque jumps at step 0 (from rest) then stays nearly constant: the window is
        // K = 2 steps, so steps 0 and 1 carry the full 15 % and the later ones almost none.
        assert!((pen.steps[0].penalty_weight - 1.0).abs() < 1e-12);
        assert!((pen.steps[1].penalty_weight - 1.0).abs() < 1e-12);
        assert!(pen.steps[3].penalty_weight < 0.05);
        let expected = 0.15 * (base.steps[0].battery_j + base.steps[1].battery_j);
        assert!((pen.penalty_j - expected).abs() < 0.05 * expected + 1.0);
        assert!(pen.total_j > base.total_j);
    }
}
