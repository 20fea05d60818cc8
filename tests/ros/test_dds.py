"""rclpy really works in the test environment: two processes talk over DDS, domains isolate."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

PEER = str(Path(__file__).with_name('dds_peer.py'))
pytestmark = pytest.mark.ros


def _start(role, count, timeout, domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    return subprocess.Popen([sys.executable, PEER, role, str(count), str(timeout)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_publish_and_receive_between_two_processes(ros_domain_id):
    listener = _start('listener', 10, 30, ros_domain_id)
    talker = _start('talker', 10, 30, ros_domain_id)
    out, err = listener.communicate(timeout=60)
    assert listener.returncode == 0, err
    assert [float(v) for v in out.split()] == [float(i) for i in range(10)]
    talker.communicate(timeout=60)
    assert talker.returncode == 0


def test_other_domain_receives_nothing(ros_domain_id, ros_domain_id_factory):
    other = ros_domain_id_factory()
    assert other != ros_domain_id
    # the talker gives up (rc 4) when nobody subscribes in its own domain
    listener = _start('listener', 1, 4, other)
    talker = _start('talker', 1, 4, ros_domain_id)
    out, _ = listener.communicate(timeout=30)
    talker.communicate(timeout=30)
    assert listener.returncode == 3 and out.strip() == ''
    assert talker.returncode == 4
