"""A probe on a test's ROS domain: a node of the test process, as an outside tool would be."""

from contextlib import contextmanager
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor


@contextmanager
def probe(domain_id):
    """Yield (node, spin) on the domain: a node of this test process, outside the package."""
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin(seconds, until=None):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
            if until is not None and until():
                return True
        return False

    try:
        yield node, spin
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
