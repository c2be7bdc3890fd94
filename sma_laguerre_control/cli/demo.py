"""
The main job (``make demo``): the paper-style step protocol on a simulated rig, over ROS 2.

Starts the nodes on an isolated ROS domain with localhost-only discovery (recorder,
identifier, controller, [antagonistic_split,] reference_generator, plant), runs the protocol
in lockstep, records a bag under runs/, stops everything with SIGINT, then reads the bag back,
prints the tracking per step and writes a figure of the run next to the bag (demo.png:
output and reference, command, weights, the sign condition over time). While it runs, a
progress line gives the simulated time, the samples per second and the time left, from the
plant's /diagnostics (once a second): rewritten in place on a terminal, a line every 10 s
otherwise. Ctrl-C stops the nodes (exit code 130). ``--processes composed`` (the default)
runs the nodes in one process on one executor (``composed``: about three times faster, the
same samples bit for bit); ``separate`` runs each as a process of its own, as ``ros2 run``
does.

``--profile`` robust (the default) or paper (the article's settings: config/paper.yaml after
the rig's file). ``--rig`` a shipped rig (single_wire, antagonistic) or any rig file: its kind
picks the graph and config/<kind>.yaml, the plant runs the file, and with the robust profile
the rig-dependent settings are ``tune``'s for it. ``--rig hand`` (or any hand file) runs the
hand's graph (config/hand.yaml: every joint in the identifier and the controller) on its
240 s protocol (sim/references/hand_steps.yaml: the fingers step at times of their own) and
prints the criteria per joint, then for the whole hand; robust profile only.
"""

from __future__ import annotations

import argparse
from collections import deque
from collections.abc import Iterable, Sequence
from datetime import datetime
import math
import os
from pathlib import Path
import sys
import time
from typing import Any, TextIO, TYPE_CHECKING

from . import analyze, common as cli
from ..experiments.tuning import tune_hand, tune_rig
from ..nodes.graph import Graph, RIG_NODES
from ..scenario.files import ScenarioError
from ..scenario.hands import HandRig, load_hand
from ..scenario.references import load_joints_reference, load_reference
from ..scenario.rigs import load_rig, Rig

if TYPE_CHECKING:
    from ..nodes.progress import PlantReports


HAND_PROTOCOL = 'hand_steps'
"""The hand's protocol (sim/references/hand_steps.yaml: rig B's steps per finger)."""
PLAIN_EVERY = 10.0
"""Seconds between two progress lines when stdout is not a terminal (a pipe, a log)."""
STALE = 5.0
"""Seconds without a report from the plant after which the line says so."""


def time_left(simulated: float, duration: float, samples_per_second: float,
              sample_period: float) -> float:
    """Return the wall-clock seconds left at that many samples per second (inf: no rate)."""
    rate = samples_per_second * sample_period  # simulated seconds per second
    if not rate > 0.0:
        return math.inf
    return max(duration - simulated, 0.0) / rate


def progress_line(simulated: float | None, duration: float, samples_per_second: float | None,
                  left: float | None, age: float = 0.0, elapsed: float = 0.0,
                  problem: str = '') -> str:
    """
    Return the progress line: what is known of the run, and nothing that is not.

    ``simulated`` None: no report from the plant yet (``elapsed`` s since the start, and
    ``problem`` why, if known); ``samples_per_second`` and ``left`` None or not finite: no
    rate yet; ``age``: seconds since the last report (said when over ``STALE``).
    """
    if simulated is None:
        why = f' ({problem})' if problem else ''
        return f'  running {elapsed:.0f} s, no progress from the plant yet{why}'
    share = 100.0 * min(simulated / duration, 1.0) if duration > 0.0 else 100.0
    line = f'  simulated {simulated:.1f} of {duration:g} s ({share:.0f} %)'
    if samples_per_second is not None and math.isfinite(samples_per_second):
        line += f', {samples_per_second:.0f} samples/s'
        if left is not None and math.isfinite(left):
            line += f', about {max(left - age, 0.0):.0f} s left'
    if age > STALE:
        line += f'; no report from the plant for {age:.0f} s'
    return line


