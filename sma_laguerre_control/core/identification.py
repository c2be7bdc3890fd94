"""
Recursive least squares identification of the Laguerre weights (paper, section 2.3).

Two algorithms with one interface, ``update(l, y) -> weights``:

``DirectionalForgettingRLS``
    The paper's DF-RLS (eqs. 11-14, after Bittanti et al.): information is forgotten only along
    the excited direction ``l(t)``, and not at all while ``||l(t)|| < eta`` (dead zone), so the
    covariance P cannot wind up in closed loop. The information matrix ``R = P^-1`` is updated
    alongside P (eq. 14), as the paper does.
``ExponentialForgettingRLS``
    Standard RLS with exponential forgetting, the algorithm the paper compares against
    (section 4.7, lambda = 0.99): every direction is forgotten at every sample, so directions
    that are not excited wind up (P grows as lambda^-t) and the weights burst.

Timing convention: at sample t the regressor is the Laguerre state ``l(t)`` (driven by the
inputs up to t-1) and ``y(t)`` is the output measured at t, so the model is
``y(t) ~ C^T l(t)``.

Initial weights (the paper: "zero, except c0, to avoid singularity in the controller's gains";
its value is not given). Decision: ``c0 = [1e-3, 0, ..., 0]``, ``DEFAULT_INITIAL_WEIGHT``.
Reason: the sign must be that of the plant gain (condition 45: heating contracts the wire and
lifts the load, so positive), and the magnitude should be the plant's: the model's static gain
is then ``c0 sqrt(1 - a^2) / (1 - a)``, about 4.4 mm/V at a = 0.9, the order of a 200 um wire's
stroke per volt (4.2 mm over 0..3 V). With P(0) = 1e5 I the first excited samples overwrite it
within milliseconds, so it only matters for the first commands, which it keeps finite and of
the right sign. Pass ``c0`` to choose otherwise, or ``static_gain_weights`` for a prior of a
given static gain whatever the pole (the robust profile's choice, see ``loop``).

Projection (not in the paper; the robust profile uses it): ``constrain(normals, floors)`` keeps
``normals[i] . C >= floors[i]`` after every update, for one or two half-spaces. With
``normal = gain_sign * S B`` (``control``) this is the law's gain Phi on the plant's side of a
floor, so condition 45 can no longer be lost by the estimate; ``loop.sign_constraint`` adds the
model's static gain. An estimate that leaves a half-space is moved onto its boundary along
``P normal``::

    C <- C + P n (floor - n . C) / (n^T P n)

which is the orthogonal projection in the metric ``R = P^-1`` of the least-squares cost: of
all estimates on the boundary, it is the one whose cost ``(C - C_ls)^T R (C - C_ls)`` exceeds
the unconstrained one's least, so the combinations of weights the data determine well (large R)
move least (Goodwin & Sin, 1984, ch. 3; Ioannou & Sun, "Robust Adaptive Control", 1996,
section 4.10). With two half-spaces the same metric gives the nearest point of their
intersection (one or both active, by the KKT conditions; tested against every active set).
P is left as it is. A Euclidean projection (along n) moves the well-determined combinations as
much as the others; measured, it failed at long horizons where this one held
(shared/reference/robustness-study.md).

Leakage (not in the paper; the robust profile uses 1e-3): ``leakage = sigma`` pulls the weights
towards c0 by the share sigma after each update (sigma-modification, Ioannou & Sun, section
8.4). Where the data carry information, the update outweighs it; where they carry none (a
regressor that vanishes while the output does not, as on rig B held near its rest position),
the weights return to the prior within about 1 / sigma updates instead of drifting. The price:
a prior far from the plant biases the model (docs/results.md, "Levers"). The order in each
update: eqs. 11-14, then the leak, then the projection, so that the weights in force always
satisfy the constraints.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

DEFAULT_INITIAL_WEIGHT = 1e-3
"""Default value of c0[0], in output units per model-input unit (m/V by default)."""


def default_weights(n: int) -> FloatArray:
    """Return the documented default c0: ``DEFAULT_INITIAL_WEIGHT`` in c0[0], zeros elsewhere."""
    weights = np.zeros(n)
    weights[0] = DEFAULT_INITIAL_WEIGHT
    return weights


def _initial_weights(n: int, c0: ArrayLike | None) -> FloatArray:
    if c0 is None:
        return default_weights(n)
    weights = np.array(c0, dtype=float).reshape(-1)
    if weights.shape != (n,) or not np.all(np.isfinite(weights)):
        raise ValueError(f'c0 must be {n} finite numbers, got {c0!r}')
    return weights


def static_gain_weights(gain: float, a: float, n: int) -> FloatArray:
    """
    Return initial weights whose Laguerre model has the static gain ``gain`` at pole a.

    ``c0 = [gain (1 - a) / sqrt(1 - a^2), 0, ..., 0]``: the static gain of the model is
    ``C^T (I - A)^-1 B``, and the first Laguerre filter's is ``sqrt(1 - a^2) / (1 - a)``. A raw
    ``c0[0]`` instead means a prior gain that depends on a: 1e-3 is 4.4 mm/V at a = 0.9, but
    63 mm/V at a = 0.9995.
    """
    if not math.isfinite(gain) or gain == 0.0:
        raise ValueError(f'static gain prior must be finite and nonzero, got {gain!r}')
    if not math.isfinite(a) or not -1.0 < a < 1.0:
        raise ValueError(f'Laguerre pole a must lie in (-1, 1), got {a!r}')
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f'model order n must be an integer >= 1, got {n!r}')
    weights = np.zeros(int(n))
    weights[0] = gain * (1.0 - a) / math.sqrt(1.0 - a * a)
    return weights


def _readonly(array: FloatArray) -> FloatArray:
    view: FloatArray = array.view()
    view.setflags(write=False)
    return view


OUTLIER_RESET = 100
"""Consecutive updates skipped for their a-priori error after which the identifier resets."""


class OutlierError(ValueError):
    """An a-priori error beyond the identifier's bound: the update was skipped."""


