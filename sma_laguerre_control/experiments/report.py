"""
The sweep's report: markdown tables and PNG figures, beside the paper's numbers.

The tables and figures are generated from the runs; the account of where the simulation agrees
with the paper and where not (``account.md`` beside the report, written by hand from these
results) is included as it is, so that a new sweep never overwrites it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from datetime import date
import math
from pathlib import Path

import numpy as np

from . import runs as ex
from .. import analysis
from ..core.loop import profile, sign_shares

TARGETS = (
    ('no unstable run in the robustness grid', 'unstable runs', lambda v: v == 0),
    ('rig A, N = 5, Hp = 3: MO <= 0.5 %', 'A53 MO', lambda v: v <= 0.5),
    ('rig A, N = 5, Hp = 3: MST <= 4 s', 'A53 MST', lambda v: v <= 4.0),
    ('rig A, N = 5, Hp = 3: MSSE <= 0.1 %', 'A53 MSSE', lambda v: v <= 0.1),
    ('rig A, N = 5, Hp = 3: MOS <= 0.3 %', 'A53 MOS', lambda v: v <= 0.3),
    ('rig A, N = 5, Hp = 3: saturated in under 25 % of the samples', 'A53 saturated %',
     lambda v: v < 25.0),
    ('every rig A configuration: MSSE <= 1 %', 'A MSSE', lambda v: v <= 1.0),
    ('every rig A configuration: MST <= 8 s, every step settled', 'A MST', lambda v: v <= 8.0),
    ('rig B: MSSE <= 0.5 %', 'B MSSE', lambda v: v <= 0.5),
)
"""The robust profile's targets over the grid: (text, key of ``worst``, test)."""


