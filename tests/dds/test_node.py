"""The node against a real DDS peer: Eclipse Cyclone DDS (Python binding) plays the ADAS
stack. It drives whole stop-to-stop segments in simulated time (it publishes /clock),
follows the advice, and checks arrival, the first plan's energy against
`speed-advisor solve`, the output rate, diagnostics, and every bad input's status."""
import json
import math
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cyclonedds.core import Qos, Policy
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

sys.path.insert(0, str(Path(__file__).parent))
import ros_types as r  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BINARY = ROOT / "target" / "release" / "speed-advisor"

RELIABLE = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)), Policy.History.KeepLast(10), Policy.Durability.Volatile)
LATCHED = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)), Policy.History.KeepLast(1), Policy.Durability.TransientLocal)
CLOCK = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1), Policy.Durability.Volatile)


class Peer:
    """The ADAS stack's side: writers for the inputs and /clock, readers for the outputs."""

    def __init__(self, domain: int):
        self.dp = DomainParticipant(domain)
        t = lambda name, ty: Topic(self.dp, "rt/" + name, ty)  # noqa: E731
        self.stop = DataWriter(self.dp, t("stop_target", r.StopTarget), qos=RELIABLE)
        self.state = DataWriter(self.dp, t("vehicle_state", r.VehicleState), qos=RELIABLE)
        self.clock = DataWriter(self.dp, t("clock", r.Clock), qos=CLOCK)
        self.profile = DataReader(self.dp, t("speed_profile", r.SpeedProfile), qos=LATCHED)
        self.energy = DataReader(self.dp, t("energy_prediction", r.EnergyPrediction), qos=LATCHED)
        self.speed = DataReader(self.dp, t("advised_speed", r.Float64), qos=RELIABLE)
        self.diag = DataReader(self.dp, t("diagnostics", r.DiagnosticArray), qos=RELIABLE)
        self.profiles = []
        self.energies = []
        self.speeds = []
        self.diags = []

    def matched(self) -> bool:
        return all(
            len(w.get_matched_subscriptions()) > 0 for w in (self.stop, self.state, self.clock)
        ) and len(self.profile.get_matched_publications()) > 0

    def poll(self):
        out = self.profile.take(N=100)
        self.profiles.extend(out)
        self.energies.extend(self.energy.take(N=100))
        self.speeds.extend(self.speed.take(N=100))
        self.diags.extend(self.diag.take(N=100))
        return out

    def tick(self, t: float):
        self.clock.write(r.Clock(clock=r.stamp(t)))
        time.sleep(0.003)

    def send_state(self, t: float, v: float, odo: float):
        self.state.write(r.VehicleState(header=r.Header(stamp=r.stamp(t)), speed_mps=v, odometer_m=odo))

    def send_stop(self, t: float, stop_id: int, distance: float, avg: float):
        self.stop.write(
            r.StopTarget(header=r.Header(stamp=r.stamp(t)), stop_id=stop_id, distance_m=distance,
                         avg_speed_mps=avg, speed_limit_mps=20.0)
        )

    def first_profile(self, send, pred, timeout=10.0, every=2.0):
        """Calls `send()` and waits for a SpeedProfile satisfying `pred`, calling `send()`
        again every `every` s until one arrives; None after `timeout`. With volatile
        durability the first samples after a match can be lost (the node's reader may not
        have matched this writer yet, although this writer has matched the reader), so a
        segment's first inputs are repeated, as an ADAS stack repeats its stop target."""
        end = time.monotonic() + timeout
        while True:
            send()
            p = self.wait_profile(pred, max(0.0, min(every, end - time.monotonic())))
            if p is not None or time.monotonic() >= end:
                return p

    def wait_profile(self, pred, timeout=3.0):
        """Waits for a SpeedProfile satisfying `pred`, returns it (or None)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for p in self.poll():
                if pred(p):
                    return p
            time.sleep(0.002)
        return None


@pytest.fixture(scope="module")
def node():
    assert BINARY.exists(), f"build first: cargo build --release ({BINARY})"
    domain = random.randint(100, 200)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    proc = subprocess.Popen(
        [str(BINARY), "node", "--params", str(ROOT / "config" / "params.yaml"), "--ros-args", "-p", "use_sim_time:=true"],
        env=env, stderr=subprocess.PIPE, text=True,
    )
    peer = Peer(domain)
    end = time.monotonic() + 20
    while not peer.matched():
        assert proc.poll() is None, f"node exited: {proc.stderr.read()}"
        assert time.monotonic() < end, "no DDS match with the node within 20 s"
        time.sleep(0.05)
    time.sleep(0.3)
    yield peer, proc
    proc.send_signal(2)  # Ctrl-C
    try:
        rc = proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("node did not stop on Ctrl-C")
    err = proc.stderr.read()
    assert "stopped" in err, err
    assert rc == 0, err


class Sim:
    """Simulated time and a vehicle that follows the latest advice exactly."""

    def __init__(self, peer: Peer, t0: float):
        self.peer, self.t0, self.k = peer, t0, 0
        self.t, self.v, self.odo = t0, 0.0, 0.0
        self.plan = None

    def step(self, dt=0.1, wait=True):
        if self.plan is not None and len(self.plan.speeds_mps) > 1:
            age = self.t + dt - r.secs(self.plan.header.stamp)
            k = min(max(age / self.plan.dt_s, 0.0), len(self.plan.speeds_mps) - 1.0)
            i = min(int(k), len(self.plan.speeds_mps) - 2)
            f = k - i
            nv = self.plan.speeds_mps[i] * (1 - f) + self.plan.speeds_mps[i + 1] * f
        else:
            nv = self.v
        self.odo += 0.5 * (self.v + nv) * dt
        self.k += 1
        self.v, self.t = nv, self.t0 + self.k * dt
        self.peer.tick(self.t)
        time.sleep(0.003)  # let /clock arrive before the state (separate DDS readers)
        self.peer.send_state(self.t, self.v, self.odo)
        if wait:
            # Re-plans happen every 0.5 s of sim time: wait for that answer.
            if self.k % 5 == 0:
                p = self.peer.wait_profile(lambda p: abs(r.secs(p.header.stamp) - self.t) < 0.15, timeout=2.0)
                if p is not None and len(p.speeds_mps) > 0:
                    self.plan = p
                return p
            arrived = None
            for p in self.peer.poll():
                if len(p.speeds_mps) > 0:
                    self.plan = p
                if p.status == "ARRIVED":
                    arrived = p
            return arrived
        return None


def solve_energy_kws(distance, avg):
    out = subprocess.run(
        [str(BINARY), "solve", "--vehicle", "type1", "--map", "type2", "--distance", str(distance),
         "--avg-speed", str(avg), "--json"], capture_output=True, text=True, check=True,
    )
    j = json.loads(out.stdout)
    return j["optimal_energy_kws"]


def start_segment(peer: Peer, t: float, stop_id: int, distance: float, avg: float, tick=True):
    """A segment's first inputs: /clock at t (sim time), the vehicle at rest, the stop."""
    if tick:
        peer.tick(t)
    peer.send_state(t, 0.0, 0.0)
    time.sleep(0.05)
    peer.send_stop(t, stop_id, distance, avg)


