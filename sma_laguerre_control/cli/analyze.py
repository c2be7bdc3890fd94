"""
``analyze BAG``: the paper's criteria per reference step, from a rosbag2 bag.

BAG is a bag directory (mcap or sqlite3, with metadata.yaml) or a single .mcap file, made by
this package's recorder or by ``ros2 bag record``. Prints the criteria of each step and their
means (docs/analysis.md), the whole run's figures and its electrical energy; ``--json FILE``
writes them; ``--plots DIR`` writes PNGs like the paper's figures: output and reference,
tracking error, control signal, identified weights and identification error; ``--figure
FILE`` one PNG of the whole run (output and reference, command and limits, weights, the sign
condition 45 over time). A bag without some topics is analysed as far as it goes, and the
missing topics are named.

A bag of several joints (joint_states with several names; docs/analysis.md, "Several
joints") is analysed per joint, each under its name, then as a hand: every joint's steps
together and the worst joint of each criterion. ``--joint NAME`` (repeatable) keeps those
joints; ``--json`` holds each joint's criteria and the hand's, ``--csv`` a column per joint
and signal, ``--figure`` a row of panels per joint (output and reference, command, weights),
``--plots`` one folder per joint. The energy is that of the wires in wire_voltages (each
wire V^2 / R, R of ``--rig`` for every wire: no hand rig file is read), else of each
joint's applied effort. Refused with exit code 2: no reference for any joint analysed,
joints that change within the bag, a weights or commands layout of other joints.

Off the happy path, one line on stderr names the problem and the exit code is 2: a bag that
cannot be read (missing, truncated, corrupt, another package's topics), no measurement, fewer
than two samples, no reference (the summary and any plots are still written), bad arguments.

- A bag directory without metadata.yaml (the recorder was killed) is not recovered here: the
  line says to run ``reindex BAG``. Recovery rewrites the bag and sets the damaged file aside,
  which a command that reads should not do on its own; doing it into a temporary copy instead
  would rewrite the whole bag (hundreds of MB for a long run) at every analyze, and would
  compute criteria from a run cut short without the user having asked for it. ``reindex``
  does it once, says what it recovered, and leaves a bag every tool reads.
- References are taken as the controller takes them: one that is not finite or lies outside
  ``--reference-range`` (default: the widest band of the controllers in config/, -2 to 5.5 mm)
  was refused by the controller, which kept the last accepted one; so does the analysis, and
  it says how many it ignored. Criteria computed with a refused 1e9 m or NaN reference would
  describe steps the controller never took; refusing the whole bag would throw away a run the
  controller handled as designed. With no accepted reference there are no criteria (exit 2).
- Samples published twice (a lockstep re-publication) count once; the repeats are counted.
- The energy, J, is sum V I dt over the sample periods (``analysis.electrical_energy``), V the
  applied voltage (joint_states effort, held over the period before each sample). I is the
  measured current where the bag has one: the plant's ``self_sensing`` topic carries the wire
  resistance R = V / I - R_lead, so I = V / (R + R_lead) with the lead resistance of
  ``--rig``. Elsewhere I = V / R with R the circuit resistance of ``--rig`` (default
  single_wire): the wire's own in martensite (cold) plus the leads, 8 ohm for both shipped
  rigs; the line says which was used. The wire's own resistance falls from 6.6 to about
  5.7 ohm when it is hot and contracted (the range of the shipped self-sensing calibration),
  so V^2 / R reads up to 11 % low; the measured current follows it. Rig B's effort is the
  signed voltage of the one wire the split drives (right - left, the other at 0 V), and both
  wires are the rig file's one wire section, so the same R serves both. A board's effort is
  its PWM duty times the supply voltage: V^2 / R of that mean reads low by the duty (not
  handled).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import json
from pathlib import Path
import sys
from typing import Any, cast

import numpy as np

from . import common as cli
from .. import analysis, contract
from ..core.loop import LoopSettings, make_model, profile, PROFILES, sign_shares
from ..core.model_input import ModelInput
from ..scenario.files import ScenarioError
from ..scenario.hands import HandRig
from ..scenario.rigs import Rig
from ..text import one_line


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = cli.Parser(prog='analyze', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', type=Path, help='bag directory or .mcap file')
    parser.add_argument('--namespace', default='', help='namespace of the relative topics')
    parser.add_argument('--measurement-topic', default=contract.MEASUREMENT)
    parser.add_argument('--reference-topic', default=contract.REFERENCE)
    parser.add_argument('--command-topic', default=contract.COMMAND)
    parser.add_argument('--weights-topic', default=contract.WEIGHTS)
    parser.add_argument('--reference-stamped-topic', default=contract.REFERENCE_STAMPED)
    parser.add_argument('--joint-commands-topic', default=contract.JOINT_COMMANDS)
    parser.add_argument('--joint-references-topic', default=contract.JOINT_REFERENCES)
    parser.add_argument('--wire-voltages-topic', default=contract.WIRE_VOLTAGES)
    parser.add_argument('--joint', action='append', dest='joints', metavar='NAME',
                        help='analyse this joint only (repeatable; default: every joint of '
                             'the bag)')
    parser.add_argument('--smoothing', type=cli.non_negative, default=0.05, metavar='S',
                        help='centred moving average on y, s (default: %(default)s)')
    parser.add_argument('--band', type=cli.positive, default=0.05,
                        help='settling band, share of the step (default: %(default)s)')
    parser.add_argument('--reference-range', type=cli.finite, nargs=2,
                        default=analysis.REFERENCE_RANGE, metavar=('LOW', 'HIGH'),
                        help='references accepted, m: the controller refuses the others '
                             '(default: %(default)s)')
    parser.add_argument('--profile', choices=tuple(PROFILES), default='robust',
                        help='the controller profile of the run: its Laguerre model gives the '
                             'identification error (default: %(default)s)')
    pole = parser.add_mutually_exclusive_group()
    pole.add_argument('--pole', type=cli.finite, default=None,
                      help='Laguerre pole a, over the profile (the paper: 0.9)')
    pole.add_argument('--pole-time-constant', type=cli.positive, default=None, metavar='S',
                      help='Laguerre time constant, s, over the profile (rig B: 7.7)')
    parser.add_argument('--model-period', type=cli.non_negative, default=None, metavar='S',
                        help='model period, s, over the profile (0: the sample period)')
    parser.add_argument('--static-gain', type=cli.positive, default=None, metavar='M_PER_V',
                        help="the initial model's static gain, m/V, over the profile (rig B: "
                             '0.00054): the scale and floors of the sign condition in --figure')
    parser.add_argument('--model-input', choices=[m.value for m in ModelInput],
                        default='voltage', help='for the identification error')
    parser.add_argument('--limits', type=cli.finite, nargs=2, default=None,
                        metavar=('LOW', 'HIGH'),
                        help='command limits, V, for the chatter figures (default: 0 3, or '
                             '-3 3 when the command goes negative)')
    parser.add_argument('--rig', default='single_wire', metavar='NAME_OR_FILE',
                        help='the rig of the run (sim/rigs name or rig file): its resistance '
                             'gives the energy; a hand file (for a bag of several joints): '
                             "each wire's resistance, and each joint's tuned model for the "
                             'identification error (default: %(default)s)')
    parser.add_argument('--json', type=Path, metavar='FILE', help='write the criteria as JSON')
    parser.add_argument('--plots', type=Path, metavar='DIR', help='write PNG plots')
    parser.add_argument('--figure', type=Path, metavar='FILE',
                        help='write one PNG of the whole run: output and reference, command and '
                             'limits, weights, sign condition (45); for several joints a row '
                             'per joint without the sign condition')
    parser.add_argument('--csv', type=Path, metavar='FILE',
                        help='write the signals aligned per sample (time from the first '
                             'sample, stamp, reference, output, applied, command, weights; '
                             'for several joints, those of each joint after its name)')
    args = parser.parse_args(argv)
    for name in ('reference_range', 'limits'):
        pair = getattr(args, name)
        if pair is not None and not pair[0] < pair[1]:
            parser.error(f'argument --{name.replace("_", "-")}: LOW must be below HIGH')
    return args


def model_settings(args: argparse.Namespace, order: int) -> LoopSettings:
    """Return the settings of the run's Laguerre model: the profile, with the options given."""
    changes: dict = {'laguerre_order': order, 'model_input': args.model_input}
    if args.pole is not None:
        changes.update(laguerre_pole=args.pole, laguerre_time_constant=None)
    if args.pole_time_constant is not None:
        changes.update(laguerre_pole=None, laguerre_time_constant=args.pole_time_constant)
    if args.model_period is not None:
        changes['model_period'] = args.model_period or None
    if args.static_gain is not None:
        changes.update(static_gain=args.static_gain, initial_weights=None)
    return profile(args.profile, **changes)


