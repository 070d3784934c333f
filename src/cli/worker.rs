//! The node's planning worker: a thread that owns the [`Advisor`], fed through a
//! coalescing mailbox, so that a re-plan (tens to hundreds of milliseconds at N ≈ 400)
//! never blocks the node's DDS loop.
//!
//! The async side posts every input with the time it was received (computed there, on
//! receipt) and never waits for the worker. The mailbox keeps the inputs in the order
//! they were received, with two kinds of coalescing:
//! - a vehicle state still pending when the next one arrives is *superseded* (counted):
//!   between two stop targets only the latest state reaches the advisor. A stop target
//!   closes the run of states before it, so the advisor still sees the state that was
//!   latest when the target arrived (a new segment takes its odometer as the reference
//!   of the target's distance) and stamps never go backwards by reordering;
//! - ticks coalesce to the latest one.
//!
//! Stop targets are never coalesced: at most [`STOP_TARGET_BOUND`] wait (beyond, the
//! oldest is dropped and the caller warns). Each round the worker takes everything
//! pending, feeds it to the advisor in order, then the tick, and sends every advice back.

use speed_advisor::advisor::{Advice, Advisor, StopTarget, VehicleState};
use speed_advisor::sqp::Stopwatch;
use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;

/// Most stop targets waiting for the worker.
pub const STOP_TARGET_BOUND: usize = 64;

/// One input, with the time it was received at, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// A stop target.
    Stop(f64, StopTarget),
    /// A vehicle state.
    State(f64, VehicleState),
}

/// What the worker takes in one round.
#[derive(Debug, Default, PartialEq)]
pub struct Batch {
    /// Stop targets and states in the order received.
    pub inputs: Vec<Input>,
    /// The latest tick's time, s.
    pub tick_s: Option<f64>,
}

/// Counters of the mailbox since the start.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MailboxStats {
    /// Vehicle states replaced by a newer one before the worker took them.
    pub superseded_states: u64,
    /// Stop targets dropped because [`STOP_TARGET_BOUND`] were waiting.
    pub dropped_stop_targets: u64,
}

#[derive(Debug, Default)]
struct Pending {
    inputs: VecDeque<Input>,
    stops: usize,
    tick_s: Option<f64>,
    closed: bool,
    stats: MailboxStats,
}

impl Pending {
    fn is_empty(&self) -> bool {
        self.inputs.is_empty() && self.tick_s.is_none()
    }
}

/// The mailbox between the node's async side (posting) and the worker (taking).
#[derive(Debug, Clone, Default)]
pub struct Mailbox(Arc<(Mutex<Pending>, Condvar)>);

impl Mailbox {
    fn pending(&self) -> MutexGuard<'_, Pending> {
        // The lock is never held across a call that can panic; a poisoned one still
        // holds consistent data.
        self.0 .0.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn post(&self, f: impl FnOnce(&mut Pending)) {
        f(&mut self.pending());
        self.0 .1.notify_one();
    }

    /// Queues a stop target received at `now_s`. Returns the stop target dropped to make
    /// room, if [`STOP_TARGET_BOUND`] were waiting.
    pub fn post_stop(&self, now_s: f64, target: StopTarget) -> Option<StopTarget> {
        let mut dropped = None;
        self.post(|p| {
            if p.stops >= STOP_TARGET_BOUND {
                if let Some(i) = p.inputs.iter().position(|x| matches!(x, Input::Stop(..))) {
                    if let Some(Input::Stop(_, old)) = p.inputs.remove(i) {
                        dropped = Some(old);
                    }
                    p.stops -= 1;
                    p.stats.dropped_stop_targets += 1;
                }
            }
            p.inputs.push_back(Input::Stop(now_s, target));
            p.stops += 1;
        });
        dropped
    }

    /// Posts a vehicle state received at `now_s`; it supersedes a pending state that no
    /// stop target has followed yet.
    pub fn post_state(&self, now_s: f64, state: VehicleState) {
        self.post(|p| match p.inputs.back_mut() {
            Some(last @ Input::State(..)) => {
                *last = Input::State(now_s, state);
                p.stats.superseded_states += 1;
            }
            _ => p.inputs.push_back(Input::State(now_s, state)),
        });
    }

    /// Posts a tick at `now_s` (replacing a pending one).
    pub fn post_tick(&self, now_s: f64) {
        self.post(|p| p.tick_s = Some(now_s));
    }

