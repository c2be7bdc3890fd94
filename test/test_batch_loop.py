"""
The hand's offline loop (core/joints.py): joint k of a JointsLoop is ClosedLoop, to the bit.

Each test runs a JointsLoop of K joints with their own poles, priors, gain signs and limits
against K independent first-order plants, and each joint's ClosedLoop against its own plant,
and compares every recorded signal bit for bit (``same``).
"""

import dataclasses
import math
import tracemalloc

import numpy as np
import pytest

from sma_laguerre_control.core.joints import check_hand, HAND_WIDE, JointsLoop
from sma_laguerre_control.core.loop import ClosedLoop, LoopSettings, profile
from sma_laguerre_control.core.sample_guard import GuardSettings
from sma_laguerre_control.plant import FirstOrderPlant, FirstOrderPlants

DT = 1e-3
SIGNALS = ('output', 'command', 'weights', 'phi', 'prediction_error', 'status')


def same(a, b):
    """Return whether two arrays are equal to the bit (floats: their bit patterns)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == 'f':
        return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))
    return np.array_equal(a, b)


def hand(k, seed, name='robust', **changes):
    """Return K settings and K plants: each joint its own pole, gain, sign and limits."""
    rng = np.random.default_rng(seed)
    settings, plants = [], []
    for j in range(k):
        sign = -1.0 if j % 4 == 3 else 1.0
        gain = float(rng.uniform(0.6e-3, 2e-3))
        tau = float(rng.uniform(0.5, 6.0))
        high = float(rng.uniform(2.0, 3.5))
        # a joint of negative gain reaches the (positive) references with negative voltages
        joint = {'voltage_max': high, 'voltage_min': -high if sign < 0 else 0.0,
                 'gain_sign': sign}
        if name == 'robust':
            joint.update(laguerre_time_constant=tau * float(rng.uniform(0.7, 1.5)),
                         static_gain=sign * gain * float(rng.uniform(0.5, 2.0)))
        else:
            joint.update(laguerre_pole=float(rng.uniform(0.85, 0.95)),
                         initial_weights=[sign * float(rng.uniform(0.5e-3, 2e-3)), 0, 0, 0, 0])
        settings.append(profile(name, **{**joint, **changes}))
        plants.append({'gain': sign * gain, 'time_constant': tau, 'noise_std': 2e-6, 'seed': j})
    return settings, plants


def staircase(samples, k, seed, hold=3000, low=0.3e-3, high=3e-3):
    """Return a reference of random steps per joint, (samples, K)."""
    rng = np.random.default_rng(seed)
    levels = rng.uniform(low, high, (samples // hold + 1, k))
    return np.repeat(levels, hold, axis=0)[:samples]


def assert_joints_are_closed_loops(settings, plants, reference, guards=None, make_plant=None):
    """Run both; assert joint k of the JointsLoop is ClosedLoop k to the bit; return both."""
    make_plant = make_plant or (lambda j: FirstOrderPlant(**plants[j]))
    loop = JointsLoop(settings, DT, guards)
    result = loop.run(FirstOrderPlants([make_plant(j) for j in range(len(settings))]), reference)
    singles = []
    for j, joint in enumerate(settings):
        single = ClosedLoop(joint, DT, None if guards is None else guards[j])
        expected = single.run(make_plant(j), reference[:, j])
        got = result.joint(j)
        for name in SIGNALS:
            assert same(getattr(got, name), getattr(expected, name)), (j, name)
        assert loop.identifier_resets[j] == single.identifier_resets
        assert loop.identifier.projections[j] == single.identifier.projections
        assert loop.identifier.outliers[j] == single.identifier.outliers
        assert loop.guards[j].bad_samples == single.guard.bad_samples
        singles.append(single)
    return loop, result, singles


@pytest.mark.slow
@pytest.mark.parametrize('k, name, changes', [
    (3, 'robust', {}),
    (4, 'robust', {'model_input': 'squared', 'prediction_horizon': 10}),
    (5, 'robust', {'hold_command': False, 'control_weight': 1e-4}),
    (3, 'robust', {'algorithm': 'exponential', 'forgetting_factor': 0.99}),
    (4, 'paper', {}),
])
def test_each_joint_of_the_hand_is_its_closed_loop_to_the_bit(k, name, changes):
    settings, plants = hand(k, seed=k, name=name, **changes)
    reference = staircase(12_000, k, seed=k)
    loop, result, singles = assert_joints_are_closed_loops(settings, plants, reference)
    assert loop.identifier.projections.sum() > 0 or name == 'paper'
    assert result.weights.shape == (12_000, k, 5) and result.time.shape == (12_000,)
    np.testing.assert_array_equal(result.saturated_share,
                                  [r.saturated_share for r in (result.joint(j)
                                                               for j in range(k))])


@pytest.mark.slow
def test_ten_joints_for_a_minute_are_ten_closed_loops_to_the_bit():
    """Ten single wires with their own plants and settings, 60 s, steps up and down."""
    settings, plants = hand(10, seed=10)
    reference = staircase(60_000, 10, seed=10, hold=5000)
    loop, _, _ = assert_joints_are_closed_loops(settings, plants, reference)
    assert np.count_nonzero(loop.identifier.projections) >= 8


class Faulty:
    """A plant whose measurements are glitched, lost and stuck at given samples."""

    def __init__(self, plant, glitches=(), lost=(), stuck=None):
        self.plant = plant
        self.glitches, self.lost, self.stuck = set(glitches), set(lost), stuck
        self.k = 0
        self.last = 0.0

    def step(self, u, dt):
        y = self.plant.step(u, dt)
        k = self.k
        self.k += 1
        if k in self.glitches:
            return 10.0
        if k in self.lost:
            return math.nan
        if self.stuck is not None and self.stuck[0] <= k < self.stuck[1]:
            return self.last
        self.last = y
        return y


@pytest.mark.slow
def test_a_glitch_or_a_sensor_fault_in_one_joint_changes_nothing_in_the_others():
    settings, plants = hand(4, seed=21)
    reference = staircase(20_000, 4, seed=21)
    guards = [GuardSettings(), GuardSettings(stuck_time=0.2), GuardSettings(), GuardSettings()]
    faults = {'glitches': [3000, 3001, 7000], 'lost': list(range(9000, 9030)),
              'stuck': (14_900, 15_600)}  # over a step: the command moves, y does not

    def faulty(j):
        plant = FirstOrderPlant(**plants[j])
        return Faulty(plant, **faults) if j == 1 else plant

    clean = JointsLoop(settings, DT, guards).run(
        FirstOrderPlants([FirstOrderPlant(**p) for p in plants]), reference)
    loop, result, singles = assert_joints_are_closed_loops(settings, plants, reference, guards,
                                                           make_plant=faulty)
    guard = loop.guards[1]
    assert guard.faults == 2 and guard.stuck_faults == 1 and guard.bad_samples > 30
    for j in (0, 2, 3):
        assert loop.guards[j].bad_samples == 0
        for name in SIGNALS:
            assert same(getattr(result, name)[:, j], getattr(clean, name)[:, j]), (j, name)
    assert not same(result.command[:, 1], clean.command[:, 1])


def test_a_joint_that_does_not_identify_keeps_its_prior():
    settings, plants = hand(3, seed=5)
    settings[1] = dataclasses.replace(settings[1], identify=False)
    reference = staircase(5000, 3, seed=5)
    loop, result, _ = assert_joints_are_closed_loops(settings, plants, reference)
    assert same(result.weights[-1, 1], loop.identifier.weights[1])
    assert same(loop.identifier.weights[1], loop.identifier.initial_weights[1])
    assert not same(result.weights[-1, 0], result.weights[0, 0])


def alternative(name):
    """Return a value of a hand-wide setting other than the robust profile's."""
    return {'laguerre_order': 4, 'model_period': 0.02, 'average_output': False,
            'hold_command': False, 'algorithm': 'exponential', 'forgetting_factor': 0.6,
            'dead_zone': 1e-2, 'initial_covariance': 1e4, 'projection': 'none',
            'projection_floor': 0.02, 'static_gain_floor': 0.2, 'leakage': 0.0,
            'identification_error_bound': None, 'model_input': 'squared',
            'prediction_horizon': 5, 'control_weight': 1e-4}[name]