def fmt(value: float | None, digits: int = 1) -> str:
    """Format a criterion for a table (a dash for NaN or None)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '–'
    return f'{value:.{digits}f}'


def _criteria(result: ex.Result) -> str:
    m = result.means
    unsettled = f' ({m.unsettled} not settled)' if m.unsettled else ''
    return (f'{fmt(m.MO)} | {fmt(m.MST)}{unsettled} | {fmt(m.MSSE, 2)} | {fmt(m.MOS)}'
            f' | {"yes" if result.unstable else "no"}')


def _chatter(result: ex.Result) -> str:
    c = result.chatter
    if c is None:
        return '– | –'
    return f'{c.switches_per_second:.1f} | {fmt(c.command_std, 2)}'


def _of(results: Sequence[ex.Result], experiment: str) -> list[ex.Result]:
    return [r for r in results if r.spec.experiment == experiment]


def _profiles(results: Sequence[ex.Result]) -> list[str]:
    seen: list[str] = []
    for r in results:
        if r.spec.controller != 'pi' and r.spec.profile not in seen:
            seen.append(r.spec.profile)
    return seen


def _table2(results: list[ex.Result]) -> list[str]:
    runs = _of(results, 'table2')
    if not runs:
        return []
    spread = _seed_spread(_of(results, 'robustness'))
    lines = ['## Table 2: prediction horizon and control weight (rig A, N = 5)', '',
             'Each cell: simulation with the output in m (SI, as the package runs) / '
             'simulation with r read for an output in mm (r x 1e-6) / the paper. "n.a." is '
             'unstable; "–" is not computable (no step settled). r = 0 does not depend on '
             'the unit; below each r = 0 cell of MO and MSSE, the range over the robustness '
             "grid's sensor seeds (seed 0 is the table's).", '']
    names = ('MO %', 'MST s', 'MSSE %', 'MOS %')
    for prof in _profiles(runs):
        by = {(e['prediction_horizon'], e['control_weight'], e['output_unit']): r
              for r in runs if r.spec.profile == prof for e in (r.entry(),)}
        lines += [f'### Profile `{prof}`', '', '| Hp | criterion | r = 1e-2 | r = 1e-4 | r = 0 |',
                  '|---|---|---|---|---|']
        for hp in (30, 15, 3):
            for c, name in enumerate(names):
                cells = []
                for r in (1e-2, 1e-4, 0.0):
                    parts = []
                    for unit in ('m', 'mm'):
                        run = by.get((hp, r, unit)) or (by.get((hp, r, 'm')) if r == 0.0
                                                        else None)
                        if run is None:
                            continue
                        value = (run.means.MO, run.means.MST, run.means.MSSE, run.means.MOS)[c]
                        parts.append('n.a.' if run.unstable and c == 0 else fmt(value))
                        if r == 0.0:
                            break
                    paper = ex.PAPER_TABLE2[(hp, r)]
                    parts.append('n.a.' if paper is None else fmt(paper[c]))
                    cell = ' / '.join(parts)
                    key = (prof, f'A N=5 Hp={hp}')
                    if r == 0.0 and c in (0, 2) and key in spread:
                        low, high = spread[key][('MO', 'MSSE')[c // 2]]
                        cell += f' (seeds: {fmt(low)}–{fmt(high)})'
                    cells.append(cell)
                lines.append(f'| {hp} | {name} | ' + ' | '.join(cells) + ' |')
        lines += ['', 'Unstable runs (n.a.): ' + (', '.join(
            r.spec.label for r in by.values() if r.unstable) or 'none') + '.', '',
            'Per run: share of samples saturated / with the sign condition (45) violated:', '']
        for run_key in sorted(by, key=lambda k: (-k[0], -k[1], k[2])):
            result = by[run_key]
            lines.append(f'- {result.spec.label}: {100 * result.saturated_share:.0f} % / '
                         f'{100 * result.sign_violated_share:.0f} %, '
                         f'{result.means.unsettled} of {len(result.steps)} steps not settled')
        lines.append('')
    return lines


def _seed_spread(runs: list[ex.Result]) -> dict[tuple[str, str], dict[str, tuple[float, float]]]:
    """Return {(profile, label): {criterion: (min, max) over the seeds}}."""
    groups: dict[tuple[str, str], list[ex.Result]] = {}
    for r in runs:
        groups.setdefault((r.spec.profile, r.spec.label), []).append(r)
    spread = {}
    for key, members in groups.items():
        values = {name: [getattr(m.means, name) for m in members]
                  for name in ('MO', 'MST', 'MSSE', 'MOS')}
        spread[key] = {name: (float(np.nanmin(v)) if np.isfinite(v).any() else math.nan,
                              float(np.nanmax(v)) if np.isfinite(v).any() else math.nan)
                       for name, v in values.items()}
    return spread


def worst(runs: list[ex.Result]) -> dict[str, float]:
    """Return the worst value over the runs of each quantity the targets name."""
    a53 = [r for r in runs if r.spec.label == 'A N=5 Hp=3']
    rig_a = [r for r in runs if r.spec.label.startswith('A ')]
    rig_b = [r for r in runs if r.spec.label.startswith('B ')]

    def most(members: list[ex.Result], value: Callable[[ex.Result], float]) -> float:
        values = [value(m) for m in members]
        return max(values) if values else math.nan

    def mst(r: ex.Result) -> float:
        return math.inf if r.means.unsettled or math.isnan(r.means.MST) else r.means.MST

    return {'unstable runs': float(sum(r.unstable for r in runs)),
            'A53 MO': most(a53, lambda r: r.means.MO), 'A53 MST': most(a53, mst),
            'A53 MSSE': most(a53, lambda r: r.means.MSSE),
            'A53 MOS': most(a53, lambda r: r.means.MOS),
            'A53 saturated %': most(a53, lambda r: 100 * r.saturated_share),
            'A MSSE': most(rig_a, lambda r: r.means.MSSE), 'A MST': most(rig_a, mst),
            'B MSSE': most(rig_b, lambda r: r.means.MSSE)}


def _robustness(results: list[ex.Result]) -> list[str]:
    runs = _of(results, 'robustness')
    if not runs:
        return []
    seeds = sorted({r.spec.seed for r in runs})
    lines = ['## Robustness: the grid under both profiles', '',
             f'The robustness grid on the full protocol for sensor seeds '
             f'{", ".join(map(str, seeds))}: rig A x N in {{2, 5}} x Hp in {{3, 15, 30}} '
             '(DF-RLS 0.5), rig A x N in {2, 5} x Hp = 3 with exponential forgetting 0.99, '
             'rig B x N in {2, 5} x Hp = 3 (its protocol scaled by 0.5 and shifted by '
             '-0.95 mm). r = 0. Hp counts model periods (1 ms in `paper`, 10 ms in `robust`).',
             '', '### Targets (worst over the grid and the seeds)', '',
             '| target | ' + ' | '.join(f'`{p}`' for p in _profiles(runs)) + ' |',
             '|---|' + '---|' * len(_profiles(runs))]
    worst_of = {p: worst([r for r in runs if r.spec.profile == p]) for p in _profiles(runs)}
    for text, key, test in TARGETS:
        cells = []
        for p in _profiles(runs):
            value = worst_of[p][key]
            shown = 'not settled' if value == math.inf else fmt(value, 2)
            cells.append(f'{shown} {"met" if test(value) else "**not met**"}')
        lines.append(f'| {text} | ' + ' | '.join(cells) + ' |')
    lines += ['', 'Chatter: switches between the two limits per second (consecutive samples at '
              'a limit that are at different limits), and the standard deviation of the '
              'command over the second half of each step (mean over the steps).', '']
    for p in _profiles(runs):
        lines += [f'### Profile `{p}`', '',
                  '| run | seed | MO % | MST s | MSSE % | MOS % | unstable | saturated % | '
                  'sign (45) violated % | switches/s | command std V | projections |',
                  '|---|---|---|---|---|---|---|---|---|---|---|---|']
        order = {label: i for i, label in enumerate(dict.fromkeys(r.spec.label for r in runs))}
        for r in sorted((r for r in runs if r.spec.profile == p),
                        key=lambda r: (order[r.spec.label], r.spec.seed)):
            lines.append(f'| {r.spec.label} | {r.spec.seed} | {_criteria(r)} | '
                         f'{100 * r.saturated_share:.0f} | {100 * r.sign_violated_share:.0f} | '
                         f'{_chatter(r)} | {r.projections} |')
        lines.append('')
    return lines


def _levers(results: list[ex.Result]) -> list[str]:
    runs = _of(results, 'levers')
    if not runs:
        return []
    lines = ['## Levers: the robust profile with one measure taken away', '',
             'The robustness grid at seed 0, each row the robust profile with one measure '
             'removed or changed. Worst over the grid; "A N=5 Hp=3" is the target '
             'configuration.', '',
             '| variant | unstable of 10 | A N=5 Hp=3: MO / MST / MSSE / MOS, saturated % | '
             'worst MSSE rig A % | worst MST rig A s | worst MSSE rig B % | saturated % '
             '(range) | switches/s (max) |', '|---|---|---|---|---|---|---|---|']
    variants: list[str] = []
    for r in runs:
        if r.spec.variant not in variants:
            variants.append(r.spec.variant)
    for variant in variants:
        members = [r for r in runs if r.spec.variant == variant]
        w = worst(members)
        a53 = next((r for r in members if r.spec.label == 'A N=5 Hp=3'), None)
        target = (f'{fmt(a53.means.MO, 2)} / {fmt(a53.means.MST, 2)} / {fmt(a53.means.MSSE, 2)}'
                  f' / {fmt(a53.means.MOS, 2)}, {100 * a53.saturated_share:.0f}' if a53 else '–')
        saturation = [100 * r.saturated_share for r in members]
        switches = max(r.chatter.switches_per_second for r in members if r.chatter)
        lines.append(f'| {variant} | {int(w["unstable runs"])} | {target} | '
                     f'{fmt(w["A MSSE"], 2)} | '
                     f'{"not settled" if w["A MST"] == math.inf else fmt(w["A MST"], 1)} | '
                     f'{fmt(w["B MSSE"], 2)} | {min(saturation):.0f}–{max(saturation):.0f} | '
                     f'{switches:.1f} |')
    return lines + ['']


def _simple(results: list[ex.Result], experiment: str, title: str,
            extra: list[str] | None = None) -> list[str]:
    chosen = _of(results, experiment)
    if not chosen:
        return []
    lines = [f'## {title}', '', '| run | profile | MO % | MST s | MSSE % | MOS % | unstable | '
             'saturated % | sign (45) violated % | switches/s | command std V | '
             'identification error variance m² | peak abs(c) | bursts s | P overflows | '
             'projections |', '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in chosen:
        prof = '–' if r.spec.controller == 'pi' else f'`{r.spec.profile}`'
        lines.append(f'| {r.spec.label} | {prof} | {_criteria(r)} | '
                     f'{100 * r.saturated_share:.0f} | {100 * r.sign_violated_share:.0f} | '
                     f'{_chatter(r)} | {r.identification_error_variance:.2e} | '
                     f'{fmt(r.peak_weight, 4)} | {fmt(r.burst_seconds, 2)} | '
                     f'{r.identifier_resets} | {r.projections} |')
    return lines + [''] + (extra or [])


FIGURES = {
    'fig8_horizon.png': ('table2', 'Hp = 3 against Hp = 30, r = 0 (cf. Fig. 8)'),
    'fig5_7_order.png': ('order', 'N = 2 against N = 5, Hp = 3 (cf. Figs. 5-7)'),
    'fig9_10_disturbance.png': ('disturbance', 'air blown at 130-150 s (cf. Figs. 9-10)'),
    'fig11_identification.png': ('identification', 'DF-RLS against exponential 0.99 '
                                                   '(cf. Fig. 11)'),
    'fig14_antagonistic.png': ('antagonistic', 'rig B, N = 2, Hp = 3 (cf. Fig. 14)'),
    'baseline.png': ('baseline', 'PI with anti-windup against the adaptive controller'),
}


def _tail_steps(runs: list[ex.Result]) -> list[str]:
    """Return the steady-state error of each step of the tail runs."""
    lines = [f'- {r.spec.label}: steady-state error per step '
             + ', '.join(f'{s.steady_state_error_pct:.3f}' for s in r.steps) + ' %'
             for r in runs]
    return lines + [''] if lines else []


FREQUENCY_FIGURE = 'frequency_response.png'
"""The Bode-style figure of the frequency experiment, one per profile."""


def _frequency_runs(results: Sequence[ex.Result], prof: str
                    ) -> dict[str, tuple[list[ex.Result], ex.Result | None]]:
    """Return {rig tag: (its sine runs by frequency, its chirp run)} of a profile."""
    runs = [r for r in _of(list(results), 'frequency') if r.spec.profile == prof]
    by: dict[str, tuple[list[ex.Result], ex.Result | None]] = {}
    for r in runs:
        tag = r.spec.label.split(' ')[0]
        sines, chirp = by.get(tag, ([], None))
        if r.spec.frequency is None:
            chirp = r
        else:
            sines = sorted([*sines, r], key=lambda x: x.spec.frequency or 0.0)
        by[tag] = (sines, chirp)
    return dict(sorted(by.items()))


def _points(runs: Sequence[ex.Result]) -> list[analysis.Response]:
    return [q for r in runs for q in r.response]


def _band(points: Sequence[analysis.Response]) -> str:
    if not points:
        return '–'
    band = analysis.bandwidth(points)
    if band is None:
        return f'above the highest tested ({max(q.frequency_hz for q in points):.3g} Hz)'
    if band == min(q.frequency_hz for q in points):
        return f'at most {band:.3g} Hz (below -3 dB already at the lowest tested)'
    return f'{band:.3g} Hz'


def _mark(q: analysis.Response) -> str:
    """Return '*' for a point at which the output does not follow the reference."""
    return '*' if q.distortion > ex.NOT_FOLLOWING else ''


def _nearest(points: Sequence[analysis.Response], f: float) -> analysis.Response:
    return min(points, key=lambda q: abs(math.log(q.frequency_hz / f)))


def _frequency(results: list[ex.Result], duration: float | None) -> list[str]:
    """Return the frequency experiment's section: a table per profile and rig."""
    if not _of(results, 'frequency'):
        return []
    chirp_shape = next((ex.reference_shape(r.spec) for r in _of(results, 'frequency')
                        if r.spec.frequency is None), None)
    chirp_text = (f'a logarithmic chirp from {chirp_shape.start_frequency:g} to '
                  f'{chirp_shape.end_frequency:g} Hz over {chirp_shape.sweep_duration:g} s, '
                  f'then {ex.CHIRP_TAIL} cycles at {chirp_shape.end_frequency:g} Hz '
                  '(sim/references/chirp.yaml)' if chirp_shape else 'a chirp (not run here)')
    lines = ['## Frequency response (sine and chirp)', '',
             'The closed loop (N = 5, Hp = 3, r = 0) following sine references of '
             f'{", ".join(f"{f:g}" for f in ex.FREQUENCIES)} Hz (sim/references/sine.yaml at '
             f'each frequency) and {chirp_text}, on rig A and on rig B (its reference scaled '
             'by 0.5 and shifted by -0.95 mm, as its protocol). Over whole periods, reference '
             'and output are each fitted by least squares to a sin + b cos + c at the '
             "reference's phase (`analysis.frequency`): amplitude ratio = output amplitude / "
             'reference amplitude; phase lag = how far the output lags, in degrees; mean '
             "shift = the output's mean minus the reference's; distortion = RMS of what the "
             'fit leaves of the output over the RMS of its fundamental; saturated = share of '
             'the samples with the command at a limit (the whole run). A sine run leaves out '
             f'its first period or {ex.SETTLE:g} s, whichever is longer (the start from rest '
             f"and the identifier's first adaptation), and fits at least {ex.SINE_PERIODS} "
             f'whole periods and {ex.SINE_FIT:g} s after it. The chirp is fitted the same way '
             f'over each of its cycles after {ex.SETTLE:g} s, each at its mean frequency '
             '(one cycle over its duration); the chirp columns are those points interpolated '
             '(in log frequency) at the sine frequencies, a dash outside them. -3 dB '
             'bandwidth: the lowest frequency where the ratio falls below 1/sqrt 2, '
             'interpolated between the points about it. The loop saturates and the wire is '
             'hysteretic: these are describing functions at this amplitude, not a transfer '
             'function.', '']
    if duration is not None:
        lines += [f'Shortened runs (--duration {duration:g} s): a sine whose transient and '
                  f'{ex.SINE_PERIODS} periods do not fit, and the chirp unless all of it fits, '
                  'were not run ("not run").', '']
    shifts: dict[str, list[tuple[str, float, float]]] = {}
    history: list[str] = []
    relay: dict[tuple[str, str], float] = {}
    not_following = False
    for prof in _profiles(_of(results, 'frequency')):
        lines += [f'### Profile `{prof}`', '']
        for tag, (sines, chirp) in _frequency_runs(results, prof).items():
            example = sines[0] if sines else chirp
            if example is None:
                continue
            shape = ex.reference_shape(example.spec)
            lines += [f'Rig {tag} ({Path(example.spec.rig).stem}), {shape.amplitude * 1e3:g} mm '
                      f'around {shape.offset * 1e3:g} mm:', '',
                      '| frequency Hz | sine: ratio | dB | phase lag deg | mean shift mm | '
                      'distortion % | saturated % | chirp: ratio | dB | phase lag deg |',
                      '|---|---|---|---|---|---|---|---|---|---|']
            by_frequency = {r.spec.frequency: r for r in sines}
            chirp_points = chirp.response if chirp else []
            for f in ex.FREQUENCIES:
                run = by_frequency.get(f)
                if run is None or not run.response:
                    sine = f'{"not run" if run is None else "too short"} | – | – | – | – | –'
                else:
                    q = run.response[0]
                    sine = (f'{q.amplitude_ratio:.3f}{_mark(q)} | {q.decibels:.1f} | '
                            f'{q.phase_lag_deg:.1f} | {q.mean_shift_m * 1e3:+.3f} | '
                            f'{100 * q.distortion:.0f} | {100 * run.saturated_share:.0f}')
                    not_following = not_following or bool(_mark(q))
                    if not _mark(q):
                        shifts.setdefault(tag, []).append(
                            (prof, f, q.mean_shift_m / shape.amplitude))
                        if run.saturated_share >= 0.9:
                            relay.setdefault((prof, tag), f)
                point = analysis.interpolate(chirp_points, f)
                if chirp is None:
                    swept = 'not run | – | –'
                elif point is None:
                    swept = '– | – | –'
                else:
                    ratio, lag = point
                    mark = _mark(_nearest(chirp_points, f))
                    not_following = not_following or bool(mark)
                    swept = f'{ratio:.3f}{mark} | {20 * math.log10(ratio):.1f} | {lag:.1f}'
                lines.append(f'| {f:g} | {sine} | {swept} |')
            span = (f' (its points from {chirp_points[0].frequency_hz:.3g} to '
                    f'{chirp_points[-1].frequency_hz:.3g} Hz, one per cycle)'
                    if chirp_points else '')
            lines += ['', f'-3 dB bandwidth: sine {_band(_points(sines))}; chirp '
                          f'{_band(chirp_points) if chirp else "not run"}{span}.', '']
            if chirp is not None:
                history += _history(tag, prof, chirp, by_frequency)
    if not_following:
        lines += [f'\\* The output does not follow the reference there (distortion over '
                  f'{100 * ex.NOT_FOLLOWING:.0f} %: the loop is pinned at a limit or cycles, '
                  'as in the robustness grid): ratio and lag mean little.', '']
    if relay:
        lines += ['The command is at a limit in 90 % of the samples or more from '
                  + ', '.join(f'{f:g} Hz up on rig {tag} (`{prof}`)'
                              for (prof, tag), f in relay.items())
                  + ' (the lowest such sine): the loop acts as a relay, the command switching '
                  'between its limits, and the ratio is what the '
                  "wire's heating and cooling rates allow over this amplitude. That bandwidth is "
                  "the actuator's at this amplitude, not the controller's; a rate-limited "
                  'actuator passes higher frequencies at smaller amplitudes.', '']
    lines += _asymmetry(shifts)
    if history:
        lines += ['At the end frequency, the chirp run (its last cycles, after the sweep) and '
                  'the sine run differ: ' + '; '.join(history) + '. The sine run starts '
                  'there from rest; the chirp arrives with the identifier adapted along the '
                  'sweep (weights apart: the norm of their difference over the larger norm). '
                  'An adaptive loop has no single frequency response: it depends on what came '
                  'before.', '']
    return lines


