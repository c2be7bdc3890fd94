"""
The sweep's report: markdown tables and PNG figures, beside the paper's numbers.

The tables and figures are generated from the runs; the account of where the simulation agrees
with the paper and where not (``account.md`` beside the report, written by hand from these
results) is included as it is, so that a new sweep never overwrites it.
"""

from __future__ import annotations

from datetime import date
import math
from pathlib import Path

import numpy as np

from . import experiments as ex


def fmt(value: float | None, digits: int = 1) -> str:
    """Format a criterion for a table (a dash for NaN or None)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '–'
    return f'{value:.{digits}f}'


def _criteria(result: ex.Result) -> str:
    m = result.means
    unsettled = f' ({m.unsettled} not settled)' if m.unsettled else ''
    return (f'{fmt(m.MO)} | {fmt(m.MST)}{unsettled} | {fmt(m.MSSE)} | {fmt(m.MOS)}'
            f' | {"yes" if result.unstable else "no"}')


def _table2(results: list[ex.Result]) -> list[str]:
    by = {(r.spec.horizon, r.spec.control_weight, r.spec.output_unit): r for r in results
          if r.spec.experiment == 'table2'}
    if not by:
        return []
    lines = ['## Table 2: prediction horizon and control weight (rig A, N = 5)', '',
             'Each cell: simulation with the output in m (SI, as the package runs) / '
             'simulation with r read for an output in mm (r x 1e-6) / the paper. "n.a." is '
             'unstable; "–" is not computable (no step settled). r = 0 does not depend on '
             'the unit.', '',
             '| Hp | criterion | r = 1e-2 | r = 1e-4 | r = 0 |', '|---|---|---|---|---|']
    names = ('MO %', 'MST s', 'MSSE %', 'MOS %')
    for hp in (30, 15, 3):
        for c, name in enumerate(names):
            cells = []
            for r in (1e-2, 1e-4, 0.0):
                parts = []
                for unit in ('m', 'mm'):
                    run = by.get((hp, r, unit)) or (by.get((hp, r, 'm')) if r == 0.0 else None)
                    if run is None:
                        continue
                    value = (run.means.MO, run.means.MST, run.means.MSSE, run.means.MOS)[c]
                    parts.append('n.a.' if run.unstable and c == 0 else fmt(value))
                    if r == 0.0:
                        break
                paper = ex.PAPER_TABLE2[(hp, r)]
                parts.append('n.a.' if paper is None else fmt(paper[c]))
                cells.append(' / '.join(parts))
            lines.append(f'| {hp} | {name} | ' + ' | '.join(cells) + ' |')
    lines += ['', 'Unstable runs of the simulation (n.a.): ' + (', '.join(
        r.spec.label for r in by.values() if r.unstable) or 'none') + '.', '',
        'Per run: share of samples saturated / with the sign condition (45) violated:', '']
    for key in sorted(by, key=lambda k: (-k[0], -k[1], k[2])):
        r = by[key]
        lines.append(f'- {r.spec.label}: {100 * r.saturated_share:.0f} % / '
                     f'{100 * r.sign_violated_share:.0f} %, '
                     f'{r.means.unsettled} of {len(r.steps)} steps not settled')
    return lines + ['']


def _simple(results: list[ex.Result], experiment: str, title: str,
            extra: list[str] | None = None) -> list[str]:
    chosen = [r for r in results if r.spec.experiment == experiment]
    if not chosen:
        return []
    lines = [f'## {title}', '', '| run | MO % | MST s | MSSE % | MOS % | unstable | '
             'saturated % | sign (45) violated % | identification error variance m² | '
             'peak abs(c) | bursts s | P overflows |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in chosen:
        lines.append(f'| {r.spec.label} | {_criteria(r)} | {100 * r.saturated_share:.0f} | '
                     f'{100 * r.sign_violated_share:.0f} | '
                     f'{r.identification_error_variance:.2e} | {fmt(r.peak_weight, 4)} | '
                     f'{fmt(r.burst_seconds, 2)} | {r.identifier_resets} |')
    return lines + [''] + (extra or [])


def _figures(results: list[ex.Result], folder: Path) -> dict[str, Path]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    folder.mkdir(parents=True, exist_ok=True)
    groups = {
        'fig8_horizon.png': ('table2', 'Hp = 3 against Hp = 30, r = 0 (cf. Fig. 8)'),
        'fig5_7_order.png': ('order', 'N = 2 against N = 5, Hp = 3 (cf. Figs. 5-7)'),
        'fig9_10_disturbance.png': ('disturbance', 'air blown at 130-150 s (cf. Figs. 9-10)'),
        'fig11_identification.png': ('identification', 'DF-RLS against exponential 0.99 '
                                                       '(cf. Fig. 11)'),
        'fig14_antagonistic.png': ('antagonistic', 'rig B, N = 2, Hp = 3 (cf. Fig. 14)'),
        'baseline.png': ('baseline', 'PI with anti-windup against the adaptive controller'),
    }
    written = {}
    for name, (experiment, title) in groups.items():
        runs = [r for r in results if r.spec.experiment == experiment and r.signals]
        if not runs:
            continue
        rows = 3 if any('weights' in r.signals for r in runs) else 2
        figure, axes = plt.subplots(rows, 1, figsize=(10, 2.6 * rows + 0.6), sharex=True)
        for r in runs:
            s = r.signals
            axes[0].plot(s['time'], s['output'] * 1e3, lw=0.7, label=r.spec.label)
            axes[1].plot(s['time'], s['command'], lw=0.3, label=r.spec.label)
            if rows == 3 and 'weights' in s:
                axes[2].plot(s['time'], s['weights'], lw=0.6)
        axes[0].plot(runs[0].signals['time'], runs[0].signals['reference'] * 1e3, 'k--', lw=0.8,
                     label='reference')
        axes[0].set(ylabel='displacement (mm)', title=title)
        axes[0].legend(fontsize=8, loc='upper right')
        axes[1].set(ylabel='command (V)')
        if rows == 3:
            axes[2].set(ylabel='weights')
        axes[-1].set(xlabel='time (s)')
        for axis in axes:
            axis.grid(alpha=0.3)
        figure.tight_layout()
        path = folder / name
        figure.savefig(path, dpi=100)
        plt.close(figure)
        written[name] = path
    return written


def write_report(path: Path, results: list[ex.Result], elapsed: float,
                 tuning: dict[str, float] | None, pi: tuple[float, float] | None,
                 duration: float | None) -> list[Path]:
    """Write the markdown report and its figures; return the files written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    figures = _figures(results, path.parent / 'figures')
    runs_time = sum(r.wall_seconds for r in results)
    protocol = (f'{duration:g} s of the variable step protocol (shortened)' if duration else
                'the variable step protocol (sim/references/variable_steps.yaml, 8 steps of '
                '30 s, 240 s)')
    lines = ["# Results: the paper's experiments on the simulated rigs", '',
             f'Written by `sweep` on {date.today():%Y-%m-%d}: {len(results)} runs of '
             f'{protocol}, at 1 kHz, offline with the same core code as the nodes, in '
             f'{elapsed:.1f} s of wall time on {2} processes ({runs_time:.1f} s of runs). '
             'Criteria: README, "Criteria". Sensor noise seed 0.', '']
    lines += _table2(results)
    order = [r for r in results if r.spec.experiment == 'order']
    extra = []
    if len(order) == 2 and all(r.signals for r in order):
        a, b = order
        difference = float(np.sqrt(np.mean((a.signals['output'] - b.signals['output']) ** 2)))
        extra = [f'RMS difference between the two outputs: {difference * 1e3:.3f} mm. '
                 f'Final weights: {a.spec.label} {np.round(a.final_weights, 6).tolist()}, '
                 f'{b.spec.label} {np.round(b.final_weights, 6).tolist()}.', '']
    lines += _simple(results, 'order', 'Order of the Laguerre model (Figs. 5-7)', extra)
    lines += _simple(results, 'disturbance', 'Disturbance rejection (Figs. 9-10)')
    lines += _simple(results, 'identification', 'Identification algorithm (Fig. 11)', [
        'Bursts: seconds in which the largest weight exceeds 10 times its median over the '
        'run; peak abs(c): the largest weight reached.', ''])
    lines += _simple(results, 'antagonistic', 'Antagonistic rig (Fig. 14)')
    extra = []
    if tuning and pi:
        extra = ['PI tuning (SIMC, tau_c = theta) from an open-loop step 2.2 -> 2.4 V on the '
                 'simulated rig A (heating branch): ' + ', '.join(
                     f'{k} {v:.4g}' for k, v in tuning.items())
                 + f'; kp = {pi[0]:.4g} V/m, ti = {pi[1]:.4g} s, back-calculation tt = ti.', '']
    lines += _simple(results, 'baseline', 'Baseline: PI with back-calculation anti-windup',
                     extra)
    if figures:
        lines += ['## Figures', '']
        lines += [f'![{name}](figures/{name})' for name in figures] + ['']
    account = path.parent / 'account.md'
    if account.exists():
        lines += [account.read_text().strip(), '']
    path.write_text('\n'.join(lines))
    return [path, *figures.values()]
