"""
Write docs/benchmarks.md from the benchmarks' JSON results (a developer tool, not installed).

    python bench/page.py --out docs/benchmarks.md runs/bench

``make bench`` runs every benchmark with ``--json`` into runs/bench/ and then this script. The
arguments are result files (bench/common.py) or folders of them (their ``*.json``). Every
result that ``make bench`` produces must be among them; otherwise nothing is written and the
error names what is missing. The page's header gives the commit the results were measured
at (results of several commits are refused), and the machine and interpreter that run this
script (``make bench`` runs it with the benchmarks' own).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
import dataclasses
from dataclasses import dataclass
from datetime import datetime
import importlib.metadata
import json
import os
from pathlib import Path
import platform
from typing import Any

from common import git, ROOT, tracked_changes

SINGLE = ('core', 'plant', 'blas', 'lockstep')
"""The benchmarks that ``make bench`` runs once each."""

PROBES = 2
"""The host-speed probes of ``make bench``: one at the start of the run, one at the end."""

REALTIME_RUNS = (('single_wire', 'separate', False), ('single_wire', 'separate', True),
                 ('single_wire', 'plant-apart', True), ('single_wire', 'composed', True),
                 ('hand', 'separate', True), ('hand', 'plant-apart', True))
"""The realtime runs of ``make bench``: (``--rig``, ``--processes``, ``--recorder``)."""

PROCESSES = {'separate': 'separate processes', 'plant-apart': 'the plant apart, the others '
             'composed', 'composed': 'all composed in one process'}
RIGS = {'single_wire': 'rig A', 'antagonistic': 'rig B', 'hand': 'the hand (10 wires)'}
CRITERIA = ('MO_percent', 'MST_s', 'MSSE_percent', 'MOS_percent')
Record = dict[str, Any]


class ResultsError(ValueError):
    """The results given are not those of one ``make bench``: some missing, or twice."""


@dataclass
class Results:
    """The results of one ``make bench``, by benchmark."""

    probes: list[Record]
    single: dict[str, Record]
    realtime: list[Record]
    everything: list[Record]

    def span(self) -> tuple[datetime, datetime]:
        """Return when the first benchmark started and when the last finished."""
        return (min(started(r) for r in self.everything),
                max(datetime.fromisoformat(r['finished']) for r in self.everything))


@dataclass
class Host:
    """The machine, the checkout and the interpreter."""

    cpu: str
    cores: int
    kernel: str
    system: str
    commit: str
    dirty: bool
    python: str
    numpy: str
    rclpy: str


# --- reading the results ---------------------------------------------------------------------


def result_files(paths: Iterable[Path]) -> list[Path]:
    """Return the JSON files among paths, a folder standing for its ``*.json``."""
    files: list[Path] = []
    for path in paths:
        found = sorted(path.glob('*.json')) if path.is_dir() else [path]
        files += [f for f in found if f.resolve() not in {g.resolve() for g in files}]
    return files


def started(record: Record) -> datetime:
    """Return when a benchmark started."""
    return datetime.fromisoformat(record['started'])


def realtime_key(record: Record) -> tuple[str, str, bool]:
    """Return a realtime run's (--rig, --processes, --recorder)."""
    r = record['results']
    return r.get('rig', 'single_wire'), r['processes'], bool(r['recorder'])


def realtime_label(key: tuple[str, str, bool]) -> str:
    """Return the options of a realtime run, as on the command line."""
    rig, processes, recorder = key
    return ('realtime' + (f' --rig {rig}' if rig != 'single_wire' else '')
            + f' --processes {processes}' + (' --recorder' if recorder else ''))