def identification_error(signals: analysis.BagSignals, settings: LoopSettings,
                         dt: float) -> np.ndarray | None:
    """
    Return the identifier's a-priori error y - C^T l at each model tick (NaN between).

    The Laguerre state of the run's model, driven by the recorded applied input, against the
    weights published before the tick; None without weights or with gaps in the input.
    """
    if signals.weights is None or not np.all(np.isfinite(signals.applied)):
        return None
    model = make_model(settings, dt)
    # weights_time is there with the weights (read_bag sets both or neither)
    index = np.searchsorted(cast(np.ndarray, signals.weights_time), signals.time,
                            side='left') - 1
    error = np.full(signals.time.shape, np.nan)
    stamps = np.round(signals.time * 1e9).astype(np.int64)
    for k, (u, y) in enumerate(zip(signals.applied, signals.output)):
        if model.observe(int(stamps[k]), float(u), float(y)) and index[k] >= 0:
            error[k] = model.output - float(signals.weights[index[k]] @ model.state)
    return error


def sign_margins(signals: analysis.BagSignals, settings: LoopSettings,
                 dt: float) -> analysis.SignMargins | None:
    """
    Return the sign condition (45) at each weights message of the bag; None without weights.

    ``loop.sign_shares``: gain_sign Phi and gain_sign times the static gain, as shares of the
    profile's initial weights'. Raises ValueError for settings whose initial weights are on
    the wrong side (sign_constraint refuses them).
    """
    if signals.weights is None or signals.weights_time is None:
        return None
    phi, static, floors = sign_shares(settings, dt, signals.weights)
    return analysis.SignMargins(signals.weights_time, phi, static, floors)