class Progress:
    """
    The run's progress from the plant's reports (samples, simulated time), ROS-free.

    The rate is that over the reports of the last ``window`` seconds of wall time.
    """

    def __init__(self, duration: float, window: float = 10.0) -> None:
        self.duration = duration
        self.window = window
        self.reports: deque[tuple[float, int, float]] = deque()
        self.problem = ''
        """Why there are no reports (set when the demo cannot listen), for the line."""

    def add(self, wall: float, samples: int, simulated: float) -> None:
        """Take a report received at ``wall`` (monotonic s)."""
        self.reports.append((wall, samples, simulated))
        while len(self.reports) > 2 and wall - self.reports[1][0] >= self.window:
            self.reports.popleft()

    def rate(self) -> float | None:
        """Return the samples per second over the window (None: fewer than two reports)."""
        if len(self.reports) < 2:
            return None
        (w0, n0, _), (w1, n1, _) = self.reports[0], self.reports[-1]
        return (n1 - n0) / (w1 - w0) if w1 > w0 else None

    def line(self, wall: float, elapsed: float) -> str:
        """Return the progress line at ``wall``, ``elapsed`` s after the start."""
        if not self.reports:
            return progress_line(None, self.duration, None, None, elapsed=elapsed,
                                 problem=self.problem)
        last_wall, samples, simulated = self.reports[-1]
        rate = self.rate()
        left = None
        if rate is not None and samples > 0:
            left = time_left(simulated, self.duration, rate, simulated / samples)
        return progress_line(simulated, self.duration, rate, left, age=wall - last_wall)


class ProgressPrinter:
    """Show the line: rewritten in place on a terminal, else a plain line every ``every`` s."""

    def __init__(self, stream: TextIO, every: float = PLAIN_EVERY,
                 start: float | None = None) -> None:
        self.stream = stream
        isatty = getattr(stream, 'isatty', None)
        self.live = bool(isatty and isatty())
        self.every = every
        self._last = time.monotonic() if start is None else start
        self._width = 0

    def show(self, wall: float, line: str) -> None:
        """Show the line now (live), or if ``every`` s passed since the last one."""
        if self.live:
            self.stream.write('\r' + line + ' ' * max(self._width - len(line), 0))
            self.stream.flush()
            self._width = len(line)
        elif wall - self._last >= self.every:
            print(line, file=self.stream, flush=True)
            self._last = wall

    def end(self) -> None:
        """End a live line, so that what is printed next starts on a line of its own."""
        if self.live and self._width:
            self.stream.write('\n')
            self.stream.flush()
            self._width = 0


def plant_report(statuses: Iterable[Any]) -> tuple[int, float] | None:
    """
    Return (samples, simulated s) of the plant's status in a DiagnosticArray's ``status``.

    None when there is none, or it lacks them or they are not numbers (no progress from it).
    """
    for status in statuses:
        if status.name != 'plant':
            continue
        values = {pair.key: pair.value for pair in status.values}
        try:
            samples, simulated = int(values['samples']), float(values['simulated time s'])
        except (KeyError, ValueError):
            continue
        if samples >= 0 and math.isfinite(simulated):
            return samples, simulated
    return None