def collect(records: dict[Path, Record]) -> Results:
    """Sort the records by benchmark; raise ResultsError naming what is missing or twice."""
    problems: list[str] = []
    by_name: dict[str, list[Path]] = {}
    for path, record in records.items():
        by_name.setdefault(record.get('benchmark', '?'), []).append(path)
    unknown = sorted(set(by_name) - {'probe', 'realtime', *SINGLE})
    problems += [f'unknown benchmark {name!r} in {", ".join(map(str, by_name[name]))}'
                 for name in unknown]
    single = {}
    for name in SINGLE:
        paths = by_name.get(name, [])
        if len(paths) > 1:
            problems.append(f'{name} twice ({", ".join(map(str, paths))})')
        elif paths:
            single[name] = records[paths[0]]
    missing = [name for name in SINGLE if name not in by_name]
    probes = sorted((records[p] for p in by_name.get('probe', [])), key=started)
    if len(probes) < PROBES:
        missing.append(f'probe ({PROBES} needed, at the start and at the end of the run; '
                       f'found {len(probes)})')
    realtime = sorted((records[p] for p in by_name.get('realtime', [])), key=started)
    keys = [realtime_key(r) for r in realtime]
    missing += [realtime_label(key) for key in REALTIME_RUNS if key not in keys]
    problems += [f'{realtime_label(key)} twice' for key in dict.fromkeys(keys)
                 if keys.count(key) > 1]
    bad = [str(p) for p in by_name.get('probe', [])
           if not (records[p].get('results', {}).get('us_per_call') or 0) > 0]
    problems += [f'a probe without its time: {", ".join(bad)}'] if bad else []
    commits = sorted({r['commit'] + (' (with uncommitted changes)' if r.get('dirty') else '')
                      for r in records.values() if r.get('commit')})
    if len(commits) > 1:
        problems.append(f'results of several commits: {", ".join(commits)}')
    if missing:
        problems.insert(0, 'missing benchmark results: ' + ', '.join(missing))
    if problems:
        raise ResultsError('; '.join(problems))
    order = {key: i for i, key in enumerate(REALTIME_RUNS)}
    realtime.sort(key=lambda r: order.get(realtime_key(r), len(order)))
    return Results(probes, single, realtime, list(records.values()))


def load(paths: Iterable[Path]) -> Results:
    """Read the result files (or folders of them) and sort them by benchmark."""
    files = result_files(paths)
    if not files:
        raise ResultsError('no result files (*.json) in ' + ', '.join(map(str, paths)))
    records = {}
    for path in files:
        try:
            records[path] = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise ResultsError(f'{path}: not a result file ({error})') from None
    return collect(records)


# --- the host ---------------------------------------------------------------------------------


def cpu_model(cpuinfo: Path = Path('/proc/cpuinfo')) -> str:
    """Return the CPU's model name, from /proc/cpuinfo (or what platform says)."""
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def operating_system(os_release: Path = Path('/etc/os-release')) -> str:
    """Return the distribution's name (PRETTY_NAME of /etc/os-release)."""
    try:
        for line in os_release.read_text().splitlines():
            if line.startswith('PRETTY_NAME='):
                return line.split('=', 1)[1].strip().strip('"')
    except OSError:
        pass
    return platform.system()


def version(*distributions: str) -> str:
    """Return the version of the first installed distribution of those named."""
    for name in distributions:
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return 'not installed'


def this_host(page: Path) -> Host:
    """Return the machine, the checkout and the interpreter this script runs on."""
    return Host(cpu=cpu_model(), cores=os.cpu_count() or 0, kernel=platform.release(),
                system=operating_system(), commit=git('rev-parse', 'HEAD').strip() or 'unknown',
                dirty=tracked_changes(git('status', '--porcelain'), page),
                python=platform.python_version(), numpy=version('numpy'),
                rclpy=version('ros-jazzy-rclpy', 'rclpy'))


# --- formatting -------------------------------------------------------------------------------


def fmt(value: float | None, digits: int = 2) -> str:
    """Format a figure for a table (a dash for None: not measured or not computable)."""
    return '–' if value is None else f'{value:.{digits}f}'


def duration(seconds: float) -> str:
    """Format a wall time in minutes and seconds."""
    minutes, rest = divmod(round(seconds), 60)
    return f'{minutes} min {rest} s' if minutes else f'{rest} s'


def utc_offset(moment: datetime) -> str:
    """Return a time's offset from UTC, as UTC+hh:mm."""
    offset = f'{moment:%z}' or '+0000'
    return f'UTC{offset[:3]}:{offset[3:5]}'


def took(*records: Record) -> str:
    """Return how long benchmarks took, from the first start to the last finish."""
    end = max(datetime.fromisoformat(r['finished']) for r in records)
    return duration((end - min(started(r) for r in records)).total_seconds())


def table(head: list[str], rows: Iterable[list[str]]) -> list[str]:
    """Return a markdown table."""
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    lines += ['| ' + ' | '.join(cell.replace('|', '\\|') for cell in row) + ' |' for row in rows]
    return lines + ['']