def resistances(rig: Rig) -> tuple[float, float]:
    """Return (circuit, lead) resistance of a rig's wire, ohm: cold wire plus leads, leads."""
    wire = rig.wire
    return wire.resistance_martensite + wire.lead_resistance, wire.lead_resistance


def plot(signals: analysis.BagSignals, error: np.ndarray | None, folder: Path) -> list[Path]:
    """Write the plots; return their paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    folder.mkdir(parents=True, exist_ok=True)
    stride = max(signals.time.size // 20000, 1)
    t0 = signals.time[0]  # every time axis from the run's first sample
    t = signals.time[::stride] - t0
    written = []

    def save(name, figure):
        figure.tight_layout()
        path = folder / name
        figure.savefig(path, dpi=110)
        plt.close(figure)
        written.append(path)

    figure, axis = plt.subplots(figsize=(10, 4))
    axis.plot(t, signals.output[::stride] * 1e3, lw=0.8, label='output (measured)')
    if signals.reference is not None:
        axis.plot(t, signals.reference[::stride] * 1e3, lw=1.0, label='reference')
    axis.set(xlabel='time (s)', ylabel='displacement (mm)', title='output and reference')
    axis.legend()
    axis.grid(alpha=0.3)
    save('output_reference.png', figure)
    if signals.reference is not None:
        figure, axis = plt.subplots(figsize=(10, 3.5))
        axis.plot(t, (signals.reference - signals.output)[::stride] * 1e3, lw=0.6)
        axis.set(xlabel='time (s)', ylabel='error (mm)', title='tracking error')
        axis.grid(alpha=0.3)
        save('tracking_error.png', figure)
    figure, axis = plt.subplots(figsize=(10, 3.5))
    if signals.command is not None:
        cs = max(signals.command.size // 20000, 1)
        command_time = cast(np.ndarray, signals.command_time)  # there with the command
        axis.plot(command_time[::cs] - t0, signals.command[::cs], lw=0.4)
    else:
        axis.plot(t, signals.applied[::stride], lw=0.4)
    axis.set(xlabel='time (s)', ylabel='voltage (V)', title='control signal')
    axis.grid(alpha=0.3)
    save('control_signal.png', figure)
    if signals.weights is not None:
        figure, axis = plt.subplots(figsize=(10, 3.5))
        ws = max(signals.weights.shape[0] // 20000, 1)
        for i in range(signals.weights.shape[1]):
            axis.plot(cast(np.ndarray, signals.weights_time)[::ws] - t0, signals.weights[::ws, i],
                      lw=0.7, label=f'c{i}')
        axis.set(xlabel='time (s)', ylabel='weight', title='identified Laguerre weights')
        axis.legend(ncol=5)
        axis.grid(alpha=0.3)
        save('weights.png', figure)
    if error is not None:
        figure, axis = plt.subplots(figsize=(10, 3.5))
        axis.plot(t, error[::stride] * 1e3, lw=0.4)
        axis.set(xlabel='time (s)', ylabel='error (mm)', title='identification error')
        axis.grid(alpha=0.3)
        save('identification_error.png', figure)
    return written


def several_joints(args: argparse.Namespace, names: tuple[str, ...],
                   topics: frozenset[str]) -> bool:
    """
    Return whether a bag is one of several joints (read_joints), not of one (read_bag).

    Several names in joint_states; or one, with the topics of several joints (joint_commands,
    joint_references, wire_voltages) and none of one joint's (reference, voltage_command).
    """
    if len(names) > 1:
        return True
    resolved = {analysis.topic_name(args.namespace, name) for name in (
        args.joint_commands_topic, args.joint_references_topic, args.wire_voltages_topic)}
    single = {analysis.topic_name(args.namespace, name) for name in (
        args.reference_topic, args.command_topic)}
    return bool(topics & resolved) and not topics & single


def counted(count: int, noun: str) -> str:
    """Return a count with its noun, plural but for one."""
    return f'{count} {noun}' + ('' if count == 1 else 's')


def folder_name(joint: str) -> str:
    """Return a joint's name as a folder name (``--plots``): other characters as _."""
    return ''.join(c if c.isalnum() or c in '-_.' else '_' for c in joint).strip('.') or '_'


