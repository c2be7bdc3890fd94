"""
Judging a run: the paper's criteria, bags read back, damaged bags recovered (ROS-free).

``criteria``
    Per-step overshoot, settling time, steady-state error, oscillation (``steps``, ``means``)
    and command chatter; ``whole_run``: RMS, peak and integrated error, saturated share.
``bags``
    ``read_bag``: a rosbag2 bag (mcap or sqlite3) as aligned arrays (``BagSignals``);
    ``write_csv``: those signals per sample as CSV.
``reindex``
    ``recover``: a bag whose recorder died, made whole again.

The names of ``criteria`` and ``bags`` are re-exported here (``analysis.read_bag``).
"""

from .bags import (
    BagError, BagSignals, EXPECTED_TYPES, read_bag, REFERENCE_RANGE, topic_name, write_csv)
from .criteria import (
    Chatter, chatter, json_safe, Means, means, moving_average, Step, steps, table, whole_run,
    WholeRun)

__all__ = ['BagError', 'BagSignals', 'chatter', 'Chatter', 'EXPECTED_TYPES', 'json_safe',
           'means', 'Means', 'moving_average', 'read_bag', 'REFERENCE_RANGE', 'Step', 'steps',
           'table', 'topic_name', 'whole_run', 'WholeRun', 'write_csv']