def _history(tag: str, prof: str, chirp: ex.Result,
             sines: dict[float | None, ex.Result]) -> list[str]:
    """Compare the chirp's cycles at its end frequency with the sine run there, if they differ."""
    end = ex.reference_shape(chirp.spec).end_frequency
    tail = [q for q in chirp.response if abs(q.frequency_hz / end - 1.0) < 1e-6]
    sine = sines.get(end)
    if not tail or sine is None or not sine.response:
        return []
    q = sine.response[0]
    ratio = float(np.mean([p.amplitude_ratio for p in tail]))
    lag = float(np.mean([p.phase_lag_deg for p in tail]))
    if _mark(q) or any(_mark(p) for p in tail) or abs(ratio / q.amplitude_ratio - 1.0) < 0.05:
        return []
    weights = np.array(chirp.final_weights), np.array(sine.final_weights)
    change = (float(np.linalg.norm(weights[0] - weights[1])
                    / max(np.linalg.norm(weights[0]), np.linalg.norm(weights[1])))
              if weights[0].shape == weights[1].shape and weights[0].any() else math.nan)
    return [f'rig {tag} `{prof}` at {end:g} Hz: ratio {ratio:.3f} and lag {lag:.1f} deg '
            f'against {q.amplitude_ratio:.3f} and {q.phase_lag_deg:.1f} deg (final weights '
            f'{fmt(100 * change, 0)} % apart)']