def model_checks(args: argparse.Namespace, signals: analysis.BagSignals,
                 with_sign: bool) -> tuple[np.ndarray | None, analysis.SignMargins | None]:
    """Return the identification error and (``with_sign``) the sign condition of weights."""
    error = sign = None
    if signals.weights is not None and signals.time.size >= 2:
        dt = float(np.median(np.diff(signals.time)))
        try:
            settings = model_settings(args, signals.weights.shape[1])
            error = identification_error(signals, settings, dt)
        except (ValueError, ArithmeticError) as reason:
            print(f'analyze: no identification error: {one_line(reason)}', file=sys.stderr)
        if with_sign:
            try:
                sign = sign_margins(signals, model_settings(args, signals.weights.shape[1]), dt)
            except (ValueError, ArithmeticError) as reason:
                print(f'analyze: no sign condition: {one_line(reason)}', file=sys.stderr)
    if error is not None and np.isfinite(error).any():
        print(f'identification error: mean {np.nanmean(error):.3e} m, '
              f'variance {np.nanvar(error):.3e} m^2')
    return error, sign


def criteria(args: argparse.Namespace, signals: analysis.BagSignals, low: float,
             high: float) -> tuple[dict[str, Any], list[analysis.Step], analysis.WholeRun]:
    """Print the steps, the means, the chatter and the whole run of signals with a reference."""
    reference = cast(np.ndarray, signals.reference)  # the caller checked
    time = signals.time - signals.time[0]  # s from the run's first sample (a realtime
    # bag's stamps are wall-clock time)
    rows = analysis.steps(time, reference, signals.output, args.band, args.smoothing)
    print(analysis.table(rows))
    chatter = analysis.chatter(time, reference, signals.applied, low, high)
    print(f'chatter: {chatter.switches_per_second:.1f} switches between {low:g} and '
          f'{high:g} V per second, command std {chatter.command_std:.3f} V in the second '
          f'halves of the steps, {100 * chatter.at_limit_share:.1f} % of the samples at a '
          'limit')
    whole = analysis.whole_run(time, reference, signals.output, signals.applied, low, high)
    print(f'whole run: RMS error {1e3 * whole.rms_error_m:.4f} mm, peak '
          f'{1e3 * whole.peak_error_m:.4f} mm, IAE {1e3 * whole.iae_m_s:.4f} mm s, '
          f'{100 * whole.saturated_share:.1f} % of the samples saturated')
    result = {'steps': [r.as_dict() for r in rows], 'mean': analysis.means(rows).as_dict(),
              'chatter': chatter.as_dict(), 'whole_run': whole.as_dict()}
    return result, rows, whole


