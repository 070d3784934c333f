"""Soak benchmark of the node through DDS (a script, not in CI): a vehicle drives the
FTP-75 over and over in simulated time, with VehicleState and /clock at 50 Hz and a
StopTarget at the start of every stop-to-stop segment of the cycle (its distance and
average speed). The vehicle follows the cycle, not the advice, so every status occurs.

Reports, per 5-minute window of simulated driving: the node's RSS at the end of the
window, the latency (VehicleState leaving the peer -> the SpeedProfile it caused
arriving back) p50/p99/max, plans, and the count of every status; then the totals.

    ./scripts/test-all      # once, to build the binary and the .venv
    .venv/bin/python benches/soak/soak.py                       # one hour, real time
    .venv/bin/python benches/soak/soak.py --duration-s 600 --rate 2 --out soak.json

`--rate` is simulated seconds per wall second (the input stays 50 Hz in simulated
time, so the node sees 50 x rate messages per wall second).
"""
import argparse
import collections
import csv
import json
import math
import os
import random
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "dds"))
import ros_types as r  # noqa: E402
from test_node import BINARY, Peer  # noqa: E402

HZ = 50
WINDOW_S = 300.0


def ftp75():
    """FTP-75 speed trace at 1 s: the UDDS, then its first 505 s again."""
    with open(ROOT / "data" / "udds.csv") as f:
        udds = [float(row["speed_meters_per_second"]) for row in csv.DictReader(f)]
    return udds + udds[:506]


def segments(trace):
    """(start index, distance m, duration s) of every stop-to-stop segment."""
    out, i = [], 0
    while i < len(trace) - 1:
        if trace[i] == 0.0 and trace[i + 1] > 0.0:
            j = i + 1
            while j < len(trace) and trace[j] > 0.0:
                j += 1
            dist = sum(0.5 * (trace[k] + trace[k + 1]) for k in range(i, min(j, len(trace) - 1)))
            out.append((i, dist, float(j - i)))
            i = j
        else:
            i += 1
    return out


