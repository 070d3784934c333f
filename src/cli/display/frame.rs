//! What the driver display shows, as one JSON-serializable frame per advice.
//!
//! The shell (node, replay, simulator) feeds a [`FrameBuilder`] the stop targets it
//! receives and, for every [`Advice`], the latest vehicle state; the builder returns a
//! [`DisplayFrame`]. It adds to the advice only what the driver needs and the advice does
//! not carry: the current speed, the distance and time to the stop, the typical baseline
//! (built by the library's [`TypicalProfile`] for the segment's distance and average
//! speed, exactly as the advisor builds it) with its cumulative energy, and the dead-banded
//! speed-up / hold / ease-off cue. Everything stays in SI units (m/s, m, s, J); the page
//! converts to km/h or mph, Wh and clock time.

use serde::Serialize;
use speed_advisor::advisor::{Advice, AdviceStatus, StopTarget, VehicleState};
use speed_advisor::cycle::DriveCycle;
use speed_advisor::energy::{EnergyModel, TransientPenalty};
use speed_advisor::map::Powertrain;
use speed_advisor::typical::TypicalProfile;
use speed_advisor::Vehicle;

/// Speed-up / hold / ease-off: what the driver should do with the pedal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cue {
    /// The advised speed is clearly above the current speed.
    SpeedUp,
    /// Within the dead band: keep the current speed.
    Hold,
    /// The advised speed is clearly below the current speed.
    EaseOff,
    /// No plan to follow (no target, stale input, segment ended).
    None,
}

/// Thresholds of the [`Cue`]'s hysteresis, so that it does not flicker around the
/// advised speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueSettings {
    /// The cue leaves `Hold` when `|advised − current|` exceeds this, m/s (default
    /// 1.0 m/s = 3.6 km/h).
    pub enter_mps: f64,
    /// The cue returns to `Hold` when `|advised − current|` falls below this, m/s (default
    /// 0.4 m/s ≈ 1.4 km/h).
    pub exit_mps: f64,
}

impl Default for CueSettings {
    fn default() -> Self {
        Self {
            enter_mps: 1.0,
            exit_mps: 0.4,
        }
    }
}

impl CueSettings {
    /// The next cue from the previous one (hysteresis): `SpeedUp` is kept while the
    /// advised speed stays more than `exit_mps` above the current one, entered when it is
    /// more than `enter_mps` above; `EaseOff` symmetrically.
    pub fn next(&self, previous: Cue, advised_mps: f64, current_mps: f64) -> Cue {
        let d = advised_mps - current_mps;
        if !d.is_finite() {
            return Cue::None;
        }
        match previous {
            Cue::SpeedUp if d > self.exit_mps => Cue::SpeedUp,
            Cue::EaseOff if d < -self.exit_mps => Cue::EaseOff,
            _ if d > self.enter_mps => Cue::SpeedUp,
            _ if d < -self.enter_mps => Cue::EaseOff,
            _ => Cue::Hold,
        }
    }
}

/// How urgent the frame's warning is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AlertLevel {
    /// Nothing to warn about.
    None,
    /// Informational (no target yet, arrived).
    Info,
    /// The advice is degraded but usable (fallback, unreachable target).
    Warning,
    /// The advice must not be followed (stale or invalid input).
    Danger,
}

/// The warning for a status: level and one short line for the driver.
pub fn alert_for(status: AdviceStatus) -> (AlertLevel, &'static str) {
    match status {
        AdviceStatus::Optimal | AdviceStatus::Converging => (AlertLevel::None, ""),
        AdviceStatus::FallbackPrevious => (
            AlertLevel::Warning,
            "Fallback advice: the planner failed, showing the previous plan",
        ),
        AdviceStatus::FallbackDefault => (
            AlertLevel::Warning,
            "Fallback advice: the planner failed, showing a simple default plan",
        ),
        AdviceStatus::Unreachable => (
            AlertLevel::Warning,
            "Target arrival time unreachable: arriving as early as the limits allow",
        ),
        AdviceStatus::Stale => (
            AlertLevel::Danger,
            "Vehicle data stale: no advice until it resumes",
        ),
        AdviceStatus::InvalidInput => {
            (AlertLevel::Danger, "Invalid input received: it was ignored")
        }
        AdviceStatus::TimeWentBackwards => (
            AlertLevel::Danger,
            "Time went backwards: the segment was reset",
        ),
        AdviceStatus::StopPassed => (AlertLevel::Info, "Stop passed: segment ended"),
        AdviceStatus::Arrived => (AlertLevel::Info, "Arrived at the stop"),
        AdviceStatus::NoTarget => (AlertLevel::Info, "No stop target yet"),
        _ => (AlertLevel::Warning, "Unknown advisor status"),
    }
}

