"""The Laguerre network: state space against eq. 4, orthonormality, the state filter."""

import math

import numpy as np
import pytest

from sma_laguerre_control.core.laguerre import laguerre_matrices, laguerre_transfer, LaguerreFilter

POLES = [-0.9, -0.5, 0.0, 0.3, 0.7, 0.9, 0.95]
ORDERS = [1, 2, 3, 5, 8, 10]


def impulse_responses(a_matrix, b_vector, samples):
    """Return the (samples, n) impulse responses of the states: l(t) = A^(t-1) B, t >= 1."""
    out = np.empty((samples, b_vector.shape[0]))
    state = b_vector.copy()
    for t in range(samples):
        out[t] = state
        state = a_matrix @ state
    return out


@pytest.mark.parametrize('a', POLES)
@pytest.mark.parametrize('n', ORDERS)
def test_impulse_responses_are_orthonormal(a, n):
    a_matrix, b_vector = laguerre_matrices(a, n)
    responses = impulse_responses(a_matrix, b_vector, 6000)
    gram = responses.T @ responses
    np.testing.assert_allclose(gram, np.eye(n), rtol=0.0, atol=1e-9)


@pytest.mark.parametrize('a', POLES)
@pytest.mark.parametrize('n', ORDERS)
def test_state_space_matches_transfer_functions(a, n):
    a_matrix, b_vector = laguerre_matrices(a, n)
    omegas = np.linspace(1e-3, math.pi, 97)
    for omega in omegas:
        z = np.exp(1j * omega)
        from_state_space = np.linalg.solve(z * np.eye(n) - a_matrix, b_vector)
        np.testing.assert_allclose(from_state_space, laguerre_transfer(a, n, z),
                                   rtol=1e-9, atol=1e-12)


def test_first_states_by_hand():
    a = 0.9
    beta = math.sqrt(1 - a * a)
    a_matrix, b_vector = laguerre_matrices(a, 3)
    expected_a = np.array([[a, 0, 0], [beta**2, a, 0], [-a * beta**2, beta**2, a]])
    np.testing.assert_allclose(a_matrix, expected_a, atol=1e-15)
    np.testing.assert_allclose(b_vector, beta * np.array([1, -a, a * a]), atol=1e-15)


def test_typeset_eq7_is_not_orthonormal():
    """The decision in laguerre.py: eq. 7 as typeset (beta below the diagonal) is wrong."""
    a, n = 0.9, 5
    beta = math.sqrt(1 - a * a)
    typeset = np.diag(np.full(n, a))
    for i in range(n):
        for j in range(i):
            typeset[i, j] = a ** (i - j - 1) * beta
    _, b_vector = laguerre_matrices(a, n)
    responses = impulse_responses(typeset, b_vector, 6000)
    assert np.abs(responses.T @ responses - np.eye(n)).max() > 0.1


def test_filter_advances_the_state_equation():
    rng = np.random.default_rng(3)
    filt = LaguerreFilter(0.9, 5)
    state = np.zeros(5)
    for u in rng.uniform(-3, 3, 200):
        state = filt.A @ state + filt.B * u
        np.testing.assert_allclose(filt.advance(u), state, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(filt.state, state, rtol=1e-12, atol=1e-15)
    filt.reset()
    assert not filt.state.any()
    filt.reset(np.arange(5.0))
    np.testing.assert_array_equal(filt.state, np.arange(5.0))


def test_filter_exposes_read_only_arrays():
    filt = LaguerreFilter(0.9, 3)
    for array in (filt.A, filt.B, filt.state):
        with pytest.raises(ValueError):
            array[0] = 1.0


def test_steady_state_of_every_filter_is_the_dc_gain():
    """All Laguerre filters have DC gain sqrt(1-a^2)/(1-a): a constant input fills l evenly."""
    a = 0.9
    filt = LaguerreFilter(a, 5)
    for _ in range(3000):
        filt.advance(2.0)
    np.testing.assert_allclose(filt.state, 2.0 * math.sqrt(1 - a * a) / (1 - a), rtol=1e-9)


@pytest.mark.parametrize('a', [1.0, -1.0, 1.5, math.nan])
def test_pole_outside_unit_interval_is_refused(a):
    with pytest.raises(ValueError, match='pole a'):
        laguerre_matrices(a, 3)


@pytest.mark.parametrize('n', [0, -1, 2.5, True])
def test_order_must_be_positive_integer(n):
    with pytest.raises(ValueError, match='order n'):
        laguerre_matrices(0.5, n)


def test_reset_refuses_bad_state():
    filt = LaguerreFilter(0.5, 3)
    with pytest.raises(ValueError, match='3 finite numbers'):
        filt.reset([1.0, math.nan, 0.0])
