"""DF-RLS (eqs. 11-14) and exponential-forgetting RLS."""

import math

import numpy as np
import pytest

from sma_laguerre_control.core.identification import (
    DEFAULT_INITIAL_WEIGHT, DirectionalForgettingRLS, ExponentialForgettingRLS)
from sma_laguerre_control.core.laguerre import LaguerreFilter


def df_rls_by_the_equations(regressors, outputs, lam, eta, p0, c0):
    """Evaluate eqs. 11-14 literally: P^-1 in eq. 13 by inversion, M(t) as a matrix."""
    n = len(c0)
    c = np.array(c0, dtype=float)
    p = p0 * np.eye(n)
    r = np.eye(n) / p0
    for reg, y in zip(regressors, outputs):
        ll = np.outer(reg, reg)
        if np.linalg.norm(reg) >= eta:
            p_bar = p + (1 - lam) / lam * ll / (reg @ np.linalg.inv(p) @ reg)  # eq. 13
            m = (1 - lam) * r @ ll / (reg @ r @ reg)  # eq. 14
        else:
            p_bar = p
            m = np.zeros((n, n))
        p = p_bar - p_bar @ ll @ p_bar / (1 + reg @ p_bar @ reg)  # eq. 12
        r = (np.eye(n) - m) @ r + ll  # eq. 14
        c = c + p @ reg * (y - reg @ c)  # eq. 11
    return c, p, r


def excitation(samples, seed, n=5, hold=50, noise=1e-6):
    """Laguerre states of a random staircase input and outputs of a known model."""
    rng = np.random.default_rng(seed)
    filt = LaguerreFilter(0.9, n)
    true = rng.normal(0, 1e-4, n)
    regressors = np.empty((samples, n))
    u = 0.0
    for k in range(samples):
        if k % hold == 0:
            u = rng.uniform(0, 3)
        regressors[k] = filt.advance(u)
    outputs = regressors @ true + noise * rng.standard_normal(samples)
    return regressors, outputs, true


def test_scalar_case_by_hand():
    """One weight, lambda = 0.5: P_bar = P / lambda, and one step worked out by hand."""
    p0, lam, reg, y, c0 = 100.0, 0.5, 2.0, 3.0, 0.25
    rls = DirectionalForgettingRLS(1, forgetting=lam, dead_zone=1e-3, p0=p0, c0=[c0])
    rls.update(np.array([reg]), y)
    p_bar = p0 + (1 - lam) / lam * reg * reg / (reg * reg / p0)
    assert p_bar == pytest.approx(p0 / lam)
    p = p_bar - p_bar * reg * reg * p_bar / (1 + reg * p_bar * reg)
    assert rls.P[0, 0] == pytest.approx(p, rel=1e-12)
    assert rls.R[0, 0] == pytest.approx(lam / p0 + reg * reg, rel=1e-12)
    assert rls.weights[0] == pytest.approx(c0 + p * reg * (y - reg * c0), rel=1e-12)
    assert rls.prediction_error == pytest.approx(y - reg * c0)


