//! Powertrain efficiency characteristics `η(ω, T)` (paper eq. 2–3, section 3.1).
//!
//! # Power flow
//!
//! With an efficiency map the battery power follows the paper's eq. 2 and eq. 3:
//!
//! ```text
//! P_bat = P_wheel / η(ω, T)     for P_wheel ≥ 0   (eq. 2, forward)
//! P_bat = η(ω, T) · P_wheel     for P_wheel < 0   (eq. 3, regenerative)
//! ```
//!
//! Both directions use the same map; regeneration reads it at negative torque. The
//! map is defined on `ω ∈ [0, ω_max]` (rad/s) and `T ∈ [−T_max, T_max]` (N·m), taken
//! from [`MotorLimits`]. Outside that box a map is evaluated at the clamped point and
//! its gradient is zero along each clamped coordinate; NaN coordinates are read as 0.
//! Values are kept in `[ETA_FLOOR, 1]` so that `1/η` stays finite.
//!
//! # Map kinds
//!
//! * **Product splines** (the paper's types 1–5, `kind: product` YAML): as in
//!   section 3.1, a horizontal spline over speed times a vertical spline over torque,
//!
//!   ```text
//!   η(ω, T) = scale · h(ω/ω_max) · g(T/T_max),   h on [0, 1], g on [−1, 1]
//!   ```
//!
//!   where `h` and `g` are monotone piecewise-cubic Hermite interpolants (PCHIP,
//!   Fritsch–Carlson) through the knots of the YAML file. PCHIP is C¹ and never
//!   overshoots its knot values, so `η` is continuously differentiable and bounded by
//!   `scale · max h · max g`.
//! * **Constant** `η ≡ η₀` (`constant`, `constant:0.85`).
//! * **Measured grid** (`.csv` with columns `speed_rpm,torque_nm,efficiency` on a
//!   rectangular grid), interpolated with C¹ bicubic Hermite patches whose node slopes
//!   are PCHIP slopes along each axis.
//! * **Loss model** ([`LossModel`], `kind: loss` YAML, preset `loss-leaf`): instead of
//!   an efficiency, an electrical loss power
//!
//!   ```text
//!   P_loss(ω, T) = k_cu·T² + k_h·ω + k_e·ω² + T_fric·ω + P_0
//!   P_bat        = T·ω + P_loss(ω, T)       (both power-flow directions)
//!   ```
//!
//!   (copper, hysteresis and eddy-current iron losses, friction, constant inverter and
//!   auxiliary draw). It loses power at zero torque whenever the motor turns.
//!
//! # Loading
//!
//! [`Powertrain::load`] accepts the names in [`MAP_PRESETS`] (embedded from
//! `config/maps/*.yaml`, so they work without the files), `constant:<η>`, or a path to
//! a `.csv` grid or a `.yaml`/`.yml` file in the same format as the presets.

mod grid;
mod loss;
mod spline;
#[cfg(test)]
mod tests;

pub use loss::{LossCoefficients, LossModel};

use crate::vehicle::MotorLimits;
use serde::Deserialize;
use spline::Pchip;
use std::path::Path;

/// Lowest efficiency any map returns, so that `1/η` stays finite.
pub const ETA_FLOOR: f64 = 0.02;

/// Efficiency of the `constant` preset.
pub const DEFAULT_CONSTANT_ETA: f64 = 0.9;

/// The names [`Powertrain::load`] accepts without a file (besides `constant:<η>`).
pub const MAP_PRESETS: &[&str] = &[
    "type1",
    "type2",
    "type3",
    "type4",
    "type5",
    "constant",
    "loss-leaf",
];

/// The embedded preset files: (name, YAML text).
const PRESET_FILES: &[(&str, &str)] = &[
    ("type1", include_str!("../../config/maps/type1.yaml")),
    ("type2", include_str!("../../config/maps/type2.yaml")),
    ("type3", include_str!("../../config/maps/type3.yaml")),
    ("type4", include_str!("../../config/maps/type4.yaml")),
    ("type5", include_str!("../../config/maps/type5.yaml")),
    (
        "loss-leaf",
        include_str!("../../config/maps/loss-leaf.yaml"),
    ),
];