    /// The counters so far.
    pub fn stats(&self) -> MailboxStats {
        self.pending().stats
    }

    /// Closes the mailbox: the worker stops after its current advisor call.
    pub fn close(&self) {
        self.pending().closed = true;
        self.0 .1.notify_all();
    }

    fn is_closed(&self) -> bool {
        self.pending().closed
    }

    /// Waits for input and takes all of it; `None` once closed.
    pub fn take(&self) -> Option<Batch> {
        let mut p = self.pending();
        while p.is_empty() && !p.closed {
            p = self.0 .1.wait(p).unwrap_or_else(|e| e.into_inner());
        }
        if p.closed {
            return None;
        }
        p.stops = 0;
        Some(Batch {
            inputs: std::mem::take(&mut p.inputs).into(),
            tick_s: p.tick_s.take(),
        })
    }
}

/// The running worker.
#[derive(Debug)]
pub struct Worker {
    mailbox: Mailbox,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts a thread that feeds what is posted to `advisor`, timing plans with `clock`,
    /// and sends every advice to `advice`. It stops when the mailbox is closed or
    /// `advice`'s receiver is dropped.
    pub fn spawn(
        mut advisor: Advisor,
        clock: impl Stopwatch + Send + 'static,
        advice: tokio::sync::mpsc::Sender<Advice>,
    ) -> std::io::Result<Self> {
        let mailbox = Mailbox::default();
        let inbox = mailbox.clone();
        let thread = std::thread::Builder::new()
            .name("advisor".into())
            .spawn(move || {
                while let Some(batch) = inbox.take() {
                    for input in batch.inputs {
                        if inbox.is_closed() {
                            return;
                        }
                        let a = match input {
                            Input::Stop(t, target) => advisor.on_stop_target(t, &target, &clock),
                            Input::State(t, state) => advisor.on_vehicle_state(t, &state, &clock),
                        };
                        if let Some(a) = a {
                            if advice.blocking_send(a).is_err() {
                                return;
                            }
                        }
                    }
                    if let Some(a) = batch.tick_s.and_then(|t| advisor.on_tick(t)) {
                        if advice.blocking_send(a).is_err() {
                            return;
                        }
                    }
                }
            })?;
        Ok(Self {
            mailbox,
            thread: Some(thread),
        })
    }

    /// Where to post inputs.
    pub fn mailbox(&self) -> &Mailbox {
        &self.mailbox
    }

