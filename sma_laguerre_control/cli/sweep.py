"""
``sweep``: the paper's experiments on the simulated rigs, offline, on both cores.

Experiments (arguments; none means all): ``table2`` (Hp x r on rig A, beside the paper's
Table 2), ``order`` (N = 2 against N = 5), ``disturbance`` (air blown at the wire),
``identification`` (exponential forgetting 0.99 against DF-RLS), ``antagonistic`` (rig B),
``baseline`` (PI with back-calculation anti-windup), ``robustness``, ``levers``, ``tail``,
``frequency`` (sine runs from 0.01 to 0.2 Hz and a chirp on rigs A and B: the closed loop's
amplitude ratio, phase lag and -3 dB bandwidth). Writes a markdown report with PNG figures
(``--report``, default docs/results.md) and, with ``--json FILE``, one entry per run.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass, replace
import json
import multiprocessing
from pathlib import Path
import sys
import time
from typing import Any, TypedDict

from . import common as cli
from .. import analysis
from ..core.loop import make_identifier, profile, PROFILES
from ..experiments import runs as ex
from ..experiments.report import fmt
from ..scenario.files import ScenarioError
from ..scenario.references import load_reference

EXPERIMENTS = ('table2', 'order', 'disturbance', 'identification', 'antagonistic', 'baseline',
               'robustness', 'levers', 'tail', 'frequency')
R_VALUES = (1e-2, 1e-4, 0.0)
HORIZONS = (30, 15, 3)
PROFILE_NAMES = tuple(PROFILES)
CHECK_DURATION = 20.0
"""The check runs: rig A, N = 5, Hp = 3, this long (test_results.py reruns them)."""


class _Shape(TypedDict):
    """How a run shapes the reference profile: ``Spec.scale`` and ``Spec.offset``."""

    scale: float
    offset: float


class _Duration(TypedDict):
    """``Spec.duration``, as the keyword argument every run of ``specs`` is given."""

    duration: float | None


RIG_B_SHAPE: _Shape = {'scale': 0.5, 'offset': -0.95e-3}
"""Rig B's protocol: the variable steps scaled and shifted so that both wires work (paper 4.8)."""


@dataclass(frozen=True)
class Rigs:
    """The rigs the experiments run: rig A (a single wire) and rig B (an antagonistic pair)."""

    a: str = 'single_wire'
    b: str = 'antagonistic'


def grid(rigs: Rigs) -> list[dict[str, Any]]:
    """
    Return the robustness grid's configurations, as Spec keyword arguments.

    Rig A x N in {2, 5} x Hp in {3, 15, 30} (DF-RLS), rig A x N in {2, 5} x Hp = 3 with
    exponential forgetting (0.99), rig B x N in {2, 5} x Hp = 3. The controller settings are
    under ``settings`` (``LoopSettings`` names).
    """
    configs: list[dict[str, Any]] = []
    for n in (2, 5):
        for hp in (3, 15, 30):
            configs.append({'label': f'A N={n} Hp={hp}', 'rig': rigs.a,
                            'settings': {'laguerre_order': n, 'prediction_horizon': hp}})
    for n in (2, 5):
        configs.append({'label': f'A N={n} Hp=3 exp', 'rig': rigs.a,
                        'settings': {'laguerre_order': n, 'algorithm': 'exponential',
                                     'forgetting_factor': 0.99}})
    for n in (2, 5):
        configs.append({'label': f'B N={n} Hp=3', 'rig': rigs.b,
                        'settings': {'laguerre_order': n}, **RIG_B_SHAPE})
    return configs


LEVERS: dict[str, dict[str, Any]] = {
    'robust (all measures)': {},
    'without the projection': {'projection': 'none'},
    'without the static-gain floor': {'static_gain_floor': None},
    'without leakage': {'leakage': 0.0},
    'without output averaging': {'average_output': False},
    'model period 1 ms (the sample period)': {'model_period': None},
    'the law at every sample (the model at 10 ms)': {'hold_command': False},
    'model period 20 ms': {'model_period': 0.02},
    'pole a = 0.9 (not from the time constant)': {'laguerre_pole': 0.9,
                                                  'laguerre_time_constant': None},
    "c0 = 1e-3 (the paper's, not the static-gain prior)": {'static_gain': None},
    "the study's tau 4 s and 4.4 mm/V on both rigs (not tune's)": {
        'laguerre_time_constant': 4.0, 'static_gain': 4.4e-3},
}
"""The robust profile with one measure taken away or changed at a time (``levers``)."""


