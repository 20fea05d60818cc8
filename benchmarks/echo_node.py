"""A minimal rclpy echo node (position -> contact_force), the latency floor for bench_node."""
import rclpy
from geometry_msgs.msg import PointStamped, TwistStamped, WrenchStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy


def main():
    rclpy.init()
    node = rclpy.create_node('echo')
    pub = node.create_publisher(WrenchStamped, 'contact_force', 10)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)

    def echo(msg):
        out = WrenchStamped()
        out.header = msg.header
        pub.publish(out)

    node.create_subscription(PointStamped, 'position', echo, qos)
    node.create_subscription(TwistStamped, 'speed', lambda msg: None, qos)
    try:
        rclpy.spin(node)
    except BaseException:  # noqa: BLE001 - SIGINT/shutdown: just leave
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
