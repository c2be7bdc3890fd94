"""
``offline_loop``: run the adaptive predictive controller against a plant, without ROS.

Runs a step protocol on the first-order test plant with the paper's Table 1 defaults (or the
given settings) and prints, for every step, where the output ended, how long it took to settle
and how often the saturation, the guard and the sign condition (eq. 45) acted.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import sys
import textwrap
import time
from typing import Any

import numpy as np

from . import common as cli
from .. import analysis
from ..core.control import LawStatus, SATURATED, status_share
from ..core.loop import (
    ALGORITHMS, ClosedLoop, LoopResult, LoopSettings, model_pole, profile, PROFILES)
from ..core.model_input import ModelInput
from ..experiments.tuning import fit_step, recommend
from ..plant import FirstOrderPlant

DEFAULT_STEPS_MM = (2.0, 1.0, 2.5, 0.5)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = cli.Parser(prog='offline_loop', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = LoopSettings()
    parser.add_argument('--steps', type=cli.finite, nargs='+', default=list(DEFAULT_STEPS_MM),
                        metavar='MM', help='reference levels, mm (default: %(default)s)')
    parser.add_argument('--step-duration', type=cli.positive, default=10.0, metavar='S',
                        help='duration of each step, s (default: %(default)s)')
    parser.add_argument('--profile', choices=tuple(PROFILES), default='robust',
                        help='controller profile; robust is tuned to the test plant by the '
                             'rules of tune (default: %(default)s)')
    parser.add_argument('--order', type=int, default=defaults.laguerre_order, help='N')
    parser.add_argument('--pole', type=cli.finite, default=None,
                        help='Laguerre pole a (default: from the profile)')
    parser.add_argument('--horizon', type=int, default=defaults.prediction_horizon,
                        help='Hp, model periods')
    parser.add_argument('--control-weight', type=cli.finite, default=defaults.control_weight,
                        help='r of eq. 21')
    parser.add_argument('--algorithm', choices=ALGORITHMS, default=defaults.algorithm)
    parser.add_argument('--forgetting', type=cli.finite, default=None,
                        help='lambda (default 0.5 for directional, 0.99 for exponential)')
    parser.add_argument('--model-input', choices=[m.value for m in ModelInput],
                        default=defaults.model_input)
    parser.add_argument('--noise', type=cli.non_negative, default=0.0, metavar='M',
                        help='sensor noise standard deviation, m (default: none)')
    parser.add_argument('--seed', type=int, default=0, help='noise seed')
    return parser.parse_args(argv)


def report(result: LoopResult) -> list[str]:
    """Return the per-step table (``analysis.table``) with the share of each law status."""
    rows = analysis.steps(result.time, result.reference, result.output)
    lines = analysis.table(rows).splitlines()
    lines[0] += f' {"sat %":>6} {"guard %":>7} {"sign viol %":>11}'
    starts = [int(np.searchsorted(result.time, step.start_s)) for step in rows] + [None]
    for i, (a, b) in enumerate(zip(starts[:-1], starts[1:])):
        status = result.status[a:b]
        shares = [100.0 * status_share(status, flags)
                  for flags in (SATURATED, LawStatus.GUARDED, LawStatus.SIGN_VIOLATED)]
        lines[i + 1] += f' {shares[0]:6.1f} {shares[1]:7.1f} {shares[2]:11.1f}'
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """Run the offline closed loop and print its result; 2 (one line on stderr) for bad input."""
    try:
        args = parse_args(argv)
    except cli.UsageError as error:
        return cli.fail('offline_loop', error)
    forgetting = args.forgetting
    if forgetting is None:
        forgetting = 0.5 if args.algorithm == 'directional' else 0.99
    try:
        changes: dict[str, Any] = {}
        if args.profile == 'robust':  # tune's rules on an open-loop 3 V step of the test plant
            plant = FirstOrderPlant(noise_std=args.noise, seed=args.seed + 1)
            voltage = np.full(20_001, 3.0)
            voltage[0] = 0.0
            output = np.array([plant.step(float(u), 1e-3) for u in voltage])
            model = fit_step(np.arange(voltage.size) * 1e-3, voltage, output, args.model_input)
            changes = recommend(model).settings()
        if args.pole is not None:
            changes.update(laguerre_pole=args.pole, laguerre_time_constant=None)
        settings = profile(args.profile, laguerre_order=args.order,
                           prediction_horizon=args.horizon, control_weight=args.control_weight,
                           algorithm=args.algorithm, forgetting_factor=forgetting,
                           model_input=args.model_input, **changes)
        loop = ClosedLoop(settings)
        plant = FirstOrderPlant(noise_std=args.noise, seed=args.seed)
    except ValueError as error:
        return cli.fail('offline_loop', error)
    step_samples = int(round(args.step_duration / loop.dt))
    reference = np.repeat(np.asarray(args.steps) * 1e-3, step_samples)
    start = time.perf_counter()
    result = loop.run(plant, reference)
    elapsed = time.perf_counter() - start
    print(f'offline closed loop: first-order test plant (1 mm/V, tau 1 s, noise {args.noise:g} m)'
          f', {args.profile} profile: a={model_pole(settings, loop.dt):.6g} at a model '
          f'period of {loop.model.period:g} s, N={settings.laguerre_order} '
          f'Hp={settings.prediction_horizon} '
          f'r={settings.control_weight:g} {settings.algorithm} lambda={forgetting:g} '
          f'input={settings.model_input}, 0..3 V, 1 kHz')
    print('\n'.join(report(result)))
    print(textwrap.fill(
        'error %: final value (mean over the last second) against the step size; settled: last'
        ' exit from a 5 % band; sat, guard, sign viol: share of samples in which the saturation,'
        ' the |Phi|'
        ' guard or a wrong sign of the identified Phi (eq. 45) acted. With a wrong sign the'
        ' command runs to a limit and stays there until the weights recover.', 99))
    samples = len(reference)
    print(f'{samples} samples ({samples * loop.dt:.0f} s simulated) in {elapsed:.2f} s: '
          f'{elapsed / samples * 1e6:.1f} us per sample; command within '
          f'[{result.command.min():.3f}, {result.command.max():.3f}] V')
    return 0


if __name__ == '__main__':
    sys.exit(main())
