"""The one QoS definition (fst_ros.msgs.topics) against rclpy: profiles and the graph's view."""
import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

from fst_ros.bag import normalize_qos
from fst_ros.msgs import topics
from fst_ros.ros import qos


def test_rclpy_profiles_are_the_documented_ones():
    assert qos.OUTPUT_QOS == QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                        reliability=ReliabilityPolicy.RELIABLE)
    assert qos.CLOCK_QOS == QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                       reliability=ReliabilityPolicy.BEST_EFFORT)
    assert qos.input_qos('best_effort') == QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert qos.input_qos('reliable') == QoSProfile(
        history=HistoryPolicy.KEEP_ALL, depth=100, reliability=ReliabilityPolicy.RELIABLE)


@pytest.mark.parametrize('qos_map', [
    topics.DEFAULT_QOS,
    topics.qos_map(depth=7, reliability='best_effort', durability='transient_local'),
    dict(topics.qos_map(), deadline={'sec': 2, 'nsec': 500}, lifespan={'sec': 0, 'nsec': 9}),
    topics.CLOCK_QOS,
], ids=['default', 'best_effort_transient_local', 'deadline_lifespan', 'clock'])
def test_map_to_profile_and_back_is_lossless(qos_map):
    assert normalize_qos(qos.qos_profile(qos_map)) == [qos_map]


@pytest.mark.ros
@pytest.mark.parametrize('qos_map', [
    topics.DEFAULT_QOS,
    topics.qos_map(depth=7, reliability='best_effort', durability='transient_local'),
    dict(topics.qos_map(), deadline={'sec': 2, 'nsec': 500}),
], ids=['default', 'best_effort_transient_local', 'deadline'])
def test_as_offered_is_what_the_graph_reports(ros, qos_map):
    """What rosbag2 records for a publisher (and the bundled bags and the replay write)."""
    name = f'/qos_probe_{abs(hash(str(qos_map))) % 10**6}'
    ros.client.create_publisher(Float64, name, qos.qos_profile(qos_map))
    assert ros.wait_for(lambda: ros.client.get_publishers_info_by_topic(name))
    seen = [normalize_qos(i.qos_profile)[0]
            for i in ros.client.get_publishers_info_by_topic(name)]
    assert seen == [topics.as_offered(qos_map)]


def test_sensor_qos_of_the_bundled_bags_is_the_graph_form_of_a_default_publisher():
    assert topics.SENSOR_QOS == topics.as_offered(topics.DEFAULT_QOS)
    assert topics.SENSOR_QOS['history'] == 'unknown' and topics.SENSOR_QOS['depth'] == 0
    assert topics.SENSOR_QOS['deadline'] == topics.INFINITE == {'sec': 9223372036,
                                                                 'nsec': 854775807}
