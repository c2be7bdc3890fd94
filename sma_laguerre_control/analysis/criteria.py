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

from dataclasses import asdict, dataclass
import math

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


@dataclass(frozen=True)
class WholeRun:
    """Figures of a whole run that controllers are compared by (not the paper's; beside)."""

    rms_error_m: float
    """Root mean square of reference - output over every sample, m."""
    peak_error_m: float
    """Largest |reference - output|, m."""
    iae_m_s: float
    """Integral of |reference - output| over the run (trapezoids on the sample times), m s."""
    saturated_share: float
    """Share of the samples whose applied input is at either limit."""

    def as_dict(self) -> dict:
        """Return the JSON form."""
        return asdict(self)


def whole_run(time: np.ndarray, reference: np.ndarray, output: np.ndarray,
              applied: np.ndarray, u_min: float, u_max: float,
              tolerance: float = 1e-9) -> WholeRun:
    """Return the whole-run figures; samples whose output is not finite are left out."""
    time = np.asarray(time, dtype=float)
    reference = np.asarray(reference, dtype=float)
    output = np.asarray(output, dtype=float)
    applied = np.asarray(applied, dtype=float)
    if not time.shape == reference.shape == output.shape == applied.shape or time.size < 2:
        raise ValueError('time, reference, output and applied must be of equal length (2 or '
                         'more)')
    good = np.isfinite(output) & np.isfinite(reference)
    if not good.any():
        raise ValueError('no sample with a finite output and reference')
    error = np.abs(reference[good] - output[good])
    t = time[good]
    iae = float(np.sum(0.5 * (error[1:] + error[:-1]) * np.diff(t))) if t.size > 1 else 0.0
    at_limit = (applied <= u_min + tolerance) | (applied >= u_max - tolerance)
    return WholeRun(rms_error_m=float(np.sqrt(np.mean(error ** 2))),
                    peak_error_m=float(np.max(error)), iae_m_s=iae,
                    saturated_share=float(np.mean(at_limit)))


@dataclass(frozen=True)
class Energy:
    """The electrical energy of a run (not the paper's; beside the whole-run figures)."""

    joules: float
    """Energy drawn from the supply over the run, J."""
    source: str
    """How the power was had: 'measured current' (V I at every powered period), 'rig
    resistance' (V^2 / R at every one) or 'mixed' (V I where the current was measured)."""
    resistance_ohm: float
    """The circuit resistance used for V^2 / R, ohm."""
    measured_share: float
    """Share of the powered periods (V != 0) whose power is V I."""
    skipped: int
    """Periods left out: their applied voltage is not finite."""

    def as_dict(self) -> dict:
        """Return the JSON form."""
        return asdict(self)


def electrical_energy(time: np.ndarray, applied: np.ndarray, resistance: float,
                      wire_resistance: np.ndarray | None = None,
                      lead_resistance: float = 0.0) -> Energy:
    """
    Return the electrical energy E = sum V_k I_k dt_k over a run, J.

    ``applied[k]`` is the voltage over the period before sample k (JointState effort), so the
    periods are ``dt_k = time[k] - time[k-1]`` for k >= 1 and the first sample's effort,
    which covers the time before the run, is not counted. The current is
    ``V / (wire_resistance[k] + lead_resistance)`` where a measured wire resistance is given
    and finite (the plant's self_sensing: R = V / I - R_lead, so this is the measured V I),
    else ``V / resistance`` (the rig's circuit resistance). A voltage that is not finite
    leaves its period out (counted in ``skipped``). The voltage is taken as a level held over
    the period: a PWM duty given as a mean voltage would be counted as its square.
    """
    time = np.asarray(time, dtype=float)
    applied = np.asarray(applied, dtype=float)
    if not time.shape == applied.shape or time.size < 2:
        raise ValueError('time and applied must be of equal length (2 or more)')
    if not (math.isfinite(resistance) and resistance > 0.0):
        raise ValueError(f'the resistance must be finite and > 0 ohm, got {resistance!r}')
    if not (math.isfinite(lead_resistance) and lead_resistance >= 0.0):
        raise ValueError(f'the lead resistance must be finite and >= 0 ohm, got '
                         f'{lead_resistance!r}')
    dt = np.diff(time)
    voltage = applied[1:]
    good = np.isfinite(voltage)
    circuit = np.full(voltage.shape, float(resistance))
    measured = np.zeros(voltage.shape, dtype=bool)
    if wire_resistance is not None:
        sensed = np.asarray(wire_resistance, dtype=float)
        if sensed.shape != time.shape:
            raise ValueError('wire_resistance must have one value per sample')
        sensed = sensed[1:] + lead_resistance
        measured = np.isfinite(sensed) & (sensed > 0.0)
        circuit[measured] = sensed[measured]
    power = np.where(good, np.square(np.where(good, voltage, 0.0)) / circuit, 0.0)
    powered = good & (voltage != 0.0)
    share = float(np.mean(measured[powered])) if powered.any() else 0.0
    source = ('rig resistance' if share == 0.0 else 'measured current' if share == 1.0
              else 'mixed')
    return Energy(joules=float(np.sum(power * dt)), source=source,
                  resistance_ohm=float(resistance), measured_share=share,
                  skipped=int(np.count_nonzero(~good)))


