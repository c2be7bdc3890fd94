"""
K joints at once: the Laguerre model state, the identifier, the law and the sample front.

A hand holds K actuators ("joints": one wire, or one antagonistic pair) that share one sample
clock and one model period. The objects here hold the K joints as arrays and update them
together with numpy, one call per operation for all joints; each joint is, row by row, what
the one-joint objects of ``model_rate``, ``identification``, ``control`` and ``loop`` compute
on the same inputs. ``joints`` builds them from K ``LoopSettings`` and runs them offline
(``JointsLoop``).

``BatchModelState``
    K Laguerre states at the model period (``model_rate.ModelState`` per joint): per-joint
    poles, one order N, one tick logic for all (the stamps are shared).
``BatchIdentifier``
    K RLS estimates, DF-RLS or exponential forgetting (one algorithm for the batch), with
    the projection, the leakage, the a-priori error bound and the resets of
    ``identification`` per joint, and a mask of the joints that update at a tick.
``BatchLaw``
    K predictive laws (``control.PredictiveLaw`` per joint): per-joint A, B, r, limits and
    gain sign, one horizon.
``BatchFront``, ``BatchLaw.act``
    ``loop.SampleFront`` and ``loop.act`` for K joints: one ``sample_guard.SampleGuard`` per
    joint, one model state for all, what the law does with each joint's sample.

Bit for bit. Every elementwise operation is the one the one-joint code performs, in the same
order, on the same operands (numpy's elementwise loops round each operation once, as Python's
floats do). The reductions are the delicate part: the one-joint code takes its dot products
and matrix-vector products through numpy's ``matmul``/``dot``, which hand them to BLAS
(``ddot``, ``dgemv``, ``dgemm``), whose kernels sum in their own order (and may fuse
multiply-adds). Here every such product is a *stacked* ``matmul``: (K, 1, N) @ (K, N, 1) for
a dot product, (K, N, N) @ (K, N, 1) for a matrix-vector product, (K, 2, N) @ (K, N, N) for
the two projection rows. ``matmul`` runs its inner loop once per stacked item and chooses
the kernel from the core dimensions of that item, so each joint goes through the same BLAS
call with the same operands as the one-joint code, and the results are the same bits;
test_batch.py asserts equality to the bit, not a tolerance, over long randomised runs. A
reduction written as ``einsum`` or ``(a * b).sum(axis=1)`` would sum in another order and
agree only to about 1e-15 relative; none is used.

Why the bits and not a tolerance: the loop feeds each result back (the identifier's
recursion, the law's command into the plant and the Laguerre state), and the paper profile's
loop is chaotic (docs/controller.md, "Profiles"): a difference of one rounding grows until
the runs part. Equal bits keep joint k of a hand and its one-joint loop the same run.

Allocation: no numpy array is allocated per sample (Python's own floats and the lists of
``tolist`` aside). Every array is allocated at construction, with the views (rows, columns,
masks broadcast to (K, 1) and (K, 1, 1)) the operations need, and the constants of the
operations are 0-d arrays; a call writes into them with ``out=`` and ``where=``. The joints
that do not take part in an operation (masked, refused, reset) keep their values: the law
and the front leave them out with ``where=``; the identifier's update, whose masks would
cost more than its arithmetic, computes every row on harmless inputs and puts back the rows
of the joints that do not update (``BatchIdentifier._set_aside``).
"""

from __future__ import annotations

from collections.abc import Sequence
import math
import sys

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .control import DEFAULT_PHI_MIN, horizon_matrices, LawStatus
from .identification import OUTLIER_RESET
from .laguerre import laguerre_matrices
from .loop import ALGORITHMS, AT_TICK, HOLD, LATEST, SAFE
from .model_input import ModelInput
from .model_rate import MAX_GAP, NANOSECONDS, period_ns, samples_per_tick
from .sample_guard import BAD, FAULT, SampleGuard

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

_LARGEST = sys.float_info.max


def _ro(array: FloatArray) -> FloatArray:
    view: FloatArray = array.view()
    view.setflags(write=False)
    return view


def _ro_bool(array: BoolArray) -> BoolArray:
    view: BoolArray = array.view()
    view.setflags(write=False)
    return view


def _ro_int(array: IntArray) -> IntArray:
    view: IntArray = array.view()
    view.setflags(write=False)
    return view


def _constant(value: float) -> FloatArray:
    """Return a 0-d array: a ufunc takes it as it is, where it converts a Python float anew."""
    return np.array(float(value))


def _check_shape(value: object, shape: tuple[int, ...], what: str) -> None:
    """Refuse what is not a numpy array of ``shape`` (no conversion on the sample path)."""
    if not isinstance(value, np.ndarray) or value.shape != shape:
        got = value.shape if isinstance(value, np.ndarray) else type(value).__name__
        raise ValueError(f'{what} must be a numpy array of shape {shape}, got {got}')


def _per_joint(value: ArrayLike, k: int, what: str) -> FloatArray:
    """Return a value given for all joints (a scalar) or per joint ((K,)) as K floats."""
    array = np.array(value, dtype=float)
    if array.ndim == 0:
        array = np.full(k, float(array))
    if array.shape != (k,):
        raise ValueError(f'{what} must be one number or {k} (one per joint), got {value!r}')
    return array


