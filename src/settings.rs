//! The advisor's settings as the node, the replay and the simulator share them: one set
//! of ROS 2 parameter names (documented in `launch_notes.md` and `config/params.yaml`),
//! parsed from [`RosArgs`] into typed values.

use crate::advisor::AdvisorConfig;
use crate::energy::TransientPenalty;
use crate::params::{ParamValue, ParamsError, RosArgs};
use std::time::Duration;

/// The node's settings, from parameters (defaults in `config/params.yaml`).
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSettings {
    /// Node name (`__node`), default `speed_advisor`.
    pub node_name: String,
    /// Namespace (`__ns`), default `/`.
    pub namespace: String,
    /// Vehicle preset or file.
    pub vehicle: String,
    /// Powertrain map preset or file.
    pub map: String,
    /// Time from `/clock` instead of the wall clock.
    pub use_sim_time: bool,
    /// The advisor's settings.
    pub advisor: AdvisorConfig,
    /// Input topic of `StopTarget` (after remapping, before namespace resolution).
    pub stop_target_topic: String,
    /// Input topic of the vehicle state.
    pub vehicle_state_topic: String,
    /// Output topic of `SpeedProfile`.
    pub speed_profile_topic: String,
    /// Output topic of `EnergyPrediction`.
    pub energy_topic: String,
    /// Output topic of the advised speed (`std_msgs/Float64`).
    pub advised_speed_topic: String,
    /// Period of `/diagnostics`, s.
    pub diagnostics_period_s: f64,
    /// `frame_id` of the output headers.
    pub frame_id: String,
    /// The state input is `nav_msgs/Odometry` (else `speed_advisor_msgs/VehicleState`).
    pub odometry_input: bool,
}

/// Every parameter name the advisor knows.
pub const KNOWN_PARAMETERS: &[&str] = &[
    "vehicle",
    "map",
    "use_sim_time",
    "dt_s",
    "replan_period_s",
    "stale_after_s",
    "penalty",
    "default_speed_limit_mps",
    "warm_max_iterations",
    "time_budget_ms",
    "warm_time_budget_ms",
    "first_plan_budget_ms",
    "dead_band_mps",
    "hold_speed_tol_mps",
    "hold_distance_tol_m",
    "max_hold_s",
    "topics.stop_target",
    "topics.vehicle_state",
    "topics.speed_profile",
    "topics.energy_prediction",
    "topics.advised_speed",
    "diagnostics_period_s",
    "frame_id",
    "vehicle_state_type",
    "qp_solver",
];

fn invalid(name: &str, v: &ParamValue, reason: &str) -> ParamsError {
    ParamsError::Invalid {
        name: name.into(),
        value: format!("{v:?}"),
        reason: reason.into(),
    }
}

fn get_str(a: &RosArgs, name: &str, default: &str) -> Result<String, ParamsError> {
    match a.params.get(name) {
        None => Ok(default.to_string()),
        Some(ParamValue::Str(s)) => Ok(s.clone()),
        Some(v) => Err(invalid(name, v, "must be a string")),
    }
}

fn get_f64(a: &RosArgs, name: &str, default: f64) -> Result<f64, ParamsError> {
    match a.params.get(name) {
        None => Ok(default),
        Some(v) => v
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| invalid(name, v, "must be a finite number")),
    }
}

fn get_bool(a: &RosArgs, name: &str, default: bool) -> Result<bool, ParamsError> {
    match a.params.get(name) {
        None => Ok(default),
        Some(ParamValue::Bool(b)) => Ok(*b),
        Some(v) => Err(invalid(name, v, "must be true or false")),
    }
}

/// Default `warm_time_budget_ms`: a warm re-plan that follows the plan takes one QP
/// (4–6 ms at N = 300); one that re-optimizes because the vehicle is off its plan takes
/// 100–530 ms at N = 400, longer than the 0.5 s re-plan period on a loaded machine. Cut
/// at 50 ms it publishes its best valid iterate, and the next re-plan continues.
pub const DEFAULT_WARM_TIME_BUDGET_MS: f64 = 50.0;

