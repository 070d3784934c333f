//! Longitudinal vehicle model (paper eq. 1 and Table I).
//!
//! The wheel force at speed `v` and acceleration `a` on a constant grade `θ` is
//!
//! ```text
//! F = (m + Δm)·a + ½·ρ·C_dA·v² + m·g·(f_r·cos θ + sin θ)
//! ```
//!
//! so that `P_wheel = F·v` is eq. 1 of the paper (which assumes a flat road, θ = 0).
//! The motor sees the speed `ω = G·v/r` and the torque `T = F·r/G`, where `G` is the
//! overall gear ratio and `r` the wheel radius. Powertrain losses (gear, motor,
//! inverter) are all in the efficiency map `η(ω, T)`.
//!
//! Presets live in `config/vehicles/*.yaml` and are embedded in the binary, so
//! `Vehicle::load("type1")` works without the files; any other argument is read as
//! a path to a YAML file with the same keys.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// Errors from loading or validating a vehicle description.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VehicleError {
    /// A parameter is outside its physical range.
    #[error("vehicle parameter `{field}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// The offending field, as named in the YAML file.
        field: &'static str,
        /// The value that was given.
        value: f64,
        /// What the field must satisfy.
        reason: &'static str,
    },
    /// The YAML text could not be parsed (unknown keys land here too).
    #[error("vehicle file {source_name}: {message}")]
    Parse {
        /// The preset name or path that was being read.
        source_name: String,
        /// The parser's message, which names the key and its line.
        message: String,
    },
    /// Neither a preset name nor a readable file.
    #[error("unknown vehicle `{0}`: not a preset (type1, type2) and not a readable file ({1})")]
    NotFound(String, String),
}

/// Motor torque and power envelope, at the motor shaft.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorLimits {
    /// Peak motoring torque, N·m.
    pub peak_torque_nm: f64,
    /// Peak motoring (electrical-to-mechanical) power at the shaft, W.
    pub peak_power_w: f64,
    /// Maximum motor speed, rpm (converted with [`MotorLimits::max_speed_rad_s`]).
    pub max_speed_rpm: f64,
    /// Peak regenerative torque magnitude, N·m.
    pub regen_torque_nm: f64,
    /// Peak regenerative power magnitude at the shaft, W.
    pub regen_power_w: f64,
}

impl MotorLimits {
    /// Maximum motor speed in rad/s.
    pub fn max_speed_rad_s(&self) -> f64 {
        self.max_speed_rpm * std::f64::consts::PI / 30.0
    }
}

/// A vehicle: the parameters of eq. 1 plus the drivetrain and its limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Human-readable name.
    pub name: String,
    /// Vehicle mass `m`, kg.
    pub mass_kg: f64,
    /// Rotational equivalent mass `Δm`, kg (0 reproduces the paper's eq. 8).
    #[serde(default)]
    pub rotational_mass_kg: f64,
    /// Drag area `C_d·A`, m².
    pub drag_area_m2: f64,
    /// Air density `ρ`, kg/m³.
    #[serde(default = "default_air_density")]
    pub air_density_kg_m3: f64,
    /// Rolling resistance coefficient `f_r`.
    #[serde(default = "default_rolling")]
    pub rolling_coefficient: f64,
    /// Gravitational acceleration `g`, m/s².
    #[serde(default = "default_gravity")]
    pub gravity_mps2: f64,
    /// Loaded wheel radius `r`, m.
    pub wheel_radius_m: f64,
    /// Overall reduction ratio `G` between motor and wheel.
    pub gear_ratio: f64,
    /// Maximum acceleration `a_max` the advice may ask for, m/s² (Table I).
    pub max_accel_mps2: f64,
    /// Maximum deceleration magnitude `d_max`, m/s² (Table I).
    pub max_decel_mps2: f64,
    /// Motor envelope.
    pub motor: MotorLimits,
}

fn default_air_density() -> f64 {
    1.2
}
fn default_rolling() -> f64 {
    0.01
}
fn default_gravity() -> f64 {
    9.81
}

/// The embedded presets: (name, YAML text).
pub const PRESETS: &[(&str, &str)] = &[
    ("type1", include_str!("../config/vehicles/type1.yaml")),
    ("type2", include_str!("../config/vehicles/type2.yaml")),
];

