"""QoS profiles of the node's topics (documented in msg_docs/README.md)."""
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

INPUT_DEPTH = 100
#: outputs and diagnostics: reliable keep-last 10 (what default subscribers expect)
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE)
#: /clock as rclpy's TimeSource subscribes it
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT)


def input_qos(reliability):
    """QoS of the input subscriptions: best effort keep-last 100 (default) or reliable keep-all.

    The deep best-effort queue absorbs bursts (e.g. a garbage-collection pause); the reliable
    option keeps every sample (DDS flow control holds a reliable publisher back instead).
    """
    if reliability == 'best_effort':
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=INPUT_DEPTH,
                          reliability=ReliabilityPolicy.BEST_EFFORT)
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=INPUT_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE)