def worst_joints(means: dict[str, analysis.Means],
                 wholes: dict[str, analysis.WholeRun]) -> dict[str, dict[str, Any]]:
    """
    Return the worst joint of each mean criterion and of the RMS error, with its value.

    The largest; a joint none of whose steps settled (MST NaN) is the worst for MST.
    """
    worst: dict[str, dict[str, Any]] = {}
    for key in ('MO', 'MST', 'MSSE', 'MOS'):
        values = {name: float(getattr(m, key)) for name, m in means.items()}
        name = max(values, key=lambda n: values[n] if np.isfinite(values[n]) else np.inf)
        worst[key] = {'joint': name, 'value': values[name]}
    name = max(wholes, key=lambda n: wholes[n].rms_error_m)
    worst['rms_error_m'] = {'joint': name, 'value': wholes[name].rms_error_m}
    return worst


def hand_energy(hand: analysis.HandSignals, joints: tuple[str, ...],
                rig: Rig | HandRig) -> dict[str, Any] | None:
    """
    Print the hand's electrical energy and that of each joint analysed; return its JSON form.

    The total is every joint's, whatever ``--joint``; None: no energy. From wire_voltages where
    the bag has it (``analysis.wire_energy``: each wire's V^2 / R over the periods its voltage
    holds), a joint's that of its wires (its share of them in wire order); else from each
    joint's applied effort (``analysis.electrical_energy``), which counts one wire of a joint
    at a time. R: the circuit resistance of ``--rig``, for every wire; of each wire of a hand
    file (from wire_voltages, whose wires are the hand's).
    """
    circuits: float | np.ndarray
    if isinstance(rig, HandRig):
        circuits = np.array([w.resistance_martensite + w.lead_resistance
                             for w in rig.wire_parameters])
        circuit = float(circuits[0])
        how = (f'V^2 / R, R of each wire of {rig.name} ({np.min(circuits):g} to '
               f'{np.max(circuits):g} ohm: its cold wire plus its leads)')
    else:
        circuit, lead = resistances(rig)
        circuits = circuit
        how = (f'V^2 / R, R = {circuit:g} ohm for every wire ({rig.name}: the cold wire '
               f'{circuit - lead:g} plus {lead:g} of leads; no hand rig file is read)')
    count = len(hand.names)
    if hand.wire_voltages is not None and hand.wire_time is not None and hand.wire_time.size:
        if isinstance(rig, HandRig) and hand.wire_voltages.shape[1] != len(rig.wires):
            circuits = circuit  # not the hand's wires: one R for every wire, as for a rig
        energy = analysis.wire_energy(hand.time, hand.wire_time, hand.wire_voltages, circuits)
        wires = hand.wire_voltages.shape[1]
        per_joint: dict[str, float | None] = dict.fromkeys(joints)
        if wires % count == 0:
            each = wires // count
            for k, name in enumerate(hand.names):
                if name in per_joint:
                    per_joint[name] = float(sum(energy.per_wire[k * each:(k + 1) * each]))
        split = (', '.join(f'{name} {value:.1f}' for name, value in per_joint.items()
                           if value is not None) + ' J') if wires % count == 0 else (
            f'not split per joint: {wires} wires for {count} joints')
        gaps = (f'; {energy.skipped} wire periods without a finite voltage left out'
                if energy.skipped else '')
        print(f'energy: {energy.joules:.1f} J into the {wires} wires of wire_voltages, {how}; '
              f'per joint: {split}{gaps}')
        return dict(energy.as_dict(), source='wire_voltages', joints=per_joint,
                    rig=str(rig.path))
    energies = {name: analysis.electrical_energy(hand.time, signals.applied, circuit)
                for name, signals in hand.joints.items() if np.isfinite(signals.applied).any()}
    if not energies:
        print('energy: none: no finite applied voltage (joint_states effort) in the bag')
        return None
    total = sum(e.joules for e in energies.values())
    shown = {name: energies[name].joules if name in energies else None for name in joints}
    print(f'energy: {total:.1f} J from the applied efforts of the {counted(count, "joint")} '
          f'(no wire_voltages: one wire of each joint counted at a time), {how}; per joint: '
          + ', '.join(f'{name} {value:.1f}' for name, value in shown.items()
                      if value is not None) + ' J')
    skipped = sum(e.skipped for e in energies.values())
    return {'joules': total, 'source': 'applied efforts', 'resistance_ohm': circuit,
            'skipped': skipped, 'joints': shown, 'rig': str(rig.path)}


