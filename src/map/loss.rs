//! Physics-based PM motor + inverter loss model.
//!
//! ```text
//! P_loss(ω, T) = k_cu·T² + k_h·ω + k_e·ω² + T_fric·ω + P_0
//! P_bat        = T·ω + P_loss            (motoring and regenerating alike)
//! ```
//!
//! `k_cu·T²` is the copper (and current-proportional conduction) loss, `k_h·ω` and
//! `k_e·ω²` the hysteresis and eddy-current iron losses, `T_fric·ω` bearing and
//! windage friction and `P_0` the constant inverter/auxiliary draw. Unlike an
//! efficiency map, the model loses power at zero torque whenever the motor turns.

use super::{clamp_axis, validate_motor, LossEval, MapError};
use crate::vehicle::MotorLimits;
use serde::{Deserialize, Serialize};

/// The coefficients of [`LossModel`], as written in a `kind: loss` YAML file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossCoefficients {
    /// Copper-loss coefficient `k_cu`, W/(N·m)².
    pub copper_w_per_nm2: f64,
    /// Hysteresis iron-loss coefficient `k_h`, W/(rad/s).
    pub hysteresis_w_per_rad_s: f64,
    /// Eddy-current iron-loss coefficient `k_e`, W/(rad/s)².
    pub eddy_w_per_rad_s2: f64,
    /// Friction and windage torque `T_fric`, N·m.
    pub friction_torque_nm: f64,
    /// Constant inverter/auxiliary loss `P_0`, W.
    pub constant_w: f64,
}

impl LossCoefficients {
    /// Checks that every coefficient is finite and `≥ 0`.
    pub fn validate(&self) -> Result<(), MapError> {
        let fields: [(&'static str, f64); 5] = [
            ("copper_w_per_nm2", self.copper_w_per_nm2),
            ("hysteresis_w_per_rad_s", self.hysteresis_w_per_rad_s),
            ("eddy_w_per_rad_s2", self.eddy_w_per_rad_s2),
            ("friction_torque_nm", self.friction_torque_nm),
            ("constant_w", self.constant_w),
        ];
        for (field, value) in fields {
            if !value.is_finite() || value < 0.0 {
                return Err(MapError::InvalidParameter {
                    field,
                    value,
                    reason: "must be finite and >= 0",
                });
            }
        }
        Ok(())
    }
}

/// A motor + inverter loss model bound to a motor's range: `P_bat = T·ω + P_loss(ω, T)`.
///
/// The domain is `ω ∈ [0, ω_max]`, `T ∈ [−T_max, T_max]`; outside it the model is
/// evaluated at the clamped point with a zero slope along each clamped coordinate.
#[derive(Debug, Clone)]
pub struct LossModel {
    name: String,
    coefficients: LossCoefficients,
    omega_max: f64,
    torque_max: f64,
}

impl LossModel {
    /// A loss model with validated `coefficients` over `motor`'s range.
    pub fn new(
        name: &str,
        coefficients: LossCoefficients,
        motor: &MotorLimits,
    ) -> Result<Self, MapError> {
        coefficients.validate()?;
        let (omega_max, torque_max) = validate_motor(motor)?;
        Ok(Self {
            name: name.to_string(),
            coefficients,
            omega_max,
            torque_max,
        })
    }

    /// Display name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The loss coefficients.
    pub fn coefficients(&self) -> &LossCoefficients {
        &self.coefficients
    }

    /// Upper end of the speed axis, rad/s.
    pub fn omega_max(&self) -> f64 {
        self.omega_max
    }

    /// Upper end of the torque axis, N·m (the axis is `[−T_max, T_max]`).
    pub fn torque_max(&self) -> f64 {
        self.torque_max
    }

    /// Clamps `(ω, T)` into the domain; the flags say which coordinates were inside.
    fn clamp(&self, omega: f64, torque: f64) -> (f64, bool, f64, bool) {
        let (w, w_in) = clamp_axis(omega, 0.0, self.omega_max);
        let (t, t_in) = clamp_axis(torque, -self.torque_max, self.torque_max);
        (w, w_in, t, t_in)
    }

    /// Evaluates the loss power `P_loss` (W) and its gradient at motor speed `omega`
    /// (rad/s) and torque `torque` (N·m).
    pub fn eval(&self, omega: f64, torque: f64) -> LossEval {
        let (w, w_in, t, t_in) = self.clamp(omega, torque);
        let c = &self.coefficients;
        let power_w = c.copper_w_per_nm2 * t * t
            + (c.hysteresis_w_per_rad_s + c.friction_torque_nm) * w
            + c.eddy_w_per_rad_s2 * w * w
            + c.constant_w;
        let d_omega =
            c.hysteresis_w_per_rad_s + c.friction_torque_nm + 2.0 * c.eddy_w_per_rad_s2 * w;
        let d_torque = 2.0 * c.copper_w_per_nm2 * t;
        LossEval {
            power_w,
            d_omega: if w_in { d_omega } else { 0.0 },
            d_torque: if t_in { d_torque } else { 0.0 },
        }
    }

    /// Battery power `T·ω + P_loss(ω, T)`, W, at the clamped operating point
    /// (negative when regenerating more than the losses).
    pub fn battery_power_w(&self, omega: f64, torque: f64) -> f64 {
        let (w, _, t, _) = self.clamp(omega, torque);
        t * w + self.eval(w, t).power_w
    }

    /// Equivalent efficiency: `P_mech/P_bat` when motoring, `P_bat/P_mech` when
    /// regenerating, clamped to `[ETA_FLOOR, 1]` (the floor when no mechanical power
    /// flows but losses do).
    pub fn equivalent_efficiency(&self, omega: f64, torque: f64) -> f64 {
        let (w, _, t, _) = self.clamp(omega, torque);
        let p_mech = t * w;
        let p_loss = self.eval(w, t).power_w;
        let eta = if p_mech > 0.0 {
            p_mech / (p_mech + p_loss)
        } else if p_mech < 0.0 {
            (p_mech + p_loss) / p_mech
        } else if p_loss > 0.0 {
            0.0
        } else {
            1.0
        };
        eta.clamp(super::ETA_FLOOR, 1.0)
    }
}