/// One point of a chart: distance to go (m) and speed (m/s).
pub type ChartPoint = [f64; 2];

/// The typical baseline of one segment, for the chart and the energy comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct TypicalBaseline {
    /// The segment's stop id.
    pub stop_id: u32,
    /// The segment's distance, m.
    pub distance_m: f64,
    /// Speed against distance to go, from `distance_m` down to 0.
    pub points: Vec<ChartPoint>,
    /// The typical profile's cumulative battery energy at each point, J.
    pub cumulative_j: Vec<f64>,
}

impl TypicalBaseline {
    /// The typical profile's battery energy over the first `travelled_m` of the segment
    /// (linear between points), J.
    pub fn energy_to(&self, travelled_m: f64) -> f64 {
        let go = self.distance_m - travelled_m;
        let p = &self.points;
        if p.is_empty() {
            return 0.0;
        }
        if go >= p[0][0] {
            return 0.0;
        }
        for i in 1..p.len() {
            if go >= p[i][0] {
                let span = p[i - 1][0] - p[i][0];
                let f = if span > 0.0 {
                    (p[i - 1][0] - go) / span
                } else {
                    1.0
                };
                return self.cumulative_j[i - 1]
                    + f * (self.cumulative_j[i] - self.cumulative_j[i - 1]);
            }
        }
        *self.cumulative_j.last().unwrap_or(&0.0)
    }
}

/// The stop target as the shell received it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopSeen {
    /// When the shell handed it to the advisor (the advisor's `now_s`), s.
    pub received_s: f64,
    /// The target.
    pub target: StopTarget,
}

/// Everything the page shows at one instant. SI units; the page converts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DisplayFrame {
    /// Frame counter of this builder (starts at 1).
    pub seq: u64,
    /// Time of the frame (the shell's clock: wall or simulated), s.
    pub time_s: f64,
    /// The segment's stop id (0 without a segment).
    pub stop_id: u32,
    /// The advisor status (`OPTIMAL`, `FALLBACK_PREVIOUS`, `STALE`, …).
    pub status: &'static str,
    /// The advisor's one-line detail.
    pub detail: String,
    /// True when the advice carries a plan the driver may follow.
    pub has_plan: bool,
    /// Warning level of the status.
    pub alert_level: AlertLevel,
    /// Warning text for the driver (empty without a warning).
    pub alert: &'static str,
    /// The advised speed now (dead-banded by the advisor), m/s.
    pub advised_speed_mps: f64,
    /// The vehicle's speed (latest state), m/s; `None` before any state.
    pub current_speed_mps: Option<f64>,
    /// What to do with the pedal.
    pub cue: Cue,
    /// Distance to the stop, m.
    pub distance_to_go_m: Option<f64>,
    /// The segment's distance (at its first target), m.
    pub segment_distance_m: Option<f64>,
    /// The target arrival time, s on the frame's clock.
    pub target_arrival_s: Option<f64>,
    /// Time left until the target arrival, s (negative when late).
    pub time_to_target_s: Option<f64>,
    /// When the plan arrives, s on the frame's clock.
    pub planned_arrival_s: Option<f64>,
    /// False when the advisor reports the target arrival time as unreachable.
    pub reachable: bool,
    /// The plan ahead: speed against distance to go.
    pub plan: Vec<ChartPoint>,
    /// The typical profile of the whole segment: speed against distance to go.
    pub typical: Vec<ChartPoint>,
    /// Battery energy used so far in the segment, J.
    pub used_energy_j: f64,
    /// Predicted battery energy from here to the stop, J.
    pub predicted_energy_j: f64,
    /// Predicted battery energy of the whole segment (used + predicted), J.
    pub segment_energy_j: f64,
    /// The typical profile's battery energy for the whole segment, J.
    pub typical_energy_j: f64,
    /// Expected saving of the segment against the typical profile, %.
    pub saving_pct: f64,
    /// The typical profile's energy up to the vehicle's position minus the energy used,
    /// J (positive: saved so far).
    pub saved_so_far_j: Option<f64>,
}

