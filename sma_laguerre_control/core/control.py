"""
The predictive law of the paper (eqs. 15-21), saturated and guarded.

With the Laguerre model ``l(t+1) = A l(t) + B u(t)``, ``y = C^T l``, a constant future input
and coincidence of the prediction with the reference ``y_r`` at ``Hp`` steps, the paper gets::

    S      = sum_{j=1..Hp} A^(Hp-j)                                     (eq. 19)
    Phi    = C^T S B                                                    (eq. 18)
    Psi^T  = C^T (A^Hp - I)                                             (eq. 20)
    u(t)   = [(y_r - y(t)) - Psi^T l(t)] Phi / (Phi^2 + r)              (eq. 21; r = 0: eq. 17)

and the output is saturated to ``[u_min, u_max]`` (0..3 V for one wire, -3..3 V before the
antagonistic split).

Why the loop needs no anti-windup: with r = 0 the law, seen from the tracking error to u, has a
pole at exactly z = 1 (``Psi^T (A - I)^-1 B = Phi``); its integrator is the Laguerre state. As
long as the state filter is driven by the input actually applied (after saturation), the
integrator cannot wind up. With r > 0 the integrator leaks and leaves an offset of about
``r u_ss / Phi`` (Table 2's MSSE column).

The guard (the paper's eq. 17 divides by Phi): when ``|Phi| < phi_min`` the law uses
``phi_min`` with the sign of Phi (with ``gain_sign`` when Phi is exactly zero) in place of Phi.
The output is then large and saturates; it never becomes inf or NaN. A command that still is
not finite (a non-finite weight, reference or measurement) is replaced by the safe command,
0 V clipped into the limits. Each case is reported in ``status`` so that a caller can count and
publish it; the sign condition of eq. 45 (the sign of Phi must be the plant's) is reported too.
"""

from __future__ import annotations

import enum
import math

import numpy as np
from numpy.typing import NDArray

from .model_input import ModelInput

FloatArray = NDArray[np.float64]

DEFAULT_PHI_MIN = 1e-9
"""Default floor on |Phi| (output units per model-input unit) below which the guard acts."""


class LawStatus(enum.IntFlag):
    """What happened in the last ``compute``; flags combine."""

    OK = 0
    SATURATED_LOW = enum.auto()
    """The unsaturated command was below u_min."""
    SATURATED_HIGH = enum.auto()
    """The unsaturated command was above u_max."""
    GUARDED = enum.auto()
    """|Phi| < phi_min: phi_min was used in its place."""
    INVALID = enum.auto()
    """The command was not finite (non-finite input or weights): the safe command was sent."""
    SIGN_VIOLATED = enum.auto()
    """The sign of Phi is not the expected plant gain sign (condition 45)."""

    @property
    def saturated(self) -> bool:
        """Return whether the saturation acted."""
        return bool(self & (LawStatus.SATURATED_LOW | LawStatus.SATURATED_HIGH))


SATURATED = LawStatus.SATURATED_LOW | LawStatus.SATURATED_HIGH
"""Either saturation flag."""


def status_share(status: NDArray[np.int64], flags: LawStatus) -> float:
    """Return the share of samples whose recorded ``LawStatus`` has any of ``flags``."""
    return float(np.mean((status & int(flags)) != 0)) if status.size else 0.0


def horizon_matrices(a_matrix: FloatArray, b_vector: FloatArray,
                     horizon: int) -> tuple[FloatArray, FloatArray]:
    """
    Return (S B, A^Hp - I) for the prediction horizon Hp (eqs. 18-20).

    Phi = C^T (S B) and Psi = (A^Hp - I)^T C.
    """
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ValueError(f'prediction horizon must be an integer >= 1, got {horizon!r}')
    n = a_matrix.shape[0]
    s_matrix = np.zeros((n, n))
    power = np.eye(n)
    for _ in range(horizon):  # after the loop, power = A^Hp and S = sum_{k=0..Hp-1} A^k
        s_matrix += power
        power = power @ a_matrix
    return s_matrix @ b_vector, power - np.eye(n)


