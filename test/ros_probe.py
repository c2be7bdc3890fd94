"""A probe on a test's ROS domain: a node of the test process, as an outside tool would be."""

from contextlib import contextmanager
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor


@contextmanager
def probe(domain_id, events=False):
    """
    Yield (node, spin) on the domain: a node of this test process, outside the package.

    ``events``: spin on rclpy's EventsExecutor, which takes less CPU per message than the
    SingleThreadedExecutor (for a probe that shares the process with a realtime emulator).
    """
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('probe', context=context)
    if events:
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor(context=context)
    else:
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


def call(spin, client, request, attempts=3, seconds=10.0):
    """
    Return the response of a service call, asking again if no response comes.

    Right after discovery, Fast DDS may drop a service's response: the server answers before it
    has matched the client's response reader, waits for the match, times out ("failed to send
    response (timeout): client will not receive response"; ros2/rclcpp#2760,
    ros2/rmw_fastrtps#706). Seen here once, in a fresh-clone run. The same request is asked
    again; a server that never answers still fails the test.
    """
    assert client.wait_for_service(timeout_sec=seconds), client.srv_name
    for _ in range(attempts):
        future = client.call_async(request)
        if spin(seconds, future.done):
            return future.result()
        client.remove_pending_request(future)
    raise AssertionError(f'{client.srv_name}: no response to {attempts} requests')
