//! Closed-loop simulation: a longitudinal vehicle and a driver who follows the advice
//! imperfectly drive a route of stops while the advisor re-plans from the simulated
//! state.
//!
//! Pure and seedable: [`Simulator::next_event`] advances the world to the next message
//! it would publish (a `StopTarget` at each leg's start and then every
//! `target_period_s`, a `VehicleState` every `state_period_s`); the caller passes them to
//! the advisor (through [`crate::replay::Replayer`], as a recording would be replayed)
//! and hands every advice back with [`Simulator::on_advice`].
//!
//! # Vehicle
//! `v ← max(0, v + a·Δt)`, `s ← s + ½(v_old + v)·Δt` with `a` clamped to
//! `[−d_max, a_max]`; the battery energy of the driven trace is evaluated by the one
//! energy model ([`crate::energy::EnergyModel::evaluate`]).
//!
//! # Driver
//! The driver follows the plan shown `reaction_s` earlier: its acceleration (the
//! display's speed-up / hold / ease-off cue) plus a gentle correction towards its speed,
//! `a = a_plan(t) + k·(v_plan(t) − v) + n(t)` (at rest, `a_plan` no lower than 0 while
//! `v_plan > 0`: a stopped vehicle cannot brake further), with the plan of the advice
//! received at or before `t − τ` (a driver who simply chases the advised speed with a stiff gain brakes
//! and accelerates in a sawtooth around it, which on maps that reward gliding costs tens
//! of percent), where `n` is an Ornstein–Uhlenbeck
//! process (standard deviation `noise_mps2`, correlation time `noise_tau_s`) drawn from
//! a ChaCha8 generator seeded by `seed`. Like a real driver, they also brake for the
//! stop line when the advice would carry them past it: when stopping within the
//! remaining distance needs more than `line_braking_fraction·d_max`, they brake with
//! `v²/(2·d_remaining)`. At the stop they wait the leg's dwell time.

use crate::advisor::Advice;
use crate::cycle::DriveCycle;
use crate::energy::{EnergyModel, TransientPenalty};
use crate::map::Powertrain;
use crate::msgs::{Header, StopTarget, Time, VehicleState};
use crate::profile::SpeedProfile;
use crate::vehicle::Vehicle;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

/// A route file or route parameter that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A malformed row of a route CSV.
    #[error("route {source_name} line {line}: {message}")]
    Route {
        /// File name.
        source_name: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The route has no legs.
    #[error("route {0} has no legs")]
    Empty(String),
    /// A setting out of range.
    #[error("simulation setting `{field}` = {value} is invalid: {reason}")]
    InvalidSetting {
        /// The setting.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
}

/// One stop-to-stop leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    /// Distance to the stop, m.
    pub distance_m: f64,
    /// Target average speed, m/s.
    pub avg_speed_mps: f64,
    /// Time at rest at the stop before the next leg, s.
    pub dwell_s: f64,
}

/// A route of legs.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// Name for reports.
    pub name: String,
    /// Legs in order.
    pub legs: Vec<Leg>,
}

impl Route {
    /// The stop-to-stop segments of a drive cycle as legs (distance, mean speed, and the
    /// cycle's standstill after each segment as the dwell, at least 2 s). Segments
    /// shorter than 5 m are skipped.
    pub fn from_cycle(cycle: &DriveCycle) -> Result<Route, SimError> {
        let segs = cycle.segments();
        let mut legs = Vec::new();
        for (i, s) in segs.iter().enumerate() {
            if s.distance_m < 5.0 || s.duration_s <= 0.0 {
                continue;
            }
            let dwell = segs.get(i + 1).map_or(5.0, |n| {
                (n.start_index as f64 - s.end_index() as f64) * cycle.dt_s
            });
            legs.push(Leg {
                distance_m: s.distance_m,
                avg_speed_mps: s.mean_speed_mps(),
                dwell_s: dwell.max(2.0),
            });
        }
        if legs.is_empty() {
            return Err(SimError::Empty(cycle.name.clone()));
        }
        Ok(Route {
            name: cycle.name.clone(),
            legs,
        })
    }

