"""sensor_msgs/JointState (invert/slab_forces): the CDR writer and reader against rclpy and
rosbags, the invert payloads' conventions, the type's schema text and RIHS01 hash."""
import json
import random
import sys
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from fst_ros.bag import message_definition, type_description_hash
from fst_ros.msgs import cdr
from fst_ros.msgs.payloads import invert_payloads
from fst_ros.msgs.topics import INVERT_TOPICS, SLAB_FORCES_TYPE


def _cases(n_cases):
    rng = random.Random(5)
    for _ in range(n_cases):
        n = rng.randint(0, 12)
        names = [f'{"s" * rng.randint(0, 9)}/{k}' for k in range(n)]
        arrays = [[rng.uniform(-2e5, 2e5) for _ in range(n)] if rng.random() < p else []
                  for p in (0.8, 0.3, 0.8)]
        yield rng.randint(0, 2 ** 31 * 10 ** 9 - 1), 'f' * rng.randint(0, 9), names, arrays


def test_joint_state_writer_and_reader_match_rclpy_and_rosbags():
    store = get_typestore(Stores.ROS2_JAZZY)
    for stamp, frame, names, (pos, vel, eff) in _cases(300):
        data = cdr.joint_state(stamp, frame, names, pos, vel, eff)
        msg = deserialize_message(data, JointState)
        assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == stamp
        assert msg.header.frame_id == frame and list(msg.name) == names
        assert (list(msg.position), list(msg.velocity), list(msg.effort)) == (pos, vel, eff)
        # rosbags' own serializer gives these bytes exactly (zero padding)
        assert bytes(store.serialize_cdr(store.deserialize_cdr(data, SLAB_FORCES_TYPE),
                                         SLAB_FORCES_TYPE)) == data
        # rmw's bytes (with some bytes of slack after the message) read back the same
        theirs = serialize_message(msg)
        assert theirs[:4] == data[:4] and len(theirs) >= len(data)
        assert cdr.read_joint_state(theirs) == (stamp, frame, names, tuple(pos), tuple(vel),
                                                tuple(eff))
        assert cdr.joint_state(stamp, frame, names, pos, vel, eff) == data   # deterministic


def test_invert_payloads_are_z_up_and_sum():
    from fst_ros.predict.invert import InvertLoad
    from fst_ros.predict.results import Output
    load = InvertLoad(('A/3', 'A/4'), np.array([468.0, 474.0]), np.array([9.0e4, 1.7e4]),
                      1.07e5, 'A')
    out = Output(7 * 10 ** 9 + 3, 470.0, 20.0, 1.08e5, 1e-3, 2.0, 0, 'A', invert=load)
    slabs, total = invert_payloads(out, 'track')
    js = deserialize_message(slabs, JointState)
    assert list(js.name) == ['A/3', 'A/4'] and list(js.position) == [468.0, 474.0]
    assert list(js.effort) == [-9.0e4, -1.7e4] and list(js.velocity) == []
    assert js.header.frame_id == 'track' and js.header.stamp.nanosec == 3
    from geometry_msgs.msg import WrenchStamped
    w = deserialize_message(total, WrenchStamped)
    assert w.wrench.force.z == -1.07e5 and w.wrench.force.x == 0.0
    out.invert = None
    assert invert_payloads(out, 'track') is None


def test_joint_state_schema_and_type_hash_are_the_installed_ones():
    assert INVERT_TOPICS['invert/slab_forces'].type == SLAB_FORCES_TYPE
    share = Path(sys.prefix) / 'share' / 'sensor_msgs' / 'msg'
    text = message_definition(SLAB_FORCES_TYPE)
    assert text.startswith((share / 'JointState.msg').read_text())
    assert '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' in text
    assert '\n' + '=' * 80 + '\nMSG: builtin_interfaces/Time\n' in text
    hashes = json.loads((share / 'JointState.json').read_text())['type_hashes']
    want = next(h['hash_string'] for h in hashes if h['type_name'] == SLAB_FORCES_TYPE)
    assert type_description_hash(SLAB_FORCES_TYPE) == want