def listen(domain_id: int, progress: Progress) -> PlantReports | None:
    """Return a PlantReports feeding ``progress``; None (the reason in progress) if it fails."""
    def take(statuses: Iterable[Any]) -> None:
        report = plant_report(statuses)
        if report is not None:
            progress.add(time.monotonic(), *report)
    try:
        from ..nodes.progress import PlantReports  # rclpy: only nodes/ imports it
        return PlantReports(domain_id, take)
    except Exception as error:  # noqa: B902 (no progress must never stop the demo)
        progress.problem = f'cannot listen to /diagnostics: {type(error).__name__}: {error}'
        return None


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = cli.Parser(prog='demo', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--rig', default='single_wire', metavar='NAME_OR_FILE',
                        help='a rig in sim/rigs (single_wire, antagonistic, hand) or a rig file')
    parser.add_argument('--profile', choices=('robust', 'paper'), default='robust',
                        help='controller profile (default: %(default)s)')
    parser.add_argument('--duration', type=cli.positive, default=None, metavar='S',
                        help='simulated seconds (default: the whole protocol)')
    parser.add_argument('--runs', type=Path, default=Path('runs'), help='output folder')
    parser.add_argument('--processes', choices=('composed', 'separate'), default='composed',
                        help='the nodes in one process (composed) or one each (default: '
                             '%(default)s)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain, 0-232 (default: $ROS_DOMAIN_ID or 42)')
    args = parser.parse_args(argv)
    if args.domain_id is None:
        text = os.environ.get('ROS_DOMAIN_ID', '').strip() or '42'
        if not text.isdigit():
            parser.error(f'ROS_DOMAIN_ID={text!r} is not a domain id; give --domain-id')
        args.domain_id = int(text)
    if not 0 <= args.domain_id <= 232:
        parser.error(f'argument --domain-id: {args.domain_id} is not a ROS domain id (0-232)')
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo and print the tracking result; 2 (one line on stderr) for bad input."""
    try:
        return demo(argv)
    except KeyboardInterrupt:  # before the graph starts or during the analysis
        print('demo: interrupted', file=sys.stderr)
        return 130


def demo(argv: Sequence[str] | None) -> int:
    """Run the demo: what main does, less the handling of Ctrl-C."""
    try:
        args = parse_args(argv)
    except cli.UsageError as error:
        return cli.fail('demo', error)
    try:
        rig = cli.load_any_rig(args.rig)
        args.runs.mkdir(parents=True, exist_ok=True)
    except ScenarioError as error:
        return cli.fail('demo', error)
    except OSError as error:
        return cli.fail('demo', f'--runs {args.runs}: {error.strerror or error}')
    if isinstance(rig, HandRig):
        return hand_demo(args, rig)
    duration = args.duration or load_reference('variable_steps').duration
    run = args.runs / f'demo_{rig.name}_{args.profile}_{datetime.now():%Y%m%d_%H%M%S}'
    bag = run / 'bag'
    print(f'demo: rig {rig.name} ({rig.path}), {args.profile} profile, {duration:g} s of the '
          f'variable step protocol in lockstep, ROS domain {args.domain_id} (localhost only); '
          f'logs and bag in {run}', flush=True)
    shared: dict[str, Any] = {'time_mode': 'lockstep'}
    files = [Graph.config(rig.kind)]
    model_args = ['--profile', args.profile]  # analyze's identification error needs the model
    if args.profile == 'paper':
        files.append(Graph.config('paper'))
    else:
        try:
            _model, recommendation = tune_rig(rig)
        except (ValueError, ArithmeticError) as error:
            return cli.fail('demo', f'cannot tune {rig.path}: {error}')
        tuned = recommendation.settings()
        model_args += ['--pole-time-constant', repr(tuned['laguerre_time_constant']),
                       '--model-period', repr(tuned['model_period']),
                       '--static-gain', repr(tuned['static_gain'])]
        if rig.path.resolve() != load_rig(rig.kind).path.resolve():  # config/ has the shipped
            shared.update(laguerre_time_constant=tuned['laguerre_time_constant'],
                          model_period=tuned['model_period'], static_gain=tuned['static_gain'])
            print('demo: tuned for this rig: '
                  + ', '.join(f'{k} {v:g}' for k, v in tuned.items()))
    listeners = 4  # joint_states subscribers: recorder, identifier, controller, reference
    nodes = nodes_of(rig, shared, bag, duration, listeners)
    return run_and_analyze(args, files, nodes, run, duration,
                           [*model_args, '--rig', str(rig.path)])


def hand_demo(args: argparse.Namespace, rig: HandRig) -> int:
    """Run the hand's protocol over its graph; print each joint's criteria, then the hand's."""
    if args.profile != 'robust':
        return cli.fail('demo', f'--profile {args.profile}: a hand ({rig.path}) runs the '
                                'robust profile only (config/hand.yaml)')
    protocol = load_joints_reference(HAND_PROTOCOL)
    duration = args.duration or protocol.duration
    run = args.runs / f'demo_{rig.name}_{args.profile}_{datetime.now():%Y%m%d_%H%M%S}'
    bag = run / 'bag'
    print(f'demo: hand {rig.name} ({rig.path}): {len(rig.joints)} joints '
          f'({", ".join(rig.joint_names)}), {len(rig.wires)} wires, robust profile, '
          f"{duration:g} s of the hand's protocol ({protocol.name}) in lockstep, ROS domain "
          f'{args.domain_id} (localhost only); logs and bag in {run}', flush=True)
    shared: dict[str, Any] = {'time_mode': 'lockstep', 'joints': list(rig.joint_names)}
    if rig.path.resolve() != load_hand('hand').path.resolve():  # config/ has the shipped one's
        try:
            tuned = tune_hand(rig).settings()
        except (ValueError, ArithmeticError) as error:
            return cli.fail('demo', f'cannot tune {rig.path}: {error}')
        shared.update(tuned)
        print('demo: tuned for this hand: ' + ', '.join(f'{k} {v:g}' for k, v in tuned.items()))
    nodes = nodes_of(rig, shared, bag, duration, 4)
    nodes['antagonistic_split']['rig'] = str(rig.path)
    nodes['reference_generator']['profile'] = HAND_PROTOCOL
    return run_and_analyze(args, [Graph.config('hand')], nodes, run, duration,
                           ['--rig', str(rig.path)])