class BatchModelState:
    """
    K Laguerre states at one model period, driven by each joint's applied input.

    ``observe(stamp_ns, applied, measurement)`` is ``model_rate.ModelState.observe`` for K
    joints that share the stamps: the tick decision, the missed samples and the clock jumps
    are the same for all (one clock), the sums, means and states are per joint. Each joint's
    ``state`` row equals, to the bit, that of a ModelState with its pole on the same inputs.

    Parameters
    ----------
    poles:
        The Laguerre pole of each joint at the model period, shape (K,).
    order:
        The number of Laguerre filters N, the same for all joints.
    model_input:
        What the models take as input (voltage or signed squared voltage), for all joints.
    sample_period, model_period:
        Seconds; ``model_period`` None or 0: every sample is a tick (the paper).
    average_output:
        At a tick, ``output`` is the mean measurement of the period (else the last one).

    """

    def __init__(self, poles: ArrayLike, order: int, model_input: ModelInput | str,
                 sample_period: float, model_period: float | None = None,
                 average_output: bool = False) -> None:
        pole_array = np.array(poles, dtype=float).reshape(-1)
        k = pole_array.shape[0]
        if k < 1:
            raise ValueError('a batch needs at least one joint (poles is empty)')
        matrices = [laguerre_matrices(float(a), order) for a in pole_array]
        n = int(order)
        self.k = k
        """The number of joints K."""
        self.n = n
        """The Laguerre order N."""
        self.poles = _ro(pole_array)
        """The pole of each joint (read-only)."""
        self._a = np.stack([a for a, _ in matrices])
        self._b = np.stack([b for _, b in matrices])
        self._a.setflags(write=False)
        self._b.setflags(write=False)
        self.model_input = ModelInput.parse(model_input)
        self.samples_per_tick = samples_per_tick(sample_period, model_period)
        self._squared = self.model_input is ModelInput.SQUARED
        self._every = self.samples_per_tick == 1
        self._sample = period_ns(sample_period)
        self._gap_limit = self._sample + self._sample // 2
        self._period = (period_ns(sample_period) if self._every
                        else period_ns(model_period or 0.0, 'model period'))
        self._average_output = bool(average_output)
        self._previous: int | None = None
        self._last: int | None = None
        self._count = 0
        self._extra = 0
        self.missed = 0
        """Sample periods missed (gaps in the stamps), since creation."""
        self.time_jumps = 0
        """Stamps that went back, or forward by more than MAX_GAP periods, since creation."""
        self._state = np.zeros((k, n))
        self._state_col = self._state[:, :, None]
        self._next = np.zeros((k, n))
        self._next_col = self._next[:, :, None]
        self._scaled_b = np.zeros((k, n))
        self._sum = np.zeros(k)
        self._output_sum = np.zeros(k)
        self._model = np.zeros(k)
        self._mean = np.zeros(k)
        self._mean_col = self._mean[:, None]
        self._output = np.zeros(k)
        self._divisor = _constant(1.0)
        self._views = (_ro(self._state), _ro(self._mean), _ro(self._output))

    @property
    def A(self) -> FloatArray:  # noqa: N802 (the paper's name)
        """Return the state matrices, (K, N, N), read-only."""
        return self._a

    @property
    def B(self) -> FloatArray:  # noqa: N802 (the paper's name)
        """Return the input vectors, (K, N), read-only."""
        return self._b

    @property
    def state(self) -> FloatArray:
        """Return the Laguerre states of the last tick, (K, N) (read-only view)."""
        return self._views[0]

    @property
    def mean(self) -> FloatArray:
        """Return the mean model input of the last model period, (K,) (read-only view)."""
        return self._views[1]

    @property
    def output(self) -> FloatArray:
        """Return the measurement of the last tick (or its period's mean), (K,) (read-only)."""
        return self._views[2]

    @property
    def period(self) -> float:
        """Return the model period, s."""
        return self._period / NANOSECONDS

    def observe(self, stamp_ns: int, applied: FloatArray, measurement: FloatArray) -> bool:
        """
        Add the inputs applied over the sample ending at stamp_ns; return True at a model tick.

        ``applied`` and ``measurement`` are numpy arrays of shape (K,), V and m.
        """
        _check_shape(applied, (self.k,), 'applied')
        _check_shape(measurement, (self.k,), 'measurement')
        previous = self._previous
        self._previous = stamp_ns
        if previous is not None and not 0 < stamp_ns - previous <= self._gap_limit:
            if self._gap_limit < stamp_ns - previous <= MAX_GAP * self._sample:
                return self._observe_gap(stamp_ns, previous, applied, measurement)
            self.time_jumps += 1
        self._add(self._to_model(applied))
        np.add(self._output_sum, measurement, out=self._output_sum)
        self._count += 1
        if not self._every:
            index = stamp_ns // self._period
            if index == self._last:
                return False
            self._last = index
        self._tick(measurement, 1)
        return True

    def _to_model(self, applied: FloatArray) -> FloatArray:
        if not self._squared:
            return applied
        model = self._model
        np.multiply(applied, applied, out=model)
        np.copysign(model, applied, out=model)
        return model

    def _add(self, model: FloatArray) -> None:
        np.add(self._sum, model, out=self._sum)

    def _tick(self, measurement: FloatArray, advances: int) -> None:
        divisor = self._divisor
        divisor[()] = self._count
        np.divide(self._sum, divisor, out=self._mean)
        if self._average_output:
            divisor[()] = self._count - self._extra
            np.divide(self._output_sum, divisor, out=self._output)
        else:
            np.copyto(self._output, measurement)
        self._sum.fill(0.0)
        self._output_sum.fill(0.0)
        self._count = 0
        self._extra = 0
        for _ in range(advances):
            # LaguerreFilter.advance for each joint: A l, B u, their sum
            np.matmul(self._a, self._state_col, out=self._next_col)
            np.multiply(self._b, self._mean_col, out=self._scaled_b)
            np.add(self._next, self._scaled_b, out=self._state)

    def _observe_gap(self, stamp_ns: int, previous: int, applied: FloatArray,
                     measurement: FloatArray) -> bool:
        """Take a sample n > 1 periods after the previous one (``model_rate``)."""
        periods = (stamp_ns - previous + self._sample // 2) // self._sample
        self.missed += periods - 1
        model = self._to_model(applied)
        if model is applied:
            model = self._model
            np.copyto(model, applied)
        np.multiply(model, periods, out=model)
        self._add(model)
        np.add(self._output_sum, measurement, out=self._output_sum)
        self._count += periods
        self._extra += periods - 1
        if self._every:
            self._tick(measurement, periods)
            return True
        index = stamp_ns // self._period
        if index == self._last:
            return False
        ticks = 1 if self._last is None else index - self._last
        self._last = index
        self._tick(measurement, ticks)
        return True

    def reset(self) -> None:
        """Zero the states and forget the period under way (all joints: one clock)."""
        self._state.fill(0.0)
        self._last = None
        self._previous = None
        self._extra = 0
        self._count = 0
        self._sum.fill(0.0)
        self._output_sum.fill(0.0)
        self._mean.fill(0.0)
        self._output.fill(0.0)


class BatchIdentifier:
    """
    K RLS estimates of the Laguerre weights, updated together; one algorithm for the batch.

    Each joint is the identifier ``loop.make_identifier`` gives (``identification``), driven
    through ``update_or_reset``: ``update(regressors, outputs, mask)`` updates the joints of
    ``mask`` with their regressor l(t) and output y(t), and for each of them, as the one-joint
    identifier does,

    - skips an a-priori error beyond ``error_bound`` (``outliers``; ``OUTLIER_RESET`` in a
      row reset the joint),
    - resets the joint when its covariance or weights overflowed (exponential forgetting),
    - refuses a non-finite sample (the joint is left unchanged: ``refused``, ``refusals``;
      the one-joint identifier raises ValueError, which here would stop the other joints).

    A reset or a refusal in one joint changes nothing in the others. ``reset_now`` says which
    joints the last update reset, ``resets`` counts them (automatic resets only), and
    ``reasons[k]`` holds the message the one-joint identifier would have given for joint k's
    last refusal or reset. Row k of ``weights``, ``P``, ``R``, ``prediction_error``,
    ``forgot`` and ``projected``, and the counters, equal to the bit those of a one-joint
    identifier on joint k's samples (module docstring).

    Parameters
    ----------
    c0:
        The initial weights, (K, N): the weights ``reset`` returns to.
    algorithm:
        'directional' (DF-RLS, the paper's) or 'exponential'.
    forgetting:
        lambda in (0, 1], for all joints; default 0.5 (DF-RLS) or 0.99 (exponential).
    dead_zone:
        DF-RLS's eta >= 0, for all joints.
    p0:
        P(0) = p0 I, R(0) = I / p0, for all joints.

    """

    def __init__(self, c0: ArrayLike, algorithm: str = 'directional',
                 forgetting: float | None = None, dead_zone: float = 1e-3,
                 p0: float = 1e5) -> None:
        if algorithm not in ALGORITHMS:
            raise ValueError(f'algorithm must be one of {ALGORITHMS}, got {algorithm!r}')
        weights = np.array(c0, dtype=float)
        if weights.ndim != 2 or weights.shape[0] < 1 or weights.shape[1] < 1 or not np.all(
                np.isfinite(weights)):
            raise ValueError(f'c0 must be K x N finite numbers (K joints, N weights), got '
                             f'shape {weights.shape}')
        if not math.isfinite(p0) or p0 <= 0.0:
            raise ValueError(f'p0 (P(0) = p0 I) must be finite and > 0, got {p0!r}')
        k, n = weights.shape
        self.k = k
        """The number of joints K."""
        self.n = n
        """The number of weights N."""
        self.algorithm = algorithm
        self._directional = algorithm == 'directional'
        self._lam, self._one_minus_lam = _constant(1.0), _constant(0.0)
        self._eta2, self._leak, self._bound = _constant(0.0), _constant(0.0), _constant(0.0)
        self._zero, self._one = _constant(0.0), _constant(1.0)
        self._false = np.zeros(weights.shape[0], dtype=bool)
        self.forgetting = (0.5 if self._directional else 0.99) if forgetting is None else (
            forgetting)
        self.dead_zone = dead_zone
        self.leakage = 0.0
        self.error_bound = math.inf
        self._p0 = float(p0)
        self._c0 = weights
        self._c0.setflags(write=False)
        eye = np.eye(n)
        self._p_start = np.stack([eye * self._p0] * k)
        self._r_start = np.stack([eye / self._p0] * k)
        self._w = weights.copy()
        self._p = self._p_start.copy()
        self._r = self._r_start.copy()
        self._w_col = self._w[:, :, None]
        # the sample and the estimate's working arrays, each with the views it is used as
        self._l = np.zeros((k, n))
        self._l_col, self._l_row = self._l[:, :, None], self._l[:, None, :]
        self._y = np.zeros(k)
        self._pl = np.zeros((k, n))
        self._pl_col, self._pl_row = self._pl[:, :, None], self._pl[:, None, :]
        self._rl = np.zeros((k, n))
        self._rl_col, self._rl_row = self._rl[:, :, None], self._rl[:, None, :]
        self._ll = np.zeros((k, n, n))
        self._outer = np.zeros((k, n, n))
        self._trial = np.zeros((k, n))
        self._dot3 = np.zeros((k, 1, 1))
        self._dot = self._dot3.reshape(k)
        self._new_error = np.zeros(k)
        self._abs = np.zeros(k)
        self._denominator = np.zeros(k)
        self._denominator3 = self._denominator[:, None, None]
        self._scale = np.zeros(k)
        self._scale2 = self._scale[:, None]
        self._scale3 = self._scale[:, None, None]
        self._error = np.zeros(k)
        # masks: the joints asked to update, those updating, those forgetting, scratch
        self._active = np.zeros(k, dtype=bool)
        self._update = np.zeros(k, dtype=bool)
        self._forget = np.zeros(k, dtype=bool)
        self._forget3 = self._forget[:, None, None]
        self._flag = np.zeros(k, dtype=bool)
        self._forgot = np.zeros(k, dtype=bool) | (not self._directional)
        self._projected = np.zeros(k, dtype=bool)
        self._refused = np.zeros(k, dtype=bool)
        self._reset_now = np.zeros(k, dtype=bool)
        self._reset_mask = np.zeros(k, dtype=bool)
        self._overflowed = False
        self._aside = np.zeros(k, dtype=bool)
        self._aside2, self._aside3 = self._aside[:, None], self._aside[:, None, None]
        self._w_kept = np.zeros((k, n))
        self._p_kept = np.zeros((k, n, n))
        self._r_kept = np.zeros((k, n, n))
        self._unit = np.zeros((k, n))
        self._unit[:, 0] = 1.0
        self._events = False  # whether the last update refused or reset a joint
        self._projections = np.zeros(k, dtype=np.int64)
        self._outliers = np.zeros(k, dtype=np.int64)
        self._refusals = np.zeros(k, dtype=np.int64)
        self._resets = np.zeros(k, dtype=np.int64)
        self._outlier_run = np.zeros(k, dtype=np.int64)
        self._runs = False  # whether some joint has an outlier run under way
        self.reasons: list[str] = [''] * k
        """Per joint, why its last update was refused or why it was last reset ('': never)."""
        self._constraint = _Projection(self)
        self._views = (_ro(self._w), _ro(self._p), _ro(self._r), _ro(self._error))
        self._flag_views = (_ro_bool(self._forgot), _ro_bool(self._projected),
                            _ro_bool(self._refused), _ro_bool(self._reset_now))
        self._count_views = (_ro_int(self._projections), _ro_int(self._outliers),
                             _ro_int(self._refusals), _ro_int(self._resets))

    # --- settings (the one-joint identifiers' names and checks) -------------------------

    @property
    def forgetting(self) -> float:
        """Return lambda in (0, 1], for all joints; may be changed between updates."""
        return self._forgetting

    @forgetting.setter
    def forgetting(self, value: float) -> None:
        if not math.isfinite(value) or not 0.0 < value <= 1.0:
            raise ValueError(f'forgetting factor must lie in (0, 1], got {value!r}')
        self._forgetting = float(value)
        self._lam[()] = self._forgetting
        self._one_minus_lam[()] = 1.0 - self._forgetting

    @property
    def dead_zone(self) -> float:
        """Return DF-RLS's dead zone eta on the regressor norm (unused by exponential)."""
        return self._dead_zone

    @dead_zone.setter
    def dead_zone(self, value: float) -> None:
        if not math.isfinite(value) or value < 0.0:
            raise ValueError(f'dead zone eta must be finite and >= 0, got {value!r}')
        self._dead_zone = float(value)
        self._eta2[()] = self._dead_zone * self._dead_zone

    @property
    def leakage(self) -> float:
        """Return sigma in [0, 1): each update pulls the weights towards c0 by this share."""
        return self._leakage

    @leakage.setter
    def leakage(self, value: float) -> None:
        if not math.isfinite(value) or not 0.0 <= value < 1.0:
            raise ValueError(f'leakage must lie in [0, 1), got {value!r}')
        self._leakage = float(value)
        self._leak[()] = self._leakage

    @property
    def error_bound(self) -> float:
        """Return the a-priori error bound (m; inf: none), for all joints."""
        return self._error_bound

    @error_bound.setter
    def error_bound(self, value: float) -> None:
        if math.isnan(value) or value <= 0.0:
            raise ValueError(f'error bound must be > 0 (inf: none), got {value!r}')
        self._error_bound = float(value)
        # |e| <= this passes: the bound, or for none the largest float (NaN and inf fail)
        self._bound[()] = min(float(value), _LARGEST)

    def constrain(self, normals: ArrayLike | None, floors: ArrayLike = 0.0) -> None:
        """
        Keep ``normals[k, i] . C_k >= floors[k, i]`` after every update (None: none).

        ``normals`` (K, c, N) and ``floors`` (K, c), c = 1 or 2 constraints per joint, the
        same c for all (what ``loop.sign_constraint`` gives each joint, stacked). Each
        joint's checks and projection are those of the one-joint ``constrain``.
        """
        self._constraint.configure(normals, floors)

    @property
    def constraint(self) -> tuple[FloatArray, FloatArray] | None:
        """Return (normals (K, c, N), floors (K, c)) of the constraints in force, or None."""
        return self._constraint.get()

    # --- read access --------------------------------------------------------------------

    @property
    def initial_weights(self) -> FloatArray:
        """Return c0, (K, N), the weights reset() returns to (read-only)."""
        return self._c0

    @property
    def weights(self) -> FloatArray:
        """Return the current weights C(t), (K, N) (read-only view)."""
        return self._views[0]

    @property
    def P(self) -> FloatArray:  # noqa: N802 (the paper's name)
        """Return the covariance matrices, (K, N, N) (read-only view)."""
        return self._views[1]

    @property
    def R(self) -> FloatArray:  # noqa: N802 (the paper's name)
        """Return the information matrices, (K, N, N) (read-only view)."""
        return self._views[2]

    @property
    def prediction_error(self) -> FloatArray:
        """Return each joint's a-priori error of its last update (or skipped update), (K,)."""
        return self._views[3]

    @property
    def forgot(self) -> BoolArray:
        """Return, per joint, whether its last update forgot: DF-RLS's ||l|| >= eta, (K,)."""
        return self._flag_views[0]

    @property
    def projected(self) -> BoolArray:
        """Return whether each joint's last update was projected, (K,)."""
        return self._flag_views[1]

    @property
    def refused(self) -> BoolArray:
        """Return the joints whose sample the last update refused as non-finite, (K,)."""
        return self._flag_views[2]

    @property
    def reset_now(self) -> BoolArray:
        """Return the joints the last update reset (overflow, or OUTLIER_RESET outliers)."""
        return self._flag_views[3]

    @property
    def projections(self) -> IntArray:
        """Return, per joint, the updates whose estimate the constraints moved, (K,)."""
        return self._count_views[0]

    @property
    def outliers(self) -> IntArray:
        """Return, per joint, the updates skipped for their a-priori error, (K,)."""
        return self._count_views[1]

    @property
    def refusals(self) -> IntArray:
        """Return, per joint, the samples refused as non-finite, (K,)."""
        return self._count_views[2]

    @property
    def resets(self) -> IntArray:
        """Return, per joint, the automatic resets: overflows and outlier runs, (K,)."""
        return self._count_views[3]

    # --- the update ---------------------------------------------------------------------

    def update(self, regressors: FloatArray, outputs: FloatArray,
               mask: BoolArray | None = None) -> FloatArray:
        """
        Update the joints of ``mask`` (None: all) with l(t) and y(t); return the weights.

        ``regressors`` (K, N), ``outputs`` (K,) and ``mask`` (K,) bool are numpy arrays; the
        joints outside ``mask`` are left as they are. Returns ``weights`` (read-only view).
        """
        k = self.k
        _check_shape(regressors, (k, self.n), 'regressors')
        _check_shape(outputs, (k,), 'outputs')
        active = self._active
        if mask is None:
            active.fill(True)
        else:
            _check_shape(mask, (k,), 'mask')
            np.copyto(active, mask)
        if self._events:
            self._refused.fill(False)
            self._reset_now.fill(False)
            self._events = False
        count = np.count_nonzero(active)
        if not count:
            return self._views[0]
        np.copyto(self._l, regressors)
        np.copyto(self._y, outputs)
        update = self._update
        # the a-priori error y - l . C: joints whose error is not finite, or beyond the
        # bound, are sorted out by _screen (rare)
        np.matmul(self._l_row, self._w_col, out=self._dot3)
        np.subtract(self._y, self._dot, out=self._new_error)
        np.abs(self._new_error, out=self._abs)
        np.less_equal(self._abs, self._bound, out=update)
        np.logical_and(update, active, out=update)
        if np.count_nonzero(update) != count:
            self._screen()
        updating = np.count_nonzero(update)
        if not updating:
            self._finish()
            return self._views[0]
        full = updating == k
        if full:
            np.copyto(self._error, self._new_error)
        else:
            self._set_aside()
            np.copyto(self._error, self._new_error, where=update)
        self._overflowed = False
        if self._directional:
            self._directional_update()
        else:
            self._exponential_update()
        if not full:
            self._restore()
        if self._overflowed:
            self._reset_rows(self._reset_mask)
        self._finish()
        return self._views[0]

    def _set_aside(self) -> None:
        """
        Keep the joints that do not update out of the update that follows.

        The update then computes on every row without masks (masks cost more than the
        arithmetic): the rows of the joints that do not update are saved here and restored
        by ``_restore``, and their working regressor is a unit vector with y = 0, so that
        their rows compute only finite numbers (their P and R are finite and positive
        definite), which are thrown away.
        """
        np.logical_not(self._update, out=self._aside)
        np.copyto(self._w_kept, self._w)
        np.copyto(self._p_kept, self._p)
        np.copyto(self._r_kept, self._r)
        np.copyto(self._l, self._unit, where=self._aside2)
        np.copyto(self._y, self._zero, where=self._aside)

    def _restore(self) -> None:
        """Put back the rows that ``_set_aside`` saved."""
        np.copyto(self._w, self._w_kept, where=self._aside2)
        np.copyto(self._p, self._p_kept, where=self._aside3)
        np.copyto(self._r, self._r_kept, where=self._aside3)

    def _screen(self) -> None:
        """Sort the joints that failed the error check: overflow, refused, outlier."""
        reset = self._reset_mask
        reset.fill(False)
        for j in np.flatnonzero(self._active & ~self._update).tolist():
            error = float(self._new_error[j])
            y = float(self._y[j])
            regressor = self._l[j]
            if not math.isfinite(error):
                if math.isfinite(y) and np.all(np.isfinite(regressor)):
                    reset[j] = True
                    self.reasons[j] = ('identifier weights are no longer finite; reset() the '
                                       'identifier')
                    continue
                self._refused[j] = True
                self._refusals[j] += 1
                self._events = True
                self.reasons[j] = (
                    f'identification refused a non-finite sample (y={y!r}, regressor='
                    f'{regressor.copy()!r}); weights and covariance are unchanged')
                continue
            self._error[j] = error
            self._outliers[j] += 1
            self._outlier_run[j] += 1
            self._runs = True
            if self._outlier_run[j] >= OUTLIER_RESET:
                self._outlier_run[j] = 0
                reset[j] = True
                self.reasons[j] = (f'a-priori error {error:.3g} m beyond the bound of '
                                   f'{self._error_bound:g} m: update skipped')
        if reset.any():
            self._reset_rows(reset)

    def _directional_update(self) -> None:
        """Eqs. 11-14 for the joints of ``_update`` (DirectionalForgettingRLS.update)."""
        forget = self._forget
        lam, one_minus_lam = self._lam, self._one_minus_lam
        np.matmul(self._l_row, self._l_col, out=self._dot3)  # ||l||^2
        np.greater_equal(self._dot, self._eta2, out=forget)
        np.greater(self._dot, self._zero, out=self._flag)
        np.logical_and(forget, self._flag, out=forget)
        np.copyto(self._forgot, forget, where=self._update)
        np.multiply(self._l_col, self._l_row, out=self._ll)  # l l^T
        forgetting = np.count_nonzero(forget)
        if self._forgetting < 1.0 and forgetting:
            every = forgetting == self.k  # then no mask (module docstring)
            np.matmul(self._r, self._l_col, out=self._rl_col)
            np.matmul(self._l_row, self._rl_col, out=self._dot3)  # l^T R l
            information = self._dot
            # Eq. 13: P_bar = P + (1 - lambda) / lambda * l l^T / (l^T R l).
            np.multiply(lam, information, out=self._denominator)
            if every:
                np.divide(one_minus_lam, self._denominator, out=self._scale)
            else:
                np.divide(one_minus_lam, self._denominator, out=self._scale, where=forget)
            np.multiply(self._ll, self._scale3, out=self._outer)
            if every:
                np.add(self._p, self._outer, out=self._p)
            else:
                np.add(self._p, self._outer, out=self._p, where=self._forget3)
            # Eq. 14: R <- R - (1 - lambda) R l l^T R / (l^T R l).
            np.multiply(self._rl_col, self._rl_row, out=self._outer)
            if every:
                np.divide(one_minus_lam, information, out=self._scale)
            else:
                np.divide(one_minus_lam, information, out=self._scale, where=forget)
            np.multiply(self._outer, self._scale3, out=self._outer)
            if every:
                np.subtract(self._r, self._outer, out=self._r)
            else:
                np.subtract(self._r, self._outer, out=self._r, where=self._forget3)
        # Eq. 14: R(t) = (I - M) R(t-1) + l l^T.
        np.add(self._r, self._ll, out=self._r)
        self._rank_one_update(self._one)
        self._after_update()

    def _exponential_update(self) -> None:
        """Exponential forgetting for the joints of ``_update`` (ExponentialForgettingRLS)."""
        lam = self._lam
        # R(t) = lambda R(t-1) + l l^T
        np.multiply(self._r, lam, out=self._r)
        np.multiply(self._l_col, self._l_row, out=self._ll)
        np.add(self._r, self._ll, out=self._r)
        # P(t) = (P - P l l^T P / (lambda + l^T P l)) / lambda
        self._rank_one_update(lam)
        np.divide(self._p, lam, out=self._p)
        self._after_update()

    def _rank_one_update(self, forgetting: FloatArray) -> None:
        """Eqs. 11-12; joints whose denominator is not finite are reset at the end instead."""
        update = self._update
        np.matmul(self._p, self._l_col, out=self._pl_col)
        np.matmul(self._l_row, self._pl_col, out=self._dot3)
        np.add(forgetting, self._dot, out=self._denominator)
        np.isfinite(self._denominator, out=self._flag)
        np.logical_and(self._flag, update, out=self._flag)
        if np.count_nonzero(self._flag) != np.count_nonzero(update):
            # P overflowed (exponential forgetting): the one-joint identifier raises here
            # and resets, so these rows take no further part and are reset by update()
            reset = self._reset_mask
            np.logical_xor(update, self._flag, out=reset)
            for j in np.flatnonzero(reset).tolist():
                self.reasons[j] = ('covariance P overflowed: forgetting wound it up along a '
                                   'direction that was not excited; weights are unchanged, '
                                   'reset() the identifier')
            np.copyto(update, self._flag)
            self._overflowed = True
        np.multiply(self._pl_col, self._pl_row, out=self._outer)
        np.divide(self._outer, self._denominator3, out=self._outer)
        np.subtract(self._p, self._outer, out=self._p)
        # P(t) l(t) = P_bar l / (f + l^T P_bar l): the gain of eq. 11.
        np.divide(self._error, self._denominator, out=self._scale)
        np.multiply(self._pl, self._scale2, out=self._pl)
        np.add(self._w, self._pl, out=self._w)

    def _after_update(self) -> None:
        """Leak the weights towards c0, then project the updated joints' weights."""
        if self._leakage:
            np.subtract(self._c0, self._w, out=self._trial)
            np.multiply(self._trial, self._leak, out=self._trial)
            np.add(self._w, self._trial, out=self._w)
        self._constraint.project(self._update, count=True)

    def _finish(self) -> None:
        """End an update: the updated joints' outlier runs end."""
        if self._runs:
            np.copyto(self._outlier_run, 0, where=self._update)
            self._runs = bool(self._outlier_run.any())

    def _reset_rows(self, mask: BoolArray) -> None:
        """Reset the joints of ``mask`` (counted as automatic resets) and project them."""
        self._resets += mask
        self._reset_now |= mask
        self._events = True
        self._reset_joints(mask)

    def _reset_joints(self, mask: BoolArray) -> None:
        np.copyto(self._w, self._c0, where=mask[:, None])
        np.copyto(self._p, self._p_start, where=mask[:, None, None])
        np.copyto(self._r, self._r_start, where=mask[:, None, None])
        np.copyto(self._error, 0.0, where=mask)
        self._constraint.project(mask, count=False)

    def reset(self, mask: BoolArray | None = None) -> None:
        """Return the joints of ``mask`` (None: all) to c0 and P(0) = p0 I (not counted)."""
        joints = np.ones(self.k, dtype=bool) if mask is None else np.array(mask, dtype=bool)
        if joints.shape != (self.k,):
            raise ValueError(f'mask must have shape ({self.k},), got {joints.shape}')
        self._reset_joints(joints)


class _Projection:
    """The constraints of a BatchIdentifier, and the projection of its weights onto them."""

    def __init__(self, owner: BatchIdentifier) -> None:
        self._owner = owner
        k, n = owner.k, owner.n
        self.rows = 0
        self._normals = np.zeros((k, 2, n))
        self._floors = np.zeros((k, 2))
        self._slack = np.zeros((k, 2))
        self._a = np.zeros((k, 4))
        self._a_views = tuple(self._a[:, i] for i in range(4))
        self._scale_first, self._scale_second = self._a_views[0], self._a_views[1]
        self._scale_first_col = self._scale_first[:, None]
        self._scale_second_col = self._scale_second[:, None]
        self._b = np.zeros((k, 3))
        self._b_views = tuple(self._b[:, i] for i in range(3))
        self._masks = np.zeros((k, 6), dtype=bool)
        self._mask_views = tuple(self._masks[:, i] for i in range(6))
        self._first_col = self._mask_views[3][:, None]
        self._second_col = self._mask_views[4][:, None]
        self._need = np.zeros(k, dtype=bool)
        self._need2 = self._need[:, None]

    def configure(self, normals: ArrayLike | None, floors: ArrayLike) -> None:
        owner = self._owner
        k, n = owner.k, owner.n
        if normals is None:
            self.rows = 0
            return
        matrix = np.array(normals, dtype=float)
        if matrix.ndim == 2:
            matrix = matrix[:, None, :]
        bounds = np.array(floors, dtype=float)
        if bounds.ndim == 1 and matrix.ndim == 3 and matrix.shape[1] == 1:
            bounds = bounds[:, None]
        if (matrix.ndim != 3 or matrix.shape[0] != k or matrix.shape[2] != n
                or not 1 <= matrix.shape[1] <= 2 or not np.all(np.isfinite(matrix))
                or not np.all(matrix.any(axis=2))):
            raise ValueError(f'constraint normals must be {k} x (1 or 2) rows of {n} finite '
                             f'numbers, none all zero, got shape {matrix.shape}')
        rows = matrix.shape[1]
        if bounds.shape != (k, rows) or not np.all(np.isfinite(bounds)):
            raise ValueError(f'constraint floors must be {k} x {rows} finite numbers, got '
                             f'shape {bounds.shape}')
        if rows == 2:
            for j in range(k):
                first, second = matrix[j]
                if abs(float(np.dot(first, second))) >= (1.0 - 1e-12) * float(
                        np.linalg.norm(first) * np.linalg.norm(second)):
                    raise ValueError(f'the two constraint normals of joint {j} must not be '
                                     'parallel')
        self.rows = rows
        self._normals = np.ascontiguousarray(matrix)
        self._floors = np.ascontiguousarray(bounds)
        self._slack = 1e-12 * np.abs(self._floors) + 1e-300
        # the views the projection computes with (see project)
        self._normals_row = self._normals[:, :, None, :]  # (K, c, 1, N)
        self._normal_row = self._normals_row[:, 0]  # (K, 1, N)
        self._normal_col = self._normals[:, 0, :, None]  # (K, N, 1)
        self._values = np.zeros((k, rows))
        self._values_col = self._values[:, :, None]
        self._gaps = np.zeros((k, rows))
        self._gap_first, self._gap_second = self._gaps[:, 0], self._gaps[:, -1]
        self._over = np.zeros((k, rows), dtype=bool)
        self._over_first, self._over_second = self._over[:, 0], self._over[:, -1]
        self._pn = np.zeros((k, rows, n))
        self._pn_first, self._pn_second = self._pn[:, 0, :], self._pn[:, -1, :]
        self._pn_col = self._pn[:, :, :, None]  # (K, c, N, 1)
        self._pn_first_col = self._pn_col[:, 0]
        self._pn_swapped_col = self._pn[:, ::-1, :, None]
        self._g = np.zeros((k, rows, 1, 1))
        self._g_first = self._g[:, 0]
        self._g11, self._g22 = self._g[:, 0, 0, 0], self._g[:, -1, 0, 0]
        self._cross = np.zeros((k, rows, 1, 1))
        self._g12, self._g21 = self._cross[:, 0, 0, 0], self._cross[:, -1, 0, 0]
        self.project(np.ones(k, dtype=bool), count=False)

    def get(self) -> tuple[FloatArray, FloatArray] | None:
        if not self.rows:
            return None
        return _ro(self._normals), _ro(self._floors)

    def project(self, mask: BoolArray, count: bool) -> None:
        """Project the weights of the joints of ``mask``; set ``projected`` for them."""
        owner = self._owner
        if not self.rows:
            np.copyto(owner._projected, owner._false, where=mask)
            return
        need = self._need
        # normals @ C, floors - normals @ C (two rows: dgemv, as in the one-joint code)
        np.matmul(self._normals, owner._w_col, out=self._values_col)
        np.subtract(self._floors, self._values, out=self._gaps)
        np.greater(self._gaps, self._slack, out=self._over)
        if self.rows == 1:
            np.logical_and(self._over_first, mask, out=need)
        else:
            np.logical_or(self._over_first, self._over_second, out=need)
            np.logical_and(need, mask, out=need)
        np.copyto(owner._projected, need, where=mask)
        if not np.count_nonzero(need):
            return
        if self.rows == 1:
            self._one(need)
        else:
            self._two(need)
        if count:
            owner._projections += need

    def _one(self, need: BoolArray) -> None:
        """One half-space: C += P n (floor - n . C) / (n^T P n)."""
        owner = self._owner
        # P n (dgemv per joint), then n . P n (ddot), as the one-joint code
        np.matmul(owner._p, self._normal_col, out=self._pn_first_col)
        np.matmul(self._normal_row, self._pn_first_col, out=self._g_first)
        scale = self._scale_first
        np.divide(self._gap_first, self._g11, out=scale, where=need)
        np.multiply(self._pn_first, self._scale_first_col, out=self._pn_first)
        np.add(owner._w, self._pn_first, out=owner._w, where=self._need2)

    def _two(self, need: BoolArray) -> None:
        """Two half-spaces: one active if its projection satisfies the other, else both."""
        owner = self._owner
        np.matmul(self._normals, owner._p, out=self._pn)  # rows P n_i (dgemm, as one joint)
        # (n1 . P n1, n2 . P n2) and (n1 . P n2, n2 . P n1), each a ddot per joint
        np.matmul(self._normals_row, self._pn_col, out=self._g)
        np.matmul(self._normals_row, self._pn_swapped_col, out=self._cross)
        g11, g22, g12, g21 = self._g11, self._g22, self._g12, self._g21
        gap1, gap2 = self._gap_first, self._gap_second
        over1, over2 = self._over_first, self._over_second
        take1, take2, both, first, second, scratch = self._mask_views
        scale1, scale2, lam1, lam2 = self._a_views
        product, det, other = self._b_views
        # the first constraint alone, if it is violated and its projection keeps the second
        np.divide(gap1, g11, out=scale1, where=need)
        np.multiply(g21, scale1, out=product)
        np.greater_equal(product, gap2, out=take1)
        np.logical_and(take1, over1, out=take1)
        np.logical_and(take1, need, out=take1)
        # else the second alone, on the same condition
        np.divide(gap2, g22, out=scale2, where=need)
        np.multiply(g12, scale2, out=product)
        np.greater_equal(product, gap1, out=take2)
        np.logical_and(take2, over2, out=take2)
        np.logical_and(take2, need, out=take2)
        np.logical_not(take1, out=scratch)
        np.logical_and(take2, scratch, out=take2)
        # else both: C += [P n1, P n2] G^-1 gaps
        np.logical_or(take1, take2, out=scratch)
        np.logical_not(scratch, out=scratch)
        np.logical_and(need, scratch, out=both)
        if np.count_nonzero(both):
            np.multiply(g11, g22, out=det)
            np.multiply(g12, g12, out=other)
            np.subtract(det, other, out=det)
            np.multiply(g22, gap1, out=lam1)
            np.multiply(g12, gap2, out=other)
            np.subtract(lam1, other, out=lam1)
            np.divide(lam1, det, out=lam1, where=both)
            np.multiply(g11, gap2, out=lam2)
            np.multiply(g12, gap1, out=other)
            np.subtract(lam2, other, out=lam2)
            np.divide(lam2, det, out=lam2, where=both)
            np.copyto(scale1, lam1, where=both)
            np.copyto(scale2, lam2, where=both)
        np.logical_or(take1, both, out=first)
        np.logical_or(take2, both, out=second)
        trial = owner._trial
        np.multiply(self._pn_first, self._scale_first_col, out=trial)
        np.add(owner._w, trial, out=owner._w, where=self._first_col)
        np.multiply(self._pn_second, self._scale_second_col, out=trial)
        np.add(owner._w, trial, out=owner._w, where=self._second_col)


class BatchLaw:
    """
    K predictive laws (eq. 21, saturated and guarded), one prediction horizon for all.

    ``compute(reference, measurement, state, weights)`` is ``control.PredictiveLaw.compute``
    for each joint: the guard on |Phi|, the safe command for what is not finite, the
    saturation, the model input, and per joint ``status`` (``LawStatus`` flags as int64),
    ``phi`` and ``unsaturated``; row k equals to the bit what a PredictiveLaw with joint k's
    A, B, r, limits and gain sign gives (module docstring).

    Parameters
    ----------
    A, B:
        The Laguerre state spaces, (K, N, N) and (K, N) (``BatchModelState.A``, ``.B``).
    horizon:
        The prediction horizon Hp (model periods), for all joints.
    r:
        The control weight r >= 0: one for all joints or (K,).
    u_min, u_max:
        The output limits in volts: one for all or (K,) each.
    model_input:
        What the Laguerre models take as input, for all joints.
    phi_min:
        The guard's floor on |Phi|, for all joints.
    gain_sign:
        The expected sign of each joint's plant gain: one for all or (K,), each +1 or -1.

    """

    def __init__(self, A: ArrayLike, B: ArrayLike, horizon: int,  # noqa: N803
                 r: ArrayLike = 0.0, u_min: ArrayLike = 0.0, u_max: ArrayLike = 3.0, *,
                 model_input: ModelInput | str = ModelInput.VOLTAGE,
                 phi_min: float = DEFAULT_PHI_MIN, gain_sign: ArrayLike = 1.0) -> None:
        a_matrices = np.array(A, dtype=float)
        b_vectors = np.array(B, dtype=float)
        if b_vectors.ndim != 2 or b_vectors.shape[0] < 1:
            raise ValueError(f'B must be K x N (K joints), got shape {b_vectors.shape}')
        k, n = b_vectors.shape
        if a_matrices.shape != (k, n, n):
            raise ValueError(f'A must be {k} x {n} x {n} to match B, got shape '
                             f'{a_matrices.shape}')
        if not math.isfinite(phi_min) or phi_min <= 0.0:
            raise ValueError(f'phi_min must be finite and > 0, got {phi_min!r}')
        signs = _per_joint(gain_sign, k, 'gain_sign')
        if not np.all((signs == 1.0) | (signs == -1.0)):
            raise ValueError(f'gain_sign must be +1 or -1, got {gain_sign!r}')
        self.k = k
        """The number of joints K."""
        self.n = n
        self._a = a_matrices
        self._b = b_vectors
        self._model_input = ModelInput.parse(model_input)
        self._squared = self._model_input is ModelInput.SQUARED
        self._phi_min = float(phi_min)
        self._phi_min0, self._zero0 = _constant(phi_min), _constant(0.0)
        self._latest, self._at_tick = np.array(LATEST), np.array(AT_TICK)
        self._safe_action = np.array(SAFE)
        self._gain_sign = signs
        self._guard_zero = self._phi_min * signs  # phi_min * gain_sign: Phi exactly zero
        self._sb = np.zeros((k, n))
        self._psi_matrix = np.zeros((k, n, n))
        self.horizon = horizon
        self.r = r
        self.set_limits(u_min, u_max)
        # working arrays and their views
        self._psi = np.zeros((k, n))
        self._psi_col, self._psi_row = self._psi[:, :, None], self._psi[:, None, :]
        self._phi3 = np.zeros((k, 1, 1))
        self._phi_new = self._phi3.reshape(k)
        self._free3 = np.zeros((k, 1, 1))
        self._free = self._free3.reshape(k)
        self._used = np.zeros(k)
        self._scratch = np.zeros(k)
        self._command = np.zeros(k)
        self._out = np.zeros(k)
        self._flags = np.zeros((k, 5), dtype=bool)
        self._flag_bits = np.array([int(f) for f in (
            LawStatus.SIGN_VIOLATED, LawStatus.GUARDED, LawStatus.INVALID,
            LawStatus.SATURATED_LOW, LawStatus.SATURATED_HIGH)], dtype=np.uint8)
        self._flags_int = self._flags.view(np.uint8)
        self._flag_views = tuple(self._flags[:, i] for i in range(5))
        self._computing = np.zeros(k, dtype=bool)
        self._selected = np.zeros(k, dtype=bool)
        self._y = np.zeros(k)
        self._new_status = np.zeros(k, dtype=np.uint8)
        self._zero = np.zeros(k, dtype=bool)
        self._status = np.zeros(k, dtype=np.int64)
        self._phi = np.zeros(k)
        self._phi3_public = self._phi.reshape(k, 1, 1)
        self._unsaturated = np.zeros(k)
        self._finite = np.zeros(k, dtype=bool)
        self._sources: tuple[object, object] = (None, None)
        self._source_columns = (np.zeros((k, n, 1)), np.zeros((k, n, 1)))
        self._views = (_ro(self._phi), _ro(self._unsaturated), _ro_int(self._status),
                       _ro(self._out))

    @property
    def horizon(self) -> int:
        """Return the prediction horizon Hp, for all joints; may be changed between samples."""
        return self._horizon

    @horizon.setter
    def horizon(self, value: int) -> None:
        sb = np.zeros_like(self._sb)
        psi = np.zeros_like(self._psi_matrix)
        for j in range(self.k):
            sb[j], a_power_minus_i = horizon_matrices(self._a[j], self._b[j], value)
            psi[j] = np.ascontiguousarray(a_power_minus_i.T)
        self._sb = sb
        self._sb_row = self._sb[:, None, :]
        self._psi_matrix = psi
        self._horizon = int(value)

    @property
    def r(self) -> FloatArray:
        """Return the control weight r of each joint, (K,); set one value, or K values."""
        return _ro(self._r)

    @r.setter
    def r(self, value: ArrayLike) -> None:
        weights = _per_joint(value, self.k, 'control weight r')
        if not np.all(np.isfinite(weights)) or np.any(weights < 0.0):
            raise ValueError(f'control weight r must be finite and >= 0, got {value!r}')
        self._r = weights

    @property
    def u_min(self) -> FloatArray:
        """Return the lower output limits (V), (K,)."""
        return _ro(self._u_min)

    @property
    def u_max(self) -> FloatArray:
        """Return the upper output limits (V), (K,)."""
        return _ro(self._u_max)

    @property
    def gain_sign(self) -> FloatArray:
        """Return the expected sign of each joint's plant gain, (K,)."""
        return _ro(self._gain_sign)

    @property
    def model_input(self) -> ModelInput:
        """Return what the Laguerre models take as input."""
        return self._model_input

    @property
    def safe_output(self) -> FloatArray:
        """Return each joint's command when no valid one exists (0 V within its limits)."""
        return _ro(self._safe)

    @property
    def phi(self) -> FloatArray:
        """Return Phi of each joint's last ``compute``, (K,)."""
        return self._views[0]

    @property
    def unsaturated(self) -> FloatArray:
        """Return each joint's last command before saturation, model-input units, (K,)."""
        return self._views[1]

    @property
    def status(self) -> IntArray:
        """Return the ``LawStatus`` flags of each joint's last ``compute``, (K,) int64."""
        return self._views[2]

    def set_limits(self, u_min: ArrayLike, u_max: ArrayLike) -> None:
        """Set the output limits in volts: one pair for all joints, or (K,) each."""
        low = _per_joint(u_min, self.k, 'u_min')
        high = _per_joint(u_max, self.k, 'u_max')
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))) or not np.all(
                low < high):
            raise ValueError(f'output limits must be finite with u_min < u_max, got '
                             f'[{u_min!r}, {u_max!r}]')
        mode = self._model_input
        self._u_min, self._u_max = low, high
        self._m_min = np.array([mode.to_model(float(v)) for v in low])
        self._m_max = np.array([mode.to_model(float(v)) for v in high])
        self._safe = np.array([min(max(0.0, float(lo)), float(hi)) for lo, hi in zip(low, high)])

    def gains(self, weights: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Return (Phi (K,), Psi (K, N)) of eqs. 18-20 for the weights (K, N) (new arrays)."""
        values = np.array(weights, dtype=float)
        if values.shape != (self.k, self.n):
            raise ValueError(f'weights must have shape ({self.k}, {self.n}), got {values.shape}')
        phi = np.matmul(self._sb_row, values[:, :, None]).reshape(self.k)
        psi = np.matmul(self._psi_matrix, values[:, :, None]).reshape(self.k, self.n)
        return phi, psi

    def compute(self, reference: FloatArray, measurement: FloatArray, state: FloatArray,
                weights: FloatArray, where: BoolArray | None = None) -> FloatArray:
        """
        Return the saturated commands (V), (K,), of eq. 21 for y_r, y, l and C of each joint.

        ``reference`` and ``measurement`` (K,), ``state`` and ``weights`` (K, N), numpy
        arrays. ``where`` (K,) bool: the joints that compute (None: all); the others keep
        their ``status``, ``phi`` and ``unsaturated``, and their entries of the result are
        meaningless. The result is a read-only view that the next call overwrites.
        """
        k, n = self.k, self.n
        _check_shape(reference, (k,), 'reference')
        _check_shape(measurement, (k,), 'measurement')
        _check_shape(state, (k, n), 'state')
        _check_shape(weights, (k, n), 'weights')
        if where is not None:
            _check_shape(where, (k,), 'where')
        sign, guarded, invalid, low, high = self._flag_views
        weights_col, state_col = self._columns(weights, state)
        every = where is None
        # with every joint computing, straight into the public arrays; else into scratch
        phi3, command = (self._phi3_public, self._unsaturated) if every else (
            self._phi3, self._command)
        phi = phi3.reshape(k)
        free, used, scratch = self._free, self._used, self._scratch
        np.matmul(self._sb_row, weights_col, out=phi3)  # Phi = C . S B
        np.matmul(self._psi_matrix, weights_col, out=self._psi_col)  # Psi
        np.matmul(self._psi_row, state_col, out=self._free3)  # Psi . l
        np.multiply(phi, self._gain_sign, out=scratch)
        np.less_equal(scratch, self._zero0, out=sign)
        np.abs(phi, out=scratch)
        np.less(scratch, self._phi_min0, out=guarded)
        np.copyto(used, phi)
        if np.count_nonzero(guarded):
            # phi_min with the sign of Phi, or with gain_sign where Phi is exactly zero
            np.copysign(self._phi_min0, phi, out=scratch)
            np.equal(phi, self._zero0, out=self._zero)
            np.copyto(scratch, self._guard_zero, where=self._zero)
            np.copyto(used, scratch, where=guarded)
        # ((y_r - y) - Psi . l) Phi / (Phi^2 + r)
        np.subtract(reference, measurement, out=command)
        np.subtract(command, free, out=command)
        np.multiply(command, used, out=command)
        np.multiply(used, used, out=scratch)
        np.add(scratch, self._r, out=scratch)
        np.divide(command, scratch, out=command)
        # saturation; a command that is not finite is neither low nor high: the safe one
        out = self._out
        np.less(command, self._m_min, out=low)
        np.greater(command, self._m_max, out=high)
        np.copyto(out, command)
        np.copyto(out, self._m_min, where=low)
        np.copyto(out, self._m_max, where=high)
        if self._squared:
            np.abs(out, out=scratch)
            np.sqrt(scratch, out=scratch)
            np.copysign(scratch, out, out=out)
        finite = self._finite
        np.isfinite(command, out=finite)
        if np.count_nonzero(finite) == k:
            invalid.fill(False)
        else:
            np.logical_not(finite, out=invalid)
            np.logical_and(low, finite, out=low)
            np.logical_and(high, finite, out=high)
            np.copyto(out, self._safe, where=invalid)
        np.matmul(self._flags_int, self._flag_bits, out=self._new_status)
        if every:
            np.copyto(self._status, self._new_status)
        else:
            np.copyto(self._status, self._new_status, where=where)
            np.copyto(self._phi, phi, where=where)
            np.copyto(self._unsaturated, command, where=where)
        return self._views[3]

    def _columns(self, weights: FloatArray, state: FloatArray) -> tuple[FloatArray, FloatArray]:
        """
        Return (K, N, 1) views of the weights and the states, for the stacked products.

        A caller passes the same arrays at every sample (the identifier's ``weights``, the
        model's ``state``): their views are made once, and made again only when another
        array comes.
        """
        if weights is not self._sources[0] or state is not self._sources[1]:
            self._sources = (weights, state)
            self._source_columns = (weights[:, :, None], state[:, :, None])
        return self._source_columns

    def act(self, action: IntArray, reference: FloatArray, model: BatchModelState,
            measurement: FloatArray, weights: FloatArray, held: FloatArray,
            out: FloatArray) -> FloatArray:
        """
        Write each joint's command into ``out`` and return it (``loop.act`` for K joints).

        ``action`` (K,) is ``BatchFront.observe``'s. AT_TICK: the law on the tick's model
        output (``model.output``); LATEST: on the latest ``measurement``; SAFE: the safe
        command; HOLD: ``held``, the command in force. ``out`` may be ``held`` itself. Only
        the joints that are AT_TICK or LATEST compute (their ``status`` and ``phi`` change,
        the others' do not), and the law does not run at all when none is.
        """
        _check_shape(action, (self.k,), 'action')
        if out is not held:
            np.copyto(out, held)
        computing, selected = self._computing, self._selected
        np.less_equal(action, self._latest, out=computing)
        acting = np.count_nonzero(computing)
        if acting:
            y = self._y
            np.copyto(y, measurement)
            np.equal(action, self._at_tick, out=selected)
            np.copyto(y, model.output, where=selected)
            every = acting == self.k
            command = self.compute(reference, y, model.state, weights,
                                   None if every else computing)
            np.copyto(out, command, where=computing)
        np.equal(action, self._safe_action, out=selected)
        if np.count_nonzero(selected):
            np.copyto(out, self._safe, where=selected)
        return out


class BatchFront:
    """
    What each sample does before the identifier and the law, for K joints (``SampleFront``).

    Each joint's sample guard judges its (y, u) (``guards[k]``, a ``SampleGuard``: its
    counters, ``reason`` and ``fault`` are the node's diagnostics per joint), the model state
    takes the values to use, and ``observe`` returns, per joint, what the law does with the
    sample (``loop.AT_TICK``, ``LATEST``, ``HOLD``, ``SAFE``); ``identify`` says which joints
    the identifier updates (a model tick whose period held no bad sample of that joint), and
    ``tick`` whether the sample was a model tick (one for all joints).

    Why K SampleGuard objects and not a guard vectorised over the joints: the guard is a
    state machine per joint (bad runs, fault, recovery, the stuck detector), which the
    vectorised version must express as some thirty masked numpy calls per sample whatever K
    is, while a good sample costs a SampleGuard about a microsecond: for the ten joints of a
    hand, the loop over the K objects measured faster (docs/benchmarks.md, "Core objects",
    gives the front's cost per sample), and it is SampleGuard itself, so each joint's
    decisions are the single joint's by construction, reasons included.
    """

    def __init__(self, model: BatchModelState, guards: Sequence[SampleGuard],
                 hold_command: bool) -> None:
        if len(guards) != model.k:
            raise ValueError(f'{model.k} joints need {model.k} sample guards, got {len(guards)}')
        k = model.k
        self.model = model
        self.guards: tuple[SampleGuard, ...] = tuple(guards)
        """The sample guard of each joint."""
        self._between = HOLD if hold_command else LATEST
        self.tick = False
        self.bad = 0
        """Whether the last sample was a model tick (for all joints)."""
        self._identify = np.zeros(k, dtype=bool)
        self._status = np.zeros(k, dtype=np.int64)
        self._action = np.zeros(k, dtype=np.int64)
        self._measurement = np.zeros(k)
        self._applied = np.zeros(k)
        self._mask = np.zeros(k, dtype=bool)
        self._views = (_ro_bool(self._identify), _ro_int(self._status), _ro_int(self._action))

    @property
    def identify(self) -> BoolArray:
        """Return the joints whose last sample the identifier takes, (K,) (read-only)."""
        return self._views[0]

    @property
    def status(self) -> IntArray:
        """Return each joint's guard class of the last sample (GOOD, BAD, FAULT), (K,)."""
        return self._views[1]

    @property
    def action(self) -> IntArray:
        """Return what the law does with each joint's last sample, (K,) (read-only)."""
        return self._views[2]

    def observe(self, stamp_ns: int, measurement: FloatArray, applied: FloatArray) -> IntArray:
        """
        Take one sample of every joint (stamp, y m (K,), u V (K,) applied before it).

        Returns the action of each joint, (K,) int64 (read-only view of ``action``).
        """
        k = self.model.k
        _check_shape(measurement, (k,), 'measurement')
        _check_shape(applied, (k,), 'applied')
        status, good_y, good_u = self._status, self._measurement, self._applied
        bad = 0
        for j, (guard, y, u) in enumerate(zip(self.guards, measurement.tolist(),
                                              applied.tolist())):
            judged = guard.check(y, u)
            status[j] = judged
            bad |= judged
            good_y[j] = guard.measurement
            good_u[j] = guard.applied
        self.bad = bad
        """Whether a guard judged the last sample of a joint not GOOD (0: all GOOD)."""
        tick = self.model.observe(stamp_ns, good_u, good_y)
        self.tick = tick
        action = self._action
        if tick:
            identify = self._identify
            for j, guard in enumerate(self.guards):
                identify[j] = guard.clean_period
                guard.tick()
            action.fill(AT_TICK)
        else:
            self._identify.fill(False)
            action.fill(self._between)
        if bad:
            mask = self._mask
            np.equal(status, BAD, out=mask)
            np.copyto(action, HOLD, where=mask)
            np.equal(status, FAULT, out=mask)
            np.copyto(action, SAFE, where=mask)
        return self._views[2]
