"""
What the controller node keeps between its messages, ROS-free: lockstep and statistics.

``LockstepSync``
    Which sample the law answers, and when. A sample is held (``hold``) until the weights
    identified from it have arrived (``weights_arrived``, tagged with its stamp) and, once
    stamped references are in use, until the reference stamped for it has (``add_reference``);
    then ``ready`` is true, ``take`` releases it and ``reference_at`` gives the reference in
    force at it. Stamped references wait in a ring of ``REFERENCE_RING`` slots; a full ring
    drops its oldest. A sample answered already (``repeated``: a lockstep repeat) gets the same
    answer again.
``LawStatistics``
    What the law did per window of samples (status shares, latency; ``window`` returns them
    and starts a new window) and the run's counters.

Both run at every sample (1 kHz): they allocate nothing there but the held sample's tuple
(preallocated numpy rings, ints and floats).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .control import LawStatus

REFERENCE_RING = 64
"""Stamped references held ahead of the sample they are for (lockstep keeps this under 3)."""
AWAITING_WEIGHTS = 'weights'
"""``LockstepSync.missing``: the weights identified from the held sample."""
AWAITING_REFERENCE = 'stamped reference'
"""``LockstepSync.missing``: the reference stamped for the held sample."""

Held = tuple[float, int, float]
"""A sample waiting to be answered: (stamp s, what the law does with it, measurement m)."""


class LockstepSync:
    """
    The lockstep synchronisation of the controller (see the module docstring).

    Parameters
    ----------
    dt:
        The sample period, s: a stamped reference is for the sample within dt / 2 of its stamp.
    ring:
        Slots of the stamped-reference ring (it holds ``ring - 1`` references).

    """

    def __init__(self, dt: float, ring: int = REFERENCE_RING) -> None:
        self._half = 0.5 * dt
        self._ring = ring
        self._stamps = np.zeros(ring)
        self._values = np.zeros(ring)
        self._head = 0  # next slot to write
        self._tail = 0  # next slot to read
        self.stamped = False
        """Whether stamped references are in use: every sample waits for its own."""
        self.latest_reference = -math.inf
        """The latest stamp of a stamped reference received, s."""
        self.weights_stamp = math.nan
        """The stamp of the sample the weights in hand were identified from, s."""
        self.pending: Held | None = None
        """The sample held until its weights (and stamped reference) are in, or None."""
        self.answered = math.nan
        """The stamp of the last sample taken (answered), s."""

    # Inputs ---------------------------------------------------------------------------------
    def add_reference(self, stamp: float, value: float) -> None:
        """Take the reference ``value`` stamped for the sample at ``stamp`` s; use them now."""
        head = self._head
        self._stamps[head] = stamp
        self._values[head] = value
        self._head = (head + 1) % self._ring
        if self._head == self._tail:  # full: drop the oldest
            self._tail = (self._tail + 1) % self._ring
        self.stamped = True
        if stamp > self.latest_reference:
            self.latest_reference = stamp

    def weights_arrived(self, stamp: float) -> None:
        """Note that the weights in hand are those identified from the sample at ``stamp``."""
        self.weights_stamp = stamp

    def hold(self, stamp: float, action: int, measurement: float) -> None:
        """Hold a sample until ``ready``."""
        self.pending = (stamp, action, measurement)

    # Questions ------------------------------------------------------------------------------
    def repeated(self, stamp: float) -> bool:
        """Return whether the sample at ``stamp`` has been answered (the last one taken)."""
        return stamp == self.answered

    def holds(self, stamp: float) -> bool:
        """Return whether the sample at ``stamp`` is the one held."""
        return self.pending is not None and self.pending[0] == stamp

    def ready(self) -> bool:
        """Return whether a sample is held and its weights (and stamped reference) are in."""
        pending = self.pending
        if pending is None:
            return False
        stamp = pending[0]
        if self.weights_stamp != stamp:
            return False
        return not self.stamped or self.latest_reference > stamp - self._half

    def missing(self) -> tuple[str, ...]:
        """Return what the held sample waits for: ``AWAITING_WEIGHTS``, ``AWAITING_REFERENCE``."""
        if self.pending is None:
            return ()
        stamp = self.pending[0]
        missing = []
        if self.weights_stamp != stamp:
            missing.append(AWAITING_WEIGHTS)
        if self.stamped and not self.latest_reference > stamp - self._half:
            missing.append(AWAITING_REFERENCE)
        return tuple(missing)

    # Answers --------------------------------------------------------------------------------
    def take(self) -> Held:
        """Release the held sample and note it as answered; return it."""
        pending = self.pending
        if pending is None:
            raise RuntimeError('no sample is held')
        self.pending = None
        self.answered = pending[0]
        return pending

    def reference_at(self, stamp: float, reference: float) -> float:
        """
        Return the reference in force at the sample at ``stamp`` s.

        That is the latest stamped reference for a sample up to ``stamp``, which puts in force
        all those up to it (they leave the ring); ``reference``, the one in force before, if
        none (or if stamped references are not in use).
        """
        if not self.stamped:
            return reference
        limit = stamp + self._half
        tail = self._tail
        while tail != self._head and self._stamps[tail] < limit:
            reference = self._values[tail]
            tail = (tail + 1) % self._ring
        self._tail = tail
        return reference


class JointsSync(LockstepSync):
    """
    ``LockstepSync`` for K joints (a hand): the references and the held sample are arrays.

    ``add_reference(stamp, values (K,))`` and ``hold(stamp, action (K,), measurement (K,))``
    copy into preallocated rings and arrays; ``take`` returns the held sample's stamp and
    ``action`` and ``measurement`` hold it; ``references_at(stamp, out)`` writes the
    references in force at it into ``out``. Nothing is allocated per sample.
    """

    def __init__(self, dt: float, joints: int, ring: int = REFERENCE_RING) -> None:
        super().__init__(dt, ring)
        self._joint_values = np.zeros((ring, joints))
        self.action = np.zeros(joints, dtype=np.int64)
        """What the law does with the held sample, per joint."""
        self.measurement = np.zeros(joints)
        """The held sample's measurements, m."""

    def add_reference(self, stamp: float, value: float | np.ndarray) -> None:
        """Take the references ``value`` (K,) stamped for the sample at ``stamp`` s."""
        np.copyto(self._joint_values[self._head], value)
        super().add_reference(stamp, 0.0)

    def hold(self, stamp: float, action: int | np.ndarray,
             measurement: float | np.ndarray) -> None:
        """Hold a sample (copies of its action and measurements) until ``ready``."""
        np.copyto(self.action, action)
        np.copyto(self.measurement, measurement)
        self.pending = (stamp, 0, 0.0)

    def references_at(self, stamp: float, out: np.ndarray) -> np.ndarray:
        """Write the references in force at the sample at ``stamp`` s into ``out``; return it."""
        if not self.stamped:
            return out
        limit = stamp + self._half
        tail = self._tail
        while tail != self._head and self._stamps[tail] < limit:
            np.copyto(out, self._joint_values[tail])
            tail = (tail + 1) % self._ring
        self._tail = tail
        return out