def header(results: Results, host: Host) -> list[str]:
    """Return the page's title and the description of the run."""
    start, end = results.span()
    ended = f'{end:%H:%M:%S}' if end.date() == start.date() else f'{end:%Y-%m-%d %H:%M:%S}'
    first, last = (p['results']['us_per_call'] for p in (results.probes[0], results.probes[-1]))
    change = 100 * (last - first) / first
    kernels = results.single['blas']['results']['kernels']
    commit = host.commit + (' with uncommitted changes' if host.dirty else '')
    return [
        '# Benchmarks', '',
        'Generated by `make bench`: `bench/page.py` writes it from the JSON results that the '
        'scripts in bench/ write into runs/bench/; edit those, not this page. What each '
        "benchmark measures is in its section and in its script's docstring. The figures come "
        "from one run on one machine, and a host's speed can change with its load: the "
        'host-speed probe, the same call timed at the start and at the end of the run, shows '
        'whether it did.', '',
        f'- Run: {start:%Y-%m-%d}, {start:%H:%M:%S} to {ended} ({utc_offset(start)}), '
        f'{duration((end - start).total_seconds())} in all.',
        f'- Machine: {host.cpu}, {host.cores} cores; Linux {host.kernel}, {host.system}.',
        f'- Commit: {commit}.',
        f'- Python {host.python}, numpy {host.numpy}, rclpy {host.rclpy}.',
        f'- OpenBLAS kernel: {kernels["default"]} (`OPENBLAS_VERBOSE=2`).',
        f'- Host-speed probe (`DirectionalForgettingRLS.update` at N = 5, as in '
        f'`bench_core.py`): {fmt(first)} us at the start ({started(results.probes[0]):%H:%M}), '
        f'{fmt(last)} us at the end ({started(results.probes[-1]):%H:%M}), {change:+.0f} %.',
        '']


def core_section(record: Record) -> list[str]:
    """Return the section of bench_core.py: the one-joint objects, then the batched core."""
    r = record['results']
    rows = r['us_per_call']
    single = {label: v for label, v in rows.items() if 'N=2' in v}
    batched = {label: v for label, v in rows.items() if 'N=2' not in v}
    lines = [
        '## Core objects (`bench/bench_core.py`)', '',
        'The time of one call of each core object, at Laguerre orders N = 2 and N = 5: '
        f'`timeit` makes {r["calls"]} calls {r["repeats"]} times and the table gives the '
        'median, in us per call. The RLS updates take the regressors of a random staircase '
        'through the Laguerre filter; "with leakage and two binding constraints" is DF-RLS '
        "with the robust profile's leakage (1e-3) and two constraints that always bind. The "
        '`ClosedLoop.step` rows run the whole controller on one sample, against a first-order '
        'test plant whose own step is subtracted, on a staircase reference: the paper '
        'profile identifies and computes on every sample; the robust profile does so at its '
        'model ticks (one sample in ten), shown as the mean per sample and as the cost of a '
        'tick. At 1 kHz everything done on a sample has 1000 us. '
        f'Wall time: {took(record)}.', '',
        *table(['what', 'N = 2, us', 'N = 5, us'],
               ([label, fmt(v['N=2']), fmt(v['N=5'])] for label, v in single.items()))]
    if batched:
        lines += [
            'The batched core of a hand (`core/batch.py`, `core/joints.py`), the robust '
            'profile at N = 5, for K = 1 and K = 10 joints with their own poles and priors: '
            "the identifier's update and the law at a model tick, the same as a mean per "
            'sample with a tick every ten samples, the sample front, the vectorised sample '
            'guard it was measured against (its path of good samples only), and the whole '
            "controller of the hand per sample beside K `ClosedLoop.step` (the plants' own "
            'steps subtracted). Medians, in us per call.', '',
            *table(['what', 'K = 1, us', 'K = 10, us'],
                   ([label, fmt(v.get('K=1')), fmt(v.get('K=10'))]
                    for label, v in batched.items()))]
    return lines


def plant_section(record: Record) -> list[str]:
    """Return the section of bench_plant.py."""
    r = record['results']
    return [
        '## Simulated rigs (`bench/bench_plant.py`)', '',
        'The time of one `step` of each simulated rig at dt = 1 ms, with inputs that vary as in '
        'closed loop (a voltage that chatters around a working point; for rig B a signed '
        'command split between its two wires), so that the hysteresis memory and the slider '
        f'solver do real work: the median of {r["repeats"]} runs of {r["steps"]} steps, in us '
        f'per step, beside the budget of each rig. Wall time: {took(record)}.', '',
        *table(['what', 'us per step', 'budget, us'],
               ([label, fmt(v['measured']), fmt(v['budget'], 0)]
                for label, v in r['us_per_step'].items()))]