def drive(peer: Peer, t0: float, stop_id: int, distance: float, avg: float):
    """Drives one segment; `first` is its first whole plan. (Under the node's
    `first_plan_budget_ms` the first plan of a new stop is cut short, and the next vehicle
    state, here the segment's inputs sent again, brings the whole plan.)"""
    sim = Sim(peer, t0)
    first = peer.first_profile(lambda: start_segment(peer, sim.t, stop_id, distance, avg),
                               lambda p: p.stop_id == stop_id and p.status == "OPTIMAL" and len(p.speeds_mps) > 0,
                               every=0.5)
    assert first is not None, "no first plan"
    sim.plan = first
    statuses = []
    target = t0 + distance / avg
    while sim.t < target + 15:
        p = sim.step()
        if p is not None:
            statuses.append(p.status)
            if p.status == "ARRIVED":
                return sim, first, statuses
    last = [(round(r.secs(q.header.stamp), 2), q.status, q.detail, [round(x, 2) for x in q.speeds_mps[:3]]) for q in peer.profiles[-6:]]
    pytest.fail(f"never arrived: t {sim.t}, odo {sim.odo}, v {sim.v}, statuses {statuses[-10:]}, last {last}")


def test_drive_arrives_on_time_and_matches_solve(node):
    peer, _ = node
    sim, first, statuses = drive(peer, 1000.0, 1, 200.0, 7.0)
    target = 1000.0 + 200.0 / 7.0
    assert abs(sim.t - target) <= 1.5, f"arrived at {sim.t - 1000.0:.2f} s, target {target - 1000.0:.2f} s"
    assert abs(sim.odo - 200.0) <= 2.0, sim.odo
    want = solve_energy_kws(200.0, 7.0) * 1e3
    assert abs(first.predicted_energy_j - want) <= 0.01 * want, (first.predicted_energy_j, want)
    assert first.status == "OPTIMAL" and first.typical_energy_j > first.predicted_energy_j
    # The segment's very first plan: the whole plan if it fits the first-plan budget (50 ms
    # by default), else a plan cut short at once and the whole plan at the next state.
    mine = [p for p in peer.profiles if p.stop_id == 1 and len(p.speeds_mps) > 0]
    if mine[0].status == "CONVERGING":
        assert "first-plan budget" in mine[0].detail, mine[0].detail
        assert first.detail.startswith("whole first plan"), first.detail
        assert mine[0].predicted_energy_j >= first.predicted_energy_j * 0.999
    else:
        assert mine[0] is first, (mine[0].status, mine[0].detail)
    # One plan per re-plan period (0.5 s) over the drive.
    expected = (sim.t - 1000.0) / 0.5
    plans = [p for p in peer.profiles if p.stop_id == 1 and len(p.speeds_mps) > 0]
    assert 0.8 * expected <= len(plans) <= 1.2 * expected + 2, (len(plans), expected)
    assert set(statuses) <= {"OPTIMAL", "CONVERGING", "ARRIVED"}, statuses
    # The vehicle follows the plan exactly: most re-plans hold it (event-triggered
    # re-planning), with no SQP iteration, and say so.
    held = [p for p in plans if p.detail.startswith("held:")]
    assert len(held) >= len(plans) // 2, (len(held), len(plans))
    assert all(p.iterations == 0 and p.status == "OPTIMAL" for p in held)
    assert peer.energies and peer.speeds
    e = peer.energies[-1]
    assert e.stop_id == 1 and math.isfinite(e.saving_pct)
    assert all(math.isfinite(s.data) for s in peer.speeds)