COUNTED = tuple(int(flags) for flags in (
    LawStatus.SATURATED_LOW | LawStatus.SATURATED_HIGH, LawStatus.GUARDED,
    LawStatus.SIGN_VIOLATED, LawStatus.INVALID))
"""Status masks counted per sample, as ints: IntFlag arithmetic costs far more at 1 kHz."""


class Window(NamedTuple):
    """What the law did over one window of samples (shares of its samples)."""

    saturated: float
    """Share of samples with the command saturated (either limit)."""
    guarded: float
    """Share of samples with |Phi| floored by the guard."""
    violated: float
    """Share of samples whose Phi had the wrong sign (condition 45)."""
    invalid: float
    """Share of samples whose command was not finite (the safe one was sent)."""
    latency_mean: float
    """Mean time from a sample's arrival to its answer, s."""
    latency_max: float
    """Longest such time, s."""


class LawStatistics:
    """The controller's statistics: per window of samples, and counters over the run."""

    def __init__(self) -> None:
        self.samples = 0
        """Samples answered."""
        self.stale_weights = 0
        """Samples answered without their own weights, or that waited for them."""
        self.stale_references = 0
        """Samples that waited for their stamped reference."""
        self.refused_references = 0
        """References refused (not a number within the accepted band)."""
        self.out_of_order = 0
        """Samples older than the one before."""
        self._counts = [0] * len(COUNTED)
        self._window = 0
        self._latency_sum = 0.0
        self._latency_max = 0.0

    def count(self, status: int, latency: float) -> None:
        """Count one answered sample: the law's status (``LawStatus``), its latency (s)."""
        status = int(status)
        self.samples += 1
        counts = self._counts
        for i, flags in enumerate(COUNTED):
            if status & flags:
                counts[i] += 1
        self._window += 1
        self._latency_sum += latency
        if latency > self._latency_max:
            self._latency_max = latency

    def window(self) -> Window:
        """Return the shares and latencies of the samples since the last call; start anew."""
        window = max(self._window, 1)
        counts = self._counts
        shares = Window(counts[0] / window, counts[1] / window, counts[2] / window,
                        counts[3] / window, self._latency_sum / window, self._latency_max)
        for i in range(len(counts)):
            counts[i] = 0
        self._window = 0
        self._latency_sum = 0.0
        self._latency_max = 0.0
        return shares


class JointsStatistics(LawStatistics):
    """``LawStatistics`` for K joints: the status shares per joint, the counters shared."""

    def __init__(self, joints: int) -> None:
        super().__init__()
        self._masks = np.array(COUNTED, dtype=np.int64)
        self._joint_counts = np.zeros((joints, len(COUNTED)), dtype=np.int64)
        self._flags = np.zeros((joints, len(COUNTED)), dtype=np.int64)
        self._hits = np.zeros((joints, len(COUNTED)), dtype=bool)

    def count_joints(self, status: np.ndarray, latency: float) -> None:
        """Count one answered sample of every joint: each law's status (K,), the latency."""
        self.count(0, latency)
        np.bitwise_and(status[:, None], self._masks, out=self._flags)
        np.not_equal(self._flags, 0, out=self._hits)
        self._joint_counts += self._hits

    def joint_windows(self) -> np.ndarray:
        """Return each joint's shares since the last call (K, 4: ``Window``'s first four)."""
        shares = self._joint_counts / max(self._window, 1)
        self._joint_counts.fill(0)
        return shares
