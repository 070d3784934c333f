"""The node with `nav_msgs/Odometry` as its vehicle-state input (chosen by parameter):
speed from the twist, odometer from the path length of the pose."""
import os
import random
import subprocess
import sys
import time
from pathlib import Path

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

sys.path.insert(0, str(Path(__file__).parent))
import ros_types as r  # noqa: E402
from test_node import BINARY, CLOCK, LATCHED, RELIABLE  # noqa: E402


def test_odometry_input_drives_the_advisor():
    domain = random.randint(201, 230)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    proc = subprocess.Popen(
        [str(BINARY), "node", "--ros-args", "-p", "use_sim_time:=true", "-p", "vehicle_state_type:=nav_msgs/Odometry",
         "-r", "vehicle_state:=/odom"],
        env=env, stderr=subprocess.PIPE, text=True,
    )
    try:
        dp = DomainParticipant(domain)
        odom = DataWriter(dp, Topic(dp, "rt/odom", r.Odometry), qos=RELIABLE)
        stop = DataWriter(dp, Topic(dp, "rt/stop_target", r.StopTarget), qos=RELIABLE)
        clock = DataWriter(dp, Topic(dp, "rt/clock", r.Clock), qos=CLOCK)
        prof = DataReader(dp, Topic(dp, "rt/speed_profile", r.SpeedProfile), qos=LATCHED)
        end = time.monotonic() + 20
        while not (odom.get_matched_subscriptions() and stop.get_matched_subscriptions() and prof.get_matched_publications()):
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < end, "no match"
            time.sleep(0.05)
        time.sleep(0.3)

        def send(t, x, v):
            clock.write(r.Clock(clock=r.stamp(t)))
            time.sleep(0.003)
            odom.write(r.Odometry(header=r.Header(stamp=r.stamp(t), frame_id="odom"),
                                  pose=r.PoseWithCovariance(pose=r.Pose(position=r.Point(x=x))),
                                  twist=r.TwistWithCovariance(twist=r.Twist(linear=r.Vector3(x=v)))))

        # The first inputs are repeated every 2 s until a plan arrives: with volatile
        # durability the first samples after a match can be lost (test_node.Peer.first_profile).
        got = []
        end = time.monotonic() + 10
        resend = 0.0
        while time.monotonic() < end and not got:
            if time.monotonic() >= resend:
                send(10.0, 0.0, 0.0)
                time.sleep(0.05)
                stop.write(r.StopTarget(header=r.Header(stamp=r.stamp(10.0)), stop_id=3, distance_m=150.0, avg_speed_mps=6.0, speed_limit_mps=20.0))
                resend = time.monotonic() + 2.0
            got = [p for p in prof.take(N=10) if p.stop_id == 3 and p.status == "OPTIMAL"]
            time.sleep(0.01)
        assert got, "no plan from Odometry input"
        # 20 m further along at 4 m/s: the re-plan sees 130 m to go from 4 m/s.
        send(10.5, 20.0, 4.0)
        end = time.monotonic() + 10
        p = None
        while time.monotonic() < end and p is None:
            for q in prof.take(N=10):
                if abs(r.secs(q.header.stamp) - 10.5) < 0.15 and q.speeds_mps:
                    p = q
            time.sleep(0.01)
        assert p is not None, "no re-plan"
        assert abs(p.speeds_mps[0] - 4.0) < 1e-6 and abs(p.distances_to_go_m[0] - 130.0) < 1e-6, (p.speeds_mps[:2], p.distances_to_go_m[:2])
    finally:
        proc.send_signal(2)
        proc.wait(10)
