"""`speed-advisor replay` on bags written by other tools (the `rosbags` library, MCAP and
sqlite3 storage), its output read back by `rosbags` and by `mcap` + `mcap_ros2`, damaged
and odd inputs, and the output of a replay killed or interrupted part-way."""
import json
import math
import random
import signal
import sqlite3
import subprocess
import time
from collections import Counter, defaultdict
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

import bagkit as b

INPUT_TOPICS = {"/stop_target", "/vehicle_state"}


@pytest.fixture(scope="module")
def drives(tmp_path_factory):
    """The drive written by rosbags in a storage, replayed once: storage -> (input bag,
    output bag, summary, process)."""
    done = {}

    def get(storage):
        if storage not in done:
            d = tmp_path_factory.mktemp(storage)
            inp = b.write_bag(d / "in", b.drive_messages(), storage)
            out, summary = d / "out", d / "summary.json"
            done[storage] = (inp, out, summary, b.replay(inp, out, "--summary-json", summary))
        return done[storage]

    return get


@pytest.fixture(params=["mcap", "sqlite3"])
def drive(request, drives):
    return drives(request.param)


def test_every_input_message_is_copied_unchanged(drive):
    inp, out, _, p = drive
    assert "warning" not in p.stderr, p.stderr
    given = b.read_rosbags(inp)
    assert Counter(m[0] for m in given) == {"/vehicle_state": 271, "/stop_target": 23}
    by_rosbags, by_mcap = b.read_rosbags(out), b.read_mcap(b.bag_file(out))
    # Same topics, types, log times and bytes, through both readers.
    assert b.raw(by_rosbags, INPUT_TOPICS) == b.raw(given)
    assert b.raw(by_mcap, INPUT_TOPICS) == b.raw(given)
    assert {(m[0], m[1]) for m in by_rosbags if m[0] in INPUT_TOPICS} == {
        ("/vehicle_state", b.STATE), ("/stop_target", b.STOP)}
    # metadata.yaml counts every topic's messages.
    with AnyReader([out]) as r:
        counted = {t: info.msgcount for t, info in r.topics.items()}
    assert counted == Counter(m[0] for m in by_rosbags)
    assert set(counted) == INPUT_TOPICS | set(b.OUTPUTS)


def test_outputs_decode_and_agree(drive):
    _, out, _, _ = drive
    msgs = b.read_rosbags(out)
    assert {(m[0], m[1]) for m in msgs if m[0] in b.OUTPUTS} == set(b.OUTPUTS.items())
    topic = defaultdict(list)
    for m in msgs:
        topic[m[0]].append(m)
    profiles, energies, advised = (topic[t] for t in b.OUTPUTS)
    assert len(profiles) == len(energies) == len(advised)
    statuses = Counter(m[4].status for m in profiles)
    assert set(statuses) <= b.STATUSES, statuses
    assert sum(statuses[s] for s in b.PLANNED) >= 30, statuses
    assert statuses["ARRIVED"] >= 1, statuses
    for m in profiles:
        p = m[4]
        assert p.stop_id == 1
        assert len(p.speeds_mps) == len(p.distances_to_go_m)
        if p.status == "OPTIMAL":
            v = p.speeds_mps
            assert v[-1] == 0.0 and min(v) >= 0.0 and max(v) <= 15.0 + 1e-6
            trapezoid = sum((v[i] + v[i + 1]) / 2 * p.dt_s for i in range(len(v) - 1))
            assert abs(trapezoid - p.distances_to_go_m[0]) < 1.0, (m[2], trapezoid)
            assert 0.0 < p.distances_to_go_m[0] <= b.DISTANCE_M + 1e-6
            assert math.isfinite(p.predicted_energy_j) and p.typical_energy_j > 0
    for m in energies:
        assert m[4].stop_id == 1
        assert all(math.isfinite(x) for x in (
            m[4].predicted_energy_j, m[4].used_energy_j, m[4].typical_energy_j))
    # /advised_speed is the profile's advised speed, message for message, same log time.
    assert [(m[2], m[4].data) for m in advised] == [
        (m[2], m[4].advised_speed_mps) for m in profiles]
    # mcap + mcap_ros2 decode the same values.
    decoded = [(m[0], m[2], m[4].status if m[0] == "/speed_profile" else None)
               for m in b.read_mcap(b.bag_file(out)) if m[0] in b.OUTPUTS]
    assert sorted(decoded) == sorted(
        (m[0], m[2], m[4].status if m[0] == "/speed_profile" else None)
        for m in msgs if m[0] in b.OUTPUTS)


