"""
The discrete Laguerre network of the paper (eqs. 4-10): its state space and state filter.

The N filters share one pole ``a`` (|a| < 1)::

    L0(z) = sqrt(1 - a^2) / (z - a)
    Li(z) = (1 - a z) / (z - a) * L(i-1)(z),        i = 1 .. N-1

and their outputs form the state ``l(t) = [l0(t) .. l(N-1)(t)]`` of
``l(t+1) = A l(t) + B u(t)``, ``yhat(t) = C^T l(t)``.

Decision (documented because the paper is ambiguous here): A and B are *derived from the
transfer functions*, not copied from the typeset eq. 7. Writing ``(z - a) l_i = (1 - a z) l_(i-1)``
in the time domain gives ``l_i(t+1) = a l_i(t) + l_(i-1)(t) - a l_(i-1)(t+1)``; substituting the
row above recursively yields a lower-triangular A with ``a`` on the diagonal and
``A[i, j] = (-a)^(i-j-1) (1 - a^2)`` below it, and ``B[i] = sqrt(1 - a^2) (-a)^i`` (eq. 8).
The typeset eq. 7 shows ``beta`` where the recursion gives ``beta^2 = 1 - a^2``; with the typeset
matrix the impulse responses are not orthonormal, so the transfer functions are taken as the
definition (tests check both the transfer functions and orthonormality).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _check_pole_and_order(a: float, n: int) -> None:
    if not math.isfinite(a) or not -1.0 < a < 1.0:
        raise ValueError(f'Laguerre pole a must lie in (-1, 1) for a stable network, got {a!r}')
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f'Laguerre order n must be an integer >= 1, got {n!r}')


def laguerre_matrices(a: float, n: int) -> tuple[FloatArray, FloatArray]:
    """
    Return (A, B) of the state space of the n-filter Laguerre network with pole a.

    Parameters
    ----------
    a:
        The Laguerre pole, in (-1, 1). The paper uses 0.9 at 1 kHz.
    n:
        The number of filters N (the model order), at least 1.

    Returns
    -------
    A:
        The (n, n) state matrix, lower triangular.
    B:
        The (n,) input vector.

    Raises
    ------
    ValueError
        If a is not inside the unit interval or n is not a positive integer.

    """
    _check_pole_and_order(a, n)
    beta = math.sqrt(1.0 - a * a)
    state = np.zeros((n, n))
    gain = np.zeros(n)
    state[0, 0] = a
    gain[0] = beta
    for i in range(1, n):
        # l_i(t+1) = a l_i(t) + l_(i-1)(t) - a l_(i-1)(t+1), with l_(i-1)(t+1) from row i-1.
        state[i] = -a * state[i - 1]
        state[i, i - 1] += 1.0
        state[i, i] = a
        gain[i] = -a * gain[i - 1]
    return state, gain


def laguerre_transfer(a: float, n: int,
                      z: complex | NDArray[np.complex128]) -> NDArray[np.complex128]:
    """
    Evaluate the transfer functions L0..L(n-1) of eq. 4 at the points z.

    Returns an array of shape (n,) + shape(z). This is the definition the state space is
    checked against.
    """
    _check_pole_and_order(a, n)
    z = np.asarray(z, dtype=complex)
    beta = math.sqrt(1.0 - a * a)
    out = np.empty((n,) + z.shape, dtype=complex)
    out[0] = beta / (z - a)
    for i in range(1, n):
        out[i] = (1.0 - a * z) / (z - a) * out[i - 1]
    return out


class LaguerreFilter:
    """
    The Laguerre state filter l(t+1) = A l(t) + B u(t), without allocation per sample.

    The filter must be driven by the model input that was actually applied to the plant
    (after saturation and any clamping by the driver): that is what makes the predictive
    law free of wind-up (see ``control``).

    Parameters
    ----------
    a:
        The Laguerre pole, in (-1, 1).
    n:
        The number of filters, at least 1.

    """

    def __init__(self, a: float, n: int) -> None:
        self._a_matrix, self._b_vector = laguerre_matrices(a, n)
        self._a_matrix.setflags(write=False)
        self._b_vector.setflags(write=False)
        self._state = np.zeros(n)
        self._next = np.zeros(n)
        self._scaled_b = np.zeros(n)
        self._view: FloatArray = self._state.view()
        self._view.setflags(write=False)

    @property
    def A(self) -> FloatArray:  # noqa: N802 (the paper's name)
        """Return the state matrix (read-only)."""
        return self._a_matrix

    @property
    def B(self) -> FloatArray:  # noqa: N802 (the paper's name)
        """Return the input vector (read-only)."""
        return self._b_vector

    @property
    def state(self) -> FloatArray:
        """Return the current state l(t), a read-only view that follows the filter."""
        return self._view

    def advance(self, u: float) -> FloatArray:
        """Advance one sample with input u(t) and return the new state l(t+1) (read-only view)."""
        np.matmul(self._a_matrix, self._state, out=self._next)
        np.multiply(self._b_vector, u, out=self._scaled_b)
        np.add(self._next, self._scaled_b, out=self._state)
        return self._view

    def reset(self, state: FloatArray | None = None) -> None:
        """Set the state to zero, or to the given state."""
        if state is None:
            self._state.fill(0.0)
            return
        value = np.asarray(state, dtype=float)
        if value.shape != self._state.shape or not np.all(np.isfinite(value)):
            raise ValueError(
                f'Laguerre state must be {self._state.shape[0]} finite numbers, got {state!r}')
        self._state[:] = value
