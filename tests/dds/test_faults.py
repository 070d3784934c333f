"""Fault injection through the real DDS path (Cyclone DDS peer, as in test_node.py):
the peer is killed and restarted, the inputs stop, the clock jumps backwards (a looping
bag), and a 1 kHz burst of VehicleState. The node must keep running, report each fault
by its status and serve valid plans again afterwards."""
import collections
import math
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import ros_types as r  # noqa: E402
from test_node import BINARY, Peer, drive, expect_status, start_segment  # noqa: E402

HERE = Path(__file__).resolve().parent


def start_node(extra_args):
    assert BINARY.exists(), f"build first: cargo build --release ({BINARY})"
    domain = random.randint(100, 200)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    proc = subprocess.Popen([str(BINARY), "node", "--ros-args", *extra_args], env=env,
                            stderr=subprocess.PIPE, text=True)
    return proc, domain


def connect(proc, domain, timeout=20.0):
    peer = Peer(domain)
    end = time.monotonic() + timeout
    while not peer.matched():
        assert proc.poll() is None, f"node exited: {proc.stderr.read()}"
        assert time.monotonic() < end, "no DDS match with the node"
        time.sleep(0.05)
    time.sleep(0.3)
    return peer


def stop_node(proc):
    proc.send_signal(signal.SIGINT)
    try:
        rc = proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("node did not stop on Ctrl-C")
    err = proc.stderr.read()
    assert "panicked" not in err, err
    assert rc == 0 and "stopped" in err, err


def rss_kb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


@pytest.fixture(scope="module")
def sim_node():
    proc, domain = start_node(["-p", "use_sim_time:=true"])
    peer = connect(proc, domain)
    yield peer, proc, domain
    stop_node(proc)


# A peer in its own process: matches, starts a segment, waits for the first plan, says
# PLANNED and keeps publishing until it is killed (SIGKILL: no DDS goodbye).
PEER_PROCESS = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {here!r})
    from test_node import Peer
    peer = Peer({domain})
    while not peer.matched():
        time.sleep(0.05)
    time.sleep(0.3)
    from test_node import start_segment
    t = {t0}
    p = peer.first_profile(lambda: start_segment(peer, t, {stop_id}, 150.0, 6.0),
                           lambda p: p.stop_id == {stop_id} and len(p.speeds_mps) > 0)
    print("PLANNED" if p is not None else "NO PLAN", flush=True)
    while True:
        t += 0.1
        peer.tick(t); peer.send_state(t, 0.0, 0.0); peer.poll(); time.sleep(0.1)