/// Builds [`DisplayFrame`]s from what a shell has: stop targets, vehicle states and
/// advice. Keeps the little state the page needs across frames (the segment's typical
/// baseline, the last distance to go, the cue's hysteresis).
#[derive(Debug)]
pub struct FrameBuilder {
    vehicle: Vehicle,
    powertrain: Powertrain,
    penalty: TransientPenalty,
    dt_s: f64,
    default_speed_limit_mps: f64,
    cue_settings: CueSettings,
    cycle: DriveCycle,
    stop: Option<StopSeen>,
    segment: Option<(StopSeen, Option<TypicalBaseline>)>,
    /// Distance to go and odometer at the last plan.
    last_go: Option<(u32, f64, f64)>,
    cue: Cue,
    seq: u64,
}

impl FrameBuilder {
    /// A builder for the advisor's vehicle, powertrain and settings (the typical
    /// baseline is built on the advisor's grid step `dt_s` with its transient penalty,
    /// so its energy is the advice's `typical_energy_j`).
    pub fn new(
        vehicle: Vehicle,
        powertrain: Powertrain,
        config: &speed_advisor::advisor::AdvisorConfig,
    ) -> Self {
        Self {
            vehicle,
            powertrain,
            penalty: config.penalty,
            dt_s: config.dt_s,
            default_speed_limit_mps: config.default_speed_limit_mps,
            cue_settings: CueSettings::default(),
            cycle: DriveCycle::ftp75(),
            stop: None,
            segment: None,
            last_go: None,
            cue: Cue::None,
            seq: 0,
        }
    }

    /// Notes a stop target the shell handed to the advisor at `received_s`.
    pub fn on_stop_target(&mut self, received_s: f64, target: &StopTarget) {
        self.stop = Some(StopSeen {
            received_s,
            target: *target,
        });
    }

    /// The typical baseline of a segment starting with `seen` (as the advisor builds it:
    /// same distance, average speed, speed limit clamp and grid).
    pub fn typical_baseline(&self, seen: &StopSeen) -> Option<TypicalBaseline> {
        let t = &seen.target;
        let x = t.distance_m;
        let arrival = arrival_of(seen)?;
        let avg = x / (arrival - seen.received_s).max(1e-3);
        let limit = if t.speed_limit_mps.is_finite() && t.speed_limit_mps > 0.0 {
            t.speed_limit_mps
        } else {
            self.default_speed_limit_mps
        };
        let avg = avg.clamp(0.1, limit);
        if !(x.is_finite() && x > 0.0 && avg.is_finite()) {
            return None;
        }
        let n = ((x / avg / self.dt_s).round() as usize).max(2);
        let typical = TypicalProfile::build(&self.cycle, x.max(1.0), avg, n).ok()?;
        let model = EnergyModel {
            penalty: self.penalty,
            ..EnergyModel::new(&self.vehicle, &self.powertrain)
        };
        let cumulative_j = model.evaluate(&typical.profile).cumulative_j();
        let points = typical
            .profile
            .cumulative_distance_m()
            .iter()
            .zip(&typical.profile.speeds_mps)
            .map(|(d, v)| [(x - d).max(0.0), *v])
            .collect();
        Some(TypicalBaseline {
            stop_id: t.stop_id,
            distance_m: x,
            points,
            cumulative_j,
        })
    }