def _asymmetry(shifts: dict[str, list[tuple[str, float, float]]]) -> list[str]:
    """Say what the mean shift shows: a wire that heats faster than it cools, if it does."""
    def largest(tag: str) -> tuple[str, float, float] | None:
        values = shifts.get(tag, [])
        return max(values, key=lambda v: v[2]) if values else None

    a, b = largest('A'), largest('B')
    if a is None or a[2] < 0.1:  # under a tenth of the amplitude: nothing to say
        return []
    text = (f"On rig A the output's mean rises above the reference's as the frequency grows, "
            f'by up to {100 * a[2]:.0f} % of the amplitude ({a[1]:g} Hz, `{a[0]}`): the wire '
            'heats at the supply limit faster than it cools in air, so it follows the rises '
            'and falls behind on the falls, and the fundamental shrinks as the cooling '
            'limits it')
    if b is not None:
        text += (f'; on rig B, whose second wire pulls the first back, the largest shift is '
                 f'{100 * b[2]:.0f} % of its amplitude')
    return [text + '.', '']


def _bode(results: Sequence[ex.Result], prof: str, path: Path) -> bool:
    """Draw the frequency experiment's figure of a profile; return whether there was one."""
    import matplotlib.pyplot as plt  # the backend chosen by _figures
    by = _frequency_runs(results, prof)
    if not any(_points(sines) or (chirp and chirp.response) for sines, chirp in by.values()):
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    figure, (magnitude, phase) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    shown: list[analysis.Response] = []  # the points that follow: the axes are theirs
    for (tag, (sines, chirp)), colour in zip(by.items(), ('tab:blue', 'tab:orange')):
        good = [not _mark(q) for q in chirp.response] if chirp else []
        if chirp and any(good):  # a gap where the output does not follow
            f = [q.frequency_hz for q in chirp.response]
            magnitude.plot(f, [q.decibels if g else math.nan
                               for q, g in zip(chirp.response, good)], '-', color=colour,
                           lw=1.0, label=f'rig {tag}, chirp')
            phase.plot(f, [q.phase_lag_deg if g else math.nan
                           for q, g in zip(chirp.response, good)], '-', color=colour, lw=1.0)
            shown += [q for q, g in zip(chirp.response, good) if g]
        for following in (True, False):
            points = [q for q in _points(sines) if (not _mark(q)) == following]
            if not points:
                continue
            f = [q.frequency_hz for q in points]
            marker = 'o' if following else 'x'
            magnitude.plot(f, [q.decibels for q in points], marker, color=colour, ms=6,
                           mfc='none', label=f'rig {tag}, sine' + (
                               '' if following else ' (not following)'))
            phase.plot(f, [q.phase_lag_deg for q in points], marker, color=colour, ms=6,
                       mfc='none')
            shown += points if following else []
    magnitude.axhline(20 * math.log10(analysis.HALF_POWER), color='k', ls='--', lw=0.7,
                      label='-3 dB')
    if shown:  # points that do not follow (a ratio of -100 dB, any lag) would squash the rest
        low = min(q.decibels for q in shown)
        high = max(q.decibels for q in shown)
        magnitude.set_ylim(max(low, -40.0) - 2.0, max(high, 0.0) + 2.0)
        lags = [q.phase_lag_deg for q in shown]
        phase.set_ylim(min(min(lags), 0.0) - 10.0, max(lags) + 10.0)
    magnitude.set(xscale='log', ylabel='amplitude ratio (dB)',
                  title=f'Closed-loop frequency response, profile {prof}')
    magnitude.legend(fontsize=8, loc='lower left')
    phase.set(xscale='log', xlabel='frequency (Hz)', ylabel='phase lag (deg)')
    for axis in (magnitude, phase):
        axis.grid(alpha=0.3, which='both')
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return True