class _RecursiveLeastSquares:
    """State and read access shared by the two algorithms."""

    def __init__(self, n: int, forgetting: float, p0: float, c0: ArrayLike | None) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f'model order n must be an integer >= 1, got {n!r}')
        if not math.isfinite(p0) or p0 <= 0.0:
            raise ValueError(f'p0 (P(0) = p0 I) must be finite and > 0, got {p0!r}')
        self._n = int(n)
        self._p0 = float(p0)
        self._c0 = _initial_weights(self._n, c0)
        self.forgetting = forgetting
        self._weights = self._c0.copy()
        self._p = np.eye(self._n) * self._p0
        self._r = np.eye(self._n) / self._p0
        self._pl = np.zeros(self._n)
        self._rl = np.zeros(self._n)
        self._outer = np.zeros((self._n, self._n))
        self._error = 0.0
        self._views = (_readonly(self._weights), _readonly(self._p), _readonly(self._r))
        self._normals: FloatArray | None = None
        self._floors = np.zeros(0)
        self._slack = np.zeros(0)
        self._pn = np.zeros((2, self._n))
        self._trial = np.zeros(self._n)
        self._values = np.zeros(2)
        self.projections = 0
        """Updates whose estimate the constraints moved (see ``constrain``), since creation; a
        projection by ``constrain`` or ``reset`` itself is not counted."""
        self.projected = False
        """Whether the last update was projected."""
        self._leakage = 0.0
        self.error_bound = math.inf
        """A-priori errors beyond this (m) never reach P and C: the sample is skipped and
        counted in ``outliers``; ``OUTLIER_RESET`` of them in a row reset the identifier (its
        model no longer predicts the plant at all)."""
        self.outliers = 0
        """Updates skipped for an a-priori error beyond ``error_bound``, since creation."""
        self._outlier_run = 0

    def constrain(self, normals: ArrayLike | None, floors: ArrayLike = 0.0) -> None:
        """
        Keep ``normals[i] . C >= floors[i]`` after every update (None: no constraint).

        One or two constraints (``normals`` of shape (n,) or (k, n), k <= 2). The estimate is
        projected onto their intersection in the metric of R = P^-1 (module docstring). The
        constraints apply from the next update on; if the current weights violate them, they
        are projected now, so that the weights in force always satisfy them.
        """
        if normals is None:
            self._normals = None
            self._floors = np.zeros(0)
            return
        matrix = np.array(normals, dtype=float)
        matrix = matrix.reshape(1, -1) if matrix.ndim <= 1 else matrix
        bounds = np.array(floors, dtype=float).reshape(-1)
        k = matrix.shape[0]
        if (matrix.ndim != 2 or matrix.shape[1] != self._n or not 1 <= k <= 2
                or not np.all(np.isfinite(matrix)) or not np.all(matrix.any(axis=1))):
            raise ValueError(f'constraint normals must be 1 or 2 rows of {self._n} finite '
                             f'numbers, none all zero, got {normals!r}')
        if bounds.shape != (k,) or not np.all(np.isfinite(bounds)):
            raise ValueError(f'constraint floors must be {k} finite numbers, got {floors!r}')
        if k == 2 and abs(float(np.dot(matrix[0], matrix[1]))) >= (
                (1.0 - 1e-12) * float(np.linalg.norm(matrix[0]) * np.linalg.norm(matrix[1]))):
            raise ValueError('the two constraint normals must not be parallel')
        self._normals = matrix
        self._floors = bounds
        # a projected estimate lands on the boundary up to rounding: within this of the floor
        # it counts as on it, and is not moved again
        self._slack = 1e-12 * np.abs(bounds) + 1e-300
        self._project(count=False)

    @property
    def constraint(self) -> tuple[FloatArray, FloatArray] | None:
        """Return (normals, floors) of the constraints in force, or None."""
        if self._normals is None:
            return None
        return _readonly(self._normals), _readonly(self._floors)

    @property
    def leakage(self) -> float:
        """Return sigma in [0, 1): each update pulls the weights towards c0 by this share."""
        return self._leakage

    @leakage.setter
    def leakage(self, value: float) -> None:
        if not math.isfinite(value) or not 0.0 <= value < 1.0:
            raise ValueError(f'leakage must lie in [0, 1), got {value!r}')
        self._leakage = float(value)

    @property
    def initial_weights(self) -> FloatArray:
        """Return c0, the weights reset() returns to (read-only)."""
        return _readonly(self._c0)

    def _after_update(self) -> None:
        """Leak the weights towards c0 (if asked), then project them onto the constraints."""
        if self._leakage:
            np.subtract(self._c0, self._weights, out=self._trial)
            self._trial *= self._leakage
            self._weights += self._trial
        self._project()

    def _project(self, count: bool = True) -> None:
        """Move the weights onto the constraints' intersection in the metric of P^-1."""
        normals = self._normals
        self.projected = False
        if normals is None:
            return
        floors = self._floors
        weights = self._weights
        if normals.shape[0] == 1:
            normal = normals[0]
            gap = floors[0] - float(normal @ weights)
            if gap <= self._slack[0]:
                return
            pn = self._pn[0]
            np.matmul(self._p, normal, out=pn)
            pn *= gap / float(normal @ pn)
            weights += pn
            self.projected = True
            self.projections += count
            return
        values = self._values
        np.matmul(normals, weights, out=values)
        slack = self._slack
        gaps = (floors[0] - float(values[0]), floors[1] - float(values[1]))
        if gaps[0] <= slack[0] and gaps[1] <= slack[1]:
            return
        first, second = normals
        np.matmul(normals, self._p, out=self._pn)  # rows: P n_i (P is symmetric)
        p_first, p_second = self._pn
        g11, g12 = float(first @ p_first), float(first @ p_second)
        g22 = float(second @ p_second)
        # One active constraint, if its projection satisfies the other (KKT: it is optimal).
        for i, (gap, p_row, normal_other, gap_other) in enumerate((
                (gaps[0], p_first, second, gaps[1]), (gaps[1], p_second, first, gaps[0]))):
            if gap <= slack[i]:
                continue
            scale = gap / (g11 if i == 0 else g22)
            if float(normal_other @ p_row) * scale >= gap_other:
                np.multiply(p_row, scale, out=self._trial)
                weights += self._trial
                self.projected = True
                self.projections += count
                return
        # Both active: C += [P n1, P n2] G^-1 gaps, G the 2 x 2 Gram matrix in the P metric.
        det = g11 * g22 - g12 * g12
        lam1 = (g22 * gaps[0] - g12 * gaps[1]) / det
        lam2 = (g11 * gaps[1] - g12 * gaps[0]) / det
        np.multiply(p_first, lam1, out=self._trial)
        weights += self._trial
        np.multiply(p_second, lam2, out=self._trial)
        weights += self._trial
        self.projected = True
        self.projections += count

    @property
    def forgetting(self) -> float:
        """Return the forgetting factor lambda, in (0, 1]; may be changed between updates."""
        return self._forgetting

    @forgetting.setter
    def forgetting(self, value: float) -> None:
        if not math.isfinite(value) or not 0.0 < value <= 1.0:
            raise ValueError(f'forgetting factor must lie in (0, 1], got {value!r}')
        self._forgetting = float(value)

    @property
    def n(self) -> int:
        """Return the number of weights."""
        return self._n

    @property
    def forgot(self) -> bool:
        """Return whether the last update applied forgetting (exponential: always)."""
        return True

    @property
    def weights(self) -> FloatArray:
        """Return the current weights C(t) (read-only view)."""
        return self._views[0]

    @property
    def P(self) -> FloatArray:  # noqa: N802 (the paper's name)
        """Covariance matrix of the last update (read-only view)."""
        return self._views[1]

    @property
    def R(self) -> FloatArray:  # noqa: N802 (the paper's name)
        """Information matrix of the last update, kept equal to the inverse of P (read-only)."""
        return self._views[2]

    @property
    def prediction_error(self) -> float:
        """Return the a-priori identification error y(t) - l(t)^T C(t-1) of the last update."""
        return self._error

    def update(self, regressor: FloatArray, y: float) -> FloatArray:
        """Update with l(t) and y(t); return C(t). Each algorithm defines its own."""
        raise NotImplementedError

    def update_or_reset(self, regressor: FloatArray,
                        y: float) -> FloatingPointError | OutlierError | None:
        """
        Update as ``update``; if P or the weights overflowed, reset() and return the error.

        The policy the loop and the identifier node share: an overflow (exponential forgetting
        only) starts the identification afresh instead of stopping it. An a-priori error beyond
        ``error_bound`` skips the update (``outliers``); ``OUTLIER_RESET`` in a row reset the
        identifier and return that error. ValueError (a refused sample) still propagates.
        Returns None after a normal or a skipped update.
        """
        try:
            self.update(regressor, y)
        except OutlierError as error:
            self.outliers += 1
            self._outlier_run += 1
            if self._outlier_run >= OUTLIER_RESET:
                self._outlier_run = 0
                self.reset()
                return error
            return None
        except FloatingPointError as error:
            self.reset()
            return error
        self._outlier_run = 0
        return None

    def reset(self) -> None:
        """Return to the initial weights and P(0) = p0 I."""
        self._weights[:] = self._c0
        self._p.fill(0.0)
        np.fill_diagonal(self._p, self._p0)
        self._r.fill(0.0)
        np.fill_diagonal(self._r, 1.0 / self._p0)
        self._error = 0.0
        self._project(count=False)

    def _a_priori_error(self, regressor: FloatArray, y: float) -> float:
        if regressor.shape != (self._n,):
            raise ValueError(
                f'regressor must have shape ({self._n},), got {regressor.shape}')
        error = y - float(regressor @ self._weights)
        if not math.isfinite(error):
            if math.isfinite(y) and np.all(np.isfinite(regressor)):
                raise FloatingPointError(
                    'identifier weights are no longer finite; reset() the identifier')
            raise ValueError(
                f'identification refused a non-finite sample (y={y!r}, regressor={regressor!r});'
                ' weights and covariance are unchanged')
        if abs(error) > self.error_bound:
            self._error = error
            raise OutlierError(f'a-priori error {error:.3g} m beyond the bound of '
                               f'{self.error_bound:g} m: update skipped')
        return error

    def _rank_one_update(self, regressor: FloatArray, error: float, forgetting: float) -> None:
        """Apply P <- (P - P l l^T P / (f + l^T P l)) and C <- C + P(t) l e (eqs. 11-12)."""
        np.matmul(self._p, regressor, out=self._pl)
        denominator = forgetting + float(regressor @ self._pl)
        if not math.isfinite(denominator):
            raise FloatingPointError(
                'covariance P overflowed: forgetting wound it up along a direction that was not'
                ' excited; weights are unchanged, reset() the identifier')
        np.outer(self._pl, self._pl, out=self._outer)
        self._outer /= denominator
        self._p -= self._outer
        # P(t) l(t) = P_bar l / (f + l^T P_bar l): the gain of eq. 11.
        self._pl *= error / denominator
        self._weights += self._pl


