"""Test settings: ROS traffic of the tests never leaves this machine."""

import os

# The child processes get it from graph.isolated_environment; this covers the probe nodes
# created in the test process itself, whoever runs pytest.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