CHIRP = 'chirp'
"""The chirp of the frequency experiment (sim/references/chirp.yaml)."""


def chirp_duration() -> float:
    """Return the chirp run's length, s: its sweep, then CHIRP_TAIL cycles at its end frequency."""
    chirp = load_reference(CHIRP)
    return chirp.duration + ex.CHIRP_TAIL / chirp.end_frequency


def frequency_plan(duration: float | None = None) -> tuple[list[float | None], list[str]]:
    """
    Return the frequency experiment's runs for ``--duration`` and what it leaves out.

    The runs: None for the chirp, then the sine frequencies (longest first, so that the longest
    runs start first). A shortened run keeps a sine whose transient and SINE_PERIODS periods
    fit (``runs.settle_time``), and the chirp only if its whole run does (``chirp_duration``):
    the rest is left out, each with why.
    """
    kept: list[float | None] = []
    left_out = []
    if duration is None or duration >= chirp_duration():
        kept.append(None)
    else:
        left_out.append(f'the chirp (it lasts {chirp_duration():g} s)')
    for frequency in ex.FREQUENCIES:
        needed = ex.settle_time(frequency) + ex.SINE_PERIODS / frequency
        if duration is None or duration >= needed:
            kept.append(frequency)
        else:
            left_out.append(f'the sine at {frequency:g} Hz (it needs {needed:g} s)')
    return kept, left_out


def _frequency(duration: float | None, profiles: Sequence[str], rigs: Rigs) -> list[ex.Spec]:
    """Return the frequency experiment's runs: rig A, and rig B through its shape."""
    runs = []
    kept, _ = frequency_plan(duration)
    for prof in profiles:
        for tag, rig, shape in (('A', rigs.a, _Shape(scale=1.0, offset=0.0)),
                                ('B', rigs.b, RIG_B_SHAPE)):
            for frequency in kept:
                if frequency is None:
                    runs.append(ex.Spec('frequency', f'{tag} chirp', rig=rig, reference=CHIRP,
                                        duration=chirp_duration(), profile=prof, **shape))
                    continue
                length = ex.sine_duration(frequency)
                runs.append(ex.Spec('frequency', f'{tag} sine {frequency:g} Hz', rig=rig,
                                    reference='sine', frequency=frequency,
                                    duration=min(length, duration or length), profile=prof,
                                    **shape))
    return runs