    /// Closes the mailbox and waits for the thread: at most the advisor call in progress.
    /// An error if the thread panicked.
    pub fn stop(mut self) -> anyhow::Result<()> {
        self.mailbox.close();
        match self.thread.take().map(JoinHandle::join) {
            Some(Err(_)) => Err(anyhow::anyhow!("the advisor thread panicked")),
            _ => Ok(()),
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Dropped without `stop` (an error path): let the thread end on its own.
        self.mailbox.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use speed_advisor::advisor::{AdviceStatus, AdvisorConfig};
    use speed_advisor::map::Powertrain;
    use speed_advisor::sqp::NoClock;
    use speed_advisor::Vehicle;
    use std::time::Duration;

    fn stop(t: f64, id: u32) -> StopTarget {
        StopTarget {
            stamp_s: t,
            stop_id: id,
            distance_m: 200.0,
            avg_speed_mps: 7.0,
            arrival_time_s: 0.0,
            speed_limit_mps: 20.0,
        }
    }

    fn state(t: f64, odo: f64) -> VehicleState {
        VehicleState {
            stamp_s: t,
            speed_mps: 5.0,
            accel_mps2: 0.0,
            odometer_m: odo,
        }
    }

    #[test]
    fn states_coalesce_between_stop_targets_in_order() {
        let m = Mailbox::default();
        m.post_state(1.0, state(1.0, 1.0));
        m.post_state(1.1, state(1.1, 2.0));
        m.post_stop(1.15, stop(1.15, 7));
        m.post_state(1.2, state(1.2, 3.0));
        m.post_tick(1.2);
        m.post_state(1.3, state(1.3, 4.0));
        m.post_tick(1.3);
        let b = m.take().unwrap();
        assert_eq!(
            b.inputs,
            vec![
                Input::State(1.1, state(1.1, 2.0)),
                Input::Stop(1.15, stop(1.15, 7)),
                Input::State(1.3, state(1.3, 4.0)),
            ]
        );
        assert_eq!(b.tick_s, Some(1.3));
        assert_eq!(m.stats().superseded_states, 2);
        // Taken: the next state starts a new run.
        m.post_state(1.4, state(1.4, 5.0));
        assert_eq!(
            m.take().unwrap().inputs,
            vec![Input::State(1.4, state(1.4, 5.0))]
        );
        assert_eq!(m.stats().superseded_states, 2);
    }

    #[test]
    fn stop_targets_are_bounded_oldest_dropped() {
        let m = Mailbox::default();
        for k in 0..STOP_TARGET_BOUND {
            m.post_state(k as f64, state(k as f64, 0.0));
            assert_eq!(m.post_stop(k as f64, stop(k as f64, k as u32)), None);
        }
        let dropped = m.post_stop(100.0, stop(100.0, 100));
        assert_eq!(dropped.map(|s| s.stop_id), Some(0));
        assert_eq!(m.stats().dropped_stop_targets, 1);
        let b = m.take().unwrap();
        let ids: Vec<u32> = b
            .inputs
            .iter()
            .filter_map(|x| match x {
                Input::Stop(_, s) => Some(s.stop_id),
                Input::State(..) => None,
            })
            .collect();
        assert_eq!(ids.len(), STOP_TARGET_BOUND);
        assert_eq!((ids[0], *ids.last().unwrap()), (1, 100));
        // Every state is kept: none was followed by another state.
        assert_eq!(b.inputs.len(), 2 * STOP_TARGET_BOUND);
        // The count restarts once taken.
        assert_eq!(m.post_stop(101.0, stop(101.0, 101)), None);
    }

    #[test]
    fn close_wakes_a_waiting_taker() {
        let m = Mailbox::default();
        let taker = {
            let m = m.clone();
            std::thread::spawn(move || m.take())
        };
        std::thread::sleep(Duration::from_millis(20));
        m.close();
        assert_eq!(taker.join().unwrap(), None);
        m.post_state(1.0, state(1.0, 0.0));
        assert_eq!(m.take(), None);
    }

    fn advisor() -> Advisor {
        let vehicle = Vehicle::load("type1").unwrap();
        let powertrain = Powertrain::load("type2", &vehicle.motor).unwrap();
        Advisor::new(vehicle, powertrain, AdvisorConfig::default()).unwrap()
    }

    fn recv(rx: &mut tokio::sync::mpsc::Receiver<Advice>) -> Advice {
        let end = std::time::Instant::now() + Duration::from_secs(60);
        loop {
            match rx.try_recv() {
                Ok(a) => return a,
                Err(tokio::sync::mpsc::error::TryRecvError::Empty) => {
                    assert!(std::time::Instant::now() < end, "no advice");
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(e) => panic!("{e}"),
            }
        }
    }

    #[test]
    fn the_worker_plans_the_latest_state_and_stops_on_close() {
        let (tx, mut rx) = tokio::sync::mpsc::channel(16);
        let w = Worker::spawn(advisor(), NoClock, tx).unwrap();
        w.mailbox().post_state(0.0, state(0.0, 0.0));
        w.mailbox().post_stop(0.0, stop(0.0, 1));
        let first = recv(&mut rx);
        assert_eq!((first.stop_id, first.status), (1, AdviceStatus::Optimal));
        // A burst: whatever the worker has not taken yet is superseded; a state a re-plan
        // period after every earlier one is planned, from its own odometer.
        for k in 1..=500 {
            let t = 0.5 + 1e-3 * k as f64;
            w.mailbox().post_state(t, state(t, 2.0 + 1e-3 * k as f64));
        }
        w.mailbox().post_state(2.0, state(2.0, 10.0));
        let mut last = recv(&mut rx);
        while last.stamp_s != 2.0 {
            last = recv(&mut rx);
        }
        assert!(last.status.has_plan(), "{:?}", last.status);
        assert!((last.distances_to_go_m[0] - 190.0).abs() < 1e-6);
        // Bad input reaches the advisor and comes back as a status.
        w.mailbox().post_state(1.6, state(f64::NAN, 0.0));
        assert_eq!(recv(&mut rx).status, AdviceStatus::InvalidInput);
        w.stop().unwrap();
        assert!(rx.blocking_recv().is_none());
    }
}
