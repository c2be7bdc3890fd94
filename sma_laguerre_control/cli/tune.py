"""
``tune``: the robust profile's rig-dependent settings, from an open-loop step of the rig.

One source of the step: ``--rig NAME_OR_FILE`` runs a simulated rig (sim/rigs name or file)
open loop at its supply limit; ``--bag BAG`` reads a recorded step from a bag (joint_states:
the stamp, position and the applied voltage in effort, as the plant node publishes them);
``--csv FILE`` reads three columns, time (s), voltage (V) and output (m), with a header line.
The record must start at rest and hold one voltage step until the output settles.

Prints the first-order-plus-dead-time model of the step and the settings it gives
(``tuning``: the rules and their reasons), as lines for a config/ parameter file.

A hand (``--rig hand``, a rig file of kind hand) is stepped joint by joint, each alone: one
model per joint, and the settings as a parameter file's per-joint keys (``index:
{laguerre_time_constant, static_gain}``, i.e. ``index.static_gain``) with one
``model_period`` for the hand (``tuning.HandTuning``).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import sys

import numpy as np

from . import common as cli
from ..core.model_input import ModelInput
from ..experiments.tuning import fit_step, HandTuning, recommend, rig_step, StepModel, tune_hand
from ..scenario.hands import HandRig
from ..scenario.rigs import Rig


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = cli.Parser(prog='tune', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--rig', metavar='NAME_OR_FILE', help='a simulated rig')
    source.add_argument('--bag', type=Path, help='a bag holding an open-loop step')
    source.add_argument('--csv', type=Path, metavar='FILE', help='time,voltage,output columns')
    parser.add_argument('--voltage', type=cli.finite, default=None, metavar='V',
                        help='--rig: the step (default: the supply limit)')
    parser.add_argument('--model-input', choices=[m.value for m in ModelInput],
                        default='voltage', help='the model input the gain is per')
    parser.add_argument('--sample-rate', type=cli.positive, default=1000.0, metavar='HZ',
                        help='of the controller (default: %(default)s)')
    return parser.parse_args(argv)


def _record(args: argparse.Namespace,
            rig: Rig | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if args.rig is not None:
        return rig_step(rig or cli.load_rig(args.rig), args.voltage, dt=1.0 / args.sample_rate)
    if args.bag is not None:
        from ..analysis.bags import read_bag
        signals = read_bag(args.bag)
        return signals.time, signals.applied, signals.output
    try:
        table = np.loadtxt(args.csv, delimiter=',', skiprows=1, ndmin=2)
    except (OSError, ValueError) as error:
        raise ValueError(f'{args.csv}: cannot read three numeric columns: {error}') from None
    if table.shape[1] != 3:
        raise ValueError(f'{args.csv}: expected 3 columns (time, voltage, output), got '
                         f'{table.shape[1]}')
    return table[:, 0], table[:, 1], table[:, 2]


def main(argv: Sequence[str] | None = None) -> int:
    """Fit the step and print the recommendation; 2 (one line on stderr) for bad input."""
    try:
        args = parse_args(argv)
    except cli.UsageError as error:
        return cli.fail('tune', error)
    if not 1.0 <= args.sample_rate <= 10000.0:  # the nodes' sample_rate range
        return cli.fail('tune', f'--sample-rate must lie in [1, 10000] Hz, got '
                                f'{args.sample_rate:g}')
    from ..analysis.bags import BagError
    from ..scenario.files import ScenarioError
    unit = 'm/V' if args.model_input == 'voltage' else 'm/V^2'
    try:
        rig = cli.load_any_rig(args.rig) if args.rig is not None else None
        if isinstance(rig, HandRig):
            tuning = tune_hand(rig, args.model_input, 1.0 / args.sample_rate, args.voltage)
            print_hand(rig, tuning, args.model_input, unit)
            return 0
        time, voltage, output = _record(args, rig)
        model = fit_step(time, voltage, output, args.model_input)
        recommendation = recommend(model, 1.0 / args.sample_rate)
    except (ValueError, ArithmeticError, ScenarioError, BagError) as error:
        return cli.fail('tune', error)
    except OSError as error:
        return cli.fail('tune', cli.os_error(error))
    print(_model_line(model, args.model_input, unit))
    print('robust profile settings (config/<rig>.yaml, under /**):')
    print(f'    laguerre_time_constant: {recommendation.laguerre_time_constant!r}   # s')
    print(f'    model_period: {recommendation.model_period!r}   # s')
    print(f'    static_gain: {recommendation.static_gain!r}   # {unit}')
    return 0


def _model_line(model: StepModel, model_input: str, unit: str) -> str:
    return (f'open-loop step of {model.step:g} ({model_input}): output change '
            f'{model.change * 1e3:.4f} mm, static gain {model.static_gain:.4g} {unit}, dead time '
            f'{model.dead_time:.3f} s, time constant {model.time_constant:.3f} s (63 % after '
            f'{model.residence_time:.3f} s)')


def print_hand(rig: HandRig, tuning: HandTuning, model_input: str, unit: str) -> None:
    """Print each joint's step model and the hand's settings, as a parameter file's keys."""
    print(f'hand {rig.name} ({rig.path}): {len(rig.joints)} joints, each stepped alone')
    for joint in tuning.joints:
        print(f'{joint.name}: {_model_line(joint.model, model_input, unit)}')
    periods = ', '.join(f'{j.name} {j.recommendation.model_period!r}' for j in tuning.joints)
    print(f'robust profile settings (config/{rig.name}.yaml, under /**; per joint: '
          '<joint>.laguerre_time_constant, <joint>.static_gain):')
    print(f"    model_period: {tuning.model_period!r}   # s, the smallest of the joints' "
          f'({periods})')
    for joint in tuning.joints:
        print(f'    {joint.name}:')
        print(f'      laguerre_time_constant: '
              f'{joint.recommendation.laguerre_time_constant!r}   # s')
        print(f'      static_gain: {joint.recommendation.static_gain!r}   # {unit}')


if __name__ == '__main__':
    sys.exit(main())