def run_and_analyze(args: argparse.Namespace, files: list[Path],
                    nodes: dict[str, dict[str, Any]], run: Path, duration: float,
                    analyze_args: list[str]) -> int:
    """Run the graph with the progress line, then analyze its bag (run/bag) with a figure."""
    bag = run / 'bag'
    start = time.monotonic()
    progress = Progress(float(duration))
    printer = ProgressPrinter(sys.stdout, start=start)
    try:
        codes, failures = run_graph(args, files, nodes, run, progress, printer)
    except KeyboardInterrupt:
        printer.end()
        print(f'demo: interrupted; the nodes were stopped; logs in {run / "logs"}',
              file=sys.stderr)
        return 130
    elapsed = time.monotonic() - start
    failed = {label: code for label, code in codes.items() if code != 0}
    print(f'{duration:g} s simulated in {elapsed:.0f} s of wall time; exit codes: '
          + ', '.join(f'{label} {code}' for label, code in codes.items()))
    if failed or not bag.exists():
        print(f'demo: failed ({failed}); logs in {run / "logs"}', file=sys.stderr)
        print(failures, file=sys.stderr)
        return 1
    print(f'analyze {bag}:', flush=True)
    return analyze.main([str(bag), *analyze_args, '--figure', str(run / 'demo.png')])


def nodes_of(rig: Rig | HandRig, shared: dict[str, Any], bag: Path,
             duration: float, listeners: int) -> dict[str, dict[str, Any]]:
    """Return the parameter overrides of each node of the rig's graph, in start order."""
    nodes = {}
    for name in RIG_NODES[rig.kind]:  # a hand file's kind: hand
        params = dict(shared)
        if name == 'recorder':
            params.update(output=str(bag), use_sim_time=True)
        elif name == 'plant':
            params.update(rig=str(rig.path), duration=float(duration),
                          wait_for_subscribers=listeners, start_delay=0.5)
        nodes[name] = params
    return nodes


def run_graph(args: argparse.Namespace, files: list[Path],
              nodes: dict[str, dict[str, Any]], run: Path, progress: Progress,
              printer: ProgressPrinter) -> tuple[dict[str, int], str]:
    """
    Run the graph until the plant ends (or a node dies), showing the progress line.

    Return the exit codes and the description of the failed processes with their logs.
    """
    start = time.monotonic()
    with Graph(args.domain_id, files, log_dir=run / 'logs') as graph:
        if args.processes == 'composed':
            graph.start_composed(nodes, label='plant')  # one process: it ends with the plant
        else:
            for name, params in nodes.items():
                graph.start(name, params)
        reports = listen(args.domain_id, progress)  # after the start: discovery overlaps
        try:
            while graph.processes['plant'].poll() is None:
                if reports is not None:
                    try:
                        reports.spin(0.5)
                    except Exception as error:  # noqa: B902 (progress is not worth a failure)
                        progress.problem = f'no more reports: {type(error).__name__}: {error}'
                        reports.close()
                        reports = None
                else:
                    time.sleep(0.5)
                now = time.monotonic()
                printer.show(now, progress.line(now, now - start))
                if any(p.poll() not in (None, 0) for label, p in graph.processes.items()
                       if label != 'plant'):
                    printer.end()
                    print('demo: a node died; see its log in', run / 'logs', file=sys.stderr)
                    break
            printer.end()
        finally:
            if reports is not None:
                reports.close()
        codes = graph.stop()  # an exited process keeps its exit code; a running one gets SIGINT
        return codes, graph.failures(codes)


if __name__ == '__main__':
    sys.exit(main())
