"""The driver display in a real browser: headless Chromium (the system's `chromium`)
driven by playwright-core (`page_driver.mjs`), during a drive in simulated time with the
node fed by a Cyclone DDS peer (as in tests/dds). The numbers on the page must match the
messages the node publishes, change as the drive goes on, and every forced abnormal status
must show its warning. Screenshots go to test-artifacts/browser/."""
import json
import math
import os
import random
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT / "tests" / "dds"))
import ros_types as r  # noqa: E402
from test_node import BINARY, Peer, Sim, start_segment  # noqa: E402

CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
ARTIFACTS = ROOT / "test-artifacts" / "browser"


def js_round(x: float) -> int:
    """JavaScript's Math.round (halves up), not Python's (halves to even)."""
    return math.floor(x + 0.5)


class Browser:
    """The page, through page_driver.mjs (one JSON line per command and reply)."""

    def __init__(self, url: str):
        assert shutil.which("node"), "node (Node.js) is needed for playwright-core"
        assert Path(CHROMIUM).exists(), f"no Chromium at {CHROMIUM} (Debian: apt-get install chromium)"
        assert (HERE / "node_modules" / "playwright-core").exists(), "run `npm ci` in tests/browser"
        self.proc = subprocess.Popen(
            ["node", str(HERE / "page_driver.mjs"), url, CHROMIUM],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=HERE,
        )

    def cmd(self, **c):
        self.proc.stdin.write(json.dumps(c) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, f"page driver exited ({self.proc.poll()})"
        reply = json.loads(line)
        assert "error" not in reply, reply["error"]
        assert not reply["errors"], f"errors in the page: {reply['errors']}"
        return reply

    def read(self):
        return self.cmd(cmd="read")

    def wait(self, pred, timeout=5.0):
        """Reads the page until `pred(page)` holds; returns the last reading."""
        end = time.monotonic() + timeout
        while True:
            page = self.read()
            if pred(page) or time.monotonic() > end:
                return page
            time.sleep(0.1)

    def shot(self, name: str):
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        self.cmd(cmd="shot", path=str(ARTIFACTS / name))

    def close(self):
        try:
            self.proc.stdin.write(json.dumps({"cmd": "quit"}) + "\n")
            self.proc.stdin.flush()
            self.proc.wait(timeout=10)
        except (BrokenPipeError, subprocess.TimeoutExpired):
            self.proc.kill()


@pytest.fixture(scope="module")
def env():
    assert BINARY.exists(), f"build first: cargo build --release ({BINARY})"
    domain = random.randint(100, 200)
    proc = subprocess.Popen(
        [str(BINARY), "node", "--display", "127.0.0.1:0", "--ros-args", "-p", "use_sim_time:=true"],
        env=dict(os.environ, ROS_DOMAIN_ID=str(domain)), stderr=subprocess.PIPE, text=True,
    )
    log, url = [], None
    for line in proc.stderr:
        log.append(line)
        if line.startswith("display: http://"):
            url = line.split()[1]
            break
    assert url, f"no display address on stderr: {log}"
    # Keep reading stderr so that the node never blocks on a full pipe.
    threading.Thread(target=lambda: log.extend(proc.stderr), daemon=True).start()
    peer = Peer(domain)
    end = time.monotonic() + 20
    while not peer.matched():
        assert proc.poll() is None and time.monotonic() < end, f"no DDS match: {log}"
        time.sleep(0.05)
    time.sleep(0.3)
    browser = Browser(url)
    yield peer, browser
    browser.close()
    proc.send_signal(2)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


def latest(peer: Peer):
    """The node's latest SpeedProfile and EnergyPrediction, once it has gone quiet."""
    time.sleep(0.3)
    peer.poll()
    return peer.profiles[-1], peer.energies[-1]


def check_page_matches(page, p, e, t_arrival, v_now):
    """The page shows what the messages say (km/h, m, s, Wh, %)."""
    assert page["status"] == p.status
    assert page["advised"] == str(js_round(p.advised_speed_mps * 3.6)), (page["advised"], p.advised_speed_mps)
    assert page["advised-unit"] == "km/h"
    assert page["current"] == str(js_round(v_now * 3.6))
    assert page["dist"] == f"{js_round(p.distances_to_go_m[0])} m", (page["dist"], p.distances_to_go_m[0])
    left = js_round(t_arrival - r.secs(p.header.stamp))
    assert page["ttg"] in (f"{left} s", f"{left // 60}:{left % 60:02d} min"), (page["ttg"], left)
    assert page["reachable"] == "Yes"
    assert abs(float(page["e-seg"]) - (e.used_energy_j + e.predicted_energy_j) / 3600) <= 0.051
    assert abs(float(page["e-typ"]) - e.typical_energy_j / 3600) <= 0.051
    assert abs(float(page["saving"].rstrip(" %")) - e.saving_pct) <= 0.051
    assert page["cueClass"] in ("speed_up", "hold", "ease_off")
    assert page["alertClass"] == "" and page["conn"] == "live"
    assert page["chartInked"] > 100, "the chart is empty"
    assert "m/s" not in page["bodyText"]


def test_page_follows_a_drive(env):
    peer, browser = env
    t0 = 1000.0
    page = browser.wait(lambda pg: pg["conn"] == "live")
    assert page["conn"] == "live" and page["advised"] == "--"
    sim = Sim(peer, t0)
    # The segment's first inputs are repeated until a plan comes (as in tests/dds: the
    # node's readers can match the peer's writers after the peer's match is seen).
    first = peer.first_profile(lambda: start_segment(peer, t0, 1, 350.0, 7.0),
                               lambda p: p.stop_id == 1 and len(p.speeds_mps) > 0)
    assert first is not None, "no first plan"
    sim.plan = first
    # 5 s in (a re-plan step, so the page's last frame is the last message).
    for _ in range(50):
        sim.step()
    p, e = latest(peer)
    page = browser.wait(lambda pg: pg["status"] == p.status and pg["dist"] == f"{js_round(p.distances_to_go_m[0])} m")
    check_page_matches(page, p, e, t0 + 50.0, sim.v)
    browser.shot("drive-5s.png")
    early = page
    # 20 s in: the numbers have moved on.
    for _ in range(150):
        sim.step()
    p, e = latest(peer)
    page = browser.wait(lambda pg: pg["dist"] == f"{js_round(p.distances_to_go_m[0])} m")
    check_page_matches(page, p, e, t0 + 50.0, sim.v)
    assert int(page["dist"].split()[0]) < int(early["dist"].split()[0]) - 50
    assert page["ttg"] != early["ttg"] and page["current"] != early["current"]
    browser.shot("drive-20s.png")
    # mph, remembered across a reload; then back.
    browser.cmd(cmd="click", id="units")
    page = browser.read()
    assert page["advised-unit"] == "mph" and page["advised"] == str(js_round(p.advised_speed_mps * 2.2369363))
    assert page["dist"].endswith(" ft") or page["dist"].endswith(" mi")
    browser.cmd(cmd="reload")
    page = browser.wait(lambda pg: pg["advised"] != "--")
    assert page["advised-unit"] == "mph"
    browser.cmd(cmd="click", id="units")
    # The light theme.
    browser.cmd(cmd="click", id="theme")
    assert browser.read()["theme"] == "light"
    browser.shot("drive-20s-light.png")
    browser.cmd(cmd="click", id="theme")
    assert browser.read()["theme"] == "dark"
    env_state["t"], env_state["odo"] = sim.t, sim.odo


env_state = {}


def test_stale_input_warns(env):
    peer, browser = env
    t = env_state.get("t", 2000.0)
    # No vehicle state for 2 s of simulated time.
    for k in range(1, 21):
        peer.tick(t + 0.1 * k)
        time.sleep(0.02)
    assert peer.wait_profile(lambda p: p.status == "STALE", 3.0) is not None, "no STALE"
    page = browser.wait(lambda pg: pg["status"] == "STALE")
    assert page["alertClass"] == "danger" and "stale" in page["alert"].lower(), page["alert"]
    assert page["advised"] == "--" and page["cueClass"] == "none"
    browser.shot("stale.png")
    env_state["t"] = t + 2.0


def test_unreachable_target_warns(env):
    peer, browser = env
    t = env_state.get("t", 3000.0) + 0.5
    odo = env_state.get("odo", 0.0)
    peer.tick(t)
    peer.send_state(t, 1.0, odo)
    time.sleep(0.05)
    peer.send_stop(t, 2, 350.0, 30.0)
    p = peer.wait_profile(lambda p: p.stop_id == 2 and p.status == "UNREACHABLE", 5.0)
    assert p is not None, "no UNREACHABLE"
    page = browser.wait(lambda pg: pg["status"] == "UNREACHABLE")
    assert page["alertClass"] == "warning" and "unreachable" in page["alert"].lower()
    assert page["reachable"].startswith("No"), page["reachable"]
    assert page["advised"] != "--" and page["dist"] == f"{js_round(p.distances_to_go_m[0])} m"
    browser.shot("unreachable.png")
    env_state["t"] = t


def test_invalid_input_warns(env):
    peer, browser = env
    t = env_state.get("t", 4000.0) + 0.5
    peer.tick(t)
    peer.send_state(t, float("nan"), 0.0)
    assert peer.wait_profile(lambda p: p.status == "INVALID_INPUT", 3.0) is not None
    page = browser.wait(lambda pg: pg["status"] == "INVALID_INPUT")
    assert page["alertClass"] == "danger" and "invalid" in page["alert"].lower()
    env_state["t"] = t