/// Value and gradient of an efficiency map at one operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapEval {
    /// Efficiency `η ∈ [ETA_FLOOR, 1]`.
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

/// Errors from loading or validating a map or loss model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MapError {
    /// The YAML text could not be parsed (unknown keys land here too).
    #[error("map file {source_name}: {message}")]
    Parse {
        /// The preset name or path that was being read.
        source_name: String,
        /// The parser's message, which names the key and its line.
        message: String,
    },
    /// The YAML `kind` is neither `product` nor `loss`.
    #[error("map file {source_name}: unknown kind `{kind}` (expected `product` or `loss`)")]
    UnknownKind {
        /// The preset name or path that was being read.
        source_name: String,
        /// The `kind` that was given.
        kind: String,
    },
    /// A scalar parameter is outside its range.
    #[error("map parameter `{field}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// The offending field, as named in the YAML file.
        field: &'static str,
        /// The value that was given.
        value: f64,
        /// What the field must satisfy.
        reason: &'static str,
    },
    /// A spline knot list has fewer than two knots.
    #[error("`{field}` has {count} knot(s); at least 2 are needed")]
    TooFewKnots {
        /// `speed_knots` or `torque_knots`.
        field: &'static str,
        /// How many knots were given.
        count: usize,
    },
    /// A spline knot is invalid.
    #[error("`{field}[{index}]` = [{x}, {y}] is invalid: {reason}")]
    InvalidKnot {
        /// `speed_knots` or `torque_knots`.
        field: &'static str,
        /// 0-based index of the knot in the list.
        index: usize,
        /// The knot's abscissa (normalized speed or torque).
        x: f64,
        /// The knot's value.
        y: f64,
        /// What the knot must satisfy.
        reason: &'static str,
    },
    /// The CSV header is missing or wrong.
    #[error("row {row}: expected the header `speed_rpm,torque_nm,efficiency`, found `{found}`")]
    CsvHeader {
        /// 1-based line number.
        row: usize,
        /// The line that was found.
        found: String,
    },
    /// A CSV row does not have three columns.
    #[error("row {row}: expected 3 columns (speed_rpm,torque_nm,efficiency), found {found}")]
    CsvColumns {
        /// 1-based line number.
        row: usize,
        /// How many columns the row has.
        found: usize,
    },
    /// A CSV field is not a number or out of range.
    #[error("row {row}: {column} = `{text}` is invalid: {reason}")]
    CsvValue {
        /// 1-based line number.
        row: usize,
        /// The column's header name.
        column: &'static str,
        /// The field as written.
        text: String,
        /// What the field must satisfy.
        reason: &'static str,
    },
    /// The same (speed, torque) pair appears twice.
    #[error(
        "row {row}: duplicate point speed {speed_rpm} rpm, torque {torque_nm} N·m \
         (first given at row {first_row})"
    )]
    CsvDuplicate {
        /// 1-based line number of the repeat.
        row: usize,
        /// 1-based line number of the first occurrence.
        first_row: usize,
        /// Speed of the pair, rpm.
        speed_rpm: f64,
        /// Torque of the pair, N·m.
        torque_nm: f64,
    },
    /// The grid is ragged: a (speed, torque) pair of the grid has no row.
    #[error(
        "row {row}: the grid is not rectangular: no efficiency for speed {speed_rpm} rpm \
         at torque {torque_nm} N·m"
    )]
    CsvMissingPoint {
        /// 1-based line number of the row most likely at fault: the first row with the
        /// rarer of the two values (a stray torque, or the speed lacking the point).
        row: usize,
        /// Speed of the missing pair, rpm.
        speed_rpm: f64,
        /// Torque of the missing pair, N·m.
        torque_nm: f64,
    },
    /// An axis has fewer than two distinct values.
    #[error("column {axis} has {count} distinct value(s); a grid needs at least 2")]
    CsvAxis {
        /// `speed_rpm` or `torque_nm`.
        axis: &'static str,
        /// How many distinct values it has.
        count: usize,
    },
    /// A spec that is none of the accepted forms.
    #[error(
        "unknown map `{spec}`: not a preset (type1..type5, constant, constant:<η>, \
         loss-leaf) and not a .csv/.yaml/.yml path"
    )]
    Unknown {
        /// The spec as given.
        spec: String,
    },
    /// A `constant:<η>` spec whose number does not parse.
    #[error("map spec `{spec}`: `{text}` is not a number")]
    InvalidSpec {
        /// The spec as given.
        spec: String,
        /// The part that should be a number.
        text: String,
    },
    /// A map file could not be read.
    #[error("map file {spec}: {message}")]
    NotFound {
        /// The path as given.
        spec: String,
        /// The I/O error.
        message: String,
    },
}