def test_summary_json_is_finite(drive):
    inp, out, summary, _ = drive
    s = json.loads(summary.read_text())
    assert s["plans"] > 0 and not s["interrupted"]
    assert s["input_messages"] == len(b.read_rosbags(inp))
    assert s["output_messages"] == sum(1 for m in b.read_rosbags(out) if m[0] in b.OUTPUTS)
    assert len(s["segments"]) >= 1
    for g in s["segments"]:
        for k in ("distance_m", "avg_speed_mps", "duration_s", "driven_kws",
                  "first_plan_kws", "typical_kws"):
            assert isinstance(g[k], float) and math.isfinite(g[k]), (k, g)
        assert g["plans"] > 0


def test_replay_is_deterministic(drives, tmp_path):
    inp = drives("mcap")[0]
    for run in ("a", "b"):
        b.replay(inp, tmp_path / run / "out")
    for name in ("out_0.mcap", "metadata.yaml"):
        assert (tmp_path / "a/out" / name).read_bytes() == (tmp_path / "b/out" / name).read_bytes()


def test_odometry_input(tmp_path):
    msgs = b.drive_messages(state="odometry", state_topic="/odom")
    inp = b.write_bag(tmp_path / "in", msgs)
    out = tmp_path / "out"
    p = b.replay(inp, out, "--ros-args", "-p", "vehicle_state_type:=nav_msgs/Odometry",
                 "-r", "vehicle_state:=/odom")
    assert "warning" not in p.stderr, p.stderr
    got = b.read_rosbags(out)
    assert b.raw(got, {"/odom", "/stop_target"}) == b.raw(b.read_rosbags(inp))
    assert {m[1] for m in got if m[0] == "/odom"} == {b.ODOM}
    statuses = Counter(m[4].status for m in got if m[0] == "/speed_profile")
    assert sum(statuses[s] for s in b.PLANNED) >= 30, statuses


# --- a simulated drive ---------------------------------------------------------------


def test_simulated_bag_is_readable_and_replays(sim_bag, sim_replay):
    by_rosbags, by_mcap = b.read_rosbags(sim_bag), b.read_mcap(b.bag_file(sim_bag))
    assert len(by_rosbags) > 1000 and b.raw(by_rosbags) == b.raw(by_mcap)
    topics = {m[0] for m in by_rosbags}
    assert INPUT_TOPICS | set(b.OUTPUTS) <= topics
    assert all(m[4] is not None for m in by_mcap)
    out, summary, p = sim_replay
    s = json.loads(summary.read_text())
    assert s["plans"] > 0 and s["input_messages"] == len(by_rosbags)
    replayed = b.read_rosbags(out)
    # The recorded advice is kept apart from the replayed advice.
    renamed = [(m[0].replace("/recorded/", "/"), m[2], m[3]) for m in replayed
               if m[0] not in b.OUTPUTS]
    assert sorted(renamed) == b.raw(by_rosbags)
    statuses = Counter(m[4].status for m in replayed if m[0] == "/speed_profile")
    assert set(statuses) <= b.STATUSES and statuses["OPTIMAL"] > 100, statuses


# --- damaged and odd inputs ----------------------------------------------------------


def complete_messages(data, cut):
    """(log time, payload) of the messages of an MCAP with uncompressed chunks (as
    rosbags writes it) whose records end within the first `cut` bytes, in file order."""
    u32 = lambda i: int.from_bytes(data[i:i + 4], "little")  # noqa: E731
    u64 = lambda i: int.from_bytes(data[i:i + 8], "little")  # noqa: E731
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, body, end = data[pos], pos + 9, pos + 9 + u64(pos + 1)
        if op == 0x06:  # Chunk: start, end, uncompressed size, crc, compression, records
            n = u32(body + 28)
            assert data[body + 32:body + 32 + n] == b"", "a compressed chunk"
            p = body + 32 + n + 8
            records_end = p + u64(p - 8)
            while p < records_end:
                iop, ib, iend = data[p], p + 9, p + 9 + u64(p + 1)
                if iop == 0x05 and iend <= cut:  # Message: channel, sequence, log time, ...
                    out.append((u64(ib + 6), data[ib + 22:iend]))
                p = iend
        pos = end
    return out