/// Default `first_plan_budget_ms`: a new segment's whole cold plan takes 0.28–1.0 s at
/// 350 m, 0.62–3.0 s at 700 m and 1.6–7.2 s at 2100 m at the node's Δt = 0.5 s (reduced
/// solver, vehicles 1 and 2 × the seven maps); cut at 50 ms, the first advice follows the
/// stop at once (above the whole plan's energy by 0.00–0.45 % at 350 m, 0.00–1.5 % at
/// 700 m, 0.00–2.3 % at 2100 m, median 0.75 % there; `docs/optimizer.md`, *Seeds that
/// end on a long glide*), and the whole plan replaces it at the next vehicle state.
pub const DEFAULT_FIRST_PLAN_BUDGET_MS: f64 = 50.0;

/// A time budget from a parameter in ms: none unless it is > 0 (NaN included).
fn budget(ms: f64) -> Option<Duration> {
    (ms > 0.0).then(|| Duration::from_secs_f64(ms.min(1e9) / 1e3))
}

impl NodeSettings {
    /// The settings from parsed parameters and `--ros-args`; unknown names and values of
    /// the wrong type are errors naming the parameter.
    pub fn from_args(a: &RosArgs) -> Result<Self, ParamsError> {
        if let Some(unknown) = a
            .params
            .keys()
            .find(|k| !KNOWN_PARAMETERS.contains(&k.as_str()))
        {
            return Err(ParamsError::Unknown(format!(
                "{unknown} (known: {})",
                KNOWN_PARAMETERS.join(", ")
            )));
        }
        let dt_s = get_f64(a, "dt_s", 0.5)?;
        let budget_ms = get_f64(a, "time_budget_ms", 0.0)?;
        let warm_budget_ms = get_f64(a, "warm_time_budget_ms", DEFAULT_WARM_TIME_BUDGET_MS)?;
        let first_budget_ms = get_f64(a, "first_plan_budget_ms", DEFAULT_FIRST_PLAN_BUDGET_MS)?;
        let d = AdvisorConfig::default();
        let advisor = AdvisorConfig {
            dt_s,
            replan_period_s: get_f64(a, "replan_period_s", dt_s)?,
            stale_after_s: get_f64(a, "stale_after_s", 1.0)?,
            penalty: TransientPenalty::with_fraction(get_f64(a, "penalty", 0.0)?),
            default_speed_limit_mps: get_f64(a, "default_speed_limit_mps", 20.0)?,
            warm_max_iterations: get_f64(a, "warm_max_iterations", 20.0)?.clamp(1.0, 1e6) as usize,
            time_budget: budget(budget_ms),
            warm_time_budget: budget(warm_budget_ms),
            first_plan_budget: budget(first_budget_ms),
            dead_band_mps: get_f64(a, "dead_band_mps", 0.3)?,
            hold_speed_tol_mps: get_f64(a, "hold_speed_tol_mps", d.hold_speed_tol_mps)?,
            hold_distance_tol_m: get_f64(a, "hold_distance_tol_m", d.hold_distance_tol_m)?,
            max_hold_s: get_f64(a, "max_hold_s", d.max_hold_s)?,
            qp_solver: {
                let name = get_str(a, "qp_solver", d.qp_solver.as_str())?;
                name.parse().map_err(|_| {
                    invalid(
                        "qp_solver",
                        &ParamValue::Str(name),
                        "must be clarabel or reduced",
                    )
                })?
            },
            ..d
        };
        let state_type = get_str(a, "vehicle_state_type", "speed_advisor_msgs/VehicleState")?;
        let odometry_input = match state_type.as_str() {
            "speed_advisor_msgs/VehicleState" | "speed_advisor_msgs/msg/VehicleState" => false,
            "nav_msgs/Odometry" | "nav_msgs/msg/Odometry" => true,
            _ => {
                return Err(invalid(
                    "vehicle_state_type",
                    &ParamValue::Str(state_type),
                    "must be speed_advisor_msgs/VehicleState or nav_msgs/Odometry",
                ))
            }
        };
        Ok(Self {
            node_name: a
                .node_name
                .clone()
                .unwrap_or_else(|| "speed_advisor".into()),
            namespace: a.namespace.clone().unwrap_or_else(|| "/".into()),
            vehicle: get_str(a, "vehicle", "type1")?,
            map: get_str(a, "map", "type2")?,
            use_sim_time: get_bool(a, "use_sim_time", false)?,
            advisor,
            stop_target_topic: a.topic(&get_str(a, "topics.stop_target", "stop_target")?),
            vehicle_state_topic: a.topic(&get_str(a, "topics.vehicle_state", "vehicle_state")?),
            speed_profile_topic: a.topic(&get_str(a, "topics.speed_profile", "speed_profile")?),
            energy_topic: a.topic(&get_str(
                a,
                "topics.energy_prediction",
                "energy_prediction",
            )?),
            advised_speed_topic: a.topic(&get_str(a, "topics.advised_speed", "advised_speed")?),
            diagnostics_period_s: get_f64(a, "diagnostics_period_s", 1.0)?.max(0.05),
            frame_id: get_str(a, "frame_id", "base_link")?,
            odometry_input,
        })
    }