/// An efficiency map sampled on a regular grid, for export and plots.
#[derive(Debug, Clone, PartialEq)]
pub struct MapGrid {
    /// Speed nodes, rad/s, from 0 to `ω_max`.
    pub omega_rad_s: Vec<f64>,
    /// Torque nodes, N·m, from `−T_max` to `T_max`.
    pub torque_nm: Vec<f64>,
    /// `eta[i][j]` is `η(omega_rad_s[i], torque_nm[j])`.
    pub eta: Vec<Vec<f64>>,
}

/// How an [`EfficiencyMap`] computes `η`.
#[derive(Debug, Clone)]
enum Shape {
    Constant(f64),
    Product {
        scale: f64,
        speed: Pchip,
        torque: Pchip,
    },
    Grid(grid::GridMap),
}

/// An efficiency map `η(ω, T)` bound to a motor's range.
#[derive(Debug, Clone)]
pub struct EfficiencyMap {
    name: String,
    shape: Shape,
    omega_max: f64,
    torque_max: f64,
}

/// Clamps `v` into `[lo, hi]` (NaN becomes 0, which the domains contain); the flag is
/// `true` when `v` was inside. Never panics, even for a NaN bound.
pub(crate) fn clamp_axis(v: f64, lo: f64, hi: f64) -> (f64, bool) {
    if v.is_nan() {
        (0.0, false)
    } else if v < lo {
        (lo, false)
    } else if v > hi {
        (hi, false)
    } else {
        (v, true)
    }
}

/// Checks the motor range and returns `(ω_max, T_max)`.
pub(crate) fn validate_motor(motor: &MotorLimits) -> Result<(f64, f64), MapError> {
    let omega_max = motor.max_speed_rad_s();
    if !omega_max.is_finite() || omega_max <= 0.0 {
        return Err(MapError::InvalidParameter {
            field: "motor.max_speed_rpm",
            value: motor.max_speed_rpm,
            reason: "must be finite and > 0",
        });
    }
    let torque_max = motor.peak_torque_nm;
    if !torque_max.is_finite() || torque_max <= 0.0 {
        return Err(MapError::InvalidParameter {
            field: "motor.peak_torque_nm",
            value: torque_max,
            reason: "must be finite and > 0",
        });
    }
    Ok((omega_max, torque_max))
}

/// Validates a knot list over `[lo, hi]` and splits it into abscissae and values.
fn validate_knots(
    field: &'static str,
    knots: &[[f64; 2]],
    lo: f64,
    hi: f64,
) -> Result<(Vec<f64>, Vec<f64>), MapError> {
    if knots.len() < 2 {
        return Err(MapError::TooFewKnots {
            field,
            count: knots.len(),
        });
    }
    let last = knots.len() - 1;
    for (index, &[x, y]) in knots.iter().enumerate() {
        let bad = |reason| MapError::InvalidKnot {
            field,
            index,
            x,
            y,
            reason,
        };
        if !x.is_finite() || !y.is_finite() {
            return Err(bad("must be finite"));
        }
        if !(y > 0.0 && y <= 1.0) {
            return Err(bad("the value must be in (0, 1]"));
        }
        if index > 0 && x <= knots[index - 1][0] {
            return Err(bad("abscissae must be strictly increasing"));
        }
        if index == 0 && x != lo {
            return Err(bad(if lo == 0.0 {
                "the first knot must be at 0"
            } else {
                "the first knot must be at -1"
            }));
        }
        if index == last && x != hi {
            return Err(bad("the last knot must be at 1"));
        }
    }
    Ok(knots.iter().map(|k| (k[0], k[1])).unzip())
}