    /// The frame for an advice computed at `now_s`, with the latest vehicle state.
    pub fn frame(
        &mut self,
        now_s: f64,
        advice: &Advice,
        state: Option<&VehicleState>,
    ) -> DisplayFrame {
        self.seq += 1;
        // A new segment: the advisor started it with the latest target of its stop id.
        let in_segment = advice.stop_id != 0
            && !matches!(
                advice.status,
                AdviceStatus::NoTarget
                    | AdviceStatus::TimeWentBackwards
                    | AdviceStatus::StopPassed
                    | AdviceStatus::Arrived
            );
        let new_segment = self
            .segment
            .as_ref()
            .is_none_or(|(s, _)| s.target.stop_id != advice.stop_id);
        if in_segment && new_segment {
            if let Some(seen) = self.stop.filter(|s| s.target.stop_id == advice.stop_id) {
                let baseline = self.typical_baseline(&seen);
                self.segment = Some((seen, baseline));
            }
        }
        let segment = self
            .segment
            .as_ref()
            .filter(|(s, _)| s.target.stop_id == advice.stop_id && advice.stop_id != 0);

        let odometer = state.map(|s| s.odometer_m);
        let distance_to_go_m = if let Some(&go) = advice.distances_to_go_m.first() {
            self.last_go = Some((advice.stop_id, go, odometer.unwrap_or(f64::NAN)));
            Some(go)
        } else {
            match (self.last_go, odometer) {
                (Some((id, go, odo0)), Some(odo)) if id == advice.stop_id && odo0.is_finite() => {
                    Some(go - (odo - odo0))
                }
                (Some((id, go, _)), _) if id == advice.stop_id => Some(go),
                _ => None,
            }
        }
        .filter(|_| in_segment)
        .filter(|d| d.is_finite());

        let current = state.map(|s| s.speed_mps).filter(|v| v.is_finite());
        self.cue = match (advice.status.has_plan(), current) {
            (true, Some(v)) => self
                .cue_settings
                .next(self.cue, advice.advised_speed_mps, v),
            _ => Cue::None,
        };

        let target_arrival_s = segment
            .and_then(|(s, _)| arrival_of(s))
            .filter(|_| in_segment);
        let plan: Vec<ChartPoint> = advice
            .distances_to_go_m
            .iter()
            .zip(&advice.speeds_mps)
            .map(|(d, v)| [*d, *v])
            .collect();
        let planned_arrival_s = (advice.speeds_mps.len() > 1)
            .then(|| advice.stamp_s + advice.dt_s * (advice.speeds_mps.len() - 1) as f64);
        let baseline = segment.and_then(|(_, b)| b.as_ref());
        let saved_so_far_j = match (baseline, distance_to_go_m) {
            (Some(b), Some(go)) => Some(b.energy_to(b.distance_m - go) - advice.used_energy_j),
            _ => None,
        };
        let (alert_level, alert) = alert_for(advice.status);
        let has_plan = advice.status.has_plan();
        DisplayFrame {
            seq: self.seq,
            time_s: now_s,
            stop_id: advice.stop_id,
            status: advice.status.as_str(),
            detail: advice.detail.clone(),
            has_plan,
            alert_level,
            alert,
            advised_speed_mps: advice.advised_speed_mps,
            current_speed_mps: current,
            cue: self.cue,
            distance_to_go_m,
            segment_distance_m: segment
                .map(|(s, _)| s.target.distance_m)
                .filter(|_| in_segment),
            target_arrival_s,
            time_to_target_s: target_arrival_s.map(|a| a - now_s),
            planned_arrival_s,
            reachable: advice.status != AdviceStatus::Unreachable,
            plan,
            typical: baseline.map_or_else(Vec::new, |b| b.points.clone()),
            used_energy_j: advice.used_energy_j,
            predicted_energy_j: advice.predicted_energy_j,
            segment_energy_j: advice.used_energy_j + advice.predicted_energy_j,
            typical_energy_j: advice.typical_energy_j,
            saving_pct: advice.saving_pct(),
            saved_so_far_j,
        }
    }
}