def _figures(results: list[ex.Result], folder: Path) -> dict[str, Path]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    written = {}
    for prof in _profiles(results):
        out = folder / prof
        for name, (experiment, title) in FIGURES.items():
            runs = [r for r in results if r.spec.experiment == experiment and r.signals
                    and (r.spec.profile == prof or r.spec.controller == 'pi')]
            if not runs:
                continue
            out.mkdir(parents=True, exist_ok=True)
            rows = 3 if any('weights' in r.signals for r in runs) else 2
            figure, axes = plt.subplots(rows, 1, figsize=(10, 2.6 * rows + 0.6), sharex=True)
            for r in runs:
                s = r.signals
                axes[0].plot(s['time'], s['output'] * 1e3, lw=0.7, label=r.spec.label)
                axes[1].plot(s['time'], s['command'], lw=0.3, label=r.spec.label)
                if rows == 3 and 'weights' in s:
                    axes[2].plot(s['time'], s['weights'], lw=0.6)
            axes[0].plot(runs[0].signals['time'], runs[0].signals['reference'] * 1e3, 'k--',
                         lw=0.8, label='reference')
            axes[0].set(ylabel='displacement (mm)', title=f'{title}, profile {prof}')
            axes[0].legend(fontsize=8, loc='upper right')
            axes[1].set(ylabel='command (V)')
            if rows == 3:
                axes[2].set(ylabel='weights')
            axes[-1].set(xlabel='time (s)')
            for axis in axes:
                axis.grid(alpha=0.3)
            figure.tight_layout()
            path = out / name
            figure.savefig(path, dpi=100)
            plt.close(figure)
            written[f'{prof}/{name}'] = path
        if _bode(results, prof, out / FREQUENCY_FIGURE):
            written[f'{prof}/{FREQUENCY_FIGURE}'] = out / FREQUENCY_FIGURE
        overview = _overview(results, prof, out / OVERVIEW_FIGURE)
        if overview is not None:
            written[f'{prof}/{OVERVIEW_FIGURE}'] = overview
    return written