def specs(name: str, duration: float | None = None, pi: tuple[float, float] | None = None,
          profiles: Sequence[str] = PROFILE_NAMES, seeds: Sequence[int] = (0, 1, 2),
          rigs: Rigs = Rigs()) -> list[ex.Spec]:
    """Return the runs of one experiment."""
    d: _Duration = {'duration': duration}
    runs: list[ex.Spec] = []
    if name == 'table2':
        for prof in profiles:
            for unit in ('m', 'mm'):
                for hp in HORIZONS:
                    for r in R_VALUES:
                        if unit == 'mm' and r == 0.0:
                            continue  # r = 0 does not depend on the unit
                        keep = r == 0.0 and hp in (3, 30)
                        runs.append(ex.Spec('table2', f'Hp={hp} r={r:g} [{unit}]', rig=rigs.a,
                                            settings={'prediction_horizon': hp,
                                                      'control_weight': r},
                                            output_unit=unit, keep_signals=keep, profile=prof,
                                            **d))
        return runs
    if name == 'order':
        return [ex.Spec('order', f'N={n}', rig=rigs.a, settings={'laguerre_order': n},
                        keep_signals=True, profile=prof, **d)
                for prof in profiles for n in (2, 5)]
    if name == 'disturbance':
        return [ex.Spec('disturbance', label, rig=rigs.a, settings={'control_weight': r},
                        output_unit=unit, disturbances='air_blow', keep_signals=True,
                        profile=prof, **d)
                for prof in profiles
                for label, r, unit in (('r=0', 0.0, 'm'), ('r=1e-4 [mm]', 1e-4, 'mm'),
                                       ('r=1e-4 [m]', 1e-4, 'm'))]
    if name == 'identification':
        return [spec for prof in profiles for spec in (
            ex.Spec('identification', 'DF-RLS 0.5', rig=rigs.a,
                    settings={'laguerre_order': 2}, keep_signals=True, profile=prof, **d),
            ex.Spec('identification', 'exponential 0.99', rig=rigs.a,
                    settings={'laguerre_order': 2, 'algorithm': 'exponential',
                              'forgetting_factor': 0.99},
                    keep_signals=True, profile=prof, **d))]
    if name == 'antagonistic':
        return [ex.Spec('antagonistic', 'rig B N=2 Hp=3 r=0', rig=rigs.b,
                        settings={'laguerre_order': 2}, keep_signals=True, profile=prof,
                        **RIG_B_SHAPE, **d)
                for prof in profiles]
    if name == 'baseline':
        return [ex.Spec('baseline', 'PI (SIMC, back-calculation)', rig=rigs.a, controller='pi',
                        pi=pi, keep_signals=True, **d)] + [
            ex.Spec('baseline', 'adaptive (Table 1, Hp=3)', rig=rigs.a, keep_signals=True,
                    profile=prof, **d) for prof in profiles]
    if name == 'robustness':
        return [ex.Spec('robustness', config['label'], profile=prof, seed=seed,
                        settings=dict(config['settings']), **d,
                        **{k: v for k, v in config.items() if k not in ('label', 'settings')})
                for prof in profiles for seed in seeds for config in grid(rigs)]
    if name == 'levers':
        return [ex.Spec('levers', config['label'], profile='robust',
                        settings={**config['settings'], **change}, variant=variant, **d,
                        **{k: v for k, v in config.items() if k not in ('label', 'settings')})
                for variant, change in LEVERS.items() for config in grid(rigs)]
    if name == 'tail':  # is the error left at long horizons an offset or a slow tail?
        return [ex.Spec('tail', f'Hp={hp}, {seconds:g} s steps', rig=rigs.a,
                        settings={'prediction_horizon': hp}, step_duration=seconds,
                        profile='robust')
                for hp in (3, 30) for seconds in (30.0, 90.0)]
    if name == 'frequency':
        return _frequency(duration, profiles, rigs)
    if name == 'check':
        return [ex.Spec('check', f'A N=5 Hp=3, {CHECK_DURATION:g} s', rig=rigs.a, profile=prof,
                        duration=CHECK_DURATION) for prof in profiles]
    raise ValueError(f'unknown experiment {name!r}; choose from '
                     f'{", ".join((*EXPERIMENTS, "check"))}')


