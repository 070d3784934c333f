//! The replay engine: recorded messages in, advice out, in recorded time.
//!
//! Pure: it is handed each input message's topic, log time and CDR bytes, decodes them
//! with the node's message types, feeds the same [`Advisor`] the node runs (time = the
//! message's log time; the node's 0.1 s tick is emulated between messages), and returns
//! the advice with the output messages the node would have published then. The replay
//! and the simulator are shells around it.
//!
//! **Deterministic.** Nothing depends on the wall clock: the advisor is given
//! [`NoClock`], so a time budget never cuts a plan short and `solve_time_s` in the
//! output messages is 0. The same inputs give byte-identical outputs; the shell measures
//! solve times itself for its report.

use crate::advisor::{Advice, AdviceStatus, Advisor, AdvisorError};
use crate::bag;
use crate::map::Powertrain;
use crate::msgs::{
    EnergyPrediction, Float64, Odometry, OdometryTracker, SpeedProfile, StopTarget, VehicleState,
};
use crate::settings::NodeSettings;
use crate::sqp::NoClock;
use crate::vehicle::Vehicle;
use std::collections::BTreeMap;

/// Period of the node's status tick, s.
pub const TICK_S: f64 = 0.1;

/// What an input topic carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// `speed_advisor_msgs/msg/StopTarget`.
    StopTarget,
    /// `speed_advisor_msgs/msg/VehicleState`.
    VehicleState,
    /// `nav_msgs/msg/Odometry`.
    Odometry,
}

impl InputKind {
    /// The ROS type name.
    pub fn type_name(self) -> &'static str {
        match self {
            InputKind::StopTarget => "speed_advisor_msgs/msg/StopTarget",
            InputKind::VehicleState => "speed_advisor_msgs/msg/VehicleState",
            InputKind::Odometry => "nav_msgs/msg/Odometry",
        }
    }
}

/// An output topic of the advisor.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputTopic {
    /// Resolved topic name.
    pub name: String,
    /// ROS type.
    pub type_name: &'static str,
    /// Latched (transient local) like the node's.
    pub latched: bool,
}

/// One output message.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputMessage {
    /// Index into [`Replayer::output_topics`].
    pub topic: usize,
    /// Time it is published, ns (the log time of the input that caused it).
    pub log_time_ns: u64,
    /// CDR bytes with header.
    pub data: Vec<u8>,
}

/// A segment's figures, as the advice reported them.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentReport {
    /// Stop id.
    pub stop_id: u32,
    /// Distance of the first target, m.
    pub distance_m: f64,
    /// Target average speed of the first target, m/s.
    pub avg_speed_mps: f64,
    /// Time of the first advice, s.
    pub start_s: f64,
    /// Time of the last advice, s.
    pub end_s: f64,
    /// Battery energy of the recorded drive in the segment (by the energy model), J.
    pub driven_j: f64,
    /// The first plan's predicted energy (the open-loop optimum from the segment's
    /// start), J.
    pub first_plan_j: f64,
    /// The typical profile's energy, J.
    pub typical_j: f64,
    /// Advice with a plan.
    pub plans: u64,
    /// Of those, plans held without a solve (the vehicle was on the last solved plan).
    pub held: u64,
    /// Fallback advice (`FALLBACK_*`).
    pub fallbacks: u64,
    /// How the segment ended (`ARRIVED`, `STOP_PASSED`, … or the last status).
    pub outcome: AdviceStatus,
}

/// The engine.
#[derive(Debug)]
pub struct Replayer {
    advisor: Advisor,
    frame_id: String,
    inputs: Vec<(String, InputKind)>,
    outputs: Vec<OutputTopic>,
    odometry: OdometryTracker,
    last_tick_s: Option<f64>,
    /// Reports by segment, in order.
    segments: Vec<SegmentReport>,
    pending_target: Option<(u32, f64, f64)>,
    /// Count of advice by status.
    status_counts: BTreeMap<&'static str, u64>,
    decode_errors: BTreeMap<String, (u64, String)>,
    last_input: Option<LastInput>,
}