impl Vehicle {
    /// Loads a preset by name (`type1`, `type2`) or a YAML file by path.
    ///
    /// ```
    /// let leaf = speed_advisor::Vehicle::load("type1").unwrap();
    /// assert_eq!(leaf.mass_kg, 1525.0);
    /// assert!(speed_advisor::Vehicle::load("no-such-car").is_err());
    /// ```
    pub fn load(spec: &str) -> Result<Self, VehicleError> {
        if let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == spec) {
            return Self::from_yaml(text, spec);
        }
        let path = Path::new(spec);
        match std::fs::read_to_string(path) {
            Ok(text) => Self::from_yaml(&text, spec),
            Err(e) => Err(VehicleError::NotFound(spec.to_string(), e.to_string())),
        }
    }

    /// Parses and validates a vehicle from YAML text; `source_name` is used in errors.
    pub fn from_yaml(text: &str, source_name: &str) -> Result<Self, VehicleError> {
        let v: Vehicle = serde_norway::from_str(text).map_err(|e| VehicleError::Parse {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        v.validate()?;
        Ok(v)
    }

    /// Checks every parameter for finiteness and physical range.
    pub fn validate(&self) -> Result<(), VehicleError> {
        // A zero regenerative power would forbid every braking step of a plan (friction
        // brakes are not planned), so it is rejected rather than read as "no limit".
        let positive: [(&'static str, f64); 13] = [
            ("mass_kg", self.mass_kg),
            ("drag_area_m2", self.drag_area_m2),
            ("air_density_kg_m3", self.air_density_kg_m3),
            ("gravity_mps2", self.gravity_mps2),
            ("wheel_radius_m", self.wheel_radius_m),
            ("gear_ratio", self.gear_ratio),
            ("max_accel_mps2", self.max_accel_mps2),
            ("max_decel_mps2", self.max_decel_mps2),
            ("motor.peak_torque_nm", self.motor.peak_torque_nm),
            ("motor.peak_power_w", self.motor.peak_power_w),
            ("motor.max_speed_rpm", self.motor.max_speed_rpm),
            ("motor.regen_torque_nm", self.motor.regen_torque_nm),
            ("motor.regen_power_w", self.motor.regen_power_w),
        ];
        for (field, value) in positive {
            if !value.is_finite() || value <= 0.0 {
                return Err(VehicleError::InvalidParameter {
                    field,
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        let non_negative: [(&'static str, f64); 2] = [
            ("rotational_mass_kg", self.rotational_mass_kg),
            ("rolling_coefficient", self.rolling_coefficient),
        ];
        for (field, value) in non_negative {
            if !value.is_finite() || value < 0.0 {
                return Err(VehicleError::InvalidParameter {
                    field,
                    value,
                    reason: "must be finite and >= 0",
                });
            }
        }
        if self.rolling_coefficient > 0.5 {
            return Err(VehicleError::InvalidParameter {
                field: "rolling_coefficient",
                value: self.rolling_coefficient,
                reason: "must be <= 0.5",
            });
        }
        Ok(())
    }

    /// Effective (translational plus rotational) mass `m + Δm`, kg.
    pub fn effective_mass_kg(&self) -> f64 {
        self.mass_kg + self.rotational_mass_kg
    }

    /// Aerodynamic coefficient `½·ρ·C_dA`, N/(m/s)².
    pub fn drag_coefficient(&self) -> f64 {
        0.5 * self.air_density_kg_m3 * self.drag_area_m2
    }

    /// Speed-independent road load `m·g·(f_r·cos θ + sin θ)` on grade `θ` (rad), N.
    pub fn road_load_n(&self, grade_rad: f64) -> f64 {
        // The same value without the sine and cosine on a flat road (the default, and
        // every step of every energy evaluation): cos 0 = 1 and sin 0 = 0 exactly.
        if grade_rad == 0.0 {
            return self.mass_kg * self.gravity_mps2 * self.rolling_coefficient;
        }
        self.mass_kg
            * self.gravity_mps2
            * (self.rolling_coefficient * grade_rad.cos() + grade_rad.sin())
    }

    /// Motor speed for a vehicle speed, rad/s.
    pub fn motor_speed(&self, v_mps: f64) -> f64 {
        v_mps * self.gear_ratio / self.wheel_radius_m
    }

    /// Motor torque for a wheel force, N·m.
    pub fn motor_torque(&self, force_n: f64) -> f64 {
        force_n * self.wheel_radius_m / self.gear_ratio
    }

    /// Highest vehicle speed the motor allows, m/s.
    pub fn top_speed_mps(&self) -> f64 {
        self.motor.max_speed_rad_s() * self.wheel_radius_m / self.gear_ratio
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_load_and_match_table_i() {
        let t1 = Vehicle::load("type1").unwrap();
        assert_eq!(t1.mass_kg, 1525.0);
        assert_eq!(t1.drag_area_m2, 0.6583);
        assert_eq!(t1.max_accel_mps2, 4.6);
        assert_eq!(t1.max_decel_mps2, 2.0);
        let t2 = Vehicle::load("type2").unwrap();
        assert_eq!(t2.mass_kg, 2018.0);
        assert_eq!(t2.drag_area_m2, 0.6720);
        assert_eq!(t2.max_accel_mps2, 8.0);
        assert_eq!(t2.max_decel_mps2, 2.5);
    }

    #[test]
    fn rejects_unknown_keys_and_bad_values() {
        let base = PRESETS[0].1;
        let unknown = format!("{base}\ncolour: red\n");
        let e = Vehicle::from_yaml(&unknown, "x").unwrap_err();
        assert!(e.to_string().contains("colour"), "{e}");
        let neg = base.replace("mass_kg: 1525", "mass_kg: -3");
        let e = Vehicle::from_yaml(&neg, "x").unwrap_err();
        assert!(
            e.to_string().contains("mass_kg") && e.to_string().contains("-3"),
            "{e}"
        );
        let zero = base.replace("wheel_radius_m: 0.316", "wheel_radius_m: 0");
        let e = Vehicle::from_yaml(&zero, "x").unwrap_err();
        assert!(e.to_string().contains("wheel_radius_m"), "{e}");
        let nan = base.replace("drag_area_m2: 0.6583", "drag_area_m2: .nan");
        let e = Vehicle::from_yaml(&nan, "x").unwrap_err();
        assert!(
            e.to_string().contains("drag_area_m2") && e.to_string().contains("NaN"),
            "{e}"
        );
        // Zero regenerative power is not "no limit": it would forbid braking.
        let no_regen = base.replace("regen_power_w: 50000", "regen_power_w: 0");
        assert_ne!(no_regen, base);
        let e = Vehicle::from_yaml(&no_regen, "x").unwrap_err();
        assert!(
            e.to_string().contains("motor.regen_power_w") && e.to_string().contains("> 0"),
            "{e}"
        );
    }
}
