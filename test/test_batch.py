"""
The batched core (core/batch.py): each joint equals a one-joint object, to the bit.

Every comparison here is of the bits (``same``: the float64 bit patterns, so that even the sign
of a zero and a NaN count), not a tolerance: the batch takes every dot product and
matrix-vector product through a stacked ``matmul``, which runs the one-joint code's BLAS call
for each joint (core/batch.py, module docstring).
"""

import math

import numpy as np
import pytest

from sma_laguerre_control.core.batch import (
    BatchFront, BatchIdentifier, BatchLaw, BatchModelState)
from sma_laguerre_control.core.control import LawStatus, PredictiveLaw
from sma_laguerre_control.core.identification import OUTLIER_RESET
from sma_laguerre_control.core.joints import make_batch_identifier
from sma_laguerre_control.core.laguerre import laguerre_matrices, LaguerreFilter
from sma_laguerre_control.core.loop import (
    AT_TICK, HOLD, make_identifier, model_pole, profile, SAFE, SampleFront)
from sma_laguerre_control.core.model_rate import ModelState
from sma_laguerre_control.core.sample_guard import BAD, FAULT, GOOD, GuardSettings, SampleGuard

MS = 1_000_000  # ns


def same(a, b):
    """Return whether two float arrays (or numbers) are equal to the bit."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


# The model state ------------------------------------------------------------------------------

def shared_stamps(rng, samples):
    """Stamps of one clock: mostly one period apart, with gaps, jumps ahead and back."""
    stamp, stamps = 0, []
    for _ in range(samples):
        draw = rng.random()
        if draw < 0.01:
            stamp += int(rng.integers(2, 6)) * MS  # missed samples
        elif draw < 0.012:
            stamp += 10**12  # a clock jump ahead
        elif draw < 0.014:
            stamp -= 3 * MS  # and back
        else:
            stamp += MS
        stamps.append(stamp)
    return stamps


@pytest.mark.slow
@pytest.mark.parametrize('mode', ['voltage', 'squared'])
@pytest.mark.parametrize('model_period, average', [(None, False), (0.01, True), (0.005, False)])
def test_the_model_state_is_k_model_states_to_the_bit(mode, model_period, average):
    rng = np.random.default_rng(1)
    poles = [0.9, 0.99, 0.998, 0.5, -0.3]
    batch = BatchModelState(poles, 5, mode, 1e-3, model_period, average)
    singles = [ModelState(LaguerreFilter(a, 5), mode, 1e-3, model_period, average)
               for a in poles]
    ticks = 0
    for stamp in shared_stamps(rng, 5000):
        applied = rng.uniform(-3.0, 3.0, len(poles))
        measurement = rng.normal(0.0, 1e-3, len(poles))
        tick = batch.observe(stamp, applied, measurement)
        ticks += tick
        for j, single in enumerate(singles):
            assert single.observe(stamp, float(applied[j]), float(measurement[j])) == tick
            assert same(batch.state[j], single.state)
            assert same(batch.mean[j], single.mean) and same(batch.output[j], single.output)
    assert batch.missed == singles[0].missed > 0
    assert batch.time_jumps == singles[0].time_jumps > 0
    assert ticks > 400
    for j, single in enumerate(singles):
        assert same(batch.A[j], single.filter.A) and same(batch.B[j], single.filter.B)
    batch.reset()
    assert not batch.state.any() and batch.observe(10**13, applied, measurement)


def test_the_model_state_refuses_wrong_shapes_and_poles():
    batch = BatchModelState([0.9, 0.8], 3, 'voltage', 1e-3)
    for applied, measurement in ((np.zeros(3), np.zeros(2)), (np.zeros(2), np.zeros((2, 1))),
                                 ([0.0, 0.0], np.zeros(2))):
        with pytest.raises(ValueError, match='shape'):
            batch.observe(0, applied, measurement)
    with pytest.raises(ValueError, match='pole'):
        BatchModelState([0.9, 1.0], 3, 'voltage', 1e-3)
    with pytest.raises(ValueError, match='at least one joint'):
        BatchModelState([], 3, 'voltage', 1e-3)
    with pytest.raises(ValueError, match='model period'):
        BatchModelState([0.9], 3, 'voltage', 1e-3, 0.0105)


# The identifier -------------------------------------------------------------------------------

def hand(k, rng, **common):
    """Return K settings with their own poles, priors and gain signs (every third: -1)."""
    return [profile('robust', laguerre_time_constant=float(rng.uniform(0.5, 8.0)),
                    static_gain=float(rng.uniform(0.5e-3, 2e-3)) * (-1 if j % 3 == 0 else 1),
                    gain_sign=-1.0 if j % 3 == 0 else 1.0, **common) for j in range(k)]


def excitation(settings, ticks, rng, dt=1e-3):
    """
    Regressors and outputs of each joint, for the identifiers to disagree with their priors.

    A staircase through each joint's Laguerre filter; the output of a model whose gain
    changes sign and size every 400 ticks (the projection then binds, on one constraint or the
    other or both); some ticks in the dead zone, some outliers, some non-finite samples.
    """
    k, n = len(settings), settings[0].laguerre_order
    filters = [LaguerreFilter(model_pole(s, dt), n) for s in settings]
    regressors = np.empty((ticks, k, n))
    outputs = np.empty((ticks, k))
    u = np.zeros(k)
    for t in range(ticks):
        if t % 400 == 0:
            truth = np.array([s.static_gain * rng.choice([1.0, -0.5, 2.0]) for s in settings])
            shape = rng.normal(0.0, 0.3, (k, n))
            shape[:, 0] = 1.0
        if t % 7 == 0:
            u = rng.uniform(0.0, 3.0, k) * (rng.random(k) < 0.9)
        for j, laguerre in enumerate(filters):
            regressors[t, j] = laguerre.advance(float(u[j]))
        outputs[t] = 0.1 * truth * np.sum(regressors[t] * shape, axis=1)
        outputs[t] += 1e-6 * rng.standard_normal(k)
    quiet = rng.random((ticks, k)) < 0.03  # ||l|| < eta: no forgetting
    regressors[quiet] *= 1e-7
    outliers = rng.random((ticks, k)) < 0.02
    outputs[outliers] += 1.0
    outputs[rng.random((ticks, k)) < 0.003] = math.nan
    regressors[rng.random((ticks, k)) < 0.003, 0] = math.inf
    return regressors, outputs


def step_single(identifier, regressor, y):
    """update_or_reset as ClosedLoop and the node call it: 'reset', 'refused' or None."""
    try:
        error = identifier.update_or_reset(regressor, y)
    except ValueError:
        return 'refused'
    return None if error is None else 'reset'


def assert_rows_equal(batch, singles, what=''):
    """Assert that row j of the batch's state is, to the bit, the single identifier j's."""
    for j, single in enumerate(singles):
        for name in ('weights', 'P', 'R', 'prediction_error'):
            assert same(getattr(batch, name)[j], getattr(single, name)), (what, j, name)
        assert batch.forgot[j] == single.forgot, (what, j)
        assert batch.projected[j] == single.projected, (what, j)
        assert batch.projections[j] == single.projections, (what, j)
        assert batch.outliers[j] == single.outliers, (what, j)


def run_against_singles(settings, regressors, outputs, masks, singles=None):
    """Run the batch and K single identifiers on the same ticks; return both and the counts."""
    batch = make_batch_identifier(settings)
    singles = singles or [make_identifier(s) for s in settings]
    assert_rows_equal(batch, singles, 'start')
    counts = {'reset': np.zeros(len(settings), int), 'refused': np.zeros(len(settings), int)}
    kinds = {'first': 0, 'second': 0, 'both': 0}
    for t, (regressor, y, mask) in enumerate(zip(regressors, outputs, masks)):
        batch.update(regressor, y, mask)
        for j, single in enumerate(singles):
            result = step_single(single, regressor[j], y[j]) if mask[j] else None
            assert batch.reset_now[j] == (result == 'reset'), (t, j)
            assert batch.refused[j] == (result == 'refused'), (t, j)
            if result:
                counts[result][j] += 1
            if mask[j] and single.projected and single.constraint is not None:
                normals, floors = single.constraint
                on = np.abs(normals @ single.weights - floors) <= 1e-9 * np.abs(floors)
                kinds['both' if on.all() else 'first' if on[0] else 'second'] += 1
        assert_rows_equal(batch, singles, t)
    np.testing.assert_array_equal(batch.resets, counts['reset'])
    np.testing.assert_array_equal(batch.refusals, counts['refused'])
    return batch, singles, counts, kinds


@pytest.mark.slow
def test_the_identifier_is_k_identifiers_to_the_bit_dfrls_robust():
    """DF-RLS with leakage, two constraints, the bound; masks, outliers, refusals, resets."""
    rng = np.random.default_rng(7)
    settings = hand(6, rng)
    regressors, outputs = excitation(settings, 4000, rng)
    masks = rng.random((4000, 6)) < 0.9
    masks[1000:1200] = True  # every joint updates: the unmasked path
    batch, singles, counts, kinds = run_against_singles(settings, regressors, outputs, masks)
    # what the run exercised: every branch of the update and of the projection
    assert min(kinds.values()) > 50, kinds
    assert np.all(batch.projections > 0) and np.all(batch.outliers > 0)
    assert counts['reset'].sum() > 0 and counts['refused'].sum() > 0
    assert 'beyond the bound' in ' '.join(batch.reasons)
    assert 'non-finite sample' in ' '.join(batch.reasons)


@pytest.mark.slow
@pytest.mark.parametrize('changes', [
    {'projection': 'none', 'leakage': 0.0, 'identification_error_bound': None},
    {'static_gain_floor': None},  # one constraint
    {'laguerre_order': 1},  # one weight: one constraint
    {'laguerre_order': 2, 'dead_zone': 0.5, 'forgetting_factor': 0.9},
    {'algorithm': 'exponential', 'forgetting_factor': 0.99},
    {'forgetting_factor': 1.0},
])
def test_the_identifier_is_k_identifiers_to_the_bit_in_other_settings(changes):
    rng = np.random.default_rng(11)
    settings = hand(4, rng, **changes)
    regressors, outputs = excitation(settings, 1500, rng)
    masks = rng.random((1500, 4)) < 0.85
    batch, _, _, _ = run_against_singles(settings, regressors, outputs, masks)
    if settings[0].projection != 'none':
        assert batch.projections.sum() > 10


@pytest.mark.slow
@pytest.mark.filterwarnings('ignore:overflow:RuntimeWarning', 'ignore:invalid:RuntimeWarning')
def test_an_overflow_resets_that_joint_only_as_the_single_identifier_does():
    """
    Exponential forgetting at 0.5 along one direction: P overflows in about 1000 updates.

    Joint 1 is excited along e0 only and overflows; the others see a staircase and do not.
    The single identifiers warn on the overflow, and so does the batch.
    """
    rng = np.random.default_rng(3)
    settings = hand(3, rng, algorithm='exponential', forgetting_factor=0.5,
                    identification_error_bound=None)
    regressors, outputs = excitation(settings, 2500, rng)
    outputs = np.nan_to_num(outputs, nan=0.0) % 1.0  # no refusals here
    regressors = np.nan_to_num(regressors, posinf=1.0)
    regressors[:, 1] = 0.0
    regressors[:, 1, 0] = 1.0
    outputs[:, 1] = 1e-4
    masks = np.ones((2500, 3), dtype=bool)
    masks[::5, 2] = False
    batch, _, counts, _ = run_against_singles(settings, regressors, outputs, masks)
    assert counts['reset'][1] >= 2 and counts['reset'][0] == counts['reset'][2] == 0
    assert 'overflowed' in batch.reasons[1]


def test_outliers_in_a_row_reset_that_joint_only():
    settings = hand(3, np.random.default_rng(2))
    batch = make_batch_identifier(settings)
    regressor = np.tile([1.0, 0.5, 0.2, 0.1, 0.05], (3, 1))
    before = batch.weights.copy()
    far = np.array([1e-3, 5.0, 1e-3])  # joint 1: a 5 m error, beyond the bound
    for _ in range(OUTLIER_RESET - 1):
        batch.update(regressor, far)
        assert not batch.reset_now.any()
    assert same(batch.weights[1], before[1]) and batch.outliers[1] == OUTLIER_RESET - 1
    batch.update(regressor, far)
    np.testing.assert_array_equal(batch.reset_now, [False, True, False])
    np.testing.assert_array_equal(batch.resets, [0, 1, 0])
    assert same(batch.weights[1], before[1]) and same(batch.P[1], 1e5 * np.eye(5))
    assert not np.array_equal(batch.weights[0], before[0])


@pytest.mark.filterwarnings('ignore:invalid value:RuntimeWarning')  # inf . 0, as one joint's
def test_a_refused_sample_changes_nothing_in_that_joint_and_the_others_update():
    settings = hand(3, np.random.default_rng(4))
    batch = make_batch_identifier(settings)
    singles = [make_identifier(s) for s in settings]
    regressor = np.tile([1.0, 0.5, 0.2, 0.1, 0.05], (3, 1))
    regressor[2, 3] = math.inf
    y = np.array([1e-3, math.nan, 2e-3])
    snapshot = (batch.weights.copy(), batch.P.copy(), batch.R.copy())
    batch.update(regressor, y)
    np.testing.assert_array_equal(batch.refused, [False, True, True])
    np.testing.assert_array_equal(batch.refusals, [0, 1, 1])
    for j in (1, 2):
        with pytest.raises(ValueError, match='non-finite'):
            singles[j].update_or_reset(regressor[j], y[j])
        for before, after in zip(snapshot, (batch.weights, batch.P, batch.R)):
            assert same(before[j], after[j])
    singles[0].update_or_reset(regressor[0], y[0])
    assert same(batch.weights[0], singles[0].weights)
    batch.update(np.tile([1.0, 0.5, 0.2, 0.1, 0.05], (3, 1)), np.full(3, 1e-3))
    assert not batch.refused.any()  # the flags are those of the last update


def test_reset_and_masks_and_run_time_changes():
    settings = hand(3, np.random.default_rng(6))
    batch = make_batch_identifier(settings)
    singles = [make_identifier(s) for s in settings]
    regressor = np.tile([1.0, 0.5, 0.2, 0.1, 0.05], (3, 1))
    y = np.array([2e-3, 1e-3, -1e-3])
    batch.update(regressor, y, np.array([True, False, True]))
    for j in (0, 2):
        singles[j].update_or_reset(regressor[j], y[j])
    assert_rows_equal(batch, singles)
    batch.forgetting = 0.8
    batch.leakage = 0.01
    batch.dead_zone = 0.1
    for single in singles:
        single.forgetting, single.leakage, single.dead_zone = 0.8, 0.01, 0.1
    batch.update(regressor, y)
    for j, single in enumerate(singles):
        single.update_or_reset(regressor[j], y[j])
    assert_rows_equal(batch, singles)
    batch.reset(np.array([False, True, False]))
    singles[1].reset()
    assert_rows_equal(batch, singles)
    batch.reset()
    for single in singles:
        single.reset()
    assert_rows_equal(batch, singles)
    assert not batch.resets.any()  # reset() is not an automatic reset
    assert same(batch.initial_weights, np.stack([s.initial_weights for s in singles]))
    batch.update(regressor, y, np.zeros(3, dtype=bool))  # nobody: nothing changes
    assert_rows_equal(batch, singles)


def test_the_identifier_refuses_what_the_single_one_refuses():
    c0 = np.array([[1e-3, 0.0], [2e-3, 0.0]])
    batch = BatchIdentifier(c0)
    for regressors, outputs, mask in ((np.zeros((2, 3)), np.zeros(2), None),
                                      (np.zeros((2, 2)), np.zeros(3), None),
                                      (np.zeros((2, 2)), [0.0, 0.0], None),
                                      (np.zeros((2, 2)), np.zeros(2), np.ones(3, bool))):
        with pytest.raises(ValueError, match='shape'):
            batch.update(regressors, outputs, mask)
    for bad, match in (({'c0': [[1.0, math.nan]]}, 'c0'), ({'c0': [1.0, 2.0]}, 'c0'),
                       ({'algorithm': 'kalman'}, 'algorithm'), ({'forgetting': 0.0}, 'forgetting'),
                       ({'dead_zone': -1.0}, 'dead zone'), ({'p0': 0.0}, 'p0')):
        with pytest.raises(ValueError, match=match):
            BatchIdentifier(**{'c0': c0, **bad})
    for attribute, value, match in (('leakage', 1.0, 'leakage'), ('forgetting', 1.5, 'forgetting'),
                                    ('error_bound', math.nan, 'bound'),
                                    ('dead_zone', math.inf, 'dead zone')):
        with pytest.raises(ValueError, match=match):
            setattr(batch, attribute, value)
    for normals, floors, match in (
            (np.ones((2, 1, 3)), np.zeros((2, 1)), 'normals'),
            (np.zeros((2, 1, 2)), np.zeros((2, 1)), 'normals'),
            (np.full((2, 1, 2), math.nan), np.zeros((2, 1)), 'normals'),
            (np.ones((2, 3, 2)), np.zeros((2, 3)), 'normals'),
            (np.ones((2, 1, 2)), np.zeros((2, 2)), 'floors'),
            (np.ones((2, 1, 2)), np.full((2, 1), math.inf), 'floors'),
            ([[[1, 0], [0, 1]], [[1, 0], [2, 0]]], np.zeros((2, 2)), 'joint 1 must not be')):
        with pytest.raises(ValueError, match=match):
            batch.constrain(normals, floors)
    with pytest.raises(ValueError, match='mask'):
        batch.reset(np.ones(3, dtype=bool))


# The law --------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize('mode', ['voltage', 'squared'])
@pytest.mark.parametrize('horizon', [1, 3, 15])
def test_the_law_is_k_laws_to_the_bit(mode, horizon):
    rng = np.random.default_rng(horizon)
    poles = [0.9, 0.99, 0.998, 0.5, 0.95, 0.7]
    k, n = len(poles), 4
    matrices = [laguerre_matrices(a, n) for a in poles]
    r = [0.0, 1e-4, 0.0, 1e-2, 1e-8, 0.0]
    u_min = [0.0, -3.0, 0.5, 0.0, -1.0, 0.0]
    u_max = [3.0, 3.0, 2.5, 1.0, 1.0, 3.5]
    sign = [1.0, -1.0, 1.0, 1.0, -1.0, 1.0]
    batch = BatchLaw(np.stack([a for a, _ in matrices]), np.stack([b for _, b in matrices]),
                     horizon, r, u_min, u_max, model_input=mode, phi_min=1e-9, gain_sign=sign)
    singles = [PredictiveLaw(a, b, horizon, r[j], u_min[j], u_max[j], model_input=mode,
                             phi_min=1e-9, gain_sign=sign[j]) for j, (a, b) in enumerate(matrices)]
    seen = 0
    for draw in range(3000):
        weights = rng.normal(0.0, 1e-3, (k, n)) * 10.0 ** rng.integers(-9, 1, (k, 1))
        weights[rng.random(k) < 0.05] = 0.0  # Phi exactly zero: the guard with gain_sign
        weights[rng.random(k) < 0.02, 1] = math.nan
        state = rng.normal(0.0, 2.0, (k, n))
        reference = rng.uniform(-3e-3, 3e-3, k)
        measurement = rng.uniform(-3e-3, 3e-3, k)
        reference[rng.random(k) < 0.02] = math.inf
        measurement[rng.random(k) < 0.02] = math.nan
        where = None if draw % 3 == 0 else rng.random(k) < 0.7
        u = batch.compute(reference, measurement, state, weights, where)
        for j, single in enumerate(singles):
            if where is None or where[j]:
                expected = single.compute(float(reference[j]), float(measurement[j]), state[j],
                                          weights[j])
                assert same(u[j], expected), (draw, j)
            assert batch.status[j] == int(single.status), (draw, j)
            assert same(batch.phi[j], single.phi) and same(batch.unsaturated[j],
                                                           single.unsaturated)
            seen |= int(single.status)
    assert seen == int(LawStatus.SATURATED_LOW | LawStatus.SATURATED_HIGH | LawStatus.GUARDED
                       | LawStatus.INVALID | LawStatus.SIGN_VIOLATED)
    assert same(batch.safe_output, [s.safe_output for s in singles])
    phi, psi = batch.gains(weights)
    for j, single in enumerate(singles):
        phi_j, psi_j = single.gains(weights[j])
        assert same(phi[j], phi_j) and same(psi[j], psi_j)


def test_the_law_changes_at_run_time_as_the_single_one():
    poles = [0.9, 0.99]
    matrices = [laguerre_matrices(a, 3) for a in poles]
    batch = BatchLaw(np.stack([a for a, _ in matrices]), np.stack([b for _, b in matrices]), 3)
    singles = [PredictiveLaw(a, b, 3) for a, b in matrices]
    batch.horizon = 30
    batch.r = [1e-4, 0.0]
    batch.set_limits(0.0, [2.0, 3.0])
    for single, r, high in zip(singles, (1e-4, 0.0), (2.0, 3.0)):
        single.horizon, single.r = 30, r
        single.set_limits(0.0, high)
    weights, state = np.full((2, 3), 1e-4), np.ones((2, 3))
    u = batch.compute(np.full(2, 1e-3), np.zeros(2), state, weights)
    for j, single in enumerate(singles):
        assert same(u[j], single.compute(1e-3, 0.0, state[j], weights[j]))
    assert batch.horizon == 30 and same(batch.r, [1e-4, 0.0]) and same(batch.u_max, [2.0, 3.0])


def test_the_law_refuses_what_the_single_one_refuses():
    a, b = laguerre_matrices(0.9, 3)
    a2, b2 = np.stack([a, a]), np.stack([b, b])
    for changes, match in (({'A': np.stack([a])}, 'A must be'), ({'B': b}, 'B must be'),
                           ({'horizon': 0}, 'horizon'), ({'r': -1.0}, 'control weight'),
                           ({'r': [0.0, 0.0, 0.0]}, 'control weight'),
                           ({'u_min': [0.0, 4.0]}, 'limits'), ({'u_max': math.nan}, 'limits'),
                           ({'phi_min': 0.0}, 'phi_min'),
                           ({'gain_sign': [1.0, 0.0]}, 'gain_sign')):
        arguments = {'A': a2, 'B': b2, 'horizon': 3, **changes}
        with pytest.raises(ValueError, match=match):
            BatchLaw(**arguments)
    law = BatchLaw(a2, b2, 3)
    good = (np.zeros(2), np.zeros(2), np.zeros((2, 3)), np.zeros((2, 3)))
    for i, wrong in enumerate((np.zeros(3), np.zeros(1), np.zeros((2, 2)), np.zeros(6))):
        arguments = list(good)
        arguments[i] = wrong
        with pytest.raises(ValueError, match='shape'):
            law.compute(*arguments)


# The front and act ----------------------------------------------------------------------------

GUARDS = [GuardSettings(), GuardSettings(measurement_min=-3e-3, measurement_max=3e-3),
          GuardSettings(max_step=5e-5, fault_samples=5, recovery_samples=3, stuck_time=0.05),
          GuardSettings(stuck_time=0.0)]


def faulty_samples(rng, samples, k):
    """Measurements with glitches, runs of bad samples (faults) and a stuck sensor."""
    y = 1e-3 + np.cumsum(rng.normal(0.0, 1e-6, (samples, k)), axis=0)
    u = rng.uniform(0.0, 3.0, (samples, k))
    y[rng.random((samples, k)) < 0.01] = 10.0
    y[rng.random((samples, k)) < 0.005] = math.nan
    u[rng.random((samples, k)) < 0.005] = math.inf
    y[1000:1030, 2] = math.nan  # a fault of joint 2, and its recovery
    y[2000:2200, 1] = y[1999, 1]  # joint 1 stuck while its input moves
    y[2000:2200, 2] = y[1999, 2]
    return y, u


@pytest.mark.parametrize('hold_command', [True, False])
def test_the_front_is_k_sample_fronts(hold_command):
    rng = np.random.default_rng(9)
    poles = [0.99, 0.998, 0.95, 0.9]
    k = len(poles)
    model = BatchModelState(poles, 3, 'squared', 1e-3, 0.005, True)
    front = BatchFront(model, [SampleGuard(g, 1e-3) for g in GUARDS], hold_command)
    singles = [SampleFront(ModelState(LaguerreFilter(a, 3), 'squared', 1e-3, 0.005, True),
                           SampleGuard(g, 1e-3), hold_command) for a, g in zip(poles, GUARDS)]
    y, u = faulty_samples(rng, 3000, k)
    seen = set()
    for i in range(3000):
        action = front.observe(i * MS, y[i], u[i])
        for j, single in enumerate(singles):
            assert single.observe(i * MS, float(y[i, j]), float(u[i, j])) == action[j], (i, j)
            assert single.identify == front.identify[j] and single.status == front.status[j]
            assert same(front.model.state[j], single.model.state)
            assert same(front.model.output[j], single.model.output)
            seen.add(int(action[j]))
    assert seen >= {AT_TICK, HOLD, SAFE}
    for guard, single in zip(front.guards, singles):
        assert (guard.bad_samples, guard.faults, guard.stuck_faults) == (
            single.guard.bad_samples, single.guard.faults, single.guard.stuck_faults)
    assert front.guards[2].stuck_faults == 1 and front.guards[2].faults >= 2
    with pytest.raises(ValueError, match='shape'):
        front.observe(10**10, np.zeros(3), np.zeros(k))
    with pytest.raises(ValueError, match='sample guards'):
        BatchFront(model, [SampleGuard()], True)


def test_the_guard_classes_are_the_single_guards():
    """The front's guards are SampleGuard objects: the decisions of one joint, by definition."""
    model = BatchModelState([0.9, 0.9], 2, 'voltage', 1e-3)
    front = BatchFront(model, [SampleGuard(), SampleGuard()], True)
    front.observe(0, np.array([1e-3, 1e-3]), np.ones(2))
    front.observe(MS, np.array([1e-3, math.nan]), np.ones(2))
    np.testing.assert_array_equal(front.status, [GOOD, BAD])
    np.testing.assert_array_equal(front.action, [AT_TICK, HOLD])
    assert front.guards[1].reason.startswith('measurement nan')
    for i in range(2, 40):
        front.observe(i * MS, np.array([1e-3, math.nan]), np.ones(2))
    np.testing.assert_array_equal(front.status, [GOOD, FAULT])
    np.testing.assert_array_equal(front.action, [AT_TICK, SAFE])
    np.testing.assert_array_equal(front.identify, [True, False])


def test_act_computes_only_the_joints_that_act():
    poles = [0.9, 0.95, 0.99]
    model = BatchModelState(poles, 5, 'voltage', 1e-3, 0.01)
    a, b = model.A, model.B
    law = BatchLaw(a, b, 3, u_min=[0.0, 0.5, 0.0])
    held = np.array([1.0, 2.0, 3.0])
    out = np.zeros(3)
    weights = np.full((3, 5), 1e-4)
    model.observe(0, np.ones(3), np.zeros(3))
    law.act(np.array([HOLD, SAFE, HOLD]), np.zeros(3), model, np.zeros(3), weights, held, out)
    np.testing.assert_array_equal(out, [1.0, 0.5, 3.0])
    assert not law.status.any() and not law.phi.any()  # the law did not run
    law.act(np.array([AT_TICK, HOLD, SAFE]), np.full(3, 5e-3), model, np.zeros(3), weights,
            held, out)
    single = PredictiveLaw(a[0], b[0], 3)
    assert out[0] == single.compute(5e-3, 0.0, model.state[0], weights[0])
    assert out[1] == 2.0 and out[2] == 0.0
    assert law.status[0] == int(single.status) and law.status[1] == law.status[2] == 0