def joint_model_args(args: argparse.Namespace, rig: Rig | HandRig,
                     name: str) -> argparse.Namespace:
    """
    Return the options of one joint's model: a hand file's tuned settings for the joint.

    With ``--rig`` a hand file, the robust profile and no model option given, the joint's
    Laguerre time constant, static gain and the hand's model period are what ``tune`` gives
    (``runs.tuned_hand``: what config/hand.yaml holds, test_hand); else the options as given.
    """
    given = (args.pole, args.pole_time_constant, args.model_period, args.static_gain)
    if (not isinstance(rig, HandRig) or args.profile != 'robust'
            or any(v is not None for v in given) or name not in rig.joint_names):
        return args
    from ..experiments.runs import tuned_hand
    tuned = tuned_hand(rig).joint_settings(name)
    return argparse.Namespace(**{**vars(args),
                                 'pole_time_constant': tuned['laguerre_time_constant'],
                                 'model_period': tuned['model_period'],
                                 'static_gain': tuned['static_gain']})


def report_joints(args: argparse.Namespace, hand: analysis.HandSignals,
                  rig: Rig | HandRig) -> int:
    """Print (and write) what a bag of several joints gives; return the exit code."""
    time = hand.time
    joints = tuple(name for name in hand.names if not args.joints or name in args.joints)
    print(f'{args.bag}: {time.size} samples over {time[-1] - time[0]:.1f} s; '
          f'{counted(len(hand.names), "joint")}: {", ".join(hand.names)}; '
          + ', '.join(f'{t} {n}' for t, n in sorted(hand.topics.items())))
    if len(joints) < len(hand.names):
        print(f'joints analysed (--joint): {", ".join(joints)}')
    if hand.missing:
        print('missing: ' + ', '.join(hand.missing) + ' (analysed without them)')
    if hand.duplicates:
        print('repeated samples dropped (the first of each stamp kept): '
              + ', '.join(f'{t} {n}' for t, n in sorted(hand.duplicates.items())))
    if hand.unreadable:
        print('unreadable messages skipped: '
              + ', '.join(f'{t} {n}' for t, n in sorted(hand.unreadable.items())))
    applied = np.concatenate([hand.joints[name].applied for name in joints])
    finite = applied[np.isfinite(applied)]
    low, high = args.limits or ((-3.0, 3.0) if finite.size and finite.min() < 0.0 else (0.0, 3.0))
    low_ref, high_ref = args.reference_range
    entries: dict[str, dict[str, Any]] = {}
    errors: dict[str, np.ndarray | None] = {}
    steps: list[analysis.Step] = []
    means: dict[str, analysis.Means] = {}
    wholes: dict[str, analysis.WholeRun] = {}
    for name in joints:
        signals = hand.joints[name]
        print(f'\njoint {name}:')  # a blank line before each joint's section
        if signals.refused_references:
            print(f'references ignored: {signals.refused_references} not finite or outside '
                  f'[{low_ref:g}, {high_ref:g}] m (refused by the controller, which kept the '
                  'last accepted one)')
        command = signals.command if signals.command is not None else signals.applied
        if np.isfinite(command).any():
            print(f'control signal within [{np.nanmin(command):.3f}, '
                  f'{np.nanmax(command):.3f}] V')
        errors[name], _ = model_checks(joint_model_args(args, rig, name), signals, False)
        entry: dict[str, Any] = {'steps': [], 'mean': None,
                                 'refused_references': signals.refused_references}
        if signals.reference is None:
            print('no accepted reference: no criteria' if signals.refused_references
                  else 'no reference: no criteria')
        elif time.size >= 2:
            result, rows, whole = criteria(args, signals, low, high)
            entry.update(result, unsettled=analysis.means(rows).unsettled)
            steps += rows
            means[name] = analysis.means(rows)
            wholes[name] = whole
        entries[name] = entry
    problem = None
    hand_entry = None
    if time.size < 2:
        problem = f'{args.bag}: {time.size} sample: too few for criteria'
    elif not means:
        stamped = analysis.topic_name(args.namespace, args.reference_stamped_topic)
        topic = analysis.topic_name(args.namespace, args.joint_references_topic)
        refused = sum(hand.joints[name].refused_references for name in joints)
        problem = (f'{args.bag}: no accepted reference for {", ".join(joints)} on {stamped} '
                   f'or {topic} ({refused} refused): no criteria' if refused else
                   f'{args.bag}: no reference for {", ".join(joints)} on {stamped} or {topic}: '
                   'no criteria')
    else:
        m = analysis.means(steps)
        worst = worst_joints(means, wholes)
        unsettled = f' ({m.unsettled} not settled)' if m.unsettled else ''
        without = [name for name in joints if name not in means]
        print(f'\nhand ({counted(len(means), "joint")}, {counted(len(steps), "step")}): '
              f'MO {m.MO:.2f} %, MST '
              f'{m.MST:.2f} s{unsettled}, MSSE {m.MSSE:.2f} %, MOS {m.MOS:.2f} %'
              + (f'; without a reference: {", ".join(without)}' if without else ''))
        units = {'MO': '%', 'MST': 's', 'MSSE': '%', 'MOS': '%'}
        print('worst joint: ' + ', '.join(
            f'{key} {worst[key]["value"]:.2f} {unit} ({worst[key]["joint"]})'
            for key, unit in units.items())
            + f', RMS error {1e3 * worst["rms_error_m"]["value"]:.4f} mm '
              f'({worst["rms_error_m"]["joint"]})')
        hand_entry = {'joints': list(means), 'steps': len(steps), 'mean': m.as_dict(),
                      'unsettled': m.unsettled, 'worst': worst}
    energy = hand_energy(hand, joints, rig) if time.size >= 2 else None
    if args.json:
        payload = {'joints': entries, 'hand': hand_entry, 'energy': energy,
                   'names': list(hand.names), 'missing': hand.missing,
                   'duplicates': hand.duplicates,
                   'refused_references': {name: hand.joints[name].refused_references
                                          for name in joints}}
        args.json.write_text(json.dumps(analysis.json_safe(payload), indent=2, allow_nan=False))
        print(f'wrote {args.json}')
    if args.plots:
        for name in joints:
            for path in plot(hand.joints[name], errors[name], args.plots / folder_name(name)):
                print(f'wrote {path}')
    if args.figure:
        path = analysis.overview_joints(hand, args.figure, (low, high), joints,
                                        title=str(args.bag))
        print(f'wrote {path} (a row per joint: output and reference, command, weights)')
    if args.csv:
        try:
            print(f'wrote {analysis.write_joints_csv(hand, args.csv, joints)}')
        except OSError as reason:
            return cli.fail('analyze', f'--csv {args.csv}: {cli.os_error(reason)}')
    if problem is not None:
        return cli.fail('analyze', problem)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Analyse a bag and print the criteria; 2 (one line on stderr) for bad input."""
    try:
        args = parse_args(argv)
    except cli.UsageError as error:
        return cli.fail('analyze', error)
    try:
        rig = cli.load_any_rig(args.rig)
    except ScenarioError as error:
        return cli.fail('analyze', f'--rig: {error}')
    names, topics = analysis.bag_joints(args.bag, args.namespace, args.measurement_topic)
    try:
        if several_joints(args, names, topics):
            hand = analysis.read_joints(
                args.bag, args.namespace, args.measurement_topic, args.joint_commands_topic,
                args.weights_topic, args.joint_references_topic, args.reference_stamped_topic,
                args.wire_voltages_topic, tuple(args.reference_range))
        else:
            signals = analysis.read_bag(args.bag, args.namespace, args.measurement_topic,
                                        args.reference_topic, args.command_topic,
                                        args.weights_topic, args.reference_stamped_topic,
                                        tuple(args.reference_range))
            hand = None
    except analysis.BagError as error:
        return cli.fail('analyze', error)
    unknown = [name for name in args.joints or () if name not in (
        hand.names if hand is not None else names)]
    if unknown:
        joints = ', '.join(hand.names if hand is not None else names) or 'none named'
        return cli.fail('analyze', f'--joint {unknown[0]}: not a joint of {args.bag} (its '
                                   f'joints: {joints})')
    if hand is None and isinstance(rig, HandRig):
        return cli.fail('analyze', f'--rig {args.rig}: a hand ({rig.path}); {args.bag} holds '
                                   'one joint: give its rig')
    try:
        if hand is not None:
            return report_joints(args, hand, rig)
        return report(args, signals, cast(Rig, rig))
    except OSError as error:  # --json or --plots where nothing can be written
        return cli.fail('analyze', cli.os_error(error))
    except (ValueError, ArithmeticError) as error:  # data no criteria can be computed from
        return cli.fail('analyze', f'{args.bag}: no criteria: {error}')


def report(args: argparse.Namespace, signals: analysis.BagSignals, rig: Rig) -> int:
    """Print (and write) what a bag gives; return the exit code."""
    duration = signals.time[-1] - signals.time[0]
    print(f'{args.bag}: {signals.time.size} samples over {duration:.1f} s; '
          + ', '.join(f'{t} {n}' for t, n in sorted(signals.topics.items())))
    if signals.missing:
        print('missing: ' + ', '.join(signals.missing) + ' (analysed without them)')
    if signals.duplicates:
        print('repeated samples dropped (the first of each stamp kept): '
              + ', '.join(f'{t} {n}' for t, n in sorted(signals.duplicates.items())))
    if signals.unreadable:
        print('unreadable messages skipped: '
              + ', '.join(f'{t} {n}' for t, n in sorted(signals.unreadable.items())))
    low_ref, high_ref = args.reference_range
    if signals.refused_references:
        print(f'references ignored: {signals.refused_references} not finite or outside '
              f'[{low_ref:g}, {high_ref:g}] m (refused by the controller, which kept the last '
              'accepted one)')
    problem = None
    if signals.time.size < 2:
        problem = f'{args.bag}: {signals.time.size} sample: too few for criteria'
    elif signals.reference is None:
        topic = analysis.topic_name(args.namespace, args.reference_topic)
        problem = (f'{args.bag}: no accepted reference on {topic} '
                   f'({signals.refused_references} refused): no criteria'
                   if signals.refused_references
                   else f'{args.bag}: no reference topic {topic}: no criteria')
    applied = signals.command if signals.command is not None else signals.applied
    if np.isfinite(applied).any():
        print(f'control signal within [{np.nanmin(applied):.3f}, {np.nanmax(applied):.3f}] V')
    finite = signals.applied[np.isfinite(signals.applied)]
    low, high = args.limits or ((-3.0, 3.0) if finite.size and finite.min() < 0.0 else (0.0, 3.0))
    error, sign = model_checks(args, signals, bool(args.figure))
    result: dict[str, Any] | None = None
    if problem is None:
        result, _, _ = criteria(args, signals, low, high)
    energy = None
    if signals.time.size >= 2 and finite.size:
        circuit, lead = resistances(rig)
        energy = analysis.electrical_energy(signals.time, signals.applied, circuit,
                                            signals.wire_resistance, lead)
        how = {'rig resistance': f'V^2 / R, R = {circuit:g} ohm ({rig.name}: the cold wire '
                                 f'{circuit - lead:g} plus {lead:g} of leads)',
               'measured current': f"V I, I from self_sensing's wire resistance plus the "
                                   f'{lead:g} ohm of leads of {rig.name}',
               'mixed': f'V I where self_sensing measured it '
                        f'({100 * energy.measured_share:.1f} % of the powered periods), else '
                        f'V^2 / R, R = {circuit:g} ohm ({rig.name})'}[energy.source]
        skipped = (f'; {energy.skipped} periods without a finite voltage left out'
                   if energy.skipped else '')
        print(f'energy: {energy.joules:.1f} J from the applied voltage, {how}{skipped}')
    elif signals.time.size >= 2:
        print('energy: none: no finite applied voltage (joint_states effort) in the bag')
    if args.json:
        payload = result or {'steps': [], 'mean': None}
        payload['energy'] = (dict(energy.as_dict(), rig=str(rig.path))
                             if energy is not None else None)
        payload['missing'] = signals.missing
        payload['duplicates'] = signals.duplicates
        payload['refused_references'] = signals.refused_references
        args.json.write_text(json.dumps(analysis.json_safe(payload), indent=2, allow_nan=False))
        print(f'wrote {args.json}')
    if args.plots:
        for path in plot(signals, error, args.plots):
            print(f'wrote {path}')
    if args.figure:
        path = analysis.overview(signals, args.figure, (low, high), sign, title=str(args.bag))
        print(f'wrote {path} (output and reference, command, weights, sign condition 45)')
    if args.csv:
        try:
            print(f'wrote {analysis.write_csv(signals, args.csv)}')
        except OSError as reason:
            return cli.fail('analyze', f'--csv {args.csv}: {cli.os_error(reason)}')
    if problem is not None:
        return cli.fail('analyze', problem)
    return 0


if __name__ == '__main__':
    sys.exit(main())