class DirectionalForgettingRLS(_RecursiveLeastSquares):
    """
    The paper's directional-forgetting RLS (eqs. 11-14).

    Parameters
    ----------
    n:
        The number of Laguerre weights N.
    forgetting:
        lambda in (0, 1]; the paper uses 0.5 (Table 1). Along the excited direction, a memory
        of about 1 / (1 - lambda) samples.
    dead_zone:
        eta >= 0: no forgetting while ||l(t)|| < eta (eqs. 13-14); the paper uses 1e-3. Choose it
        above the Laguerre-filtered sensor noise.
    p0:
        P(0) = p0 I, R(0) = I / p0; the paper uses 1e5.
    c0:
        The initial weights; default: ``DEFAULT_INITIAL_WEIGHT`` in c0[0], zeros elsewhere.

    """

    def __init__(self, n: int, forgetting: float = 0.5, dead_zone: float = 1e-3,
                 p0: float = 1e5, c0: ArrayLike | None = None) -> None:
        super().__init__(n, forgetting, p0, c0)
        self.dead_zone = dead_zone
        self._forgot = False

    @property
    def dead_zone(self) -> float:
        """Return the dead zone eta on the regressor norm."""
        return self._dead_zone

    @dead_zone.setter
    def dead_zone(self, value: float) -> None:
        if not math.isfinite(value) or value < 0.0:
            raise ValueError(f'dead zone eta must be finite and >= 0, got {value!r}')
        self._dead_zone = float(value)

    @property
    def forgot(self) -> bool:
        """Return whether the last update applied forgetting: ||l|| >= eta, not the dead zone."""
        return self._forgot

    def update(self, regressor: FloatArray, y: float) -> FloatArray:
        """
        Update with the regressor l(t) and the measurement y(t); return C(t) (read-only).

        Raises
        ------
        ValueError
            If the regressor has the wrong shape or the sample is not finite; nothing changes.
        FloatingPointError
            If the covariance or the weights are no longer finite (only exponential forgetting
            can get there: about 70 s at 1 kHz with lambda = 0.99 and a direction not excited).

        """
        error = self._a_priori_error(regressor, y)
        self._error = error
        lam = self._forgetting
        norm_sq = float(regressor @ regressor)
        self._forgot = norm_sq >= self._dead_zone * self._dead_zone and norm_sq > 0.0
        if self._forgot and lam < 1.0:
            np.matmul(self._r, regressor, out=self._rl)
            information = float(regressor @ self._rl)
            # Eq. 13: P_bar = P + (1 - lambda) / lambda * l l^T / (l^T R l).
            np.outer(regressor, regressor, out=self._outer)
            self._outer *= (1.0 - lam) / (lam * information)
            self._p += self._outer
            # Eq. 14: R <- (I - M) R = R - (1 - lambda) R l l^T R / (l^T R l).
            np.outer(self._rl, self._rl, out=self._outer)
            self._outer *= (1.0 - lam) / information
            self._r -= self._outer
        # Eq. 14: R(t) = (I - M) R(t-1) + l l^T.
        np.outer(regressor, regressor, out=self._outer)
        self._r += self._outer
        # Eqs. 11-12.
        self._rank_one_update(regressor, error, 1.0)
        self._after_update()
        return self._views[0]