OVERVIEW_FIGURE = 'overview.png'
"""The adaptive baseline run drawn as ``analyze --figure`` draws a bag: what make demo shows."""


def _overview(results: list[ex.Result], prof: str, path: Path) -> Path | None:
    """
    Draw the profile's adaptive baseline run (rig A, the variable steps) as the demo's figure.

    The demo's graph reproduces this run bit for bit, so its bag's ``analyze --figure`` and
    this figure show the same signals (this one from every 20th sample the run kept).
    """
    runs = [r for r in results if r.spec.experiment == 'baseline' and r.spec.profile == prof
            and r.spec.controller != 'pi' and 'weights' in r.signals]
    if not runs:
        return None
    run = runs[0]
    s, settings = run.signals, run.settings
    time = s['time']
    signals = analysis.BagSignals(time=time, output=s['output'], applied=s['command'],
                                  reference=s['reference'], command_time=time,
                                  command=s['command'], weights_time=time,
                                  weights=s['weights'], topics={}, missing=[])
    phi, static, floors = sign_shares(settings, ex.DT, s['weights'])
    sign = analysis.SignMargins(time, phi, static, floors)
    path.parent.mkdir(parents=True, exist_ok=True)
    return analysis.overview(signals, path, (settings.voltage_min, settings.voltage_max), sign,
                             title=f'{run.spec.label}, profile {prof} (what make demo shows)')


