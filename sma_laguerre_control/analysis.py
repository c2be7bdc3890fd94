"""
The paper's criteria per reference step, from arrays or from a rosbag2 bag (ROS-free).

The paper judges the controller by four criteria at every step of the reference, and by
their means over the steps (MO, MST, MSSE, MOS); it does not define them. Here:

- A step starts where the reference changes by more than ``tolerance`` and lasts until the
  next change or the end of the data. D = new reference - previous reference (for the first
  step, the measured output at its start stands for the previous reference).
- e = y - new reference, with y smoothed by a centred moving average of ``smoothing`` s
  (default 0.05 s) within the step.
- overshoot % = 100 max(0, max over the step of sign(D) e) / |D|
- settling time (s) = time from the step's start until |e| stays within ``band`` |D|
  (default 5 %); a step that is outside the band at its end is not settled
- steady-state error % = 100 |mean of e over the last 10 % of the step| / |D|
- oscillation % = 100 (max - min of y over the second half of the step) / |D|

A step no larger than ``tolerance`` (the output already at the reference) is scaled by the
reference itself.

MST is the mean over the settled steps; the number of steps that did not settle is reported
beside it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import math
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Step:
    """The criteria of one reference step."""

    start_s: float
    """Start time, s."""
    reference: float
    """The step's reference, m."""
    previous: float
    """The reference before (for the first step: the output at its start), m."""
    overshoot_pct: float
    settling_time_s: float | None
    """None: not settled."""
    steady_state_error_pct: float
    oscillation_pct: float
    final: float
    """Mean smoothed output over the last 10 % of the step, m."""

    @property
    def settled(self) -> bool:
        """Return whether the step settled."""
        return self.settling_time_s is not None

    def as_dict(self) -> dict:
        """Return the JSON form (analyze --json)."""
        row = {k: v for k, v in asdict(self).items() if k not in ('previous', 'final')}
        row['settled'] = self.settled
        return row


@dataclass(frozen=True)
class Means:
    """The paper's mean criteria over the steps."""

    MO: float  # noqa: N815 (the paper's names)
    MST: float  # noqa: N815
    MSSE: float  # noqa: N815
    MOS: float  # noqa: N815
    unsettled: int
    """Steps that did not settle (not in MST)."""

    def as_dict(self) -> dict:
        """Return the JSON form."""
        return {'MO': self.MO, 'MST': self.MST, 'MSSE': self.MSSE, 'MOS': self.MOS}


def moving_average(values: np.ndarray, width: int) -> np.ndarray:
    """Return the centred moving average over ``width`` samples (shrinking at the ends)."""
    if width <= 1:
        return np.asarray(values, dtype=float).copy()
    half = width // 2
    padded = np.concatenate([[0.0], np.cumsum(values, dtype=float)])
    index = np.arange(values.shape[0])
    low = np.clip(index - half, 0, values.shape[0])
    high = np.clip(index + half + 1, 0, values.shape[0])
    return (padded[high] - padded[low]) / (high - low)


