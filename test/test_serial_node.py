"""
The plant node's serial backend over DDS, against the device emulator on a pty.

The emulator (``hardware.emulator.Emulator``: rig A behind a pseudo-terminal, the firmware's
rules) runs in this process, so that a test can inject its faults; the nodes run as processes
(``graph.Graph``), as in test_nodes.py. The tracking test runs the emulator in its lockstep
mode (it ticks once each sample has been answered), so that its result does not depend on
the machine's load; the fault tests run it in realtime, as a board.
"""

from dataclasses import replace
import json
import os

from helpers import serial_params
import numpy as np
import pytest
from sma_laguerre_control import analysis
from sma_laguerre_control.analysis import criteria
from sma_laguerre_control.hardware.emulator import Emulator
from sma_laguerre_control.nodes.graph import Graph

pytestmark = [pytest.mark.integration, pytest.mark.ros]
"""Nodes as processes over DDS (not in make check)."""

assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'  # conftest.py sets it

LEVELS = [2.0e-3, 1.0e-3, 3.0e-3, 1.5e-3]
"""The first four levels of sim/references/variable_steps.yaml ..."""
STEP = 10.0
"""... 10 s each (the protocol's are 30 s; rig A settles within 4.5 s): 40 s, 2-3 min here."""
SEEDS = range(5)
"""The simulation backend's sensor-noise seeds: its criteria are a spread, not one number."""


def protocol():
    """Return (time, reference) of the shortened protocol, one sample per ms, to t = 40 s."""
    reference = np.append(np.repeat(LEVELS, int(STEP * 1000)), LEVELS[-1])
    return np.arange(reference.size) * 1e-3, reference


def simulation_criteria(seed):
    """Return the simulation backend's criteria for a seed: the offline closed loop's."""
    from sma_laguerre_control.core.loop import ClosedLoop
    from sma_laguerre_control.experiments.runs import make_plant, Spec
    spec = replace(Spec('graph', 'graph'), seed=seed)
    time, reference = protocol()
    run = ClosedLoop(spec.loop_settings(), 1e-3).run(make_plant(spec), reference)
    return criteria.means(criteria.steps(time, reference, run.output))


def test_the_graph_tracks_the_variable_steps_through_the_serial_backend(tmp_path):
    """
    Through the emulator on a pty, the criteria are within 10 % of the simulation backend's.

    The plant runs apart on its serial backend, the other nodes composed in one process (as a
    small computer beside a board would run them: fewer processes to schedule). The
    simulation backend's graph equals the offline closed loop bit for bit (test_nodes.py),
    so the offline loop stands for it here, over five sensor-noise seeds (its criteria move by
    up to 30 % with the seed). What differs on the serial path is what the shipped board adds:
    the 10-bit ADC (10 um per count), the 8-bit PWM, the duty limit, and the protocol.
    """
    domain = 181
    bag = tmp_path / 'bag'
    with Emulator('single_wire', 'lockstep') as emulator, \
            Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph:
        graph.start_composed({name: {'time_mode': 'lockstep', **params} for name, params in (
            ('recorder', {'output': str(bag), 'use_sim_time': True}),
            ('identifier', {}), ('controller', {}),
            ('reference_generator', {'levels': LEVELS, 'step_duration': STEP}))})
        graph.start('plant', {'time_mode': 'lockstep', 'wait_for_subscribers': 4,
                              'start_delay': 0.5, 'duration': STEP * len(LEVELS),
                              **serial_params(emulator)})
        assert graph.wait('plant', timeout=900.0) == 0, graph.log_tail('plant')
        codes = graph.stop()
        assert all(code == 0 for code in codes.values()), graph.failures(codes)
        ticks = emulator.ticks
    signals = analysis.read_bag(bag)
    time, reference = protocol()
    assert signals.time.size == time.size  # every sample, none lost
    assert ticks >= time.size
    np.testing.assert_allclose(signals.time, time, atol=1e-9)
    np.testing.assert_array_equal(signals.reference, reference)
    assert np.all((signals.applied >= 0.0) & (signals.applied <= 3.0 + 1e-9))
    rows = criteria.steps(signals.time, signals.reference, signals.output)
    serial = criteria.means(rows)
    simulated = [simulation_criteria(seed) for seed in SEEDS]
    print('serial backend (the shipped board, 10-bit ADC):', json.dumps(serial.as_dict()))
    for seed, means in zip(SEEDS, simulated):
        print(f'simulation backend, seed {seed}:', json.dumps(means.as_dict()))
    assert len(rows) == len(LEVELS) and serial.unsettled == 0
    # Criteria are costs: none more than 10 % above the simulation's worst seed; MST within
    # 10 % of the simulation's mean.
    for name in ('MO', 'MSSE', 'MOS'):
        worst = max(getattr(m, name) for m in simulated)
        assert getattr(serial, name) <= 1.1 * worst, (name, getattr(serial, name), worst)
    mst = float(np.mean([m.MST for m in simulated]))
    assert serial.MST == pytest.approx(mst, rel=0.10), (serial.MST, mst)