def _profile_table(results: list[ex.Result]) -> list[str]:
    """Describe the two profiles and the tuned settings of each rig the robust runs used."""
    rigs = sorted({r.spec.rig for r in results if r.spec.profile == 'robust'
                   and r.spec.controller != 'pi'})
    if not rigs:
        return []
    paper, robust = profile('paper'), profile('robust')
    fields = ('laguerre_pole', 'laguerre_time_constant', 'model_period', 'average_output',
              'static_gain', 'projection', 'projection_floor', 'static_gain_floor', 'leakage')
    lines = ['## Profiles', '', '| setting | `paper` | `robust` |', '|---|---|---|']
    for name in fields:
        cells = [repr(getattr(p, name)) if p.projection != 'none' or 'floor' not in name
                 else '(no projection)' for p in (paper, robust)]
        lines.append(f'| `{name}` | ' + ' | '.join(cells) + ' |')
    lines += ['', 'The robust runs take the rig-dependent settings from `tune` (an open-loop step '
              'of the rig; docs/controller.md, "Profiles"):', '']
    for rig in rigs:
        tuned = ex.tuned_settings(ex.load_rig(rig))
        values = ', '.join(f'`{k}` = {v:g}' for k, v in tuned.items())
        lines.append(f'- {Path(rig).stem}: {values}')
    return lines + ['']