@pytest.mark.parametrize('name', HAND_WIDE)
def test_a_hand_wide_setting_that_differs_is_refused_by_name(name):
    settings = [LoopSettings(), LoopSettings(**{name: alternative(name)}), LoopSettings()]
    with pytest.raises(ValueError, match=f'^{name} must be the same for every joint'):
        JointsLoop(settings)


def test_per_joint_settings_may_differ_and_bad_ones_are_refused_as_for_one_joint():
    check_hand([LoopSettings(), LoopSettings(laguerre_time_constant=2.0, static_gain=-1e-3,
                                             gain_sign=-1.0, voltage_min=-1.0,
                                             voltage_max=2.0)])
    check_hand([LoopSettings(laguerre_pole=0.99, laguerre_time_constant=None,
                             static_gain=None, initial_weights=[1e-3, 0, 0, 0, 0])])
    for bad, match in (({'static_gain': -1e-3}, 'right side'),
                       ({'laguerre_pole': 0.9}, 'exactly one of laguerre_pole'),
                       ({'voltage_max': -1.0}, 'limits'), ({'gain_sign': 0.5}, 'gain_sign')):
        with pytest.raises(ValueError, match=match):
            ClosedLoop(LoopSettings(**bad))
        with pytest.raises(ValueError, match=match):
            JointsLoop([LoopSettings(), LoopSettings(**bad)])
    with pytest.raises(ValueError, match='at least one joint'):
        JointsLoop([])
    with pytest.raises(ValueError, match='guard settings'):
        JointsLoop([LoopSettings()] * 2, DT, [GuardSettings()])
    with pytest.raises(ValueError, match='sample period'):
        JointsLoop([LoopSettings()], 0.0)


