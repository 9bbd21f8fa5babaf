"""obm's Fast DDS profile (obm_msgs_py.middleware) and the end-of-run acknowledgement wait
(obm_msgs_py.nodeutil.flush_publishers): the profile is what Fast DDS parses (a fresh process, its own
XML parser's errors as the check), the user's profile wins, and the wait really waits for a reader that
cannot acknowledge (a stopped process) and returns once it has every message."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
from livekit import HANG, wait_until
from rosdomain import reserve

from obm_msgs_py import middleware

NODE = "import obm_msgs_py, rclpy; rclpy.init(); rclpy.create_node('profile_check'); rclpy.shutdown(); print('ok')"


def test_configure_names_the_profile_unless_the_user_named_one():
    env = {}
    assert middleware.configure(env) == str(middleware.PROFILE)
    assert env == dict.fromkeys(middleware.ENV_VARS, str(middleware.PROFILE))
    mine = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"}
    assert middleware.configure(mine) is None and mine == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"}
    # the import did it in this process (and so in every child it starts)
    assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] in (str(middleware.PROFILE), os.environ.get("FASTDDS_DEFAULT_PROFILES_FILE"))


def test_the_profile_sets_the_heartbeat_it_documents():
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    writer = ET.parse(middleware.PROFILE).getroot().find("f:profiles/f:data_writer", ns)
    assert writer.get("is_default_profile") == "true"
    hb = writer.find("f:times/f:heartbeatPeriod", ns)
    assert int(hb.find("f:sec", ns).text) + int(hb.find("f:nanosec", ns).text) * 1e-9 == middleware.HEARTBEAT_PERIOD_S


def _fresh_node(profile: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(reserve("middleware")))
    for v in middleware.ENV_VARS:
        env[v] = profile
    return subprocess.run([sys.executable, "-c", NODE], env=env, capture_output=True, text=True, timeout=HANG)


def test_fast_dds_parses_the_profile(tmp_path):
    good = _fresh_node(str(middleware.PROFILE))         # Fast DDS logs on stdout
    assert good.stdout.strip() == "ok" and "XMLPARSER" not in good.stdout + good.stderr, good.stdout + good.stderr
    # the control: the check sees Fast DDS's parser errors (Fast DDS 2.x spells it heartbeatPeriod)
    bad = tmp_path / "bad.xml"
    bad.write_text(middleware.PROFILE.read_text().replace("heartbeatPeriod", "heartbeat_period"))
    out = _fresh_node(str(bad))
    assert "XMLPARSER" in out.stdout + out.stderr


READER = """
import sys, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt32
rclpy.init()
node = rclpy.create_node("flush_reader")
got = []
sub = node.create_subscription(UInt32, "/obm_test/flush", lambda m: got.append(m.data),
                               QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
while sub.get_publisher_count() < 1:
    rclpy.spin_once(node, timeout_sec=0.05)
print("matched", flush=True)
while len(got) < int(sys.argv[1]):
    rclpy.spin_once(node, timeout_sec=0.05)
print(" ".join(map(str, got)), flush=True)
rclpy.shutdown()
"""


def _stopped(pid: int) -> bool:
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()[0] == "T"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_flush_waits_for_a_reader_that_cannot_acknowledge():
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import UInt32

    from obm_msgs_py.nodeutil import flush_publishers
    did = reserve("flush")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(did))
    n = 20
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=did)
    reader = subprocess.Popen([sys.executable, "-c", READER, str(n)], env=env, stdout=subprocess.PIPE, text=True)
    try:
        node = rclpy.create_node("flush_writer", context=ctx)
        pub = node.create_publisher(UInt32, "/obm_test/flush", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        assert reader.stdout.readline().strip() == "matched"         # the reader's side is paired
        wait_until(lambda: pub.get_subscription_count() == 1, "the writer's side of the pairing")
        reader.send_signal(signal.SIGSTOP)
        wait_until(lambda: _stopped(reader.pid), "the reader process to stop")
        for i in range(n):
            pub.publish(UInt32(data=i))
        assert flush_publishers([node], timeout=0.5) == ["/obm_test/flush"]      # nobody can acknowledge
        reader.send_signal(signal.SIGCONT)
        assert flush_publishers([node], timeout=HANG) == []
        out, _ = reader.communicate(timeout=HANG)
        assert out.split() == [str(i) for i in range(n)]             # every message, in order
    finally:
        if reader.poll() is None:
            reader.send_signal(signal.SIGCONT)
            reader.kill()
            reader.wait()
        ctx.try_shutdown()