@dataclass(frozen=True)
class WireEnergy:
    """The electrical energy of the wires of several joints, from their voltages (J)."""

    joules: float
    """Energy drawn by every wire over the run, J."""
    per_wire: tuple[float, ...]
    """Each wire's, J, in wire order."""
    resistance_ohm: tuple[float, ...]
    """The circuit resistance of each wire used for V^2 / R, ohm."""
    covered_s: float
    """The time of the run the voltages cover, s: from the first message (or the first
    sample) to the last sample."""
    skipped: int
    """Wire periods left out: their voltage is not finite."""

    def as_dict(self) -> dict:
        """Return the JSON form."""
        return {'joules': self.joules, 'per_wire': list(self.per_wire),
                'resistance_ohm': list(self.resistance_ohm), 'covered_s': self.covered_s,
                'skipped': self.skipped}


def wire_energy(time: np.ndarray, wire_time: np.ndarray, voltages: np.ndarray,
                resistance: float | np.ndarray) -> WireEnergy:
    """
    Return the energy sum over the wires of the integral of V_w^2 / R_w over the run, J.

    ``voltages`` (messages, W) are the wire voltages (wire_voltages) by receive time
    ``wire_time``: each message's hold from its receipt until the next one's, the last until
    the run's last sample. The run is ``time[0]`` .. ``time[-1]`` (the samples' span, as in
    ``electrical_energy``); before the first message no voltage is known and nothing is
    counted. ``resistance``: one circuit resistance for every wire, or one per wire (ohm). A
    voltage that is not finite leaves that wire's period out (counted in ``skipped``).
    """
    time = np.asarray(time, dtype=float)
    wire_time = np.asarray(wire_time, dtype=float)
    voltages = np.asarray(voltages, dtype=float)
    if time.size < 2:
        raise ValueError('the run needs 2 samples or more')
    if voltages.ndim != 2 or voltages.shape[0] != wire_time.size:
        raise ValueError('voltages must be (messages, wires), one row per wire_time')
    wires = voltages.shape[1]
    circuit = np.broadcast_to(np.asarray(resistance, dtype=float), (wires,))
    if not np.all(np.isfinite(circuit) & (circuit > 0.0)):
        raise ValueError(f'the resistances must be finite and > 0 ohm, got {resistance!r}')
    order = np.argsort(wire_time, kind='stable')
    start, end = float(time[0]), float(time[-1])
    edges = np.clip(np.append(wire_time[order], end), start, end)
    held = np.diff(edges)  # each message's time within the run
    v = voltages[order]
    good = np.isfinite(v)
    power = np.where(good, np.square(np.where(good, v, 0.0)), 0.0) / circuit
    per_wire = held @ power if wire_time.size else np.zeros(wires)
    skipped = int(np.count_nonzero(~good & (held > 0.0)[:, None]))
    covered = end - float(edges[0]) if wire_time.size else 0.0
    return WireEnergy(joules=float(np.sum(per_wire)),
                      per_wire=tuple(float(e) for e in per_wire),
                      resistance_ohm=tuple(float(r) for r in circuit), covered_s=covered,
                      skipped=skipped)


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