def one_line_error(p, *words):
    assert p.returncode != 0
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    for w in words:
        assert str(w) in lines[0], (w, p.stderr)


def test_truncated_mcap_from_rosbags(drives, tmp_path):
    data = b.bag_file(drives("mcap")[0]).read_bytes()
    cut = len(data) * 6 // 10
    (tmp_path / "cut.mcap").write_bytes(data[:cut])
    expected = complete_messages(data, cut)
    assert 0 < len(expected) < 294
    p = b.replay(tmp_path / "cut.mcap", tmp_path / "out")
    assert "truncated" in p.stderr, p.stderr
    got = b.read_rosbags(tmp_path / "out")
    # Exactly the messages complete before the cut, nothing else; the stream reader of
    # mcap itself reads none of them (it drops the whole unfinished chunk).
    assert sorted(m[2:4] for m in got if m[0] in INPUT_TOPICS) == sorted(expected)
    assert b.read_mcap_stream(tmp_path / "cut.mcap")[0] == []
    assert all(m[4] is not None for m in got)


def test_truncated_zstd_mcap_gives_what_mcap_reads(sim_bag, tmp_path):
    data = b.bag_file(sim_bag).read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[:len(data) * 6 // 10])
    expected, end = b.read_mcap_stream(tmp_path / "cut.mcap")
    assert end is not None and 0 < len(expected) < len(b.read_mcap(b.bag_file(sim_bag)))
    p = b.replay(tmp_path / "cut.mcap", tmp_path / "out")
    assert "truncated" in p.stderr, p.stderr
    got = b.read_rosbags(tmp_path / "out")
    assert sorted(m[2:4] for m in got if m[0] not in b.OUTPUTS) == sorted(
        m[2:4] for m in expected)


def test_truncated_sqlite(drives, tmp_path):
    db3 = b.bag_file(drives("sqlite3")[0])
    data = db3.read_bytes()
    (tmp_path / "cut.db3").write_bytes(data[:len(data) * 6 // 10])
    # What sqlite3 itself reads of the table (it needs writable_schema to open the file).
    # Python's sqlite3 steps one row ahead, so the row just before the damage is lost to
    # it: the replay may hold that one more.
    db = sqlite3.connect(f"file:{tmp_path / 'cut.db3'}?mode=ro", uri=True)
    db.execute("PRAGMA writable_schema=ON")
    expected = []
    with pytest.raises(sqlite3.DatabaseError):
        for _, ts, blob in db.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id"):
            expected.append((ts, bytes(blob)))
    assert 0 < len(expected) < 294
    p = b.replay(tmp_path / "cut.db3", tmp_path / "out")
    assert "truncated" in p.stderr and "damaged" in p.stderr, p.stderr
    got = [m[2:4] for m in b.read_rosbags(tmp_path / "out") if m[0] in INPUT_TOPICS]
    # The first messages of the bag as written, in order (no gap), nothing else.
    written = [m[2:4] for m in b.drive_messages()]
    assert len(got) in (len(expected), len(expected) + 1)
    assert got[:len(expected)] == expected and got == written[:len(got)]


def test_garbage_file_is_a_one_line_error(tmp_path):
    f = tmp_path / "garbage.mcap"
    f.write_bytes(bytes(random.Random(7).randrange(256) for _ in range(5000)))
    one_line_error(b.replay(f, tmp_path / "out", check=False), f, "not a rosbag2 file")
    assert not (tmp_path / "out").exists()


def test_unknown_storage_identifier(drives, tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    src = drives("mcap")[0]
    for f in src.iterdir():
        (bag / f.name).write_bytes(f.read_bytes())
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    assert "storage_identifier: mcap" in text
    meta.write_text(text.replace("storage_identifier: mcap", "storage_identifier: foo"))
    one_line_error(b.replay(bag, tmp_path / "out", check=False), "`foo`", meta)


def test_missing_vehicle_state(tmp_path):
    inp = b.write_bag(tmp_path / "in", b.drive_messages(state_topic="/elsewhere"))
    p = b.replay(inp, tmp_path / "out")
    assert "warning: no messages on /vehicle_state" in p.stderr, p.stderr
    got = b.read_rosbags(tmp_path / "out")
    assert b.raw(got, {"/elsewhere", "/stop_target"}) == b.raw(b.read_rosbags(inp))
    assert not {m[4].status for m in got if m[0] == "/speed_profile"} & b.PLANNED


def test_vehicle_state_of_an_unknown_type_is_copied(tmp_path):
    inp = b.write_bag(tmp_path / "in", b.drive_messages(state="twist"))
    p = b.replay(inp, tmp_path / "out")
    assert "/vehicle_state has type geometry_msgs/msg/Twist" in p.stderr, p.stderr
    got = b.read_rosbags(tmp_path / "out")
    assert b.raw(got, INPUT_TOPICS) == b.raw(b.read_rosbags(inp))
    twists = [m for m in got if m[0] == "/vehicle_state"]
    assert {m[1] for m in twists} == {b.TWIST} and twists[10][4].linear.x > 0
    assert not {m[4].status for m in got if m[0] == "/speed_profile"} & b.PLANNED


def test_messages_out_of_log_time_order(drives, tmp_path):
    msgs = b.drive_messages()
    random.Random(3).shuffle(msgs)
    inp = b.write_bag(tmp_path / "in", msgs)
    p = b.replay(inp, tmp_path / "out")
    assert "out of log-time order" in p.stderr, p.stderr
    got = b.read_mcap(b.bag_file(tmp_path / "out"))
    times = [m[2] for m in got if m[0] in INPUT_TOPICS]
    assert times == sorted(times) and len(times) == len(msgs)
    # Processed in log-time order: the same advice as from the bag written in order.
    in_order = b.read_mcap(b.bag_file(drives("mcap")[1]))
    assert [m[:4] for m in got if m[0] in b.OUTPUTS] == [
        m[:4] for m in in_order if m[0] in b.OUTPUTS]


# --- a replay killed or interrupted part-way -------------------------------------------


def start_and_wait_for(sim_bag, out, fraction, full_size, *extra):
    """Starts a replay of the simulated drive and returns it once its output file holds
    `fraction` of the full output's bytes."""
    proc = subprocess.Popen([str(b.BIN), "replay", str(sim_bag), "-o", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    f = out / f"{out.name}_0.mcap"
    deadline = time.monotonic() + 60
    while not (f.exists() and f.stat().st_size >= fraction * full_size):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the replay wrote too little"
        time.sleep(0.05)
    return proc


def file_order(path):
    return [(m[0], m[2], m[3]) for m in b.read_mcap(path)]


def test_sigkill_leaves_a_readable_prefix(sim_bag, sim_replay, tmp_path):
    full = b.bag_file(sim_replay[0])
    out = tmp_path / "killed"
    proc = start_and_wait_for(sim_bag, out, 0.3, full.stat().st_size)
    proc.kill()
    proc.communicate()
    partial = out / "killed_0.mcap"
    msgs, end = b.read_mcap_stream(partial)
    assert end is not None  # the chunk being written when killed, unfinished
    assert len(msgs) > 500 and all(m[4] is not None for m in msgs)
    # Every complete chunk: the messages of the full replay, in order, up to some point.
    assert [(m[0], m[2], m[3]) for m in msgs] == file_order(full)[:len(msgs)]


def test_sigint_finishes_the_bag(sim_bag, sim_replay, tmp_path):
    full = b.bag_file(sim_replay[0])
    out, summary = tmp_path / "stopped", tmp_path / "summary.json"
    proc = start_and_wait_for(sim_bag, out, 0.3, full.stat().st_size,
                              "--summary-json", str(summary))
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert "interrupted" in stderr
    assert json.loads(summary.read_text())["interrupted"] is True
    got = b.read_rosbags(out)
    assert 500 < len(got) < len(file_order(full))
    with AnyReader([out]) as r:
        assert {t: i.msgcount for t, i in r.topics.items()} == Counter(m[0] for m in got)
    ordered = file_order(out / "stopped_0.mcap")
    assert ordered == file_order(full)[:len(ordered)]