    /// The fully resolved name of a topic (namespace applied), as ROS 2 resolves it.
    pub fn resolved(&self, topic: &str) -> String {
        crate::params::resolve_topic(&self.namespace, topic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sqp::QpSolver;

    #[test]
    fn defaults_unknown_names_and_wrong_types() {
        let s = NodeSettings::from_args(&RosArgs::default()).unwrap();
        assert_eq!(s.advisor.dt_s, 0.5);
        assert_eq!(s.resolved(&s.stop_target_topic), "/stop_target");
        let a = RosArgs::parse(&["-p".into(), "dt_z:=1".into()]).unwrap();
        let e = NodeSettings::from_args(&a).unwrap_err().to_string();
        assert!(e.contains("dt_z"), "{e}");
        let a = RosArgs::parse(&["-p".into(), "dt_s:=fast".into()]).unwrap();
        let e = NodeSettings::from_args(&a).unwrap_err().to_string();
        assert!(e.contains("dt_s") && e.contains("fast"), "{e}");
        let a = RosArgs::parse(&["-p".into(), "vehicle_state_type:=x/Y".into()]).unwrap();
        let e = NodeSettings::from_args(&a).unwrap_err().to_string();
        assert!(e.contains("vehicle_state_type") && e.contains("x/Y"), "{e}");
        assert_eq!(s.advisor.qp_solver, QpSolver::Reduced);
        let a = RosArgs::parse(&["-p".into(), "qp_solver:=clarabel".into()]).unwrap();
        let s = NodeSettings::from_args(&a).unwrap();
        assert_eq!(s.advisor.qp_solver, QpSolver::Clarabel);
        let a = RosArgs::parse(&["-p".into(), "qp_solver:=osqp".into()]).unwrap();
        let e = NodeSettings::from_args(&a).unwrap_err().to_string();
        assert!(e.contains("qp_solver") && e.contains("osqp"), "{e}");
    }

    #[test]
    fn the_first_plan_budget_is_50_ms_unless_set_and_0_turns_it_off() {
        let s = NodeSettings::from_args(&RosArgs::default()).unwrap();
        assert_eq!(s.advisor.first_plan_budget, Some(Duration::from_millis(50)));
        let a = RosArgs::parse(&["-p".into(), "first_plan_budget_ms:=0".into()]).unwrap();
        assert_eq!(
            NodeSettings::from_args(&a)
                .unwrap()
                .advisor
                .first_plan_budget,
            None
        );
        let a = RosArgs::parse(&["-p".into(), "first_plan_budget_ms:=120".into()]).unwrap();
        let s = NodeSettings::from_args(&a).unwrap();
        assert_eq!(
            s.advisor.first_plan_budget,
            Some(Duration::from_millis(120))
        );
    }
}