    /// A route from CSV rows `distance_m,avg_speed_mps[,dwell_s]` (a header line and
    /// `#` comments are allowed; the dwell defaults to 5 s).
    pub fn from_csv_str(text: &str, source_name: &str) -> Result<Route, SimError> {
        let mut legs = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let err = |message: String| SimError::Route {
                source_name: source_name.into(),
                line: i + 1,
                message,
            };
            let cols: Vec<&str> = line.split(',').map(str::trim).collect();
            if legs.is_empty() && cols.first().is_some_and(|c| c.parse::<f64>().is_err()) {
                continue; // header
            }
            if !(2..=3).contains(&cols.len()) {
                return Err(err(format!(
                    "expected distance_m,avg_speed_mps[,dwell_s], got {} columns",
                    cols.len()
                )));
            }
            let num = |k: usize, name: &str| -> Result<f64, SimError> {
                let v: f64 = cols[k]
                    .parse()
                    .map_err(|_| err(format!("{name} `{}` is not a number", cols[k])))?;
                if !v.is_finite() || v <= 0.0 {
                    return Err(err(format!("{name} = {v} must be finite and > 0")));
                }
                Ok(v)
            };
            legs.push(Leg {
                distance_m: num(0, "distance_m")?,
                avg_speed_mps: num(1, "avg_speed_mps")?,
                dwell_s: if cols.len() == 3 {
                    num(2, "dwell_s")?
                } else {
                    5.0
                },
            });
        }
        if legs.is_empty() {
            return Err(SimError::Empty(source_name.into()));
        }
        Ok(Route {
            name: source_name.into(),
            legs,
        })
    }

    /// Total distance, m.
    pub fn distance_m(&self) -> f64 {
        self.legs.iter().map(|l| l.distance_m).sum()
    }

    /// Planned driving time (without dwells), s.
    pub fn driving_time_s(&self) -> f64 {
        self.legs
            .iter()
            .map(|l| l.distance_m / l.avg_speed_mps)
            .sum()
    }
}

/// How the simulated driver follows the advice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriverModel {
    /// Reaction lag τ, s.
    pub reaction_s: f64,
    /// Tracking gain k, 1/s.
    pub gain_per_s: f64,
    /// Standard deviation of the acceleration noise, m/s².
    pub noise_mps2: f64,
    /// Correlation time of the noise, s.
    pub noise_tau_s: f64,
    /// The driver brakes for the stop line when stopping needs more than this fraction
    /// of `d_max`.
    pub line_braking_fraction: f64,
}

impl Default for DriverModel {
    fn default() -> Self {
        Self {
            reaction_s: 0.7,
            gain_per_s: 0.5,
            noise_mps2: 0.05,
            noise_tau_s: 2.0,
            line_braking_fraction: 0.6,
        }
    }
}

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Period of `VehicleState`, s.
    pub state_period_s: f64,
    /// Period of the repeated `StopTarget` (remaining distance), s.
    pub target_period_s: f64,
    /// The driver.
    pub driver: DriverModel,
    /// Seed of the driver's noise.
    pub seed: u64,
    /// A leg that lasts longer than this multiple of its planned time (+ 30 s) is
    /// abandoned.
    pub timeout_factor: f64,
    /// At rest within this distance of the stop counts as arrived, m.
    pub arrival_tolerance_m: f64,
    /// Transient penalty of the energy evaluation (the advisor's).
    pub penalty: TransientPenalty,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            state_period_s: 0.1,
            target_period_s: 1.0,
            driver: DriverModel::default(),
            seed: 1,
            timeout_factor: 3.0,
            arrival_tolerance_m: 2.0,
            penalty: TransientPenalty::default(),
        }
    }
}

/// A message the simulated vehicle and ADAS publish.
#[derive(Debug, Clone, PartialEq)]
pub enum SimEvent {
    /// The upcoming stop.
    StopTarget(StopTarget),
    /// The vehicle's state.
    VehicleState(VehicleState),
}

/// How a leg ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegOutcome {
    /// At rest within the arrival tolerance.
    Arrived,
    /// Stopped beyond the stop.
    Overshot,
    /// Took longer than the timeout.
    TimedOut,
}

/// The result of one leg.
#[derive(Debug, Clone, PartialEq)]
pub struct LegResult {
    /// Stop id (1-based leg number).
    pub stop_id: u32,
    /// The leg.
    pub leg: Leg,
    /// Time from the target to rest at the stop, s.
    pub duration_s: f64,
    /// Distance driven, m.
    pub driven_m: f64,
    /// Battery energy of the driven trace, J.
    pub energy_j: f64,
    /// How it ended.
    pub outcome: LegOutcome,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Driving,
    Dwelling { until_k: u64 },
    Done,
}

