"""The sample guard, and the loop with glitched, stuck and missing samples (no ROS)."""

import math

import numpy as np
import pytest
from sma_laguerre_control import analysis
from sma_laguerre_control.core.identification import DirectionalForgettingRLS
from sma_laguerre_control.core.loop import ClosedLoop, LoopSettings, profile
from sma_laguerre_control.core.sample_guard import BAD, FAULT, GOOD, GuardSettings, SampleGuard
from sma_laguerre_control.experiments.runs import make_plant, Spec


def test_glitches_are_bad_and_replaced_by_the_last_good_sample():
    guard = SampleGuard()
    assert guard.check(1e-3, 1.0) == GOOD
    for y in (math.nan, math.inf, 10.0, -1.0, 1e308, 3e-3):  # the last: a jump
        assert guard.check(y, 1.0) == BAD, y
        assert guard.measurement == 1e-3 and guard.applied == 1.0
    assert guard.check(1e-3 + 5e-6, 1.5) == GOOD
    assert guard.applied == 1.5 and guard.bad_samples == 6 and guard.faults == 0
    assert guard.check(1e-3, math.nan) == BAD and guard.applied == 1.5  # a corrupt effort


def test_the_jump_bound_grows_with_the_samples_since_the_last_good_one():
    guard = SampleGuard(GuardSettings(max_step=1e-4))
    guard.check(0.0, 0.0)
    assert guard.check(10.0, 0.0) == BAD
    assert guard.check(1.5e-4, 0.0) == GOOD  # two samples since the last good one: 2e-4


def test_consecutive_bad_samples_are_a_sensor_fault_until_good_ones_return():
    guard = SampleGuard(GuardSettings(fault_samples=5, recovery_samples=3))
    guard.check(1e-3, 1.0)
    states = [guard.check(math.nan, 1.0) for _ in range(6)]
    assert states == [BAD] * 4 + [FAULT, FAULT] and guard.fault and guard.faults == 1
    # the wire moved meanwhile: recovery needs 3 samples consistent with the one before each
    values = (3e-3, 3e-3 + 1e-6, 3e-3 + 2e-6, 3e-3 + 3e-6)
    assert [guard.check(y, 0.0) for y in values] == [FAULT, FAULT, FAULT, GOOD]
    assert not guard.fault and guard.measurement == values[-1]


def test_a_stuck_sensor_is_a_fault_only_while_the_input_moves():
    guard = SampleGuard(GuardSettings(stuck_time=0.1, stuck_input=0.5), dt=1e-3)
    for k in range(300):  # constant input: identical values are a wire at rest
        assert guard.check(1e-3, 1.0) == GOOD
    result = [guard.check(1e-3, 1.0 + k * 0.01) for k in range(200)]
    assert FAULT in result and guard.stuck_faults == 1
    assert guard.check(1e-3, 0.0) == FAULT  # the stuck value does not end the fault
    for k in range(GuardSettings().recovery_samples):
        state = guard.check(1e-3 + (k + 1) * 1e-6, 0.0)
    assert state == GOOD


def test_settings_that_make_no_sense_are_refused_with_the_name():
    with pytest.raises(ValueError, match='measurement_min'):
        SampleGuard(GuardSettings(measurement_min=1.0, measurement_max=0.0))
    with pytest.raises(ValueError, match='max_step'):
        SampleGuard(GuardSettings(max_step=0.0))


def test_the_identifier_skips_a_priori_errors_beyond_its_bound_and_resets_after_many():
    rls = DirectionalForgettingRLS(2)
    rls.error_bound = 0.01
    before = rls.weights.copy()
    assert rls.update_or_reset(np.array([1.0, 0.5]), 5.0) is None  # a 5 m error: skipped
    np.testing.assert_array_equal(rls.weights, before)
    assert rls.outliers == 1
    for _ in range(98):
        assert rls.update_or_reset(np.array([1.0, 0.5]), 5.0) is None
    assert rls.update_or_reset(np.array([1.0, 0.5]), 5.0) is not None  # the 100th: reset
    assert rls.update_or_reset(np.array([1.0, 0.5]), 1e-3) is None