def write_report(path: Path, results: list[ex.Result], elapsed: float,
                 tuning: dict[str, float] | None, pi: tuple[float, float] | None,
                 duration: float | None, processes: int = 2) -> list[Path]:
    """Write the markdown report and its figures; return the files written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    figures = _figures(results, path.parent / 'figures')
    runs_time = sum(r.wall_seconds for r in results)
    protocol = (f'{duration:g} s of the variable step protocol (shortened)' if duration else
                'the variable step protocol (sim/references/variable_steps.yaml, 8 steps of '
                '30 s, 240 s)')
    tracking = len(_of(results, 'frequency'))
    if tracking:
        protocol += (f' (of which {tracking}, for the frequency response, follow sines and a '
                     'chirp instead)')
    lines = ["# Results: the paper's experiments on the simulated rigs", '',
             f'Written by `sweep` on {date.today():%Y-%m-%d}: {len(results)} runs of '
             f'{protocol}, at 1 kHz, offline with the same core code as the nodes, in '
             f'{elapsed:.1f} s of wall time on {processes} processes ({runs_time:.1f} s of '
             'runs). Criteria: docs/analysis.md. Sensor noise seed 0 unless a table says '
             'otherwise. Two controller profiles: `paper` (the article literally) and '
             '`robust` (the default; docs/controller.md, "Profiles").', '']
    lines += _profile_table(results)
    lines += _robustness(results)
    lines += _levers(results)
    lines += _table2(results)
    extra = []
    for prof in _profiles(results):
        order = [r for r in _of(results, 'order') if r.spec.profile == prof]
        if len(order) == 2 and all(r.signals for r in order):
            a, b = order
            difference = float(np.sqrt(np.mean((a.signals['output'] - b.signals['output']) ** 2)))
            extra += [f'`{prof}`: RMS difference between the two outputs: '
                      f'{difference * 1e3:.3f} mm. Final weights: {a.spec.label} '
                      f'{np.round(a.final_weights, 6).tolist()}, {b.spec.label} '
                      f'{np.round(b.final_weights, 6).tolist()}.', '']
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
    lines += _simple(results, 'tail', 'The error at long horizons: an offset or a slow tail?', [
        'Rig A, N = 5, robust, the protocol with steps of 30 s and stretched to 90 s: if the '
        'error left at the end of the steps were an offset, longer steps would not shrink it.',
        ''] + _tail_steps(_of(results, 'tail')))
    lines += _frequency(results, duration)
    lines += _simple(results, 'check', 'Check runs (test_results.py reruns them)')
    if figures:
        lines += ['## Figures', '']
        lines += [f'![{name}](figures/{name})' for name in figures] + ['']
    account = path.parent / 'account.md'
    if account.exists():
        lines += [account.read_text().strip(), '']
    path.write_text('\n'.join(lines))
    return [path, *figures.values()]