impl EfficiencyMap {
    /// A constant map `η ≡ eta` (clamped into `[ETA_FLOOR, 1]`; NaN becomes the floor).
    pub fn constant(eta: f64, motor: &MotorLimits) -> Self {
        let eta = if eta.is_nan() {
            ETA_FLOOR
        } else {
            eta.clamp(ETA_FLOOR, 1.0)
        };
        Self {
            name: format!("constant:{eta}"),
            shape: Shape::Constant(eta),
            omega_max: motor.max_speed_rad_s(),
            torque_max: motor.peak_torque_nm,
        }
    }

    /// A product-spline map `scale · h(ω/ω_max) · g(T/T_max)` (paper section 3.1).
    ///
    /// `speed_knots` are `[ω/ω_max, h]` pairs covering `[0, 1]`, `torque_knots` are
    /// `[T/T_max, g]` pairs covering `[−1, 1]`; abscissae strictly increasing, values
    /// in `(0, 1]`, `scale` in `(0, 1]`.
    ///
    /// ```
    /// let motor = speed_advisor::Vehicle::load("type1").unwrap().motor;
    /// let m = speed_advisor::map::EfficiencyMap::product(
    ///     "demo", 0.9, &[[0.0, 0.5], [1.0, 1.0]], &[[-1.0, 1.0], [1.0, 1.0]], &motor,
    /// ).unwrap();
    /// assert!((m.eval(m.omega_max(), 0.0).eta - 0.9).abs() < 1e-12);
    /// ```
    pub fn product(
        name: &str,
        scale: f64,
        speed_knots: &[[f64; 2]],
        torque_knots: &[[f64; 2]],
        motor: &MotorLimits,
    ) -> Result<Self, MapError> {
        if !(scale.is_finite() && scale > 0.0 && scale <= 1.0) {
            return Err(MapError::InvalidParameter {
                field: "scale",
                value: scale,
                reason: "must be in (0, 1]",
            });
        }
        let (sx, sy) = validate_knots("speed_knots", speed_knots, 0.0, 1.0)?;
        let (tx, ty) = validate_knots("torque_knots", torque_knots, -1.0, 1.0)?;
        let (omega_max, torque_max) = validate_motor(motor)?;
        Ok(Self {
            name: name.to_string(),
            shape: Shape::Product {
                scale,
                speed: Pchip::new(sx, sy),
                torque: Pchip::new(tx, ty),
            },
            omega_max,
            torque_max,
        })
    }

    /// A measured map from CSV text: a header `speed_rpm,torque_nm,efficiency` and one
    /// row per point of a rectangular grid, in any order (blank lines and lines
    /// starting with `#` are skipped). Errors give the 1-based line number.
    ///
    /// A grid whose torques are all `≥ 0` serves both directions (evaluated at `|T|`).
    pub fn from_csv(text: &str, name: &str, motor: &MotorLimits) -> Result<Self, MapError> {
        let (omega_max, torque_max) = validate_motor(motor)?;
        let grid = grid::parse_csv(text)?;
        Ok(Self {
            name: name.to_string(),
            shape: Shape::Grid(grid),
            omega_max,
            torque_max,
        })
    }

    /// Evaluates `η` and its gradient at motor speed `omega` (rad/s) and torque
    /// `torque` (N·m). Never panics and never returns NaN (see the module docs for
    /// clamping).
    pub fn eval(&self, omega: f64, torque: f64) -> MapEval {
        let (w, w_in) = clamp_axis(omega, 0.0, self.omega_max);
        let (t, t_in) = clamp_axis(torque, -self.torque_max, self.torque_max);
        let (eta, dw, dt) = match &self.shape {
            Shape::Constant(eta) => (*eta, 0.0, 0.0),
            Shape::Product {
                scale,
                speed,
                torque,
            } => {
                let (h, dh) = speed.eval(w / self.omega_max);
                let (g, dg) = torque.eval(t / self.torque_max);
                (
                    scale * h * g,
                    scale * dh * g / self.omega_max,
                    scale * h * dg / self.torque_max,
                )
            }
            Shape::Grid(grid) => grid.eval(w, t),
        };
        if !eta.is_finite() || eta < ETA_FLOOR {
            return MapEval {
                eta: ETA_FLOOR,
                d_omega: 0.0,
                d_torque: 0.0,
            };
        }
        if eta > 1.0 {
            return MapEval {
                eta: 1.0,
                d_omega: 0.0,
                d_torque: 0.0,
            };
        }
        let keep = |inside: bool, d: f64| if inside && d.is_finite() { d } else { 0.0 };
        MapEval {
            eta,
            d_omega: keep(w_in, dw),
            d_torque: keep(t_in, dt),
        }
    }

