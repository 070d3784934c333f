//! Powertrain efficiency characteristics `η(ω, T)` (paper eq. 2–3, section 3.1).
//!
//! INTERFACE STUB — the full module (splines, paper types 1–5, loss model, CSV grid)
//! is written on top of this interface.

use crate::vehicle::MotorLimits;

/// Value and gradient of an efficiency map at one operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapEval {
    /// Efficiency `η ∈ (0, 1]`.
    pub eta: f64,
    /// `∂η/∂ω`, 1/(rad/s).
    pub d_omega: f64,
    /// `∂η/∂T`, 1/(N·m).
    pub d_torque: f64,
}

/// Value and gradient of a loss model's electrical loss power.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossEval {
    /// Loss power `P_loss ≥ 0`, W.
    pub power_w: f64,
    /// `∂P_loss/∂ω`, W/(rad/s).
    pub d_omega: f64,
    /// `∂P_loss/∂T`, W/(N·m).
    pub d_torque: f64,
}

/// An efficiency map `η(ω, T)` bound to a motor's range.
#[derive(Debug, Clone)]
pub struct EfficiencyMap {
    name: String,
    eta: f64,
    omega_max: f64,
    torque_max: f64,
}

impl EfficiencyMap {
    /// A constant map `η ≡ eta`.
    pub fn constant(eta: f64, motor: &MotorLimits) -> Self {
        Self {
            name: format!("constant {eta}"),
            eta,
            omega_max: motor.max_speed_rad_s(),
            torque_max: motor.peak_torque_nm,
        }
    }
    /// Evaluates `η` and its gradient at motor speed `omega` (rad/s) and torque `torque` (N·m).
    pub fn eval(&self, _omega: f64, _torque: f64) -> MapEval {
        MapEval { eta: self.eta, d_omega: 0.0, d_torque: 0.0 }
    }
    /// Display name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Upper end of the speed axis, rad/s.
    pub fn omega_max(&self) -> f64 {
        self.omega_max
    }
    /// Upper end of the torque axis, N·m (the axis is `[−T_max, T_max]`).
    pub fn torque_max(&self) -> f64 {
        self.torque_max
    }
}

/// A physics-based motor + inverter loss model: `P_bat = T·ω + P_loss(ω, T)`.
#[derive(Debug, Clone)]
pub struct LossModel {}

impl LossModel {
    /// Evaluates the loss power and its gradient.
    pub fn eval(&self, _omega: f64, _torque: f64) -> LossEval {
        LossEval { power_w: 0.0, d_omega: 0.0, d_torque: 0.0 }
    }
}

/// What the energy model needs of a powertrain.
#[derive(Debug, Clone)]
pub enum Powertrain {
    /// Battery power `P/η` forward (eq. 2) and `η·P` regenerative (eq. 3).
    Efficiency(EfficiencyMap),
    /// Battery power `P + P_loss(ω, T)` both ways.
    Loss(LossModel),
}

impl Powertrain {
    /// Display name.
    pub fn name(&self) -> &str {
        match self {
            Powertrain::Efficiency(m) => m.name(),
            Powertrain::Loss(_) => "loss-leaf",
        }
    }
}
