"""
Judging a run: the paper's criteria, bags read back, damaged bags recovered (ROS-free).

``criteria``
    Per-step overshoot, settling time, steady-state error, oscillation (``steps``, ``means``)
    and command chatter; ``whole_run``: RMS, peak and integrated error, saturated share;
    ``electrical_energy``: the energy put into the wire, J; ``wire_energy``: that of several
    wires from their voltages.
``bags``
    ``read_bag``: a rosbag2 bag (mcap or sqlite3) as aligned arrays (``BagSignals``);
    ``read_joints``: a bag of several joints (``HandSignals``, a BagSignals per joint),
    ``bag_joints`` to tell them apart; ``write_csv``, ``write_joints_csv``: those signals per
    sample as CSV.
``frequency``
    Amplitude ratio and phase lag from a sine or a chirp reference (``sine_response``,
    ``chirp_response``) and the -3 dB ``bandwidth``.
``figure``
    ``overview``: one figure of a run (output and reference, command, weights, sign condition);
    ``overview_joints``: one of several joints, a row per joint.
``reindex``
    ``recover``: a bag whose recorder died, made whole again.

The names of ``criteria``, ``bags``, ``frequency`` and ``figure`` are re-exported here
(``analysis.read_bag``).
"""

from .bags import (
    bag_joints, BagError, BagSignals, EXPECTED_TYPES, HAND_EXPECTED_TYPES, HandSignals,
    read_bag, read_joints, REFERENCE_RANGE, topic_name, write_csv, write_joints_csv)
from .criteria import (
    Chatter, chatter, electrical_energy, Energy, json_safe, Means, means, moving_average, Step,
    steps, table, whole_run, WholeRun, wire_energy, WireEnergy)
from .figure import overview, overview_joints, SignMargins
from .frequency import (
    bandwidth, chirp_response, fit_window, HALF_POWER, interpolate, Response, sine_response)

__all__ = ['bag_joints', 'BagError', 'BagSignals', 'bandwidth', 'chatter', 'Chatter',
           'chirp_response', 'electrical_energy', 'Energy', 'EXPECTED_TYPES', 'fit_window',
           'HALF_POWER', 'HAND_EXPECTED_TYPES', 'HandSignals', 'interpolate', 'json_safe',
           'means', 'Means', 'moving_average', 'overview', 'overview_joints', 'read_bag',
           'read_joints', 'REFERENCE_RANGE', 'Response', 'sine_response', 'SignMargins', 'Step',
           'steps', 'table', 'topic_name', 'whole_run', 'WholeRun', 'wire_energy',
           'WireEnergy', 'write_csv', 'write_joints_csv']
