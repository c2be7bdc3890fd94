"""
Test settings: ROS traffic never leaves this machine; every test has a time budget by kind.

A budget (pytest-timeout) turns a hang into a failure with its stacks instead of a stalled
CI run: it guards against hangs and measures nothing (docs/testing.md, "Time budgets"). A
test that starts nodes or talks to them over DDS must be marked ``ros``: the collection
refuses one that is not, and every ``ros`` test runs on one xdist worker, one after the
other (``xdist_group``), so that two graphs never share the two cores.
"""

import os

from helpers import uses_dds
import pytest

# The child processes get it from graph.isolated_environment; this covers the probe nodes
# created in the test process itself, whoever runs pytest.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

UNIT_BUDGET = 60.0
"""Wall-time budget of a unit test (no marker below), s."""
BUDGETS = {'slow': 180.0, 'integration': 600.0, 'colcon': 600.0, 'ros': 600.0, 'sweep': 900.0}
"""Wall-time budget of a test by marker, s: the largest of its markers' applies."""
SCALE = float(os.environ.get('SMA_TEST_BUDGET_SCALE', '1'))
"""Every budget times this (a much slower machine may want 2)."""


def budget(item):
    """Return the time budget of a test item: by its markers, or the unit tests' budget."""
    found = [BUDGETS[m.name] for m in item.iter_markers() if m.name in BUDGETS]
    return max(found, default=UNIT_BUDGET) * SCALE


def pytest_collection_modifyitems(config, items):
    """Give each test its budget and its xdist group; refuse a DDS test not marked ros."""
    unmarked = []
    for item in items:
        ros = item.get_closest_marker('ros') is not None
        function = getattr(item, 'function', None)
        if not ros and function is not None and uses_dds(function):
            unmarked.append(item.nodeid)
        if item.get_closest_marker('timeout') is None:
            item.add_marker(pytest.mark.timeout(budget(item)))
        if ros:
            item.add_marker(pytest.mark.xdist_group('ros'))
    if unmarked:
        raise pytest.UsageError('tests that use DDS must be marked ros: ' + ', '.join(unmarked))