/// The target arrival time of a segment started by `seen`, as the advisor computes it.
fn arrival_of(seen: &StopSeen) -> Option<f64> {
    let t = &seen.target;
    let a = if t.arrival_time_s.is_finite() && t.arrival_time_s > 0.0 {
        t.arrival_time_s
    } else if t.avg_speed_mps.is_finite() && t.avg_speed_mps > 0.0 {
        seen.received_s + t.distance_m / t.avg_speed_mps
    } else {
        return None;
    };
    a.is_finite().then_some(a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use speed_advisor::advisor::{Advisor, AdvisorConfig};
    use speed_advisor::sqp::Stopwatch;
    use std::time::Duration;

    struct Zero;
    impl Stopwatch for Zero {
        fn elapsed(&self) -> Duration {
            Duration::ZERO
        }
    }

    fn model() -> (Vehicle, Powertrain) {
        let v = Vehicle::load("type1").unwrap();
        let p = Powertrain::load("type2", &v.motor).unwrap();
        (v, p)
    }

    #[test]
    fn cue_has_a_dead_band_and_hysteresis() {
        let c = CueSettings::default();
        assert_eq!(c.next(Cue::None, 10.0, 10.5), Cue::Hold);
        assert_eq!(c.next(Cue::Hold, 11.2, 10.0), Cue::SpeedUp);
        // Inside the band but above the exit threshold: stays.
        assert_eq!(c.next(Cue::SpeedUp, 10.6, 10.0), Cue::SpeedUp);
        assert_eq!(c.next(Cue::SpeedUp, 10.3, 10.0), Cue::Hold);
        assert_eq!(c.next(Cue::Hold, 8.0, 10.0), Cue::EaseOff);
        assert_eq!(c.next(Cue::EaseOff, 9.5, 10.0), Cue::EaseOff);
        assert_eq!(c.next(Cue::EaseOff, 9.8, 10.0), Cue::Hold);
        assert_eq!(c.next(Cue::Hold, f64::NAN, 10.0), Cue::None);
    }

    #[test]
    fn frames_follow_a_segment() {
        let (v, p) = model();
        let config = AdvisorConfig::default();
        let mut advisor = Advisor::new(v.clone(), p.clone(), config.clone()).unwrap();
        let mut b = FrameBuilder::new(v, p, &config);
        let state = VehicleState {
            stamp_s: 100.0,
            speed_mps: 0.0,
            accel_mps2: 0.0,
            odometer_m: 50.0,
        };
        assert!(advisor.on_vehicle_state(100.0, &state, &Zero).is_none());
        let target = StopTarget {
            stamp_s: 100.0,
            stop_id: 3,
            distance_m: 350.0,
            avg_speed_mps: 7.0,
            arrival_time_s: 0.0,
            speed_limit_mps: 20.0,
        };
        b.on_stop_target(100.0, &target);
        let a = advisor.on_stop_target(100.0, &target, &Zero).unwrap();
        let f = b.frame(100.0, &a, Some(&state));
        assert_eq!(f.status, "OPTIMAL");
        assert_eq!(f.alert_level, AlertLevel::None);
        assert!((f.distance_to_go_m.unwrap() - 350.0).abs() < 1e-6);
        assert!((f.target_arrival_s.unwrap() - 150.0).abs() < 1e-9);
        assert!((f.time_to_target_s.unwrap() - 50.0).abs() < 1e-9);
        assert!(f.reachable && !f.plan.is_empty());
        // The baseline is the advisor's: same total energy.
        let tb = b.segment.as_ref().unwrap().1.as_ref().unwrap();
        let total = *tb.cumulative_j.last().unwrap();
        assert!(
            (total - a.typical_energy_j).abs() <= 1e-6 * total,
            "{total} {}",
            a.typical_energy_j
        );
        assert!((tb.energy_to(350.0) - total).abs() < 1e-6 * total);
        assert_eq!(tb.energy_to(0.0), 0.0);
        assert!((f.typical[0][0] - 350.0).abs() < 1e-9 && f.typical.last().unwrap()[0] < 1e-6);
        assert!(f.saved_so_far_j.unwrap().abs() < 1e-9);
        assert!(f.saving_pct > 10.0);
        // Moving on, then stale: the distance to go follows the odometer.
        let s2 = VehicleState {
            stamp_s: 100.5,
            speed_mps: 2.0,
            odometer_m: 50.5,
            ..state
        };
        let a2 = advisor.on_vehicle_state(100.5, &s2, &Zero).unwrap();
        let f2 = b.frame(100.5, &a2, Some(&s2));
        assert!(f2.seq == 2 && f2.distance_to_go_m.unwrap() < 350.0);
        let stale = advisor.on_tick(103.0).unwrap();
        let f3 = b.frame(103.0, &stale, Some(&s2));
        assert_eq!(f3.status, "STALE");
        assert_eq!(f3.alert_level, AlertLevel::Danger);
        assert_eq!(f3.cue, Cue::None);
        assert!((f3.distance_to_go_m.unwrap() - f2.distance_to_go_m.unwrap()).abs() < 1e-9);
        let json = serde_json::to_string(&f3).unwrap();
        assert!(json.contains("\"status\":\"STALE\"") && json.contains("\"cue\":\"none\""));
    }

    #[test]
    fn every_abnormal_status_warns() {
        for s in [
            AdviceStatus::FallbackPrevious,
            AdviceStatus::FallbackDefault,
            AdviceStatus::Unreachable,
            AdviceStatus::Stale,
            AdviceStatus::InvalidInput,
            AdviceStatus::TimeWentBackwards,
        ] {
            let (level, text) = alert_for(s);
            assert!(
                matches!(level, AlertLevel::Warning | AlertLevel::Danger),
                "{s:?}"
            );
            assert!(!text.is_empty());
        }
    }
}
