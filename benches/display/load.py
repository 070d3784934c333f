"""Load check of the driver display: does serving many viewers slow the advisor?

Runs one node with `--display` in simulated time and drives the same stop-to-stop
segment several times, alternating 0 and N server-sent-event viewers (each reads every
event, as a browser does). For each phase it reports the DDS round trip from a
VehicleState leaving the peer to the SpeedProfile it causes arriving back, and the
solve time the node reports in each SpeedProfile. A benchmark, not a test.

    ./scripts/test-all   # once, to build the binary and the .venv
    .venv/bin/python benches/display/load.py [--viewers 20] [--rounds 2] [--distance 350] [--avg 7]
"""
import argparse
import os
import random
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "dds"))
import ros_types as r  # noqa: E402
from test_node import BINARY, Peer  # noqa: E402


class Viewer(threading.Thread):
    """One display viewer: an open /events stream, read as fast as it comes."""

    def __init__(self, host: str, port: int, stop: threading.Event):
        super().__init__(daemon=True)
        self.addr, self.stop, self.frames, self.bytes = (host, port), stop, 0, 0

    def run(self):
        s = socket.create_connection(self.addr, timeout=5)
        s.sendall(b"GET /events HTTP/1.1\r\nHost: x\r\nAccept: text/event-stream\r\n\r\n")
        s.settimeout(0.5)
        while not self.stop.is_set():
            try:
                chunk = s.recv(65536)
            except socket.timeout:
                continue
            if not chunk:
                break
            self.bytes += len(chunk)
            self.frames += chunk.count(b"\ndata: {") + chunk.startswith(b"data: {")
        s.close()


def drive(peer: Peer, t0: float, stop_id: int, x: float, v: float):
    """One segment with a vehicle following the advice; returns round trips and solve times (s)."""
    lat, solve = [], []
    t, speed, odo = t0, 0.0, 0.0
    peer.tick(t)
    peer.send_state(t, 0.0, 0.0)
    time.sleep(0.05)
    peer.send_stop(t, stop_id, x, v)
    plan = peer.wait_profile(lambda p: p.stop_id == stop_id and len(p.speeds_mps) > 0, 30.0)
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
        if k % 5 == 0:
            p = peer.wait_profile(lambda p, t=t: abs(r.secs(p.header.stamp) - t) < 0.15, 5.0)
            if p is None:
                break
            lat.append(time.monotonic() - sent)
            if p.status == "ARRIVED":
                break
            if len(p.speeds_mps) > 0:
                plan = p
                solve.append(p.solve_time_s)
        else:
            time.sleep(0.01)
    return lat, solve, t


def stats(xs):
    xs = sorted(xs)
    q = lambda f: xs[min(len(xs) - 1, int(round(f * (len(xs) - 1))))] * 1e3  # noqa: E731
    return f"{len(xs):4d} | {q(0.5):7.2f} | {q(0.99):7.2f} | {xs[-1] * 1e3:7.2f} | {statistics.mean(xs) * 1e3:7.2f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--viewers", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=2, help="pairs of (0 viewers, N viewers) drives")
    ap.add_argument("--distance", type=float, default=350.0)
    ap.add_argument("--avg", type=float, default=7.0)
    a = ap.parse_args()
    domain = random.randint(100, 200)
    proc = subprocess.Popen(
        [str(BINARY), "node", "--display", "127.0.0.1:0", "--ros-args", "-p", "use_sim_time:=true"],
        env=dict(os.environ, ROS_DOMAIN_ID=str(domain)), stderr=subprocess.PIPE, text=True,
    )
    url = None
    for line in proc.stderr:
        if line.startswith("display: http://"):
            url = line.split()[1]
            break
    assert url, "no display address"
    threading.Thread(target=lambda: [None for _ in proc.stderr], daemon=True).start()
    host, port = url.removeprefix("http://").rstrip("/").rsplit(":", 1)
    peer = Peer(domain)
    while not peer.matched():
        time.sleep(0.05)
    time.sleep(0.3)
    results = {0: ([], []), a.viewers: ([], [])}
    frames = []
    t0, sid = 1000.0, 100
    for _ in range(a.rounds):
        for n in (0, a.viewers):
            stop = threading.Event()
            viewers = [Viewer(host, int(port), stop) for _ in range(n)]
            for v in viewers:
                v.start()
            time.sleep(0.5)
            lat, solve, t_end = drive(peer, t0, sid, a.distance, a.avg)
            stop.set()
            for v in viewers:
                v.join()
            frames += [v.frames for v in viewers]
            results[n][0].extend(lat)
            results[n][1].extend(solve)
            t0, sid = t_end + 100.0, sid + 1
    proc.send_signal(2)
    proc.wait(10)
    print(f"{a.rounds} x 2 drives of {a.distance:.0f} m at {a.avg} m/s, alternating 0 and {a.viewers} viewers")
    print("| viewers | what | n | p50 ms | p99 ms | max ms | mean ms |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for n, (lat, solve) in results.items():
        print(f"| {n} | DDS round trip | {stats(lat)} |")
        print(f"| {n} | solve time | {stats(solve)} |")
    if frames:
        print(f"frames received per viewer per drive: min {min(frames)}, max {max(frames)}")


if __name__ == "__main__":
    main()