/// The simulator.
#[derive(Debug)]
pub struct Simulator {
    vehicle: Vehicle,
    powertrain: Powertrain,
    route: Route,
    config: SimConfig,
    rng: ChaCha8Rng,
    /// Step counter: time = k · state_period.
    k: u64,
    v: f64,
    a: f64,
    odometer: f64,
    noise: f64,
    leg: usize,
    leg_start_k: u64,
    leg_start_odometer: f64,
    next_target_k: u64,
    trace: Vec<f64>,
    /// Plans received: (stamp, step, speeds from the stamp on).
    shown: VecDeque<(f64, f64, Vec<f64>)>,
    phase: Phase,
    /// The leg's first StopTarget went out.
    leg_announced: bool,
    pending: VecDeque<SimEvent>,
    results: Vec<LegResult>,
}

fn stamp(t: f64) -> Header {
    Header {
        stamp: Time::from_secs_f64(t),
        frame_id: "base_link".into(),
    }
}

impl Simulator {
    /// A simulator at rest at the start of the route's first leg, at time 0.
    pub fn new(
        vehicle: Vehicle,
        powertrain: Powertrain,
        route: Route,
        config: SimConfig,
    ) -> Result<Self, SimError> {
        let check = |field: &'static str, value: f64, ok: bool, reason: &'static str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(SimError::InvalidSetting {
                    field,
                    value,
                    reason,
                })
            }
        };
        let c = &config;
        check(
            "state_period_s",
            c.state_period_s,
            c.state_period_s >= 0.001 && c.state_period_s <= 1.0,
            "must be within [0.001, 1] s",
        )?;
        check(
            "target_period_s",
            c.target_period_s,
            c.target_period_s > 0.0,
            "must be > 0 s",
        )?;
        check(
            "reaction_s",
            c.driver.reaction_s,
            (0.0..=5.0).contains(&c.driver.reaction_s),
            "must be within [0, 5] s",
        )?;
        check(
            "gain_per_s",
            c.driver.gain_per_s,
            c.driver.gain_per_s > 0.0,
            "must be > 0",
        )?;
        check(
            "noise_mps2",
            c.driver.noise_mps2,
            c.driver.noise_mps2 >= 0.0,
            "must be >= 0",
        )?;
        check(
            "noise_tau_s",
            c.driver.noise_tau_s,
            c.driver.noise_tau_s > 0.0,
            "must be > 0",
        )?;
        check(
            "timeout_factor",
            c.timeout_factor,
            c.timeout_factor >= 1.0,
            "must be >= 1",
        )?;
        if route.legs.is_empty() {
            return Err(SimError::Empty(route.name.clone()));
        }
        let mut sim = Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            vehicle,
            powertrain,
            route,
            config,
            k: 0,
            v: 0.0,
            a: 0.0,
            odometer: 0.0,
            noise: 0.0,
            leg: 0,
            leg_start_k: 0,
            leg_start_odometer: 0.0,
            next_target_k: 0,
            trace: Vec::new(),
            shown: VecDeque::new(),
            phase: Phase::Driving,
            leg_announced: false,
            pending: VecDeque::new(),
            results: Vec::new(),
        };
        sim.start_leg(0);
        Ok(sim)
    }

    fn t(&self) -> f64 {
        self.k as f64 * self.config.state_period_s
    }

    fn start_leg(&mut self, leg: usize) {
        self.leg = leg;
        self.leg_start_k = self.k;
        self.leg_start_odometer = self.odometer;
        self.next_target_k = self.k;
        self.trace = vec![self.v];
        self.shown.clear();
        self.phase = Phase::Driving;
        self.leg_announced = false;
    }

    fn remaining_m(&self) -> f64 {
        self.route.legs[self.leg].distance_m - (self.odometer - self.leg_start_odometer)
    }

    fn energy_j(&self) -> f64 {
        let model = EnergyModel {
            penalty: self.config.penalty,
            ..EnergyModel::new(&self.vehicle, &self.powertrain)
        };
        if self.trace.len() < 2 {
            return 0.0;
        }
        model
            .evaluate(&SpeedProfile::new(
                self.config.state_period_s,
                self.trace.clone(),
            ))
            .total_j
    }

    fn end_leg(&mut self, outcome: LegOutcome) {
        let leg = self.route.legs[self.leg];
        self.results.push(LegResult {
            stop_id: self.leg as u32 + 1,
            leg,
            duration_s: (self.k - self.leg_start_k) as f64 * self.config.state_period_s,
            driven_m: self.odometer - self.leg_start_odometer,
            energy_j: self.energy_j(),
            outcome,
        });
        let dwell_steps = (leg.dwell_s / self.config.state_period_s).round().max(1.0) as u64;
        self.phase = if self.leg + 1 < self.route.legs.len() {
            Phase::Dwelling {
                until_k: self.k + dwell_steps,
            }
        } else {
            Phase::Done
        };
    }

    /// The speed and acceleration of the plan the driver saw `reaction_s` ago, at the
    /// current time (rest before any plan; after the plan's end, rest).
    fn seen_plan(&self) -> (f64, f64) {
        let t = self.t();
        let t_seen = t - self.config.driver.reaction_s;
        let Some((stamp, dt, v)) = self
            .shown
            .iter()
            .rev()
            .find(|(s, _, _)| *s <= t_seen + 1e-9)
        else {
            return (0.0, 0.0);
        };
        let x = ((t - stamp) / dt).max(0.0);
        let i = x.floor() as usize;
        if i + 1 >= v.len() {
            return (0.0, 0.0);
        }
        let f = x - i as f64;
        let slope = (v[i + 1] - v[i]) / dt;
        (v[i] + f * (v[i + 1] - v[i]), slope)
    }

    /// Hands an advice to the driver: a plan replaces the one shown; an advice without a
    /// plan leaves the last plan on the display.
    pub fn on_advice(&mut self, a: &Advice) {
        if self.phase != Phase::Driving || !a.status.has_plan() || a.speeds_mps.len() < 2 {
            return;
        }
        if a.dt_s.is_nan() || a.dt_s <= 0.0 || a.speeds_mps.iter().any(|v| !v.is_finite()) {
            return;
        }
        self.shown
            .push_back((a.stamp_s, a.dt_s, a.speeds_mps.clone()));
        // Only plans newer than the reaction lag matter (plus the one in effect).
        let horizon = self.t() - self.config.driver.reaction_s - 1.0;
        while self.shown.len() > 2 && self.shown[1].0 < horizon {
            self.shown.pop_front();
        }
    }

    fn physics_step(&mut self) {
        let dt = self.config.state_period_s;
        let d = self.config.driver;
        // Ornstein–Uhlenbeck noise, exact discretization.
        let phi = (-dt / d.noise_tau_s).exp();
        let z: f64 = self.rng.sample(rand_distr::StandardNormal);
        self.noise = phi * self.noise + d.noise_mps2 * (1.0 - phi * phi).sqrt() * z;
        let (v_ref, a_ref) = self.seen_plan();
        // At rest, the plan's deceleration cannot slow the vehicle further and says
        // nothing about moving off: a driver stopped short of the line, behind a plan
        // still above their speed, moves off on the speed error alone. (Otherwise a late
        // vehicle stopped 2 m short, advised plans to the line shorter than twice the
        // reaction lag, only ever saw their braking half and never moved again.)
        let a_ref = if self.v == 0.0 && v_ref > 0.0 {
            a_ref.max(0.0)
        } else {
            a_ref
        };
        let mut a = a_ref + d.gain_per_s * (v_ref - self.v) + self.noise;
        let rem = self.remaining_m();
        let d_max = self.vehicle.max_decel_mps2;
        if self.v > 0.0 {
            let need = self.v * self.v / (2.0 * rem.max(0.05));
            if need > d.line_braking_fraction * d_max || rem <= 0.0 {
                a = a.min(-need);
            }
        }
        let a = a.clamp(-d_max, self.vehicle.max_accel_mps2);
        let v_old = self.v;
        self.v = (self.v + a * dt).max(0.0);
        // At the line and nearly stopped: the driver stops.
        if self.remaining_m() < 0.3 && self.v < 0.3 {
            self.v = 0.0;
        }
        self.a = (self.v - v_old) / dt;
        self.odometer += 0.5 * (v_old + self.v) * dt;
        self.k += 1;
        self.trace.push(self.v);
    }

    /// Advances the world to the next message and returns it with its time, s; `None`
    /// when the route is done.
    pub fn next_event(&mut self) -> Option<(f64, SimEvent)> {
        loop {
            if let Some(e) = self.pending.pop_front() {
                let t = match &e {
                    SimEvent::StopTarget(m) => m.header.stamp.as_secs_f64(),
                    SimEvent::VehicleState(m) => m.header.stamp.as_secs_f64(),
                };
                return Some((t, e));
            }
            match self.phase {
                Phase::Done => return None,
                Phase::Dwelling { until_k } => {
                    if self.k >= until_k {
                        self.start_leg(self.leg + 1);
                        continue;
                    }
                    self.k += 1;
                }
                Phase::Driving => {
                    if self.leg_announced {
                        self.physics_step();
                    }
                    let leg = self.route.legs[self.leg];
                    let rem = self.remaining_m();
                    let elapsed = (self.k - self.leg_start_k) as f64 * self.config.state_period_s;
                    let limit =
                        self.config.timeout_factor * leg.distance_m / leg.avg_speed_mps + 30.0;
                    if !self.leg_announced || self.k >= self.next_target_k && self.v > 0.0 {
                        self.leg_announced = true;
                        self.pending.push_back(SimEvent::StopTarget(StopTarget {
                            header: stamp(self.t()),
                            stop_id: self.leg as u32 + 1,
                            distance_m: rem.max(0.0),
                            avg_speed_mps: leg.avg_speed_mps,
                            arrival_time: Time::default(),
                            speed_limit_mps: 0.0,
                        }));
                        self.next_target_k = self.k
                            + (self.config.target_period_s / self.config.state_period_s)
                                .round()
                                .max(1.0) as u64;
                    }
                    let at_rest = self.v == 0.0 && self.k > self.leg_start_k;
                    if at_rest && rem.abs() <= self.config.arrival_tolerance_m {
                        self.end_leg(LegOutcome::Arrived);
                    } else if at_rest && rem < -self.config.arrival_tolerance_m {
                        self.end_leg(LegOutcome::Overshot);
                    } else if elapsed > limit {
                        self.v = 0.0;
                        self.end_leg(LegOutcome::TimedOut);
                    }
                }
            }
            self.pending.push_back(SimEvent::VehicleState(VehicleState {
                header: stamp(self.t()),
                speed_mps: self.v,
                accel_mps2: self.a,
                odometer_m: self.odometer,
            }));
        }
    }

    /// Results of the legs finished so far.
    pub fn results(&self) -> &[LegResult] {
        &self.results
    }

    /// The route.
    pub fn route(&self) -> &Route {
        &self.route
    }

    /// Simulated time now, s.
    pub fn time_s(&self) -> f64 {
        self.t()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stopped 2.5 m short of the line (beyond the arrival tolerance), behind a plan to
    /// the line whose lagged view is already in its braking half: the driver moves off
    /// on the speed error (the FTP-75 leg 17 of vehicle 2 / map type 2 timed out at
    /// rest before a stopped vehicle ignored a plan's deceleration).
    #[test]
    fn a_driver_stopped_short_moves_off_behind_a_braking_plan() {
        let car = Vehicle::load("type2").unwrap();
        let pt = Powertrain::load("type2", &car.motor).unwrap();
        let route = Route::from_csv_str("201.3,6.71\n", "r.csv").unwrap();
        let mut config = SimConfig::default();
        config.driver.noise_mps2 = 0.0;
        let mut sim = Simulator::new(car, pt, route, config).unwrap();
        sim.leg_announced = true;
        sim.k = 100;
        sim.odometer = 201.3 - 2.5;
        let t = sim.t();
        // The advisor's plan from rest to the line, shown 0.7 s ago: its speed now is
        // 2.1 m/s, its slope −2.2 m/s².
        sim.shown
            .push_back((t - 0.7, 0.527, vec![0.0, 2.48, 1.32, 0.0]));
        let (v_ref, a_ref) = sim.seen_plan();
        assert!(v_ref > 1.0 && a_ref < -1.0, "{v_ref} {a_ref}");
        sim.physics_step();
        assert!(sim.v > 0.05, "still at rest: {}", sim.v);
        // Moving, the plan's deceleration counts again.
        let v = sim.v;
        sim.physics_step();
        assert!(sim.v < v, "{} after {v}", sim.v);
    }

    #[test]
    fn routes_from_cycles_and_csv() {
        let r = Route::from_cycle(&DriveCycle::ftp75()).unwrap();
        assert!(r.legs.len() > 10, "{}", r.legs.len());
        assert!(r
            .legs
            .iter()
            .all(|l| l.distance_m >= 5.0 && l.avg_speed_mps > 0.0 && l.dwell_s >= 2.0));
        let csv = "distance_m,avg_speed_mps,dwell_s\n350,7,10\n# a comment\n200, 5\n";
        let r = Route::from_csv_str(csv, "r.csv").unwrap();
        assert_eq!(r.legs.len(), 2);
        assert_eq!(r.legs[1].dwell_s, 5.0);
        let e = Route::from_csv_str("350,7\n200,-5\n", "bad.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("avg_speed_mps"), "{e}");
        let e = Route::from_csv_str("350,x\n", "bad.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`x`"), "{e}");
        assert!(Route::from_csv_str("", "e.csv").is_err());
    }
}