def steps(time: np.ndarray, reference: np.ndarray, output: np.ndarray, band: float = 0.05,
          smoothing: float = 0.05, tolerance: float = 1e-9) -> list[Step]:
    """Split a run into reference steps and compute the criteria of each."""
    time = np.asarray(time, dtype=float)
    reference = np.asarray(reference, dtype=float)
    output = np.asarray(output, dtype=float)
    if not time.shape == reference.shape == output.shape or time.size < 2:
        raise ValueError('time, reference and output must be of equal length (2 or more)')
    if not np.all(np.isfinite(reference)):
        raise ValueError('the reference has gaps (NaN): no reference before the first sample?')
    period = float(np.median(np.diff(time)))
    width = int(round(smoothing / period)) if period > 0 else 1
    changes = np.nonzero(np.abs(np.diff(reference)) > tolerance)[0] + 1
    bounds = np.concatenate([[0], changes, [time.size]])
    result = []
    for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        t = time[a:b]
        y = moving_average(output[a:b], width)  # within the step: no leak across a change
        level = float(reference[a])
        previous = float(reference[a - 1]) if i else float(y[0])
        size = abs(level - previous)
        if size <= tolerance:  # the output already at the reference: no step to scale by
            size = abs(level) or 1.0
        sign = 1.0 if level >= previous else -1.0
        e = y - level
        overshoot = 100.0 * max(0.0, float(np.max(sign * e))) / size
        outside = np.nonzero(np.abs(e) > band * size)[0]
        if not outside.size:
            settling: float | None = 0.0
        elif outside[-1] == e.size - 1:
            settling = None
        else:
            settling = float(t[outside[-1] + 1] - t[0])
        tail = e[-max(int(math.ceil(0.1 * e.size)), 1):]
        half = y[e.size // 2:]
        result.append(Step(
            start_s=float(t[0]), reference=level, previous=previous, overshoot_pct=overshoot,
            settling_time_s=settling,
            steady_state_error_pct=100.0 * abs(float(np.mean(tail))) / size,
            oscillation_pct=100.0 * float(np.max(half) - np.min(half)) / size,
            final=level + float(np.mean(tail))))
    return result


@dataclass(frozen=True)
class Chatter:
    """How much the command chatters over a run (not criteria of the paper's; reported beside)."""

    switches_per_second: float
    """Switches between the two limits per second: consecutive samples at a limit that are
    at different limits, with anything in between, count once."""
    command_std: float
    """Standard deviation of the command over the second half of each step, V, mean over the
    steps."""
    at_limit_share: float
    """Share of the samples at either limit."""

    def as_dict(self) -> dict:
        """Return the JSON form."""
        return asdict(self)


def chatter(time: np.ndarray, reference: np.ndarray, command: np.ndarray, u_min: float,
            u_max: float, tolerance: float = 1e-9) -> Chatter:
    """Return the chatter figures of a run's command between the limits [u_min, u_max]."""
    time = np.asarray(time, dtype=float)
    command = np.asarray(command, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if not time.shape == reference.shape == command.shape or time.size < 2:
        raise ValueError('time, reference and command must be of equal length (2 or more)')
    side = np.where(command <= u_min + tolerance, -1, np.where(command >= u_max - tolerance, 1, 0))
    at_limit = side[side != 0]
    switches = int(np.count_nonzero(np.diff(at_limit))) if at_limit.size > 1 else 0
    duration = float(time[-1] - time[0]) or 1.0
    changes = np.nonzero(np.abs(np.diff(reference)) > tolerance)[0] + 1
    bounds = np.concatenate([[0], changes, [time.size]])
    spread = [float(np.std(command[(a + b) // 2:b])) for a, b in zip(bounds[:-1], bounds[1:])
              if b - a >= 2]
    return Chatter(switches_per_second=switches / duration,
                   command_std=float(np.mean(spread)) if spread else math.nan,
                   at_limit_share=float(np.mean(side != 0)))


def means(rows: list[Step]) -> Means:
    """Return MO, MST (over settled steps), MSSE and MOS."""
    settled = [r.settling_time_s for r in rows if r.settling_time_s is not None]
    return Means(MO=float(np.mean([r.overshoot_pct for r in rows])),
                 MST=float(np.mean(settled)) if settled else math.nan,
                 MSSE=float(np.mean([r.steady_state_error_pct for r in rows])),
                 MOS=float(np.mean([r.oscillation_pct for r in rows])),
                 unsettled=len(rows) - len(settled))


def json_safe(value):
    """Return value with NaN and infinite floats as None (strict JSON has no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def table(rows: list[Step]) -> str:
    """Return the per-step criteria and their means as text."""
    lines = [f'{"step":>4} {"start s":>8} {"ref mm":>7} {"final mm":>9} {"overshoot %":>11} '
             f'{"settling s":>10} {"SSE %":>7} {"oscill. %":>9}']
    for i, s in enumerate(rows):
        settled = f'{s.settling_time_s:10.2f}' if s.settled else f'{"not settled":>10}'
        lines.append(f'{i + 1:4d} {s.start_s:8.2f} {s.reference * 1e3:7.3f} '
                     f'{s.final * 1e3:9.4f} {s.overshoot_pct:11.2f} {settled} '
                     f'{s.steady_state_error_pct:7.2f} {s.oscillation_pct:9.2f}')
    m = means(rows)
    unsettled = f' ({m.unsettled} not settled)' if m.unsettled else ''
    lines.append(f'means: MO {m.MO:.2f} %, MST {m.MST:.2f} s{unsettled}, MSSE {m.MSSE:.2f} %, '
                 f'MOS {m.MOS:.2f} %')
    return '\n'.join(lines)


class BagError(ValueError):
    """A bag that cannot be read or holds no measurement; the message says why."""


REFERENCE_RANGE = (-0.002, 0.0055)
"""
References accepted by default (m): the widest band of the controllers in config/ (rig A
[0, 5.5] mm, rig B [-2, 2] mm; test_bags.py checks it against the files). A reference outside
it, or not finite, is one the controller refused (see read_bag).
"""
EXPECTED_TYPES = {
    'measurement': 'sensor_msgs/msg/JointState',
    'reference': 'std_msgs/msg/Float64',
    'command': 'std_msgs/msg/Float64',
    'weights': 'std_msgs/msg/Float64MultiArray',
    'reference_stamped': 'sensor_msgs/msg/JointState',
}


@dataclass
class BagSignals:
    """The controller's signals from a bag, one row per measurement sample."""

    time: np.ndarray
    """Sample times (header stamps), s."""
    output: np.ndarray
    """Measured displacement, m."""
    applied: np.ndarray
    """Input applied over the period before each sample (JointState effort), V."""
    reference: np.ndarray | None
    """
    Reference in force at each sample, m; None: no topic, or no accepted reference.

    From reference_stamped where the bag has it (lockstep with the reference_generator: each
    message names the sample it is for), else from reference by the bag's receive times.
    """
    command_time: np.ndarray | None
    command: np.ndarray | None
    """voltage_command by receive time, V; None: no topic."""
    weights_time: np.ndarray | None
    """Sample time each weights message was identified from, s."""
    weights: np.ndarray | None
    """Laguerre weights, shape (messages, N); None: no topic."""
    topics: dict[str, int]
    """Message counts per topic in the bag."""
    missing: list[str]
    """Topics looked for and not found (or of another type: then named with it)."""
    duplicates: dict[str, int] = field(default_factory=dict)
    """Repeated stamps dropped per topic (the first message of each stamp is kept)."""
    refused_references: int = 0
    """References not finite or outside the accepted range, ignored as the controller does."""
    unreadable: dict[str, int] = field(default_factory=dict)
    """Messages skipped per topic: they do not deserialise, or hold no position."""


def topic_name(namespace: str, name: str) -> str:
    """Return a topic name resolved in a namespace (absolute names as they are)."""
    if name.startswith('/'):
        return name
    prefix = namespace.strip('/')
    return f'/{prefix}/{name}' if prefix else f'/{name}'


def _first_of_each(keys: np.ndarray) -> np.ndarray:
    """Return the indices of the first occurrence of each key, in their original order."""
    _, first = np.unique(keys, return_index=True)
    return np.sort(first)


def _seconds(ns: np.ndarray) -> np.ndarray:
    """Return integer nanosecond stamps as float seconds, computed as sec + nanosec 1e-9."""
    return (ns // 1_000_000_000) + (ns % 1_000_000_000) * 1e-9


def _unclosed(path: Path) -> str | None:
    """Return why a bag directory is not a closed bag, or None if it has its metadata.yaml."""
    if not path.is_dir() or (path / 'metadata.yaml').exists():
        return None
    if any(p.suffix in ('.mcap', '.db3') for p in path.iterdir()):
        return (f'{path}: no metadata.yaml: the recording was not closed (recorder killed?); '
                f'run `reindex {path}` to recover it, then analyze it')
    return f'{path}: not a bag (no metadata.yaml, no .mcap or .db3 file)'


def read_bag(path: str | Path, namespace: str = '', measurement: str = 'joint_states',
             reference: str = 'reference', command: str = 'voltage_command',
             weights: str = 'laguerre_weights', reference_stamped: str = 'reference_stamped',
             reference_range: tuple[float, float] = REFERENCE_RANGE) -> BagSignals:
    """
    Read the controller's topics from a rosbag2 bag: a directory (mcap or sqlite3) or a file.

    Relative topic names are taken in ``namespace``. The measurement topic (JointState) is
    required; the others are read when present and listed in ``missing`` otherwise.

    A sample published twice (a lockstep plant re-publishes one after a timeout; the weights
    and reference_stamped of a sample may repeat too) counts once: the first message of each
    stamp is kept, and the repeats dropped are counted in ``duplicates``. A reference that is
    not finite or lies outside ``reference_range`` (m) is ignored, as the controller refuses it:
    the last accepted one stays in force (before the first accepted one: the first accepted
    one); they are counted in ``refused_references``. A message that does not deserialise is
    skipped and counted in ``unreadable``.

    Raises
    ------
    BagError
        If the bag cannot be opened or read (missing, not closed, corrupt, truncated), or has
        no measurement.

    """
    from rosbags.highlevel import AnyReader
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    try:
        unclosed = _unclosed(path)
    except OSError as error:
        raise BagError(f'{path}: cannot read the bag ({error.strerror or error})') from None
    if unclosed:
        raise BagError(unclosed)
    names = {key: topic_name(namespace, name) for key, name in (
        ('measurement', measurement), ('reference', reference), ('command', command),
        ('weights', weights), ('reference_stamped', reference_stamped))}
    series: dict[str, list] = {key: [] for key in names}
    unreadable: dict[str, int] = {}
    wrong_type: dict[str, str] = {}
    try:
        with AnyReader([path]) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            key_of = {topic: key for key, topic in names.items()}
            wanted = []
            for c in reader.connections:
                key = key_of.get(c.topic)
                if key is None:
                    continue
                if c.msgtype == EXPECTED_TYPES[key]:
                    wanted.append(c)
                else:
                    wrong_type[key] = c.msgtype
            if names['measurement'] not in {c.topic for c in wanted}:
                if 'measurement' in wrong_type:
                    raise BagError(f'{path}: the measurement topic {names["measurement"]} is '
                                   f'{wrong_type["measurement"]}, not '
                                   f'{EXPECTED_TYPES["measurement"]}')
                raise BagError(f'{path}: no measurement topic {names["measurement"]} '
                               f'(topics: {", ".join(sorted(counts)) or "none"})')
            for connection, stamp, raw in reader.messages(connections=wanted):
                key = key_of[connection.topic]
                try:
                    m = reader.deserialize(raw, connection.msgtype)
                    if key in ('reference_stamped', 'measurement'):
                        if not len(m.position):
                            raise ValueError('no position')
                        ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                        row: tuple = (ns, float(m.position[0]))
                        if key == 'measurement':
                            row += (float(m.effort[0]) if len(m.effort) else math.nan,)
                    elif key == 'weights':
                        offset = m.layout.data_offset
                        data = [float(x) for x in m.data]
                        row = (([data[0]] if offset >= 1 else [stamp * 1e-9]) + data[offset:],
                               offset >= 1)
                    else:
                        row = (stamp * 1e-9, float(m.data))
                except Exception:  # noqa: B902 (damaged data: rosbags raises many kinds)
                    unreadable[connection.topic] = unreadable.get(connection.topic, 0) + 1
                    continue
                series[key].append(row)
    except BagError:
        raise
    except Exception as error:  # noqa: B902 (rosbags raises several kinds for broken files)
        hint = f'; `reindex --force {path}` recovers what is readable' if path.is_dir() else ''
        raise BagError(f'{path}: cannot read the bag ({type(error).__name__}: '
                       f'{" ".join(str(error).split())}); it may be truncated or corrupt'
                       f'{hint}') from None
    if not series['measurement']:
        raise BagError(f'{path}: the measurement topic {names["measurement"]} is empty'
                       + (' (no message of it is readable)' if unreadable else ''))
    duplicates: dict[str, int] = {}

    def unique(key: str, stamps: np.ndarray) -> np.ndarray:
        keep = _first_of_each(stamps)
        if keep.size < stamps.size:
            duplicates[names[key]] = int(stamps.size - keep.size)
        return keep

    ns = np.array([row[0] for row in series['measurement']], dtype=np.int64)
    values = np.array([row[1:] for row in series['measurement']], dtype=float)
    keep = unique('measurement', ns)
    ns, values = ns[keep], values[keep]
    order = np.argsort(ns, kind='stable')
    time = _seconds(ns[order])
    output, applied = values[order, 0], values[order, 1]
    low, high = reference_range
    refused = 0

    def accepted(r: np.ndarray) -> np.ndarray:
        nonlocal refused
        good = np.isfinite(r[:, 1]) & (r[:, 1] >= low) & (r[:, 1] <= high)
        refused += int(np.count_nonzero(~good))
        return r[good]

    ref = None
    if series['reference_stamped']:
        stamped_ns = np.array([row[0] for row in series['reference_stamped']], dtype=np.int64)
        keep = unique('reference_stamped', stamped_ns)
        r = accepted(np.column_stack([
            _seconds(stamped_ns), [row[1] for row in series['reference_stamped']]])[keep])
        if r.size:
            r = r[np.argsort(r[:, 0], kind='stable')]
            # the stamps are sample times (ns in the bag, floats here): match within a microsecond
            index = np.searchsorted(r[:, 0], time + 1e-6, side='right') - 1
            ref = r[np.clip(index, 0, None), 1]
    if ref is None and series['reference']:
        r = accepted(np.array(series['reference'], dtype=float))
        if r.size:
            index = np.searchsorted(r[:, 0], time, side='right') - 1
            ref = r[np.clip(index, 0, None), 1]  # before the first message: the first value
    cmd_t = cmd = None
    if series['command']:
        c = np.array(series['command'], dtype=float)
        cmd_t, cmd = c[:, 0], c[:, 1]
    w_t = w = None
    if series['weights']:
        rows = series['weights']
        width = max(len(row[0]) for row in rows)
        odd = sum(len(row[0]) != width for row in rows)
        if odd:  # a damaged message
            unreadable[names['weights']] = unreadable.get(names['weights'], 0) + odd
            rows = [row for row in rows if len(row[0]) == width]
        w_all = np.array([row[0] for row in rows], dtype=float)
        stamped = np.array([row[1] for row in rows], dtype=bool)
        keep = np.flatnonzero(~stamped)  # stamped by receipt: no repeats to find
        if stamped.any():  # repeats: the same sample time (data[0]) more than once
            keep = np.sort(np.concatenate([keep, np.flatnonzero(stamped)[
                unique('weights', w_all[stamped, 0])]]))
        w_t, w = w_all[keep, 0], w_all[keep, 1:]
    missing = [names[k] + (f' ({wrong_type[k]}, not {EXPECTED_TYPES[k]})' if k in wrong_type
                           else '')
               for k in ('reference', 'command', 'weights') if not series[k]]
    return BagSignals(time, output, applied, ref, cmd_t, cmd, w_t, w, counts, missing,
                      duplicates, refused, unreadable)