    /// Samples `η` on `n_omega` evenly spaced speeds over `[0, ω_max]` and `n_torque`
    /// torques over `[−T_max, T_max]` (a count of 1 samples the lower end).
    pub fn sample(&self, n_omega: usize, n_torque: usize) -> MapGrid {
        let omega_rad_s = linspace(0.0, self.omega_max, n_omega);
        let torque_nm = linspace(-self.torque_max, self.torque_max, n_torque);
        let eta = omega_rad_s
            .iter()
            .map(|&w| torque_nm.iter().map(|&t| self.eval(w, t).eta).collect())
            .collect();
        MapGrid {
            omega_rad_s,
            torque_nm,
            eta,
        }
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

/// `n` evenly spaced points from `a` to `b` (`[a]` for `n = 1`; the last is exactly `b`).
pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![a],
        _ => (0..n)
            .map(|i| {
                if i == n - 1 {
                    b
                } else {
                    a + (b - a) * i as f64 / (n - 1) as f64
                }
            })
            .collect(),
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

/// Reads only the `kind` of a map YAML file.
#[derive(Deserialize)]
struct KindProbe {
    kind: Option<String>,
}

/// A `kind: product` YAML file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProductFile {
    #[allow(dead_code)]
    kind: String,
    #[serde(default)]
    name: Option<String>,
    scale: f64,
    speed_knots: Vec<[f64; 2]>,
    torque_knots: Vec<[f64; 2]>,
}

/// A `kind: loss` YAML file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LossFile {
    #[allow(dead_code)]
    kind: String,
    #[serde(default)]
    name: Option<String>,
    copper_w_per_nm2: f64,
    hysteresis_w_per_rad_s: f64,
    eddy_w_per_rad_s2: f64,
    friction_torque_nm: f64,
    constant_w: f64,
}

impl Powertrain {
    /// Loads a powertrain: a name from [`MAP_PRESETS`], `constant:<η>` (η in
    /// `[ETA_FLOOR, 1]`), or a path to a `.csv` measured grid or a `.yaml`/`.yml` map
    /// or loss-model file.
    ///
    /// ```
    /// use speed_advisor::map::{Powertrain, MAP_PRESETS};
    /// let motor = speed_advisor::Vehicle::load("type1").unwrap().motor;
    /// for name in MAP_PRESETS {
    ///     assert_eq!(Powertrain::load(name, &motor).unwrap().name(), *name);
    /// }
    /// let c = Powertrain::load("constant:0.85", &motor).unwrap();
    /// assert_eq!(c.equivalent_efficiency(100.0, 50.0), 0.85);
    /// assert!(Powertrain::load("type9", &motor).is_err());
    /// ```
    pub fn load(spec: &str, motor: &MotorLimits) -> Result<Powertrain, MapError> {
        if let Some((name, text)) = PRESET_FILES.iter().find(|(n, _)| *n == spec) {
            return Self::from_yaml(text, name, motor);
        }
        if spec == "constant" {
            let mut m = EfficiencyMap::constant(DEFAULT_CONSTANT_ETA, motor);
            m.name = "constant".to_string();
            return Ok(Powertrain::Efficiency(m));
        }
        if let Some(text) = spec.strip_prefix("constant:") {
            let eta: f64 = text.trim().parse().map_err(|_| MapError::InvalidSpec {
                spec: spec.to_string(),
                text: text.to_string(),
            })?;
            if !(eta.is_finite() && (ETA_FLOOR..=1.0).contains(&eta)) {
                return Err(MapError::InvalidParameter {
                    field: "constant",
                    value: eta,
                    reason: "must be in [0.02, 1]",
                });
            }
            let mut m = EfficiencyMap::constant(eta, motor);
            m.name = spec.to_string();
            return Ok(Powertrain::Efficiency(m));
        }
        let path = Path::new(spec);
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(spec)
            .to_string();
        let read = || {
            std::fs::read_to_string(path).map_err(|e| MapError::NotFound {
                spec: spec.to_string(),
                message: e.to_string(),
            })
        };
        match ext.as_deref() {
            Some("csv") => Ok(Powertrain::Efficiency(EfficiencyMap::from_csv(
                &read()?,
                &stem,
                motor,
            )?)),
            Some("yaml") | Some("yml") => {
                // A file without a `name` key is named after its file stem.
                Self::from_yaml_named(&read()?, spec, &stem, motor)
            }
            _ => Err(MapError::Unknown {
                spec: spec.to_string(),
            }),
        }
    }