def _run(item: tuple[int, ex.Spec]) -> tuple[int, ex.Result]:
    index, spec = item
    return index, ex.run(spec)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = cli.Parser(prog='sweep', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('experiments', nargs='*', metavar='EXPERIMENT',
                        help=f'some of: {" ".join(EXPERIMENTS)} check (default: all)')
    parser.add_argument('--json', type=Path, metavar='FILE', help='write one entry per run')
    parser.add_argument('--report', type=Path, default=Path('docs') / 'results.md',
                        help='markdown report; figures go beside it (default: %(default)s)')
    parser.add_argument('--duration', type=cli.positive, default=None, metavar='S',
                        help='shorten every run to S simulated seconds (default: the protocol)')
    parser.add_argument('--profiles', nargs='+', choices=PROFILE_NAMES,
                        default=list(PROFILE_NAMES), help='controller profiles (default: both)')
    parser.add_argument('--seeds', type=int, default=3, metavar='K',
                        help='sensor seeds 0..K-1 of the robustness grid (default: %(default)s)')
    parser.add_argument('--rig', action='append', default=[], metavar='NAME_OR_FILE',
                        help='a rig (sim/rigs name or file) in place of the shipped one of its '
                             'kind; give it twice for both kinds')
    parser.add_argument('--processes', type=int, default=2, help='worker processes')
    return parser.parse_args(argv)


def _rigs(names: Sequence[str]) -> Rigs:
    """Return the rigs to run: the shipped ones, with those given in place of their kind."""
    rigs = Rigs()
    for name in names:
        rig = cli.load_rig(name)
        rigs = replace(rigs, **{'b' if rig.kind == 'antagonistic' else 'a': str(rig.path)})
    return rigs


def main(argv: Sequence[str] | None = None) -> int:
    """Run the experiments and write the report; 2 (one line on stderr) for bad input."""
    try:
        args = parse_args(argv)
    except cli.UsageError as error:
        return cli.fail('sweep', error)
    chosen = args.experiments or [*EXPERIMENTS, 'check']
    for name in chosen:
        if name not in (*EXPERIMENTS, 'check'):
            return cli.fail('sweep', f'unknown experiment {name!r}; choose from '
                                     f'{" ".join((*EXPERIMENTS, "check"))}')
    if args.seeds < 1 or args.processes < 1:
        return cli.fail('sweep', '--seeds and --processes must be >= 1')
    try:
        rigs = _rigs(args.rig)
        if 'robust' in args.profiles:  # tune here: a rig that cannot be tuned stops it now
            for rig in (rigs.a, rigs.b):
                loaded = cli.load_rig(rig)
                settings = profile('robust', **ex.tuned_settings(loaded))
                make_identifier(settings, ex.DT)
    except (ScenarioError, ValueError, ArithmeticError) as error:
        return cli.fail('sweep', error)
    try:
        for path in (args.report, args.json):  # before the runs, not after them
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
                if path.is_dir():
                    raise IsADirectoryError(21, 'is a directory', str(path))
    except OSError as error:
        return cli.fail('sweep', f'cannot write there: {cli.os_error(error)}')
    pi = None
    tuning = None
    if 'baseline' in chosen:
        kp, ti, model = ex.pi_tuning(rigs.a)
        pi, tuning = (kp, ti), model
    seeds = range(args.seeds)
    if 'frequency' in chosen:
        _, left_out = frequency_plan(args.duration)
        if left_out:
            print(f'sweep: frequency: --duration {args.duration:g} s leaves out '
                  f'{", ".join(left_out)}', flush=True)
    runs = [s for name in chosen
            for s in specs(name, args.duration, pi, args.profiles, seeds, rigs)]
    print(f'sweep: {len(runs)} runs of {", ".join(chosen)} ({", ".join(args.profiles)}) on '
          f'{args.processes} processes', flush=True)
    start = time.perf_counter()
    results: list[ex.Result | None] = [None] * len(runs)
    # forkserver, not fork: a process with threads (DDS's, where rclpy ran) forked mid-lock
    # leaves a child that waits for ever; the forkserver forks from a process of one thread
    with multiprocessing.get_context('forkserver').Pool(args.processes) as pool:
        for done, (index, result) in enumerate(pool.imap_unordered(_run, enumerate(runs))):
            results[index] = result
            m = result.means
            spec = result.spec
            name = ' '.join(x for x in (spec.experiment, spec.variant, spec.label,
                                        spec.profile if spec.controller != 'pi' else '',
                                        f'seed {spec.seed}' if spec.seed else '') if x)
            if result.response:  # a sine or a chirp
                q = result.response
                band = analysis.bandwidth(q)
                figures = (f'ratio {q[0].amplitude_ratio:.3f} lag {q[0].phase_lag_deg:.1f} deg'
                           if len(q) == 1 else f'{len(q)} cycles, -3 dB ' + (
                               f'at {band:.3f} Hz' if band is not None else
                               f'above {max(x.frequency_hz for x in q):.3f} Hz'))
                figures += ' (not following: unstable)' if result.unstable else ''
            else:
                figures = (f'MO {fmt(m.MO)} MST {fmt(m.MST)} MSSE {fmt(m.MSSE)} MOS {fmt(m.MOS)}'
                           f'{" unstable" if result.unstable else ""}')
            print(f'[{done + 1}/{len(runs)}] {name}: {figures} ({result.wall_seconds:.1f} s)',
                  flush=True)
    elapsed = time.perf_counter() - start
    print(f'sweep: {len(runs)} runs in {elapsed:.1f} s of wall time', flush=True)
    done_results = [r for r in results if r is not None]
    from ..experiments.report import write_report
    try:
        if args.json:
            entries = analysis.json_safe([r.entry() for r in done_results])
            args.json.write_text(json.dumps(entries, indent=2, allow_nan=False) + '\n')
            print(f'wrote {args.json}')
        written = write_report(args.report, done_results, elapsed, tuning, pi, args.duration,
                               args.processes)
    except OSError as error:
        return cli.fail('sweep', f'cannot write there: {cli.os_error(error)}')
    for path in written:
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
