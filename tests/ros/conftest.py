"""Fixtures for the ROS tests: an isolated rclpy context with a spinning client node."""
import threading
import time

import pytest



class RosHarness:
    """An isolated rclpy context, a client node and an executor spinning in a thread."""

    def __init__(self, domain_id):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.client = rclpy.create_node('test_client', context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.client)
        self.nodes = [self.client]
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def add(self, node):
        """Spin another node (created with context=self.ctx)."""
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def collect(self, msg_type, topic, qos=10):
        """Subscribe the client; returns the list receiving the messages."""
        got = []
        self.client.create_subscription(msg_type, topic, got.append, qos)
        return got

    def wait_for(self, predicate, timeout=10.0):
        """Poll predicate() until true or timeout (s); returns its last value."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(0.01)
        return predicate()

    def close(self):
        """Stop spinning, destroy nodes, shut the context down (teardown order of rclpy#968)."""
        self.executor.shutdown()
        self.thread.join(timeout=5)
        for node in self.nodes:
            node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def ros(ros_domain_id):
    """A running :class:`RosHarness` in an isolated domain."""
    harness = RosHarness(ros_domain_id)
    yield harness
    harness.close()