def criteria(values: dict[str, float | None]) -> str:
    """Format MO / MST / MSSE / MOS."""
    return ' / '.join(fmt(values[name], 3) for name in CRITERIA)


def blas_section(record: Record) -> list[str]:
    """Return the section of bench_blas.py."""
    r = record['results']
    kernels = r['kernels']
    rows = ([run['profile'], run['run'], criteria(run['default']), criteria(run['Sandybridge'])]
            for run in r['runs'])
    return [
        '## Floating-point rounding (`bench/bench_blas.py`)', '',
        'Both profiles on the full protocol, offline (rig A with N = 5 at Hp = 3 and Hp = 30, '
        "rig B with N = 2 at Hp = 3), each kernel in a process of its own: once with numpy's "
        f'default OpenBLAS kernel for this CPU ({kernels["default"]}), once with '
        f'`OPENBLAS_CORETYPE=Sandybridge` ({kernels["Sandybridge"]}), which rounds '
        'differently. Each cell is MO % / MST s / MSSE % / MOS % (docs/analysis.md); a dash '
        'is a criterion that cannot be computed (no step settled). The two columns differ only '
        f'in how the arithmetic rounds. Wall time: {took(record)}.', '',
        *table(['profile', 'run', f'default kernel ({kernels["default"]})',
                f'OPENBLAS_CORETYPE=Sandybridge ({kernels["Sandybridge"]})'], rows)]


def realtime_row(record: Record) -> list[str]:
    """Return a realtime run's row."""
    r = record['results']
    plant, controller = r['plant'], r['controller']
    bag = r.get('bag')
    rig = 'the hand (5 joints, 10 wires)' if r.get('rig') == 'hand' else 'rig A'
    graph = (f'{rig}, {"with" if r["recorder"] else "without"} the recorder, '
             f'{PROCESSES.get(r["processes"], r["processes"])}')
    if r.get('profile', 'robust') != 'robust':
        graph += f', profile {r["profile"]}'
    lost = f'{bag["lost"]} of {bag["published"]}' if bag else '(no recorder)'
    return [graph, f'{plant["late_ticks"]} ({fmt(plant["late_ticks_percent"], 3)} %)',
            f'{plant["missed_periods"]} ({fmt(plant["missed_periods_percent"], 3)} %)',
            fmt(plant['worst_period_ms']),
            f'{fmt(controller["latency_mean_us"], 0)} / {fmt(controller["latency_worst_us"], 0)}',
            str(controller['missed_samples']), lost,
            ', '.join(f'{label} {value:.0f}'
                      for label, value in r['cpu_percent_of_one_core'].items())
            + (f'; the graph {r["cpu_percent_total"]:.0f}' if 'cpu_percent_total' in r
               and len(r['cpu_percent_of_one_core']) > 1 else '')]


def realtime_section(records: list[Record]) -> list[str]:
    """Return the section of bench_realtime.py."""
    seconds = ', '.join(dict.fromkeys(f'{r["results"]["seconds"]:g}' for r in records))
    scheduling = ', '.join(dict.fromkeys(str(r['results']['plant'].get('scheduling'))
                                         for r in records))
    return [
        '## Realtime at 1 kHz (`bench/bench_realtime.py`)', '',
        "Rig A's graph (identifier, controller, reference_generator and plant, and the "
        "recorder where the row says so), and the hand's (config/hand.yaml: five joints, ten "
        'wires, the antagonistic_split too; its targets: under 0.05 % late ticks, no sample '
        'lost by the recorder, the graph under 150 % of one core), '
        'in realtime mode with the robust profile, on a ROS '
        f'domain of its own; the plant runs {seconds} s of wall time and the figures are its '
        "and the controller's final /diagnostics. Late ticks: ticks of the plant's loop that "
        'find more than one sample period elapsed. Missed periods: the periods the plant '
        "integrates without publishing a sample (the wire's physics has them all). Worst "
        "period: the longest time between two ticks. Latency: from the controller's receipt "
        'of a sample to its command published, the mean over the last second and the worst '
        "seen. Lost by the recorder: gaps in the bag's sample stamps that the plant did not "
        'miss, of the samples published. CPU: user and system time of each process over the '
        'run (one process per node when separate). '
        f'The plant runs under: {scheduling}. Wall time: {took(*records)}.', '',
        *table(['graph, processes', 'late ticks', 'missed periods', 'worst period, ms',
                'latency mean / worst, us', 'missed samples (controller)',
                'lost by the recorder', 'CPU, % of one core'],
               (realtime_row(r) for r in records))]


