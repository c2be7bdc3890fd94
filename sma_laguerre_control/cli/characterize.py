"""
``characterize``: run the simulated rigs open loop, print their figures, write PNG plots.

Plots (in --out, default runs/characterize):

- ``fig4_hysteresis.png``: rig A displacement against temperature and against voltage,
  the major loop and minor loops (the paper's Fig. 4);
- ``step_responses.png``: rig A heating (0 -> 3 V) and cooling (3 -> 0 V) steps, in still air
  and in the breeze of sim/disturbances/air_blow.yaml;
- ``fig13_antagonistic.png``: rig B under a slow sine of 3 V split by sign: the inputs and the
  pinched loop of displacement against input (the paper's Fig. 13).

``--hand NAME_OR_FILE`` characterises a hand instead (a rig file of kind hand): each joint's
stroke each way, its cooling, its hottest wire and that driving it alone moves no other
joint (``characterization.hand_figures``); printed only, no plots.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import sys
import time

import numpy as np

from . import common as cli
from ..experiments import characterization as ch
from ..plant import AntagonisticPair, SingleWire
from ..scenario.files import ScenarioError
from ..scenario.hands import HandRig


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = cli.Parser(prog='characterize', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=Path, default=Path('runs') / 'characterize',
                        help='folder for the PNG files (default: %(default)s)')
    parser.add_argument('--rig-a', default='single_wire', metavar='NAME_OR_FILE',
                        help='rig A file in sim/rigs or a path (default: %(default)s)')
    parser.add_argument('--rig-b', default='antagonistic', metavar='NAME_OR_FILE',
                        help='rig B file in sim/rigs or a path (default: %(default)s)')
    parser.add_argument('--hand', metavar='NAME_OR_FILE',
                        help='characterise this hand (kind hand) instead of rigs A and B')
    parser.add_argument('--no-plots', action='store_true', help='print the figures only')
    return parser.parse_args(argv)


def characterize_hand(name: str) -> int:
    """Print each joint's figures of a hand; 2 (one line on stderr) for bad input."""
    try:
        rig = cli.load_any_rig(name)
    except ScenarioError as error:
        return cli.fail('characterize', error)
    if not isinstance(rig, HandRig):
        return cli.fail('characterize',
                        f'{rig.path}: a rig of kind {rig.kind}; --hand takes one of kind hand')
    start = time.perf_counter()
    figures = ch.hand_figures(rig)
    print(f'hand: {rig.path}')
    print('\n'.join(figures.lines()))
    print(f'characterisation took {time.perf_counter() - start:.1f} s')
    return 0


def plot_hysteresis(rig_a, path: Path) -> None:
    """Write the Fig. 4 plot: displacement against temperature and voltage."""
    import matplotlib.pyplot as plt
    record = ch.run_single_wire(ch.ramps(ch.MAJOR_AND_MINOR_LOOPS, 0.01), SingleWire(rig_a))
    figure, (by_t, by_v) = plt.subplots(1, 2, figsize=(11, 4.5))
    by_t.plot(record.temperature, record.displacement * 1e3, lw=0.8)
    by_t.set(xlabel='wire temperature (degC)', ylabel='displacement (mm)',
             title='displacement against temperature')
    by_v.plot(record.voltage, record.displacement * 1e3, lw=0.8, color='tab:red')
    by_v.set(xlabel='voltage (V)', ylabel='displacement (mm)',
             title='displacement against voltage (0.01 V/s ramps)')
    for axis in (by_t, by_v):
        axis.grid(alpha=0.3)
    figure.suptitle('Rig A: major loop and minor loops (cf. paper Fig. 4)')
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_steps(rig_a, path: Path) -> None:
    """Write heating and cooling step responses, still air and breeze."""
    import matplotlib.pyplot as plt
    voltages = ch.holds([3.0, 0.0], 40.0)
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for speed, label in ((0.0, 'still air'), (ch.BREEZE, f'breeze {ch.BREEZE:g} m/s')):
        rig = SingleWire(rig_a)
        record = ch.run_single_wire(voltages, rig, air_speed=np.full(voltages.shape, speed))
        top.plot(record.time, record.displacement * 1e3, label=label)
        bottom.plot(record.time, record.temperature, label=label)
    top.set(ylabel='displacement (mm)', title='Rig A: 3 V for 40 s, then 0 V')
    bottom.set(xlabel='time (s)', ylabel='temperature (degC)')
    for axis in (top, bottom):
        axis.grid(alpha=0.3)
        axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_pair(rig_b, path: Path) -> None:
    """Write the Fig. 13 plot: rig B under a slow sine split by sign."""
    import matplotlib.pyplot as plt
    record = ch.run_pair(ch.sine(3.0, ch.PAIR_SINE_PERIOD, 3.0), AntagonisticPair(rig_b))
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7))
    top.plot(record.time, record.command, label='signed input (V): < 0 left, > 0 right')
    top.plot(record.time, record.displacement * 1e3, label='displacement (mm)')
    top.set(xlabel='time (s)', title='Rig B: slow sine (3 V, 120 s) split by sign')
    top.legend(loc='upper right')
    last = slice(-int(ch.PAIR_SINE_PERIOD / ch.DT), None)
    bottom.plot(record.command, record.displacement * 1e3, lw=0.6, color='0.7', label='all')
    bottom.plot(record.command[last], record.displacement[last] * 1e3, color='tab:purple',
                label='last cycle')
    bottom.axhline(0.0, color='k', lw=0.5)
    bottom.axvline(0.0, color='k', lw=0.5)
    bottom.set(xlabel='signed input (V)', ylabel='displacement (mm)',
               title='pinched loop, displacement against input (cf. paper Fig. 13)')
    bottom.legend()
    for axis in (top, bottom):
        axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the figures and write the plots; 2 (one line on stderr) for bad input."""
    try:
        args = parse_args(argv)
    except cli.UsageError as error:
        return cli.fail('characterize', error)
    if args.hand is not None:
        return characterize_hand(args.hand)
    try:
        rig_a = cli.load_rig(args.rig_a)
        rig_b = cli.load_rig(args.rig_b)
        if not args.no_plots:
            args.out.mkdir(parents=True, exist_ok=True)
    except ScenarioError as error:
        return cli.fail('characterize', error)
    except OSError as error:
        return cli.fail('characterize', f'--out {args.out}: {error.strerror or error}')
    for rig, kind in ((rig_a, 'single_wire'), (rig_b, 'antagonistic')):
        if rig.kind != kind:
            option = '--rig-a' if kind == 'single_wire' else '--rig-b'
            return cli.fail('characterize', f'{rig.path}: a rig of kind {rig.kind}; {option} '
                                            f'takes one of kind {kind}')
    start = time.perf_counter()
    figures = ch.figures(rig_a, rig_b)
    print(f'rig A: {rig_a.path}\nrig B: {rig_b.path}')
    print('\n'.join(figures.lines()))
    if not args.no_plots:
        for name, plot, rig in (('fig4_hysteresis.png', plot_hysteresis, rig_a),
                                ('step_responses.png', plot_steps, rig_a),
                                ('fig13_antagonistic.png', plot_pair, rig_b)):
            plot(rig, args.out / name)
            print(f'wrote {args.out / name}')
    print(f'characterisation took {time.perf_counter() - start:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