def test_diagnostics(node):
    peer, _ = node
    end = time.monotonic() + 5
    while time.monotonic() < end and not peer.diags:
        peer.tick(2000.0)
        peer.poll()
        time.sleep(0.1)
    assert peer.diags, "no /diagnostics"
    keys = {kv.key for kv in peer.diags[-1].status[0].values}
    assert {"status", "solve_time_p50_ms", "solve_time_p99_ms", "vehicle_state_age_s", "stop_target_age_s",
            "superseded_states", "dropped_stop_targets", "held_plans", "plans"} <= keys


def expect_status(peer, t, status, timeout=3.0):
    """Waits for a profile stamped t with `status` (one, or a tuple of accepted ones)."""
    ok = status if isinstance(status, tuple) else (status,)
    p = peer.wait_profile(lambda p: p.status in ok and abs(r.secs(p.header.stamp) - t) < 0.15, timeout)
    assert p is not None, f"no {status} at t = {t}: last {[(q.status, q.detail) for q in peer.profiles[-5:]]}"
    assert all(math.isfinite(x) for x in [p.advised_speed_mps, p.predicted_energy_j, *p.speeds_mps])
    return p


def test_bad_inputs_get_their_status_and_the_node_keeps_serving(node):
    peer, proc = node
    t = 3000.0
    first = peer.first_profile(lambda: start_segment(peer, t, 5, 300.0, 6.0),
                               lambda p: p.stop_id == 5 and p.status == "OPTIMAL")
    assert first is not None
    # NaN speed.
    t += 0.5
    peer.tick(t)
    peer.send_state(t, float("nan"), 0.0)
    assert "speed_mps" in expect_status(peer, t, "INVALID_INPUT").detail
    # Negative distance.
    t += 0.5
    peer.tick(t)
    peer.send_stop(t, 5, -10.0, 6.0)
    assert "distance_m" in expect_status(peer, t, "INVALID_INPUT").detail
    # Still serving: a valid state re-plans (CONVERGING when a slow machine cuts the warm
    # re-plan at warm_time_budget_ms).
    t += 0.5
    peer.tick(t)
    peer.send_state(t, 1.0, 0.3)
    expect_status(peer, t, ("OPTIMAL", "CONVERGING"))
    # Stale: no state for 2 s of sim time.
    for k in range(1, 21):
        peer.tick(t + 0.1 * k)
        time.sleep(0.02)
    stale = peer.wait_profile(lambda p: p.status == "STALE", 3.0)
    assert stale is not None, "no STALE"
    t += 2.0
    # Unreachable target.
    t += 0.5
    peer.tick(t)
    peer.send_state(t, 1.0, 0.5)
    peer.send_stop(t, 6, 350.0, 30.0)
    p = peer.wait_profile(lambda p: p.stop_id == 6 and p.status == "UNREACHABLE", 5.0)
    assert p is not None and len(p.speeds_mps) > 0, "no UNREACHABLE plan"
    # Stop passed.
    t += 0.5
    peer.tick(t)
    peer.send_state(t, 5.0, 0.5 + 400.0)
    expect_status(peer, t, "STOP_PASSED")
    # Time going backwards resets the segment.
    peer.send_stop(t, 7, 200.0, 6.0)
    t_back = t - 100.0
    peer.tick(t_back)
    peer.send_state(t_back, 1.0, 410.0)
    # (matched by status alone: which clock sample the node had seen is a race)
    p = peer.wait_profile(lambda p: p.status == "TIME_WENT_BACKWARDS", 3.0)
    assert p is not None and "segment reset" in p.detail
    # And the node serves a whole new drive afterwards.
    sim, _, _ = drive(peer, 5000.0, 9, 120.0, 6.0)
    assert abs(sim.t - (5000.0 + 20.0)) <= 1.5
    assert proc.poll() is None
