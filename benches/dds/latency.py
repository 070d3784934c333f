"""End-to-end latency of the node through DDS: from a VehicleState leaving the peer to
the SpeedProfile it causes arriving back, over whole stop-to-stop drives in simulated
time (the vehicle follows the advice). A benchmark, not a test.

    ./scripts/test-all   # once, to build the binary and the .venv
    .venv/bin/python benches/dds/latency.py [--drives 5] [--dt 0.5] [-p name:=value ...]
"""
import argparse
import os
import random
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "dds"))
import ros_types as r  # noqa: E402
from test_node import BINARY, Peer  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--drives", type=int, default=5)
    ap.add_argument("--dt", type=float, default=0.5)
    ap.add_argument("--map", default="type2")
    ap.add_argument("-p", "--param", action="append", default=[], help="extra node parameter name:=value")
    a = ap.parse_args()
    domain = random.randint(100, 200)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    proc = subprocess.Popen(
        [str(BINARY), "node", "--ros-args", "-p", "use_sim_time:=true", "-p", f"dt_s:={a.dt}", "-p", f"map:={a.map}"]
        + [x for kv in a.param for x in ("-p", kv)],
        env=env, stderr=subprocess.DEVNULL,
    )
    peer = Peer(domain)
    while not peer.matched():
        time.sleep(0.05)
    time.sleep(0.3)
    lat = []
    # (distance, speed, latency of the first plan after the stop, its status, its energy,
    # and for a cut first plan the latency and energy of the whole plan after the next state)
    first = []
    t0 = 1000.0
    drives = [(350.0, 7.0), (210.0, 7.0), (700.0, 7.0), (2100.0, 10.0), (350.0, 5.0)]
    for i in range(a.drives):
        x, v = drives[i % len(drives)]
        t, speed, odo, plan = t0, 0.0, 0.0, None
        peer.tick(t)
        peer.send_state(t, 0.0, 0.0)
        time.sleep(0.05)
        sent = time.monotonic()
        peer.send_stop(t, 100 + i, x, v)
        plan = peer.wait_profile(lambda p, i=i: p.stop_id == 100 + i and len(p.speeds_mps) > 0, 30.0)
        if plan is None:
            continue
        got = [x, v, time.monotonic() - sent, plan.status, plan.predicted_energy_j, None]
        if plan.status != "OPTIMAL":
            # A first plan cut by first_plan_budget_ms: the whole plan comes at the next
            # state; wait for it, so that the latencies below are the drive's re-plans.
            sent = time.monotonic()
            plan = peer.first_profile(lambda: peer.send_state(t, 0.0, 0.0),
                                      lambda p, i=i: p.stop_id == 100 + i and p.status == "OPTIMAL" and len(p.speeds_mps) > 0,
                                      timeout=60.0, every=1.0)
            if plan is not None:
                got[5] = (time.monotonic() - sent, plan.predicted_energy_j)
        first.append(got)
        steps_per_plan = round(a.dt / 0.1)
        k = 0
        while plan is not None and t < t0 + x / v + 10:
            k += 1
            nt = t0 + k * 0.1
            age = nt - r.secs(plan.header.stamp)
            j = min(max(age / plan.dt_s, 0.0), len(plan.speeds_mps) - 1.0)
            m = min(int(j), len(plan.speeds_mps) - 2)
            nv = plan.speeds_mps[m] * (1 - (j - m)) + plan.speeds_mps[m + 1] * (j - m) if len(plan.speeds_mps) > 1 else 0.0
            odo += 0.5 * (speed + nv) * 0.1
            speed, t = nv, nt
            peer.tick(t)
            sent = time.monotonic()
            peer.send_state(t, speed, odo)
            if k % steps_per_plan == 0:
                p = peer.wait_profile(lambda p, t=t: abs(r.secs(p.header.stamp) - t) < 0.15, 5.0)
                if p is None:
                    break
                lat.append(time.monotonic() - sent)
                if p.status == "ARRIVED":
                    break
                if len(p.speeds_mps) > 0:
                    plan = p
        t0 = t + 100.0
    proc.send_signal(2)
    proc.wait(10)
    lat.sort()
    q = lambda f: lat[min(len(lat) - 1, int(round(f * (len(lat) - 1))))] * 1e3  # noqa: E731
    print(f"{len(lat)} re-plans over {a.drives} drives (map {a.map}, dt {a.dt} s): "
          f"p50 {q(0.5):.2f} ms, p99 {q(0.99):.2f} ms, max {lat[-1] * 1e3:.2f} ms, mean {statistics.mean(lat) * 1e3:.2f} ms")
    def whole(w):
        return "" if w is None else f", whole plan {1e3 * w[0]:.0f} ms after the next state, {w[1] / 1e3:.2f} kWs"
    print("first plan after each stop target:\n" + "\n".join(
        f"  {x:.0f} m at {v:.0f} m/s: {1e3 * s:.0f} ms ({st}), {e / 1e3:.2f} kWs{whole(w)}"
        for x, v, s, st, e, w in first))


if __name__ == "__main__":
    main()