""")


def test_peer_killed_and_restarted(sim_node):
    """Three peers in turn are SIGKILLed mid-segment; the node keeps running and each
    new peer (and finally a whole drive) is served."""
    _, proc, domain = sim_node
    for cycle in range(3):
        t0 = 10_000.0 + 1000.0 * cycle
        child = subprocess.Popen(
            [sys.executable, "-c", PEER_PROCESS.format(here=str(HERE), domain=domain, t0=t0, stop_id=300 + cycle)],
            stdout=subprocess.PIPE, text=True,
        )
        try:
            line = child.stdout.readline().strip()
            assert line == "PLANNED", f"cycle {cycle}: peer got {line!r}"
            time.sleep(0.5)
        finally:
            child.kill()
            child.wait(timeout=5)
        assert proc.poll() is None, f"node died after peer {cycle} was killed"
    # A fresh peer in this process: served at once, and a whole drive arrives on time.
    peer = connect(proc, domain)
    t_served = time.monotonic()
    sim, first, statuses = drive(peer, 20_000.0, 310, 120.0, 6.0)
    assert time.monotonic() - t_served < 60
    assert first.status == "OPTIMAL"
    assert abs(sim.t - (20_000.0 + 20.0)) <= 1.5, sim.t
    assert set(statuses) <= {"OPTIMAL", "CONVERGING", "ARRIVED"}, statuses
    assert proc.poll() is None


def test_clock_jumps_back_like_a_looping_bag(sim_node):
    """A drive, then the clock jumps back to its start and the same messages replay: the
    segment resets, the replayed stop starts a clean new segment (no energy carried
    over, the same first plan) and the drive arrives on time."""
    peer, proc, _ = sim_node
    t0 = 30_000.0
    # The whole first plan (a first plan cut by first_plan_budget_ms is followed by it
    # at the next state, here the segment's inputs sent again).
    first = peer.first_profile(lambda: start_segment(peer, t0, 400, 150.0, 6.0),
                               lambda p: p.stop_id == 400 and p.status == "OPTIMAL" and len(p.speeds_mps) > 0,
                               every=0.5)
    assert first is not None
    # Ten seconds of the drive (the vehicle creeps along), then the loop.
    t, odo = t0, 0.0
    for _ in range(100):
        t += 0.1
        odo += 0.3
        peer.tick(t)
        time.sleep(0.003)
        peer.send_state(t, 3.0, odo)
        peer.poll()
    peer.energies.clear()
    peer.tick(t0)
    time.sleep(0.01)
    peer.send_state(t0, 0.0, 0.0)
    p = peer.wait_profile(lambda p: p.status == "TIME_WENT_BACKWARDS", 3.0)
    assert p is not None and "segment reset" in p.detail, [(q.status, q.detail) for q in peer.profiles[-5:]]
    # The bag replays the same stop: a new segment, planned exactly as the first time.
    n_before = len(peer.profiles)
    sim, again, statuses = drive(peer, t0, 400, 150.0, 6.0)
    assert abs(again.predicted_energy_j - first.predicted_energy_j) <= 0.01 * first.predicted_energy_j
    assert abs(sim.t - (t0 + 25.0)) <= 1.5, sim.t
    assert set(statuses) <= {"OPTIMAL", "CONVERGING", "ARRIVED"}, statuses
    seg_energies = [e for e in peer.energies if e.stop_id == 400]
    assert seg_energies and seg_energies[0].used_energy_j < 1.0, seg_energies[:1]
    # Every plan after the reset belongs to the new segment and is valid.
    assert all(q.stop_id in (0, 400) for q in peer.profiles[n_before:])


def test_burst_of_1khz_vehicle_state(sim_node):
    """2000 VehicleStates at 1 kHz (simulated time 10x faster: a re-plan every 50
    states, 40 in all) on a 2000 m segment (N = 400): the node keeps up, every re-plan
    reflects the latest state, latency stays bounded and memory does not grow.

    The node's side holds: the advisor runs on its own thread behind a mailbox where the
    latest state wins (about 1940 of the 2000 are superseded), so the DDS readers and
    /clock never wait for a plan, nothing goes STALE and every plan is for the state it
    was made from. At least half the re-plans means one per 100 ms of wall time: warm
    re-plans are cut at warm_time_budget_ms (50 by default), from warm starts repaired
    onto the motor envelope, and a cut SQP returns its best iterate within the envelope,
    so every plan stays OPTIMAL or CONVERGING."""
    peer, proc, _ = sim_node
    t0 = 40_000.0
    # The whole first plan, before the burst (a first plan cut by first_plan_budget_ms is
    # followed by it at the next state, here the segment's inputs sent again).
    assert peer.first_profile(lambda: start_segment(peer, t0, 500, 2000.0, 10.0),
                              lambda p: p.stop_id == 500 and p.status == "OPTIMAL" and len(p.speeds_mps) > 0,
                              timeout=40.0, every=5.0) is not None
    rss0 = rss_kb(proc.pid)
    sent = {}  # stamp (rounded) -> (wall time sent, odometer)
    arrivals = []  # (profile, wall time taken)
    n, v = 2000, 8.0
    start = time.perf_counter()
    for k in range(1, n + 1):
        t = t0 + 0.01 * k
        odo = v * 0.01 * k
        while time.perf_counter() < start + 0.001 * k:
            pass
        if k % 10 == 0:
            peer.tick(t)
        peer.send_state(t, v, odo)
        sent[round(t, 3)] = (time.perf_counter(), odo)
        if k % 5 == 0:
            got = time.perf_counter()
            arrivals.extend((q, got) for q in peer.poll())
    burst_s = time.perf_counter() - start
    # One last state after the burst: its plan must come, and reflect it.
    t_last = t0 + 0.01 * n + 0.5
    odo_last = v * 0.01 * n + 4.0
    peer.tick(t_last)
    time.sleep(0.003)
    sent_last = time.perf_counter()
    peer.send_state(t_last, v, odo_last)
    last = peer.wait_profile(lambda p: abs(r.secs(p.header.stamp) - t_last) < 0.005 and p.stop_id == 500
                             and len(p.speeds_mps) > 0, 3.0)
    seen = collections.Counter(q.status for q, _ in arrivals)
    assert last is not None, f"no plan for the state after the burst; statuses {seen}: {[(q.status, q.detail) for q in peer.profiles[-5:]]}"
    latency_last = time.perf_counter() - sent_last
    assert abs(last.distances_to_go_m[0] - (2000.0 - odo_last)) < 0.5, last.distances_to_go_m[0]
    assert last.status in ("OPTIMAL", "CONVERGING"), (last.status, last.detail)
    # Latency of every re-plan during the burst, from its state leaving the peer.
    plans = [p for p in peer.profiles if p.stop_id == 500 and t0 < r.secs(p.header.stamp) < t_last - 0.1]
    lat = sorted(got - sent[round(r.secs(q.header.stamp), 3)][0] for q, got in arrivals
                 if q.stop_id == 500 and round(r.secs(q.header.stamp), 3) in sent)
    assert plans and lat, "no plans during the burst"
    # Each plan is for the state that caused it: the distance to go matches its odometer.
    for q, _ in arrivals:
        s = sent.get(round(r.secs(q.header.stamp), 3))
        if s is not None and len(q.distances_to_go_m) > 0:
            assert abs(q.distances_to_go_m[0] - (2000.0 - s[1])) < 0.5
    p99 = lat[min(len(lat) - 1, round(0.99 * (len(lat) - 1)))]
    assert p99 < 0.25, f"burst latency p99 {1e3 * p99:.1f} ms"
    expected = 0.01 * n / 0.5
    assert len(plans) >= 0.5 * expected, (len(plans), expected)
    assert all(p.status in ("OPTIMAL", "CONVERGING") for p in plans), {p.status for p in plans}
    assert all(math.isfinite(x) for p in plans for x in p.speeds_mps)
    rss1 = rss_kb(proc.pid)
    assert rss1 - rss0 < 20_000, f"RSS grew {rss0} -> {rss1} kB during the burst"
    assert latency_last < 0.5, latency_last
    print(f"burst: {n} states in {burst_s:.2f} s, {len(plans)} plans, latency p50 {1e3 * lat[len(lat) // 2]:.1f} ms, max {1e3 * lat[-1]:.1f} ms, last-state latency {1e3 * latency_last:.1f} ms, RSS {rss0} -> {rss1} kB")


def test_inputs_stop_then_resume():
    """Wall-clock node: when VehicleState stops, STALE arrives within stale_after_s (1 s)
    plus the 0.1 s tick and transport; when it resumes, valid plans again. Twice."""
    proc, domain = start_node(["-p", "stale_after_s:=1.0"])
    try:
        peer = connect(proc, domain)
        now = time.time
        assert peer.first_profile(lambda: start_segment(peer, now(), 600, 300.0, 6.0, tick=False),
                                  lambda p: p.stop_id == 600 and len(p.speeds_mps) > 0) is not None
        odo = 0.0
        for cycle in range(2):
            for _ in range(15):
                odo += 0.2
                peer.send_state(now(), 2.0, odo)
                peer.poll()
                time.sleep(0.1)
            t_stop = time.monotonic()
            stale = peer.wait_profile(lambda p: p.status == "STALE", 3.0)
            assert stale is not None, f"cycle {cycle}: no STALE"
            waited = time.monotonic() - t_stop
            assert 0.9 <= waited <= 1.6, f"cycle {cycle}: STALE after {waited:.2f} s"
            assert "no VehicleState" in stale.detail
            # Resume: the next re-plan is valid.
            peer.send_state(now(), 2.0, odo)
            p = peer.wait_profile(lambda p: p.stop_id == 600 and p.status in ("OPTIMAL", "CONVERGING"), 3.0)
            assert p is not None, f"cycle {cycle}: no plan after resuming: {[(q.status, q.detail) for q in peer.profiles[-5:]]}"
            assert all(math.isfinite(x) for x in p.speeds_mps)
        assert proc.poll() is None
    finally:
        stop_node(proc)