/// The input message the engine decoded last, in the advisor's terms (for shells that
/// show it, such as the display).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LastInput {
    /// A stop target.
    StopTarget(crate::advisor::StopTarget),
    /// A vehicle state (from `VehicleState` or `Odometry`).
    VehicleState(crate::advisor::VehicleState),
}

fn ns_to_s(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

impl Replayer {
    /// An engine with the node's settings.
    pub fn new(
        settings: &NodeSettings,
        vehicle: Vehicle,
        powertrain: Powertrain,
    ) -> Result<Self, AdvisorError> {
        let advisor = Advisor::new(vehicle, powertrain, settings.advisor.clone())?;
        let r = |t: &str| settings.resolved(t);
        let state_kind = if settings.odometry_input {
            InputKind::Odometry
        } else {
            InputKind::VehicleState
        };
        Ok(Self {
            advisor,
            frame_id: settings.frame_id.clone(),
            inputs: vec![
                (r(&settings.stop_target_topic), InputKind::StopTarget),
                (r(&settings.vehicle_state_topic), state_kind),
            ],
            outputs: vec![
                OutputTopic {
                    name: r(&settings.speed_profile_topic),
                    type_name: "speed_advisor_msgs/msg/SpeedProfile",
                    latched: true,
                },
                OutputTopic {
                    name: r(&settings.energy_topic),
                    type_name: "speed_advisor_msgs/msg/EnergyPrediction",
                    latched: true,
                },
                OutputTopic {
                    name: r(&settings.advised_speed_topic),
                    type_name: "std_msgs/msg/Float64",
                    latched: false,
                },
            ],
            odometry: OdometryTracker::default(),
            last_tick_s: None,
            segments: Vec::new(),
            pending_target: None,
            status_counts: BTreeMap::new(),
            decode_errors: BTreeMap::new(),
            last_input: None,
        })
    }

    /// The input topics (resolved names) and what they carry.
    pub fn input_topics(&self) -> &[(String, InputKind)] {
        &self.inputs
    }

    /// The output topics.
    pub fn output_topics(&self) -> &[OutputTopic] {
        &self.outputs
    }

    /// What `topic` carries, if it is an input.
    pub fn input_kind(&self, topic: &str) -> Option<InputKind> {
        self.inputs
            .iter()
            .find(|(n, _)| n == topic)
            .map(|(_, k)| *k)
    }

    /// Feeds one recorded message. Messages on other topics are ignored (`Ok(empty)`);
    /// a message that does not decode is counted (see [`Replayer::decode_errors`]) and
    /// skipped. Returns the advice it caused, with the messages to publish.
    pub fn input(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        data: &[u8],
    ) -> Vec<(Advice, Vec<OutputMessage>)> {
        let Some(kind) = self.input_kind(topic) else {
            return Vec::new();
        };
        let now = ns_to_s(log_time_ns);
        let mut advice: Vec<Advice> = self.tick_until(now);
        let fed = match kind {
            InputKind::StopTarget => bag::decode::<StopTarget>(data).map(|m| {
                let t = m.to_advisor();
                self.last_input = Some(LastInput::StopTarget(t));
                if self.advisor.stop_id() != Some(t.stop_id) {
                    self.pending_target = Some((t.stop_id, t.distance_m, t.avg_speed_mps));
                }
                self.advisor.on_stop_target(now, &t, &NoClock)
            }),
            InputKind::VehicleState => bag::decode::<VehicleState>(data).map(|m| {
                let s = m.to_advisor();
                self.last_input = Some(LastInput::VehicleState(s));
                self.advisor.on_vehicle_state(now, &s, &NoClock)
            }),
            InputKind::Odometry => bag::decode::<Odometry>(data).map(|m| {
                let s = self.odometry.to_advisor(&m);
                self.last_input = Some(LastInput::VehicleState(s));
                self.advisor.on_vehicle_state(now, &s, &NoClock)
            }),
        };
        match fed {
            Ok(a) => advice.extend(a),
            Err(e) => {
                let entry = self
                    .decode_errors
                    .entry(topic.to_string())
                    .or_insert((0, e.to_string()));
                entry.0 += 1;
            }
        }
        advice
            .into_iter()
            .map(|a| {
                self.record(&a);
                let msgs = self.messages(&a, log_time_ns);
                (a, msgs)
            })
            .collect()
    }

    /// Runs the status tick at every multiple of [`TICK_S`] up to `now` (at most 10 000
    /// ticks per gap; a longer gap ticks once at its end).
    fn tick_until(&mut self, now: f64) -> Vec<Advice> {
        let mut out = Vec::new();
        let Some(last) = self.last_tick_s else {
            self.last_tick_s = Some(now);
            return out;
        };
        if now < last || now.is_nan() {
            self.last_tick_s = Some(now);
            return out;
        }
        if now == last {
            return out;
        }
        let first = (last / TICK_S).floor() as i64 + 1;
        let lastk = (now / TICK_S).floor() as i64;
        if lastk - first > 10_000 {
            out.extend(self.advisor.on_tick(now));
        } else {
            for k in first..=lastk {
                out.extend(self.advisor.on_tick(k as f64 * TICK_S));
            }
        }
        self.last_tick_s = Some(now);
        out
    }

    /// The node's three output messages for an advice.
    pub fn messages(&self, a: &Advice, log_time_ns: u64) -> Vec<OutputMessage> {
        vec![
            OutputMessage {
                topic: 0,
                log_time_ns,
                data: bag::encode(&SpeedProfile::from_advice(a, &self.frame_id)),
            },
            OutputMessage {
                topic: 1,
                log_time_ns,
                data: bag::encode(&EnergyPrediction::from_advice(a, &self.frame_id)),
            },
            OutputMessage {
                topic: 2,
                log_time_ns,
                data: bag::encode(&Float64 {
                    data: a.advised_speed_mps,
                }),
            },
        ]
    }

    fn record(&mut self, a: &Advice) {
        *self.status_counts.entry(a.status.as_str()).or_insert(0) += 1;
        if a.stop_id == 0 {
            return;
        }
        let new = self.segments.last().is_none_or(|s| {
            s.stop_id != a.stop_id
                || matches!(
                    s.outcome,
                    AdviceStatus::Arrived
                        | AdviceStatus::StopPassed
                        | AdviceStatus::TimeWentBackwards
                )
        });
        if new {
            let (distance_m, avg_speed_mps) = match self.pending_target {
                Some((id, d, v)) if id == a.stop_id => (d, v),
                _ => (f64::NAN, f64::NAN),
            };
            self.segments.push(SegmentReport {
                stop_id: a.stop_id,
                distance_m,
                avg_speed_mps,
                start_s: a.stamp_s,
                end_s: a.stamp_s,
                driven_j: 0.0,
                first_plan_j: f64::NAN,
                typical_j: a.typical_energy_j,
                plans: 0,
                held: 0,
                fallbacks: 0,
                outcome: a.status,
            });
        }
        let Some(s) = self.segments.last_mut() else {
            return;
        };
        s.end_s = a.stamp_s;
        s.driven_j = a.used_energy_j;
        s.outcome = a.status;
        if a.status.has_plan() {
            s.plans += 1;
            s.held += u64::from(a.held);
            if s.first_plan_j.is_nan() {
                s.first_plan_j = a.used_energy_j + a.predicted_energy_j;
            }
        }
        if matches!(
            a.status,
            AdviceStatus::FallbackPrevious | AdviceStatus::FallbackDefault
        ) {
            s.fallbacks += 1;
        }
    }

    /// The input decoded by the last [`Replayer::input`] call that decoded one.
    pub fn last_input(&self) -> Option<LastInput> {
        self.last_input
    }

    /// Per-segment reports so far.
    pub fn segments(&self) -> &[SegmentReport] {
        &self.segments
    }

    /// Advice counts by status.
    pub fn status_counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.status_counts
    }

    /// Input messages that did not decode, by topic: (count, first error).
    pub fn decode_errors(&self) -> &BTreeMap<String, (u64, String)> {
        &self.decode_errors
    }
}