    /// Parses and validates a `kind: product` or `kind: loss` YAML text (the format of
    /// `config/maps/*.yaml`); the map is named by its `name` key or else `source_name`,
    /// which is also used in errors.
    pub fn from_yaml(
        text: &str,
        source_name: &str,
        motor: &MotorLimits,
    ) -> Result<Powertrain, MapError> {
        Self::from_yaml_named(text, source_name, source_name, motor)
    }

    /// [`Powertrain::from_yaml`] with a separate name for files without a `name` key.
    fn from_yaml_named(
        text: &str,
        source_name: &str,
        default_name: &str,
        motor: &MotorLimits,
    ) -> Result<Powertrain, MapError> {
        let parse_err = |e: serde_norway::Error| MapError::Parse {
            source_name: source_name.to_string(),
            message: e.to_string(),
        };
        let probe: KindProbe = serde_norway::from_str(text).map_err(parse_err)?;
        match probe.kind.as_deref() {
            Some("product") => {
                let f: ProductFile = serde_norway::from_str(text).map_err(parse_err)?;
                let name = f.name.as_deref().unwrap_or(default_name);
                Ok(Powertrain::Efficiency(EfficiencyMap::product(
                    name,
                    f.scale,
                    &f.speed_knots,
                    &f.torque_knots,
                    motor,
                )?))
            }
            Some("loss") => {
                let f: LossFile = serde_norway::from_str(text).map_err(parse_err)?;
                let coefficients = LossCoefficients {
                    copper_w_per_nm2: f.copper_w_per_nm2,
                    hysteresis_w_per_rad_s: f.hysteresis_w_per_rad_s,
                    eddy_w_per_rad_s2: f.eddy_w_per_rad_s2,
                    friction_torque_nm: f.friction_torque_nm,
                    constant_w: f.constant_w,
                };
                let name = f.name.as_deref().unwrap_or(default_name);
                Ok(Powertrain::Loss(LossModel::new(name, coefficients, motor)?))
            }
            Some(other) => Err(MapError::UnknownKind {
                source_name: source_name.to_string(),
                kind: other.to_string(),
            }),
            None => Err(MapError::Parse {
                source_name: source_name.to_string(),
                message: "missing field `kind` (`product` or `loss`)".to_string(),
            }),
        }
    }

    /// Display name.
    pub fn name(&self) -> &str {
        match self {
            Powertrain::Efficiency(m) => m.name(),
            Powertrain::Loss(l) => l.name(),
        }
    }

    /// Upper end of the speed axis, rad/s.
    pub fn omega_max(&self) -> f64 {
        match self {
            Powertrain::Efficiency(m) => m.omega_max(),
            Powertrain::Loss(l) => l.omega_max(),
        }
    }

    /// Upper end of the torque axis, N·m (the axis is `[−T_max, T_max]`).
    pub fn torque_max(&self) -> f64 {
        match self {
            Powertrain::Efficiency(m) => m.torque_max(),
            Powertrain::Loss(l) => l.torque_max(),
        }
    }

    /// Efficiency at `(ω, T)`, for plots: `η` for a map; for a loss model
    /// `P_mech/P_bat` when motoring and `P_bat/P_mech` when regenerating, clamped to
    /// `[ETA_FLOOR, 1]`.
    pub fn equivalent_efficiency(&self, omega: f64, torque: f64) -> f64 {
        match self {
            Powertrain::Efficiency(m) => m.eval(omega, torque).eta,
            Powertrain::Loss(l) => l.equivalent_efficiency(omega, torque),
        }
    }
}