def rss_kb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def pct(xs, q):
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, round(q * (len(xs) - 1)))]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration-s", type=float, default=3600.0, help="simulated driving, s")
    ap.add_argument("--rate", type=float, default=1.0, help="simulated s per wall s")
    ap.add_argument("--map", default="type2")
    ap.add_argument("--out", help="write the figures as JSON here")
    a = ap.parse_args()
    trace = ftp75()
    segs = {s[0]: s for s in segments(trace)}
    domain = random.randint(100, 200)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    proc = subprocess.Popen(
        [str(BINARY), "node", "--ros-args", "-p", "use_sim_time:=true", "-p", f"map:={a.map}"],
        env=env, stderr=subprocess.DEVNULL,
    )
    peer = Peer(domain)
    while not peer.matched():
        assert proc.poll() is None, "node exited"
        time.sleep(0.05)
    time.sleep(0.3)

    t0 = 1000.0
    n_steps = int(a.duration_s * HZ)
    sent = {}  # stamp key -> wall time sent
    windows = collections.defaultdict(lambda: {"lat": [], "status": collections.Counter(), "rss_kb": 0})
    totals = collections.Counter()
    lat_all = []
    nonfinite = 0
    odo, stop_id = 0.0, 0
    start = time.perf_counter()
    last_rss_sample = 0.0
    rss_samples = []

    def drain():
        nonlocal nonfinite
        got = time.perf_counter()
        for p in peer.profile.take(N=100):
            ts = r.secs(p.header.stamp)
            w = windows[int((ts - t0) // WINDOW_S)]
            w["status"][p.status] += 1
            totals[p.status] += 1
            if not all(math.isfinite(x) for x in [p.advised_speed_mps, p.predicted_energy_j, p.typical_energy_j,
                                                   *p.speeds_mps, *p.distances_to_go_m]):
                nonfinite += 1
            s = sent.pop(round(ts, 3), None)
            if s is not None and len(p.speeds_mps) > 0:
                w["lat"].append(got - s)
                lat_all.append(got - s)
        peer.energy.take(N=100)
        peer.speed.take(N=100)
        peer.diag.take(N=100)

    for k in range(n_steps + 1):
        sim = k / HZ
        t = t0 + sim
        cyc = sim % len(trace)
        i = int(cyc)
        f = cyc - i
        v = trace[i] * (1 - f) + trace[min(i + 1, len(trace) - 1)] * f
        if k > 0:
            odo += v / HZ  # rectangle rule is enough: the advisor only sees the odometer
        # Pace in wall time; drain the readers while waiting.
        due = start + sim / a.rate
        while True:
            drain()
            if time.perf_counter() >= due:
                break
            time.sleep(0.0005)
        peer.clock.write(r.Clock(clock=r.stamp(t)))
        if f == 0.0 and k % HZ == 0 and i in segs:
            _, dist, dur = segs[i]
            stop_id += 1
            peer.send_stop(t, stop_id, dist, dist / dur)
        peer.send_state(t, v, odo)
        sent[round(t, 3)] = time.perf_counter()
        if len(sent) > 10_000:  # states that caused no plan
            for key in sorted(sent)[:5000]:
                del sent[key]
        if time.perf_counter() - last_rss_sample > 5.0:
            last_rss_sample = time.perf_counter()
            rss = rss_kb(proc.pid)
            rss_samples.append((sim, rss))
            windows[int(sim // WINDOW_S)]["rss_kb"] = rss
    time.sleep(0.5)
    drain()
    wall = time.perf_counter() - start
    alive = proc.poll() is None
    proc.send_signal(2)
    try:
        rc = proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        rc = None

    statuses = sorted(totals)
    print(f"soak: {a.duration_s:.0f} s simulated ({a.duration_s / len(trace):.2f} x FTP-75) in {wall:.0f} s wall, "
          f"{n_steps} states at {HZ} Hz, {stop_id} stops, map {a.map}; node alive {alive}, exit code {rc}")
    print()
    print("| window (sim min) | RSS MB | plans | latency p50 ms | p99 ms | max ms | " + " | ".join(statuses) + " |")
    print("|---|---:|---:|---:|---:|---:|" + "---:|" * len(statuses))
    rows = []
    for wi in sorted(windows):
        w = windows[wi]
        lat = w["lat"]
        row = {
            "window_min": [wi * WINDOW_S / 60, (wi + 1) * WINDOW_S / 60],
            "rss_mb": w["rss_kb"] / 1024,
            "plans": len(lat),
            "p50_ms": 1e3 * pct(lat, 0.5),
            "p99_ms": 1e3 * pct(lat, 0.99),
            "max_ms": 1e3 * max(lat) if lat else float("nan"),
            "status": dict(w["status"]),
        }
        rows.append(row)
        print(f"| {row['window_min'][0]:.0f}–{row['window_min'][1]:.0f} | {row['rss_mb']:.1f} | {row['plans']} | "
              f"{row['p50_ms']:.2f} | {row['p99_ms']:.2f} | {row['max_ms']:.2f} | "
              + " | ".join(str(w["status"].get(s, 0)) for s in statuses) + " |")
    rss_mb = [x / 1024 for _, x in rss_samples]
    print()
    print(f"RSS: first {rss_mb[0]:.1f} MB, min {min(rss_mb):.1f}, max {max(rss_mb):.1f}, last {rss_mb[-1]:.1f} MB "
          f"({len(rss_mb)} samples)")
    print(f"latency over all {len(lat_all)} plans: p50 {1e3 * pct(lat_all, 0.5):.2f} ms, "
          f"p99 {1e3 * pct(lat_all, 0.99):.2f} ms, max {1e3 * max(lat_all):.2f} ms")
    print(f"statuses: {dict(totals)}; profiles with non-finite numbers: {nonfinite}")
    if a.out:
        Path(a.out).write_text(json.dumps({
            "duration_s": a.duration_s, "rate": a.rate, "wall_s": wall, "states": n_steps, "stops": stop_id,
            "windows": rows, "rss_samples": rss_samples, "status": dict(totals), "nonfinite": nonfinite,
            "node_alive": alive, "exit_code": rc,
        }, indent=1))
    sys.exit(0 if alive and rc == 0 and nonfinite == 0 else 1)


if __name__ == "__main__":
    main()