class ExponentialForgettingRLS(_RecursiveLeastSquares):
    """
    Standard RLS with exponential forgetting (the paper's comparison, section 4.7).

    Parameters
    ----------
    n:
        The number of Laguerre weights N.
    forgetting:
        lambda in (0, 1]; the paper compares with 0.99.
    p0:
        P(0) = p0 I, R(0) = I / p0.
    c0:
        The initial weights; default as for ``DirectionalForgettingRLS``.

    """

    def __init__(self, n: int, forgetting: float = 0.99, p0: float = 1e5,
                 c0: ArrayLike | None = None) -> None:
        super().__init__(n, forgetting, p0, c0)

    def update(self, regressor: FloatArray, y: float) -> FloatArray:
        """
        Update with l(t) and y(t); return C(t) (read-only).

        Raises as ``DirectionalForgettingRLS.update``. Without excitation along some direction,
        P grows as lambda^-t there and overflows after about ln(1e303 / p0) / -ln(lambda)
        samples (about 69 000 for lambda = 0.99, p0 = 1e5): then FloatingPointError.
        """
        error = self._a_priori_error(regressor, y)
        self._error = error
        lam = self._forgetting
        # R(t) = lambda R(t-1) + l l^T
        self._r *= lam
        np.outer(regressor, regressor, out=self._outer)
        self._r += self._outer
        # P(t) = (P - P l l^T P / (lambda + l^T P l)) / lambda
        self._rank_one_update(regressor, error, lam)
        self._p /= lam
        self._after_update()
        return self._views[0]