def test_wrong_shapes_are_refused():
    loop = JointsLoop([LoopSettings()] * 3)
    for measurements, references in ((np.zeros(2), np.zeros(3)), (np.zeros(3), np.zeros(4)),
                                     ([0.0, 0.0, 0.0], np.zeros(3)),
                                     (np.zeros((3, 1)), np.zeros(3))):
        with pytest.raises(ValueError, match='shape'):
            loop.step(measurements, references)
    with pytest.raises(ValueError, match='references'):
        loop.run(FirstOrderPlants([FirstOrderPlant()] * 3), np.zeros((10, 2)))
    with pytest.raises(ValueError, match='commands'):
        FirstOrderPlants([FirstOrderPlant()] * 3).step(np.zeros(2), DT)


def kept_allocations(step, samples):
    """
    Run ``step(i)`` for i < samples under tracemalloc; return (numpy buffers kept, bytes kept).

    tracemalloc traces numpy's data buffers in a domain of their own: the first figure counts
    those allocated during the run and still alive after it, the second is the growth of all
    the memory traced.
    """
    numpy_only = [tracemalloc.DomainFilter(True, np.lib.tracemalloc_domain)]
    tracemalloc.start()
    try:
        before = len(tracemalloc.take_snapshot().filter_traces(numpy_only).traces)
        size_before, _ = tracemalloc.get_traced_memory()
        for i in range(samples):
            step(i)
        size_after, _ = tracemalloc.get_traced_memory()
        after = len(tracemalloc.take_snapshot().filter_traces(numpy_only).traces)
    finally:
        tracemalloc.stop()
    return after - before, size_after - size_before


@pytest.mark.slow
def test_the_step_allocates_nothing_per_sample():
    """Thousands of steps of ten joints leave no numpy buffer and no memory behind."""
    settings, plants = hand(10, seed=8)
    loop = JointsLoop(settings, DT)
    plant = FirstOrderPlants([FirstOrderPlant(**p) for p in plants])
    reference = staircase(7000, 10, seed=8, hold=500)
    measurements = np.zeros(10)

    def step(i):
        measurements[:] = plant.step(loop.command, DT)
        loop.step(measurements, reference[i])

    for i in range(1000):  # warm up: numpy's caches, the law's views of its inputs
        step(i)
    buffers, growth = kept_allocations(lambda i: step(1000 + i), 6000)
    assert buffers == 0 and growth < 20_000, (buffers, growth)
    assert loop.identifier.projections.sum() > 0  # the projection acted meanwhile
    # the check sees an allocation kept per sample
    kept = []
    buffers, growth = kept_allocations(lambda i: kept.append(np.zeros(10)), 2000)
    assert buffers == 2000 and growth > 2000 * 80