class Faulty:
    """Rig A through its sensor, with sensor faults injected at given samples."""

    def __init__(self, glitches=(), stuck=None, value=10.0):
        self.plant = make_plant(Spec('guard', 'guard'))
        self.glitches = set(glitches)
        self.stuck = stuck
        self.value = value
        self.k = 0
        self.last = 0.0

    def step(self, u, dt):
        y = self.plant.step(u, dt)
        k = self.k
        self.k += 1
        if k in self.glitches:
            return self.value
        if self.stuck is not None and self.stuck[0] <= k < self.stuck[1]:
            return self.last
        self.last = y
        return y


REFERENCE = np.repeat([2e-3, 1e-3], 30_000)


@pytest.mark.slow
@pytest.mark.parametrize('name, tolerance', [('paper', 2.0), ('robust', 0.1)])
def test_one_glitched_sample_changes_next_to_nothing(name, tolerance):
    """
    One y = 1e308 (or 10 m) leaves the run as it was, in both profiles.

    Before the guard, one y = 1e308 left weights of 1e308 and the safe command for ever (paper
    profile), and a 10 m glitch over ROS drove the wire to 3 V for good. The held command
    perturbs the paper's loop, which is that sensitive to anything (another sensor seed moves
    its MO by 1.6 points); the robust loop's criteria move by under 0.1 points.
    """
    clean = ClosedLoop(profile(name)).run(Faulty(), REFERENCE)
    for value in (1e308, 10.0):
        loop = ClosedLoop(profile(name))
        glitched = loop.run(Faulty(glitches=[10_000], value=value), REFERENCE)
        assert loop.guard.bad_samples == 1 and loop.guard.faults == 0
        assert np.all(np.isfinite(glitched.weights))
        assert np.all((glitched.command >= 0.0) & (glitched.command <= 3.0))
        output = glitched.output.copy()
        output[10_000] = output[9_999]  # the criteria of the wire, not of the glitch itself
        a = analysis.means(analysis.steps(clean.time, REFERENCE, clean.output))
        b = analysis.means(analysis.steps(glitched.time, REFERENCE, output))
        for criterion in ('MO', 'MSSE', 'MOS'):
            assert getattr(b, criterion) == pytest.approx(getattr(a, criterion), abs=tolerance)
        assert b.unsettled == a.unsettled
        tail = slice(-5000, None)
        assert np.mean(glitched.output[tail]) == pytest.approx(1e-3, rel=0.05)


@pytest.mark.slow
def test_a_stuck_sensor_cuts_the_voltage_and_control_resumes_when_it_moves_again():
    """
    The sensor sticks at the step from 2 to 1 mm: the command moves, the reading does not.

    (Stuck at a steady state, with a steady command, it cannot be told from a wire at rest.)
    """
    loop = ClosedLoop(LoopSettings())
    plant = Faulty(stuck=(30_000, 35_000))
    fault, command, output = [], [], []
    u = loop.command
    for r in REFERENCE:
        output.append(plant.plant.rig.displacement)
        u = loop.step(plant.step(u, 1e-3), r)
        fault.append(loop.guard.fault)
        command.append(u)
    fault, command = np.array(fault), np.array(command)
    assert loop.guard.stuck_faults == 1 and loop.guard.faults == 1
    start = int(np.argmax(fault))
    end = start + int(np.argmin(fault[start:]))
    assert 30_000 < start <= 31_000  # stuck_time 0.5 s once the input has moved 0.5 V
    assert 35_000 < end <= 35_000 + 2 * GuardSettings().recovery_samples  # it moves again
    assert np.all(command[start:end] == 0.0)  # 0 V while the sensor is stuck
    assert np.mean(output[-5000:]) == pytest.approx(1e-3, rel=0.05)  # and it tracks again


@pytest.mark.slow
def test_the_guard_changes_nothing_on_a_clean_run():
    """The defaults never fire on rig A's clean sensor: the loop is bit for bit as before."""
    loop = ClosedLoop(LoopSettings())
    loop.run(Faulty(), REFERENCE)
    assert loop.guard.bad_samples == 0 and loop.identifier.outliers == 0