def graph_label(run: Record) -> str:
    """Return a lockstep graph's description."""
    nodes = [n for n in run['nodes'] if n != 'recorder']
    label = f'{RIGS.get(run["rig"], run["rig"])}, {len(nodes)} nodes'
    return label + (', with the recorder' if run['recorder'] else '')


def lockstep_section(record: Record) -> list[str]:
    """Return the section of bench_lockstep.py."""
    r = record['results']
    cells: dict[str, dict[str, str]] = {}
    for run in r['graphs']:
        row = cells.setdefault(graph_label(run), {})
        if run['processes'] in row:
            raise ResultsError(f'lockstep: {graph_label(run)}, {run["processes"]} twice')
        row[run['processes']] = (
            f'{fmt(run["ms_per_sample"], 3)} ({fmt(run["times_real_time"], 1)} x real time)')
    lines = [
        '## Lockstep (`bench/bench_lockstep.py`)', '',
        'Each graph in lockstep mode, where the plant takes its next step once every node has '
        'answered the sample (as fast as the nodes allow, the same samples as the offline '
        f'loop), for {r["graph_simulated_s"]:g} s of simulated time: as separate processes, '
        "and composed in one process on one executor. The time counts from the plant's start "
        "to its exit, less its 0.5 s start delay, so the nodes' start and discovery are in it. "
        f'Executor: `{r["executor"]}` (`SMA_EXECUTOR`). Then the whole protocol on rig A, '
        f'composed, without and with the recorder. Wall time: {took(record)}.', '',
        *table([f'graph ({r["graph_simulated_s"]:g} s simulated), ms per sample',
                'separate processes', 'composed (one process)'],
               ([label, row.get('separate', '–'), row.get('composed', '–')]
                for label, row in cells.items()))]
    if r.get('protocol'):
        lines += table([f'the whole protocol ({r["protocol_simulated_s"]:g} s simulated), '
                        'composed', 'wall time, s', 'x real time', 'ms per sample'],
                       ([graph_label(run), fmt(run['wall_s'], 1),
                         fmt(run['times_real_time']), fmt(run['ms_per_sample'], 3)]
                        for run in r['protocol']))
    hand = r.get('hand_protocol')
    if hand:
        lines += ['', f"The hand's protocol ({hand['simulated_s']:g} s simulated; the target: "
                  'under 240 s of wall time, bit for bit equal to the offline hand loop, '
                  '`experiments.hands.run_hand`):', '']
        lines += table(['graph', 'wall time, s', 'x real time', 'ms per sample',
                        'every sample the offline one, to the bit'],
                       [[graph_label(hand) + ', composed', fmt(hand['wall_s'], 1),
                         fmt(hand['times_real_time']), fmt(hand['ms_per_sample'], 3),
                         'yes' if hand['bit_for_bit'] else '**no**']])
    return lines


def render(results: Results, host: Host) -> str:
    """Return the page."""
    lines = header(results, host)
    lines += core_section(results.single['core'])
    lines += plant_section(results.single['plant'])
    lines += blas_section(results.single['blas'])
    lines += realtime_section(results.realtime)
    lines += lockstep_section(results.single['lockstep'])
    return '\n'.join(lines).rstrip('\n') + '\n'


def main(argv: list[str] | None = None) -> None:
    """Write the page from the results given on the command line."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=Path, default=ROOT / 'docs' / 'benchmarks.md',
                        help='the page to write (default: docs/benchmarks.md)')
    parser.add_argument('results', type=Path, nargs='+',
                        help='result files (--json of the bench scripts), or folders of them')
    args = parser.parse_args(argv)
    try:
        results = load(args.results)
    except ResultsError as error:
        raise SystemExit(f'bench/page.py: {error}') from None
    host = this_host(args.out)
    measured = [r for r in results.everything if r.get('commit')]
    if measured:  # the commit the results were measured at, not this checkout's now
        host = dataclasses.replace(host, commit=measured[0]['commit'],
                                   dirty=bool(measured[0].get('dirty')))
    try:
        text = render(results, host)
    except ResultsError as error:
        raise SystemExit(f'bench/page.py: {error}') from None
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
