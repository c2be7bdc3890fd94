"""
``sweep``: the paper's experiments on the simulated rigs, offline, on both cores.

Experiments (arguments; none means all): ``table2`` (Hp x r on rig A, beside the paper's
Table 2), ``order`` (N = 2 against N = 5), ``disturbance`` (air blown at the wire),
``identification`` (exponential forgetting 0.99 against DF-RLS), ``antagonistic`` (rig B),
``baseline`` (PI with back-calculation anti-windup). Writes a markdown report with PNG
figures (``--report``, default docs/results.md) and, with ``--json FILE``, one entry per run.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import json
import multiprocessing
from pathlib import Path
import sys
import time

from . import analysis, experiments as ex
from .report import fmt

EXPERIMENTS = ('table2', 'order', 'disturbance', 'identification', 'antagonistic', 'baseline')
R_VALUES = (1e-2, 1e-4, 0.0)
HORIZONS = (30, 15, 3)


def specs(name: str, duration: float | None = None, pi: tuple[float, float] | None = None
          ) -> list[ex.Spec]:
    """Return the runs of one experiment."""
    d = {'duration': duration}
    if name == 'table2':
        runs = []
        for unit in ('m', 'mm'):
            for hp in HORIZONS:
                for r in R_VALUES:
                    if unit == 'mm' and r == 0.0:
                        continue  # r = 0 does not depend on the unit
                    keep = r == 0.0 and hp in (3, 30)
                    runs.append(ex.Spec('table2', f'Hp={hp} r={r:g} [{unit}]', horizon=hp,
                                        control_weight=r, output_unit=unit, keep_signals=keep,
                                        **d))
        return runs
    if name == 'order':
        return [ex.Spec('order', f'N={n}', order=n, keep_signals=True, **d) for n in (2, 5)]
    if name == 'disturbance':
        return [ex.Spec('disturbance', label, control_weight=r, output_unit=unit,
                        disturbances='air_blow', keep_signals=True, **d)
                for label, r, unit in (('r=0', 0.0, 'm'), ('r=1e-4 [mm]', 1e-4, 'mm'),
                                       ('r=1e-4 [m]', 1e-4, 'm'))]
    if name == 'identification':
        return [ex.Spec('identification', 'DF-RLS 0.5', order=2, keep_signals=True, **d),
                ex.Spec('identification', 'exponential 0.99', order=2,
                        algorithm='exponential', forgetting=0.99, keep_signals=True, **d)]
    if name == 'antagonistic':
        return [ex.Spec('antagonistic', 'rig B N=2 Hp=3 r=0', rig='antagonistic', order=2,
                        scale=0.5, offset=-0.95e-3, keep_signals=True, **d)]
    if name == 'baseline':
        return [ex.Spec('baseline', 'PI (SIMC, back-calculation)', controller='pi', pi=pi,
                        keep_signals=True, **d),
                ex.Spec('baseline', 'adaptive (Table 1, Hp=3)', keep_signals=True, **d)]
    raise ValueError(f'unknown experiment {name!r}; choose from {", ".join(EXPERIMENTS)}')


def _run(item: tuple[int, ex.Spec]) -> tuple[int, ex.Result]:
    index, spec = item
    return index, ex.run(spec)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(prog='sweep', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('experiments', nargs='*', metavar='EXPERIMENT',
                        help=f'some of: {" ".join(EXPERIMENTS)} (default: all)')
    parser.add_argument('--json', type=Path, metavar='FILE', help='write one entry per run')
    parser.add_argument('--report', type=Path, default=Path('docs') / 'results.md',
                        help='markdown report; figures go beside it (default: %(default)s)')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='shorten every run to S simulated seconds (default: the protocol)')
    parser.add_argument('--processes', type=int, default=2, help='worker processes')
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the experiments and write the report."""
    args = parse_args(argv)
    chosen = args.experiments or list(EXPERIMENTS)
    for name in chosen:
        if name not in EXPERIMENTS:
            print(f'sweep: unknown experiment {name!r}; choose from {" ".join(EXPERIMENTS)}',
                  file=sys.stderr)
            return 2
    pi = None
    tuning = None
    if 'baseline' in chosen:
        kp, ti, model = ex.pi_tuning()
        pi, tuning = (kp, ti), model
    runs = [s for name in chosen for s in specs(name, args.duration, pi)]
    print(f'sweep: {len(runs)} runs of {", ".join(chosen)} on {args.processes} processes',
          flush=True)
    start = time.perf_counter()
    results: list[ex.Result | None] = [None] * len(runs)
    with multiprocessing.Pool(args.processes) as pool:
        for done, (index, result) in enumerate(pool.imap_unordered(_run, enumerate(runs))):
            results[index] = result
            m = result.means
            print(f'[{done + 1}/{len(runs)}] {result.spec.experiment} {result.spec.label}: '
                  f'MO {fmt(m.MO)} MST {fmt(m.MST)} MSSE {fmt(m.MSSE)} MOS {fmt(m.MOS)}'
                  f'{" unstable" if result.unstable else ""} ({result.wall_seconds:.1f} s)',
                  flush=True)
    elapsed = time.perf_counter() - start
    print(f'sweep: {len(runs)} runs in {elapsed:.1f} s of wall time', flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        entries = analysis.json_safe([r.entry() for r in results])
        args.json.write_text(json.dumps(entries, indent=2, allow_nan=False))
        print(f'wrote {args.json}')
    from .report import write_report
    written = write_report(args.report, results, elapsed, tuning, pi, args.duration)
    for path in written:
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