class PredictiveLaw:
    """
    The paper's adaptive predictive law, eq. 21 saturated to [u_min, u_max].

    Parameters
    ----------
    A, B:
        The Laguerre state space (``laguerre.laguerre_matrices``).
    horizon:
        The prediction horizon Hp in samples, >= 1 (the paper: 3, 15, 30).
    r:
        The control weight r >= 0 of eq. 21 (the paper: 0, 1e-4, 1e-2); 0 gives eq. 17.
    u_min, u_max:
        The output limits in volts; the paper uses 0..3 V for one wire.
    model_input:
        What the Laguerre model takes as input (``ModelInput``); eq. 21 is evaluated in those
        units and the result returned as a voltage.
    phi_min:
        The guard: floor on |Phi| (default ``DEFAULT_PHI_MIN``).
    gain_sign:
        The expected sign of the plant gain (+1: more voltage, more output), used for the sign
        condition and for the guard when Phi is exactly zero.

    """

    def __init__(self, A: FloatArray, B: FloatArray, horizon: int,  # noqa: N803
                 r: float = 0.0, u_min: float = 0.0, u_max: float = 3.0, *,
                 model_input: ModelInput | str = ModelInput.VOLTAGE,
                 phi_min: float = DEFAULT_PHI_MIN, gain_sign: float = 1.0) -> None:
        a_matrix = np.array(A, dtype=float)
        b_vector = np.array(B, dtype=float).reshape(-1)
        n = b_vector.shape[0]
        if a_matrix.shape != (n, n):
            raise ValueError(f'A must be {n} x {n} to match B, got shape {a_matrix.shape}')
        if not math.isfinite(phi_min) or phi_min <= 0.0:
            raise ValueError(f'phi_min must be finite and > 0, got {phi_min!r}')
        if gain_sign not in (1.0, -1.0):
            raise ValueError(f'gain_sign must be +1 or -1, got {gain_sign!r}')
        self._a_matrix = a_matrix
        self._b_vector = b_vector
        self._model_input = ModelInput.parse(model_input)
        self._phi_min = float(phi_min)
        self._gain_sign = float(gain_sign)
        self._psi = np.zeros(n)
        self.horizon = horizon
        self.r = r
        self.set_limits(u_min, u_max)
        self.status = LawStatus.OK
        """Flags of the last ``compute``."""
        self.phi = 0.0
        """Phi of the last ``compute``."""
        self.unsaturated = 0.0
        """The command of the last ``compute`` before saturation, in model-input units."""

    @property
    def horizon(self) -> int:
        """Return the prediction horizon Hp (samples); may be changed between samples."""
        return self._horizon

    @horizon.setter
    def horizon(self, value: int) -> None:
        sb, a_power_minus_i = horizon_matrices(self._a_matrix, self._b_vector, value)
        self._sb = sb
        self._psi_matrix = np.ascontiguousarray(a_power_minus_i.T)
        self._horizon = int(value)

    @property
    def r(self) -> float:
        """Return the control weight r >= 0; may be changed between samples."""
        return self._r

    @r.setter
    def r(self, value: float) -> None:
        if not math.isfinite(value) or value < 0.0:
            raise ValueError(f'control weight r must be finite and >= 0, got {value!r}')
        self._r = float(value)

    @property
    def u_min(self) -> float:
        """Return the lower output limit (V)."""
        return self._u_min

    @property
    def u_max(self) -> float:
        """Return the upper output limit (V)."""
        return self._u_max

    @property
    def model_input(self) -> ModelInput:
        """Return what the Laguerre model takes as input."""
        return self._model_input

    @property
    def safe_output(self) -> float:
        """Return the command sent when no valid command exists: 0 V clipped into the limits."""
        return self._safe

    def set_limits(self, u_min: float, u_max: float) -> None:
        """Set the output limits in volts (u_min < u_max, both finite)."""
        if not (math.isfinite(u_min) and math.isfinite(u_max)) or not u_min < u_max:
            raise ValueError(
                f'output limits must be finite with u_min < u_max, got [{u_min!r}, {u_max!r}]')
        self._u_min = float(u_min)
        self._u_max = float(u_max)
        self._m_min = self._model_input.to_model(self._u_min)
        self._m_max = self._model_input.to_model(self._u_max)
        self._safe = min(max(0.0, self._u_min), self._u_max)

    def gains(self, weights: FloatArray) -> tuple[float, FloatArray]:
        """Return (Phi, Psi) of eqs. 18-20 for the weights C (Psi is a new array)."""
        phi = float(np.dot(self._sb, weights))
        return phi, self._psi_matrix @ np.asarray(weights, dtype=float)

    def closed_loop_matrix(self, weights: FloatArray) -> FloatArray:
        """
        Return the state matrix of the model in closed loop with the law (eq. 25).

        ``A - Phi / (Phi^2 + r) B C^T A^Hp``. The paper's stability argument (section 3.3)
        needs its eigenvalues inside the unit circle, which holds for a large enough Hp; a
        model for which it does not hold gives a loop that limit-cycles against the limits.
        """
        weights = np.asarray(weights, dtype=float)
        phi = float(np.dot(self._sb, weights))
        a_power = self._psi_matrix.T + np.eye(self._b_vector.shape[0])
        gain = phi / (phi * phi + self._r) if phi or self._r else 0.0
        return self._a_matrix - gain * np.outer(self._b_vector, weights @ a_power)

    def model_loop_radius(self, weights: FloatArray) -> float:
        """Return the spectral radius of ``closed_loop_matrix(weights)`` (< 1: stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_loop_matrix(weights)))))

    def compute(self, reference: float, measurement: float, state: FloatArray,
                weights: FloatArray) -> float:
        """
        Return the saturated command (V) of eq. 21 for y_r, y(t), l(t) and C(t).

        Sets ``status``, ``phi`` and ``unsaturated``. Never returns a value outside
        [u_min, u_max], nor a non-finite one.
        """
        status = LawStatus.OK
        phi = float(np.dot(self._sb, weights))
        np.matmul(self._psi_matrix, weights, out=self._psi)
        free_response = float(np.dot(self._psi, state))
        if phi * self._gain_sign <= 0.0:
            status |= LawStatus.SIGN_VIOLATED
        phi_used = phi
        if abs(phi) < self._phi_min:
            status |= LawStatus.GUARDED
            phi_used = math.copysign(self._phi_min, phi) if phi != 0.0 else (
                self._phi_min * self._gain_sign)
        command = ((reference - measurement) - free_response) * phi_used / (
            phi_used * phi_used + self._r)
        self.phi = phi
        self.unsaturated = command
        if not math.isfinite(command):
            self.status = status | LawStatus.INVALID
            return self._safe
        if command < self._m_min:
            command = self._m_min
            status |= LawStatus.SATURATED_LOW
        elif command > self._m_max:
            command = self._m_max
            status |= LawStatus.SATURATED_HIGH
        self.status = status
        return self._model_input.to_voltage(command)


class PIController:
    """
    The baseline a user would otherwise pick: PI with back-calculation anti-windup.

    ``u = clip(kp e + I)``, ``I += dt (kp / ti e + (u - u_unsat) / tt)``: when the output
    saturates, the integrator is pulled back at the rate 1 / tt, so it does not wind up.

    Parameters
    ----------
    kp:
        Proportional gain, V per output unit.
    ti:
        Integral time, s.
    dt:
        Sample period, s.
    u_min, u_max:
        Output limits, V.
    tt:
        Tracking time constant of the back-calculation, s (default: ti).

    """

    def __init__(self, kp: float, ti: float, dt: float, u_min: float = 0.0,
                 u_max: float = 3.0, tt: float | None = None) -> None:
        if not (kp > 0.0 and ti > 0.0 and dt > 0.0 and u_min < u_max):
            raise ValueError('PI needs kp > 0, ti > 0, dt > 0 and u_min < u_max')
        self.kp, self.ti, self.dt = float(kp), float(ti), float(dt)
        self.tt = float(tt) if tt is not None else self.ti
        self.u_min, self.u_max = float(u_min), float(u_max)
        self.integral = 0.0
        self.status = LawStatus.OK

    def compute(self, reference: float, measurement: float) -> float:
        """Return the saturated command for the tracking error reference - measurement."""
        error = reference - measurement
        unsaturated = self.kp * error + self.integral
        command = min(max(unsaturated, self.u_min), self.u_max)
        self.status = (LawStatus.SATURATED_HIGH if unsaturated > self.u_max else
                       LawStatus.SATURATED_LOW if unsaturated < self.u_min else LawStatus.OK)
        self.integral += self.dt * (self.kp / self.ti * error
                                    + (command - unsaturated) / self.tt)
        return command
