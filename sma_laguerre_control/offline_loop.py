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

import numpy as np

from .control import LawStatus
from .loop import ALGORITHMS, ClosedLoop, LoopResult, LoopSettings
from .model_input import ModelInput
from .plant import FirstOrderPlant

DEFAULT_STEPS_MM = (2.0, 1.0, 2.5, 0.5)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(prog='offline_loop', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = LoopSettings()
    parser.add_argument('--steps', type=float, nargs='+', default=list(DEFAULT_STEPS_MM),
                        metavar='MM', help='reference levels, mm (default: %(default)s)')
    parser.add_argument('--step-duration', type=float, default=10.0, metavar='S',
                        help='duration of each step, s (default: %(default)s)')
    parser.add_argument('--order', type=int, default=defaults.order, help='N')
    parser.add_argument('--pole', type=float, default=defaults.pole, help='Laguerre pole a')
    parser.add_argument('--horizon', type=int, default=defaults.horizon, help='Hp, samples')
    parser.add_argument('--control-weight', type=float, default=defaults.control_weight,
                        help='r of eq. 21')
    parser.add_argument('--algorithm', choices=ALGORITHMS, default=defaults.algorithm)
    parser.add_argument('--forgetting', type=float, default=None,
                        help='lambda (default 0.5 for directional, 0.99 for exponential)')
    parser.add_argument('--model-input', choices=[m.value for m in ModelInput],
                        default=defaults.model_input)
    parser.add_argument('--noise', type=float, default=0.0, metavar='M',
                        help='sensor noise standard deviation, m (default: none)')
    parser.add_argument('--seed', type=int, default=0, help='noise seed')
    return parser.parse_args(argv)


def report(result: LoopResult, step_samples: int, dt: float) -> list[str]:
    """Return the table rows, one per step, and a summary line."""
    rows = [f'{"step":>4} {"ref mm":>7} {"end mm":>8} {"error %":>8} {"settled s":>9} '
            f'{"sat %":>6} {"guard %":>7} {"sign viol %":>11}']
    steps = len(result.reference) // step_samples
    for i in range(steps):
        span = slice(i * step_samples, (i + 1) * step_samples)
        y = result.output[span]
        ref = float(result.reference[span][0])
        previous = float(result.reference[i * step_samples - 1]) if i else 0.0
        band = 0.05 * abs(ref - previous) if ref != previous else 0.05 * abs(ref)
        tail = float(np.mean(y[-int(1.0 / dt):]))
        outside = np.nonzero(np.abs(y - ref) > band)[0]
        settled = (outside[-1] + 1) * dt if outside.size else 0.0
        settled_text = f'{settled:9.2f}' if settled < len(y) * dt else f'{"no":>9}'
        status = result.status[span]

        def share(flags: LawStatus, status: np.ndarray = status) -> float:
            return 100.0 * float(np.mean((status & int(flags)) != 0))

        rows.append(
            f'{i + 1:4d} {ref * 1e3:7.3f} {tail * 1e3:8.4f} '
            f'{100.0 * (tail - ref) / abs(ref - previous or ref):8.3f} {settled_text} '
            f'{share(LawStatus.SATURATED_LOW | LawStatus.SATURATED_HIGH):6.1f} '
            f'{share(LawStatus.GUARDED):7.1f} {share(LawStatus.SIGN_VIOLATED):11.1f}')
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """Run the offline closed loop and print its result."""
    args = parse_args(argv)
    forgetting = args.forgetting
    if forgetting is None:
        forgetting = 0.5 if args.algorithm == 'directional' else 0.99
    try:
        settings = LoopSettings(pole=args.pole, order=args.order, horizon=args.horizon,
                                control_weight=args.control_weight, algorithm=args.algorithm,
                                forgetting=forgetting, model_input=args.model_input)
        loop = ClosedLoop(settings)
        plant = FirstOrderPlant(noise_std=args.noise, seed=args.seed)
    except ValueError as error:
        print(f'offline_loop: {error}', file=sys.stderr)
        return 2
    step_samples = int(round(args.step_duration / loop.dt))
    reference = np.repeat(np.asarray(args.steps) * 1e-3, step_samples)
    start = time.perf_counter()
    result = loop.run(plant, reference)
    elapsed = time.perf_counter() - start
    print(f'offline closed loop: first-order test plant (1 mm/V, tau 1 s, noise {args.noise:g} m)'
          f', a={settings.pole} N={settings.order} Hp={settings.horizon} '
          f'r={settings.control_weight:g} {settings.algorithm} lambda={forgetting:g} '
          f'input={settings.model_input}, 0..3 V, 1 kHz')
    print('\n'.join(report(result, step_samples, loop.dt)))
    print(textwrap.fill(
        'error %: mean over the last second against the step size; settled: last exit from a'
        ' 5 % band; sat, guard, sign viol: share of samples in which the saturation, the |Phi|'
        ' guard or a wrong sign of the identified Phi (eq. 45) acted. With a wrong sign the'
        ' command runs to a limit and stays there until the weights recover.', 99))
    samples = len(reference)
    print(f'{samples} samples ({samples * loop.dt:.0f} s simulated) in {elapsed:.2f} s: '
          f'{elapsed / samples * 1e6:.1f} us per sample; command within '
          f'[{result.command.min():.3f}, {result.command.max():.3f}] V')
    return 0


if __name__ == '__main__':
    sys.exit(main())
