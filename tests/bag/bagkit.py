"""Shared helpers of the bag tests: the project's message types in a `rosbags`
typestore, bags of a short stop-to-stop drive written by `rosbags`, the replay binary,
and readers of the output through `rosbags` and through `mcap`."""
import math
import os
import subprocess
from pathlib import Path

from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("SPEED_ADVISOR_BIN", ROOT / "target" / "release" / "speed-advisor"))

PKG = "speed_advisor_msgs/msg/"
STOP = PKG + "StopTarget"
STATE = PKG + "VehicleState"
PROFILE = PKG + "SpeedProfile"
ENERGY = PKG + "EnergyPrediction"
FLOAT = "std_msgs/msg/Float64"
ODOM = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/Twist"
OUTPUTS = {"/speed_profile": PROFILE, "/energy_prediction": ENERGY, "/advised_speed": FLOAT}
STATUSES = {
    "OPTIMAL", "CONVERGING", "FALLBACK_PREVIOUS", "FALLBACK_DEFAULT", "UNREACHABLE",
    "NO_TARGET", "STALE", "INVALID_INPUT", "STOP_PASSED", "TIME_WENT_BACKWARDS", "ARRIVED",
}
PLANNED = {"OPTIMAL", "CONVERGING"}

# The drive: a stop 150 m ahead reached in 25 s (average 6 m/s, peak 12 m/s).
DISTANCE_M = 150.0
DURATION_S = 25.0
T0_NS = 1_700_000_000 * 10**9


def typestore():
    """Jazzy's standard types plus the project's, parsed from msg/msg/*.msg."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for p in sorted((ROOT / "msg" / "msg").glob("*.msg")):
        types.update(get_types_from_msg(p.read_text(), PKG + p.stem))
    ts.register(types)
    return ts


TS = typestore()


def _time(t):
    sec = math.floor(t)
    return TS.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t - sec) * 1e9) % 10**9)


def _header(t):
    return TS.types["std_msgs/msg/Header"](stamp=_time(T0_NS * 1e-9 + t), frame_id="base_link")


def drive(t):
    """Distance driven, speed and acceleration at `t` s of the drive."""
    t = min(max(t, 0.0), DURATION_S)
    w = 2 * math.pi / DURATION_S
    v_avg = DISTANCE_M / DURATION_S
    s = v_avg * (t - math.sin(w * t) / w)
    return s, v_avg * (1 - math.cos(w * t)), v_avg * w * math.sin(w * t)


def stop_target(t):
    s, _, _ = drive(t)
    m = TS.types[STOP](
        header=_header(t), stop_id=1, distance_m=DISTANCE_M - s,
        avg_speed_mps=DISTANCE_M / DURATION_S, arrival_time=_time(0.0), speed_limit_mps=15.0,
    )
    return TS.serialize_cdr(m, STOP)


def vehicle_state(t):
    s, v, a = drive(t)
    m = TS.types[STATE](header=_header(t), speed_mps=v, accel_mps2=a, odometer_m=1000.0 + s)
    return TS.serialize_cdr(m, STATE)


def odometry(t):
    import numpy as np

    s, v, _ = drive(t)
    g = TS.types
    vec = g["geometry_msgs/msg/Vector3"]
    pose = g["geometry_msgs/msg/Pose"](
        position=g["geometry_msgs/msg/Point"](x=s * 0.6, y=s * 0.8, z=0.0),
        orientation=g["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    m = g[ODOM](
        header=_header(t), child_frame_id="base_link",
        pose=g["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=g["geometry_msgs/msg/TwistWithCovariance"](
            twist=g[TWIST](linear=vec(x=v, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36),
        ),
    )
    return TS.serialize_cdr(m, ODOM)


def twist(t):
    _, v, _ = drive(t)
    vec = TS.types["geometry_msgs/msg/Vector3"]
    m = TS.types[TWIST](linear=vec(x=v, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0))
    return TS.serialize_cdr(m, TWIST)


def drive_messages(state="vehicle_state", state_topic="/vehicle_state", stop=True):
    """(topic, type, log time ns, CDR) of the drive in log-time order: the stop target at
    the start and then at 1 Hz until 3 s before the stop (50 ms after the state of the same second, so no two
    messages share a log time), the vehicle state at 10 Hz, 2 s past the stop."""
    make, ty = {"vehicle_state": (vehicle_state, STATE), "odometry": (odometry, ODOM),
                "twist": (twist, TWIST)}[state]
    out = []
    for k in range(int((DURATION_S + 2) * 10) + 1):
        t = k / 10
        out.append((state_topic, ty, T0_NS + k * 100_000_000, make(t)))
        if stop and k % 10 == 0 and t <= DURATION_S - 3:
            out.append(("/stop_target", STOP, T0_NS + k * 100_000_000 + 50_000_000, stop_target(t)))
    return out


def write_bag(path, messages, storage="mcap"):
    """Writes `messages` (in the order given) with rosbags' writer, metadata version 9."""
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {}
        for topic, ty, _, _ in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, ty, typestore=TS)
        for topic, _, t, data in messages:
            w.write(conns[topic], t, data)
    return path


def bag_file(path):
    """The one storage file of a bag directory."""
    files = [p for p in Path(path).iterdir() if p.suffix in (".mcap", ".db3")]
    assert len(files) == 1, files
    return files[0]


def run(*args, timeout=120, check=True):
    """Runs the binary; returns the completed process (text output)."""
    p = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=timeout)
    if check:
        assert p.returncode == 0, f"exit {p.returncode}: {p.stderr}"
    return p


def replay(inp, out, *extra, check=True):
    return run("replay", inp, "-o", out, *extra, check=check)


def read_rosbags(path):
    """(topic, type, log time ns, raw bytes, decoded) of every message, by rosbags."""
    out = []
    with AnyReader([Path(path)], default_typestore=TS) as r:
        for c, t, raw in r.messages():
            out.append((c.topic, c.msgtype, t, bytes(raw), r.deserialize(raw, c.msgtype)))
    return out


def read_mcap(path):
    """(topic, schema name, log time ns, raw bytes, decoded) of every message in file
    order, by mcap with mcap_ros2's decoder."""
    out = []
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, ch, m, d in r.iter_decoded_messages(log_time_order=False):
            out.append((ch.topic, schema.name, m.log_time, bytes(m.data), d))
    return out


def read_mcap_stream(path):
    """Like read_mcap, but reading the file as a stream in file order, as far as it is
    readable (for a damaged or unfinished file: up to its last complete chunk); returns
    (messages, the exception that ended the read or None)."""
    out = []
    with open(path, "rb") as f:
        r = NonSeekingReader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        try:
            for schema, ch, m, d in r.iter_decoded_messages(log_time_order=False):
                out.append((ch.topic, schema.name, m.log_time, bytes(m.data), d))
        except Exception as e:  # the end of a damaged file: mcap's own exception types
            return out, e
    return out, None


def raw(messages, topics=None):
    """Sorted (topic, log time, bytes) of messages, optionally of some topics only."""
    return sorted((m[0], m[2], m[3]) for m in messages if topics is None or m[0] in topics)
