"""
Tracking per reference step, from arrays or from a rosbag2 bag (ROS-free; rosbags for bags).

A step starts where the reference changes and lasts until the next change or the end of the
data. For each: the final value (mean over the last ``tail`` seconds), the error at the end as a
percentage of the step size, and the settling time (the last exit from a band of ``band`` times
the step size around the reference; None if the output is outside the band at the end).
The paper's four criteria per step come with the analysis issue; this is what the demo prints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Step:
    """Tracking of one reference step."""

    start: float
    """Start time, s."""
    reference: float
    """The step's reference, m."""
    previous: float
    """The reference before (for the first step, the output at its start), m."""
    final: float
    """Mean output over the step's last second, m."""
    error_pct: float
    """100 (final - reference) / |step|."""
    settling_time: float | None
    """Time from the start until the output stays in the band, s; None: not settled."""


def steps(time: np.ndarray, reference: np.ndarray, output: np.ndarray, band: float = 0.05,
          tail: float = 1.0, tolerance: float = 1e-9) -> list[Step]:
    """Split a run into reference steps and summarise each."""
    time = np.asarray(time, dtype=float)
    reference = np.asarray(reference, dtype=float)
    output = np.asarray(output, dtype=float)
    if not time.shape == reference.shape == output.shape or time.size == 0:
        raise ValueError('time, reference and output must be non-empty and of equal length')
    changes = np.nonzero(np.abs(np.diff(reference)) > tolerance)[0] + 1
    bounds = np.concatenate([[0], changes, [time.size]])
    result = []
    for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        level = float(reference[a])
        previous = float(reference[a - 1]) if i else float(output[a])
        size = abs(level - previous) or abs(level) or 1.0
        t, y = time[a:b], output[a:b]
        final = float(np.mean(y[t >= t[-1] - tail]))
        outside = np.nonzero(np.abs(y - level) > band * size)[0]
        if not outside.size:
            settling: float | None = 0.0
        elif outside[-1] == y.size - 1:
            settling = None
        else:
            settling = float(t[outside[-1] + 1] - t[0])
        result.append(Step(float(t[0]), level, previous, final,
                           100.0 * (final - level) / size, settling))
    return result


def table(rows: list[Step]) -> str:
    """Return the per-step table as text."""
    lines = [f'{"step":>4} {"start s":>8} {"ref mm":>7} {"final mm":>9} {"error %":>8} '
             f'{"settled s":>9}']
    for i, s in enumerate(rows):
        settled = f'{s.settling_time:9.2f}' if s.settling_time is not None else f'{"no":>9}'
        lines.append(f'{i + 1:4d} {s.start:8.2f} {s.reference * 1e3:7.3f} {s.final * 1e3:9.4f} '
                     f'{s.error_pct:8.2f} {settled}')
    return '\n'.join(lines)


@dataclass
class BagSignals:
    """The controller's signals from a bag, one row per joint_states sample."""

    time: np.ndarray
    """Sample times (header stamps), s."""
    output: np.ndarray
    """Measured displacement, m."""
    applied: np.ndarray
    """Input applied over the period before each sample, V."""
    reference: np.ndarray
    """Reference in force at each sample (by the bag's receive times), m."""
    topics: dict[str, int]
    """Message counts per topic in the bag."""


def read_bag(path: str | Path, namespace: str = '') -> BagSignals:
    """Read joint_states and reference of one namespace from a rosbag2 bag (mcap or sqlite3)."""
    from rosbags.highlevel import AnyReader
    prefix = '/' + namespace.strip('/') if namespace.strip('/') else ''
    with AnyReader([Path(path)]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        by_topic = {c.topic: c for c in reader.connections}
        samples = by_topic.get(f'{prefix}/joint_states')
        if samples is None:
            raise ValueError(f'{path}: no {prefix}/joint_states topic (topics: {sorted(counts)})')
        rows = []
        for connection, _, raw in reader.messages(connections=[samples]):
            m = reader.deserialize(raw, connection.msgtype)
            rows.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.position[0],
                         m.effort[0]))
        references = []
        if f'{prefix}/reference' in by_topic:
            connection = by_topic[f'{prefix}/reference']
            for _, stamp, raw in reader.messages(connections=[connection]):
                references.append((stamp * 1e-9,
                                   reader.deserialize(raw, connection.msgtype).data))
    data = np.array(rows).reshape(-1, 3)
    time, output, applied = data[:, 0], data[:, 1], data[:, 2]
    reference = np.full(time.shape, np.nan)
    if references:
        ref = np.array(references)
        index = np.searchsorted(ref[:, 0], time, side='right') - 1
        reference = np.where(index >= 0, ref[np.clip(index, 0, None), 1], ref[0, 1])
    return BagSignals(time, output, applied, reference, counts)