@pytest.mark.parametrize('p0', [1e2, 1e5])
@pytest.mark.parametrize('eta', [1e-3, 0.5])
def test_df_rls_follows_eqs_11_to_14(p0, eta):
    regressors, outputs, _ = excitation(300, seed=1)
    regressors[100:120] *= 1e-4  # some samples in the dead zone
    c0 = np.array([1e-3, 0, 0, 0, 0])
    rls = DirectionalForgettingRLS(5, forgetting=0.5, dead_zone=eta, p0=p0, c0=c0)
    for reg, y in zip(regressors, outputs):
        rls.update(reg, y)
    c, p, r = df_rls_by_the_equations(regressors, outputs, 0.5, eta, p0, c0)
    np.testing.assert_allclose(rls.weights, c, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(rls.P, p, rtol=1e-6, atol=1e-9 * np.abs(p).max())
    np.testing.assert_allclose(rls.R, r, rtol=1e-6, atol=1e-9 * np.abs(r).max())


@pytest.mark.slow
def test_p_stays_symmetric_positive_definite_and_inverse_of_r():
    regressors, outputs, true = excitation(100_000, seed=2)
    rls = DirectionalForgettingRLS(5, forgetting=0.5)
    worst_inverse = 0.0
    for k, (reg, y) in enumerate(zip(regressors, outputs)):
        rls.update(reg, y)
        if k % 1000 == 999:
            assert np.array_equal(rls.P, rls.P.T)
            assert np.array_equal(rls.R, rls.R.T)
            assert np.linalg.eigvalsh(rls.P).min() > 0.0
            assert np.linalg.eigvalsh(rls.R).min() > 0.0
            worst_inverse = max(worst_inverse, np.abs(rls.P @ rls.R - np.eye(5)).max())
    print(f'max |P R - I| over 1e5 steps: {worst_inverse:.2e}')
    assert worst_inverse < 1e-8
    np.testing.assert_allclose(rls.weights, true, rtol=0.0, atol=1e-6)


def test_dead_zone_stops_forgetting():
    rls = DirectionalForgettingRLS(3, forgetting=0.5, dead_zone=1e-2)
    small = np.array([1e-3, 2e-3, -1e-3])  # ||reg|| < eta
    before = rls.R.copy()
    rls.update(small, 0.0)
    assert not rls.forgot
    np.testing.assert_allclose(rls.R, before + np.outer(small, small), rtol=1e-12)
    large = np.array([1.0, 0.0, 0.0])
    before = rls.R.copy()
    rls.update(large, 0.0)
    assert rls.forgot
    # Along the excited direction the old information is scaled by lambda.
    assert rls.R[0, 0] == pytest.approx(0.5 * before[0, 0] + 1.0, rel=1e-9)


def traces_of_p_under_one_direction(rls, steps):
    """Excite all directions, then only e0; return trace P at the start, after steps, 2 steps."""
    regressors, outputs, _ = excitation(2000, seed=4, n=rls.n)
    for reg, y in zip(regressors, outputs):
        rls.update(reg, y)
    traces = [float(np.trace(rls.P))]
    direction = np.zeros(rls.n)
    direction[0] = 1.0
    for _ in range(2):
        for _ in range(steps):
            rls.update(direction, 1e-4)
        traces.append(float(np.trace(rls.P)))
    return traces


def test_unexcited_directions_keep_information_where_exponential_forgetting_winds_up():
    df = DirectionalForgettingRLS(5)
    df_traces = traces_of_p_under_one_direction(df, 3000)
    ef_traces = traces_of_p_under_one_direction(ExponentialForgettingRLS(5), 3000)
    print('trace P after full excitation, then 3000 and 6000 samples along e0: '
          f'DF-RLS 0.5 {df_traces}; exponential 0.99 {ef_traces}')
    # DF-RLS: P settles (along e0 at the lambda equilibrium), bounded by its start plus 1/reg^2.
    assert df_traces[2] == pytest.approx(df_traces[1], rel=1e-9)
    assert df_traces[2] < df_traces[0] + 1.0
    assert ef_traces[2] > 1e6 * ef_traces[0]  # grows as 0.99^-t in the 4 unexcited directions
    assert ef_traces[2] > 1e4 * ef_traces[1]


@pytest.mark.filterwarnings('ignore:overflow:RuntimeWarning', 'ignore:invalid:RuntimeWarning')
def test_exponential_forgetting_overflows_without_excitation_and_says_so():
    rls = ExponentialForgettingRLS(2, forgetting=0.99)
    direction = np.array([1.0, 0.0])
    with pytest.raises(FloatingPointError, match='wound it up') as raised:
        for step in range(80_000):
            rls.update(direction, 1e-4)
    print(f'exponential forgetting 0.99: P overflowed after {step} samples without excitation')
    assert 60_000 < step < 75_000
    assert np.all(np.isfinite(rls.weights))  # refused before the weights were touched
    assert 'wound' in str(raised.value)
    rls.reset()
    assert np.isfinite(rls.update(direction, 1e-4)).all()


def test_exponential_forgetting_is_standard_rls():
    regressors, outputs, true = excitation(5000, seed=5, noise=0.0)
    rls = ExponentialForgettingRLS(5, forgetting=0.99, p0=1e5)
    lam = 0.99
    p = 1e5 * np.eye(5)
    c = rls.weights.copy()
    for reg, y in zip(regressors[:50], outputs[:50]):
        rls.update(reg, y)
        gain = p @ reg / (lam + reg @ p @ reg)
        c = c + gain * (y - reg @ c)
        p = (p - np.outer(gain, reg @ p)) / lam
    np.testing.assert_allclose(rls.weights, c, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(rls.P @ rls.R, np.eye(5), atol=1e-6)
    for reg, y in zip(regressors[50:], outputs[50:]):
        rls.update(reg, y)
    np.testing.assert_allclose(rls.weights, true, atol=1e-9)


def test_default_initial_weights_are_documented_value():
    rls = DirectionalForgettingRLS(4)
    np.testing.assert_array_equal(rls.weights, [DEFAULT_INITIAL_WEIGHT, 0, 0, 0])
    assert DEFAULT_INITIAL_WEIGHT > 0.0  # the sign of the plant gain (heating contracts)
    np.testing.assert_array_equal(rls.P, 1e5 * np.eye(4))
    np.testing.assert_allclose(rls.R, 1e-5 * np.eye(4))


def test_reset_returns_to_the_start():
    rls = DirectionalForgettingRLS(3, c0=[1.0, 2.0, 3.0], p0=10.0)
    rls.update(np.array([1.0, 0.5, 0.2]), 4.0)
    rls.reset()
    np.testing.assert_array_equal(rls.weights, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(rls.P, 10.0 * np.eye(3))


def test_non_finite_sample_is_refused_and_changes_nothing():
    rls = DirectionalForgettingRLS(2)
    rls.update(np.array([1.0, 0.5]), 1e-3)
    snapshot = (rls.weights.copy(), rls.P.copy(), rls.R.copy())
    for reg, y in [(np.array([1.0, 0.5]), math.nan), (np.array([math.inf, 0.0]), 0.0)]:
        with pytest.raises(ValueError, match='non-finite'):
            rls.update(reg, y)
    for before, after in zip(snapshot, (rls.weights, rls.P, rls.R)):
        np.testing.assert_array_equal(before, after)


def test_bad_arguments_are_refused_with_their_name():
    with pytest.raises(ValueError, match='forgetting'):
        DirectionalForgettingRLS(3, forgetting=0.0)
    with pytest.raises(ValueError, match='dead zone'):
        DirectionalForgettingRLS(3, dead_zone=-1.0)
    with pytest.raises(ValueError, match='p0'):
        ExponentialForgettingRLS(3, p0=0.0)
    with pytest.raises(ValueError, match='c0'):
        DirectionalForgettingRLS(3, c0=[1.0, 2.0])
    with pytest.raises(ValueError, match='regressor'):
        DirectionalForgettingRLS(3).update(np.zeros(2), 0.0)
    rls = DirectionalForgettingRLS(3)
    rls.forgetting = 0.9
    assert rls.forgetting == 0.9
    with pytest.raises(ValueError):
        rls.forgetting = 1.5


# The projection (robust profile) ---------------------------------------------------------------

def constrained_least_squares(estimate, p, normals, floors):
    """
    Solve min (c - estimate)^T P^-1 (c - estimate) s.t. normals c >= floors, the reference.

    By trying every active set (a handful of half-spaces) and keeping the cheapest feasible
    point.
    """
    r = np.linalg.inv(p)
    best, best_cost = None, math.inf
    k = len(floors)
    for mask in range(1 << k):
        active = [i for i in range(k) if mask >> i & 1]
        c = estimate.copy()
        if active:
            n = normals[active]
            gram = n @ p @ n.T
            c = estimate + p @ n.T @ np.linalg.solve(gram, floors[active] - n @ estimate)
        if np.all(normals @ c >= floors - 1e-12):
            cost = (c - estimate) @ r @ (c - estimate)
            if cost < best_cost:
                best, best_cost = c, cost
    return best


@pytest.mark.parametrize('rows', [1, 2])
def test_projection_is_the_least_squares_estimate_in_the_metric_of_p(rows):
    """Each projected update equals the constrained least-squares point in the R = P^-1 metric."""
    regressors, outputs, _true = excitation(3000, seed=7, n=4)
    rng = np.random.default_rng(11)
    normals = rng.normal(size=(rows, 4))
    # floors that the free estimate keeps violating, so that the projection works
    free = DirectionalForgettingRLS(4, c0=[1e-4, 0, 0, 0])
    values = np.array([normals @ free.update(reg, y) for reg, y in zip(regressors, outputs)])
    floors = np.quantile(values, 0.7, axis=0)
    rls = DirectionalForgettingRLS(4, c0=[1e-4, 0, 0, 0])
    rls.constrain(normals, floors)
    at_start = rls.projections  # the initial weights may be projected at once
    checked = 0
    for reg, y in zip(regressors, outputs):
        before = rls.weights.copy()
        # the unconstrained step from the same state, for the reference
        probe = DirectionalForgettingRLS(4, c0=before, p0=1.0)
        probe._p[:] = rls.P
        probe._r[:] = rls.R
        free_step = probe.update(reg, y).copy()
        after = rls.update(reg, y).copy()
        np.testing.assert_allclose(rls.P, probe.P, rtol=1e-12, atol=0)  # P is left as it is
        assert np.all(normals @ after >= floors - 1e-12 * np.abs(floors).max())
        if rls.projected:
            expected = constrained_least_squares(free_step, rls.P, normals, floors)
            np.testing.assert_allclose(after, expected, rtol=1e-9, atol=1e-15)
            checked += 1
        else:
            np.testing.assert_array_equal(after, free_step)
    assert checked > 100 and rls.projections - at_start == checked


def test_projection_holds_in_exponential_forgetting_too_and_counts():
    regressors, outputs, true = excitation(2000, seed=5, n=3)
    normal = np.array([1.0, 0.5, 0.25])
    floor = float(normal @ true) + 1e-4  # above the truth: the estimate must sit on the floor
    rls = ExponentialForgettingRLS(3, c0=[1e-3, 0, 0])
    rls.constrain(normal, floor)
    for reg, y in zip(regressors, outputs):
        rls.update(reg, y)
        assert normal @ rls.weights >= floor - 1e-12 * abs(floor)
    assert rls.projections > 1000
    rls.constrain(None)
    rls.update(regressors[0], outputs[0])
    assert not rls.projected


def test_weights_that_violate_a_new_constraint_are_projected_at_once():
    rls = DirectionalForgettingRLS(2, c0=[1e-3, 0.0])
    rls.constrain([[1.0, 0.0], [0.0, 1.0]], [2e-3, 1e-3])
    np.testing.assert_allclose(rls.weights, [2e-3, 1e-3])  # P = p0 I: the Euclidean corner
    rls.reset()
    np.testing.assert_allclose(rls.weights, [2e-3, 1e-3])  # and after a reset


def test_constraint_and_leakage_refusals():
    rls = DirectionalForgettingRLS(3)
    for normals, floors, match in (([1.0, 2.0], 0.0, 'normals'), ([0.0, 0.0, 0.0], 0.0, 'normals'),
                                   ([[1, 0, 0], [2, 0, 0]], [0, 0], 'parallel'),
                                   ([1.0, 0.0, 0.0], [0.0, 1.0], 'floors'),
                                   ([1.0, 0.0, 0.0], math.nan, 'floors'),
                                   (np.ones((3, 3)), np.zeros(3), 'normals')):
        with pytest.raises(ValueError, match=match):
            rls.constrain(normals, floors)
    for bad in (-0.1, 1.0, math.nan):
        with pytest.raises(ValueError, match='leakage'):
            rls.leakage = bad


def test_leakage_pulls_unexcited_weights_back_to_c0():
    c0 = np.array([1e-3, 0.0])
    rls = DirectionalForgettingRLS(2, c0=c0)
    regressors, outputs, _ = excitation(200, seed=2, n=2)
    for reg, y in zip(regressors, outputs):
        rls.update(reg, y)
    start = rls.weights - c0
    rls.leakage = 0.01
    for _ in range(100):
        rls.update(np.zeros(2), 0.0)  # no information: only the leak acts
    np.testing.assert_allclose(rls.weights - c0, start * 0.99 ** 100, rtol=1e-9)


def test_static_gain_weights_give_that_static_gain_whatever_the_pole():
    from sma_laguerre_control.core.identification import static_gain_weights
    from sma_laguerre_control.core.laguerre import laguerre_matrices
    for a in (0.5, 0.9, 0.998):
        for n in (1, 2, 5):
            c = static_gain_weights(1.4e-3, a, n)
            a_matrix, b_vector = laguerre_matrices(a, n)
            gain = c @ np.linalg.solve(np.eye(n) - a_matrix, b_vector)
            assert gain == pytest.approx(1.4e-3, rel=1e-12)
    with pytest.raises(ValueError, match='static gain'):
        static_gain_weights(0.0, 0.9, 2)
