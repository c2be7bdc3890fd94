"""
One figure of a whole run (``analyze --figure``, ``make demo``): stacked panels on one time axis.

Output and reference (mm), the command (V) with the voltage limits, the identified Laguerre
weights, and the sign condition (45) over time (``overview``); for several joints, a row of
panels per joint (``overview_joints``). ROS-free, and free of the core too: the sign
margins come computed (``SignMargins``, from ``core.loop.sign_shares``: ``analyze`` and the
``sweep`` report make them). matplotlib is imported when a figure is drawn.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bags import BagSignals, HandSignals

POINTS = 20000
"""Points drawn per curve at most: longer signals are decimated (every k-th sample)."""


@dataclass(frozen=True)
class SignMargins:
    """
    The sign condition at each weights message: the model's gains on the plant's side.

    ``phi`` is gain_sign * Phi(C) (eq. 18, the law's gain at the horizon) and ``static_gain``
    gain_sign * G(C) (the model's static gain), each as a share of that of the initial
    weights, so that 1 is the prior model and 0 the edge. Condition 45 holds where ``phi`` > 0
    (the law's ``LawStatus.SIGN_VIOLATED`` is its failure). ``floors``: the projection's
    floors on the two, as the same shares (empty when the run's profile does not project).
    """

    time: np.ndarray
    """The sample time each weights message was identified from, s."""
    phi: np.ndarray
    static_gain: np.ndarray | None
    floors: tuple[float, ...] = ()

    @property
    def violated_share(self) -> float:
        """Return the share of the weights messages that violate condition 45."""
        return float(np.mean(~(self.phi > 0.0))) if self.phi.size else 0.0


def _stride(size: int) -> int:
    return max(size // POINTS, 1)


def overview(signals: BagSignals, path: str | Path, limits: tuple[float, float],
             sign: SignMargins | None = None, title: str = '') -> Path:
    """
    Write the whole-run figure of a bag's signals as a PNG; return its path.

    Time is counted from the run's first sample on every panel. The command is
    voltage_command where the bag has it, else the applied voltage (joint_states effort);
    ``limits`` are drawn as lines. Panels without data (no weights, no sign margins) say so.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out = Path(path)
    t0 = signals.time[0]
    figure, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True,
                                gridspec_kw={'height_ratios': [3, 2, 2, 2]})
    tracking, command, weights, condition = axes
    if title:
        figure.suptitle(title)
    s = _stride(signals.time.size)
    t = signals.time[::s] - t0
    if signals.reference is not None:
        tracking.plot(t, signals.reference[::s] * 1e3, lw=1.0, color='C1', label='reference')
    tracking.plot(t, signals.output[::s] * 1e3, lw=0.8, color='C0', label='output (measured)')
    tracking.set(ylabel='displacement (mm)', title='output and reference')
    tracking.legend(loc='upper right')

    if signals.command is not None and signals.command_time is not None:
        cs = _stride(signals.command.size)
        command.plot(signals.command_time[::cs] - t0, signals.command[::cs], lw=0.4,
                     color='C2', label='voltage_command')
    else:
        command.plot(t, signals.applied[::s], lw=0.4, color='C2', label='applied (effort)')
    for limit in limits:
        command.axhline(limit, color='k', ls='--', lw=0.8)
    command.set(ylabel='voltage (V)',
                title=f'command, limits {limits[0]:g} and {limits[1]:g} V (dashed)')
    command.legend(loc='upper right')

    if signals.weights is not None and signals.weights_time is not None:
        ws = _stride(signals.weights.shape[0])
        for i in range(signals.weights.shape[1]):
            weights.plot(signals.weights_time[::ws] - t0, signals.weights[::ws, i], lw=0.7,
                         label=f'c{i}')
        weights.legend(ncol=min(signals.weights.shape[1], 5), loc='upper right')
    else:
        weights.text(0.5, 0.5, 'no laguerre_weights in the bag', ha='center', va='center',
                     transform=weights.transAxes)
    weights.set(ylabel='weight', title='identified Laguerre weights')

    if sign is not None and sign.phi.size:
        ms = _stride(sign.time.size)
        st = sign.time[::ms] - t0
        condition.plot(st, sign.phi[::ms], lw=0.8, color='C0', label='gain_sign Phi')
        if sign.static_gain is not None:
            condition.plot(st, sign.static_gain[::ms], lw=0.8, color='C4',
                           label='gain_sign static gain')
        for floor in sign.floors:
            condition.axhline(floor, color='C3', ls=':', lw=0.8)
        condition.axhline(0.0, color='k', lw=0.8)
        violated = ~(sign.phi[::ms] > 0.0)
        if violated.any():
            condition.fill_between(st, 0.0, 1.0, where=violated, color='C3', alpha=0.25,
                                   transform=condition.get_xaxis_transform(), step='mid',
                                   label='condition 45 violated')
        condition.set_yscale('symlog', linthresh=1.0)
        drawn = np.concatenate([sign.phi, sign.static_gain if sign.static_gain is not None
                                else sign.phi])
        drawn = drawn[np.isfinite(drawn)]
        if drawn.size:  # room below the edge at 0, more where the margins went negative
            condition.set_ylim(bottom=min(-1.0, 2.0 * float(np.min(drawn))))
        condition.set(title=f'sign condition (45): gain_sign Phi > 0; violated in '
                            f'{100 * sign.violated_share:.1f} % of the weights'
                            + (', projection floors dotted' if sign.floors else ''),
                      ylabel='share of the prior model')
        condition.legend(loc='upper right')
    else:
        condition.text(0.5, 0.5, 'no weights: no sign condition', ha='center', va='center',
                       transform=condition.transAxes)
        condition.set(title='sign condition (45)')
    condition.set(xlabel='time (s)')
    for axis in axes:
        axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(out, dpi=100)
    plt.close(figure)
    return out


def overview_joints(hand: HandSignals, path: str | Path, limits: tuple[float, float],
                    joints: tuple[str, ...] | None = None, title: str = '') -> Path:
    """
    Write the whole-run figure of a bag of several joints as a PNG; return its path.

    One row per joint (``joints``, default all, in joint order), three panels on one time axis
    from the run's first sample: output and reference (mm); the command (joint_commands, else
    the applied effort) with ``limits`` dashed; the identified weights. The sign condition,
    which needs each joint's model, is left out: ``overview`` of a joint's signals draws it.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out = Path(path)
    names = joints or hand.names
    t0 = hand.time[0]
    figure, axes = plt.subplots(len(names), 3, figsize=(15, 0.6 + 2.3 * len(names)),
                                sharex=True, squeeze=False)
    if title:
        figure.suptitle(title)
    s = _stride(hand.time.size)
    t = hand.time[::s] - t0
    for row, name in zip(axes, names):
        signals = hand.joints[name]
        tracking, command, weights = row
        if signals.reference is not None:
            tracking.plot(t, signals.reference[::s] * 1e3, lw=1.0, color='C1', label='reference')
        else:
            tracking.text(0.5, 0.9, 'no reference', ha='center', va='top',
                          transform=tracking.transAxes)
        tracking.plot(t, signals.output[::s] * 1e3, lw=0.8, color='C0', label='output')
        tracking.set(ylabel=f'{name}\n(mm)')
        if signals.command is not None and signals.command_time is not None:
            cs = _stride(signals.command.size)
            command.plot(signals.command_time[::cs] - t0, signals.command[::cs], lw=0.4,
                         color='C2', label='joint_commands')
        else:
            command.plot(t, signals.applied[::s], lw=0.4, color='C2', label='applied (effort)')
        for limit in limits:
            command.axhline(limit, color='k', ls='--', lw=0.8)
        command.set(ylabel='V')
        if signals.weights is not None and signals.weights_time is not None:
            ws = _stride(signals.weights.shape[0])
            for i in range(signals.weights.shape[1]):
                weights.plot(signals.weights_time[::ws] - t0, signals.weights[::ws, i], lw=0.7,
                             label=f'c{i}')
        else:
            weights.text(0.5, 0.5, 'no laguerre_weights in the bag', ha='center',
                         va='center', transform=weights.transAxes)
        weights.set(ylabel='weight')
    first = axes[0]
    first[0].set_title('output and reference')
    first[1].set_title(f'command, limits {limits[0]:g} and {limits[1]:g} V (dashed)')
    first[2].set_title('identified Laguerre weights')
    first[0].legend(loc='upper right')
    first[1].legend(loc='upper right')
    if first[2].get_legend_handles_labels()[0]:
        first[2].legend(ncol=5, loc='upper right', fontsize='small')
    for axis in axes[-1]:
        axis.set(xlabel='time (s)')
    for axis in axes.flat:
        axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(out, dpi=100)
    plt.close(figure)
    return out
