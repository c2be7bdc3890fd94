"""
Benchmark: endurance of the node graph. Prints figures; asserts nothing.

``--seconds S``: one lockstep run of rig A's graph (recorder, identifier, controller,
reference_generator on a repeated step protocol, plant) for S simulated seconds; samples the
resident memory (VmRSS) of every node every ``--every`` wall seconds, and prints each node's
growth (first to last sample, and the slope of a least-squares line in MB per 100 000
samples), and whether the bag holds every sample (joint_states, commands, weights).

``--cycles N``: N start/stop cycles of the realtime graph (each: start the five nodes, wait
until the plant has published samples, SIGINT everything); prints how many cycles had a
non-zero exit code, and which.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import tempfile
import time

import numpy as np
from sma_laguerre_control import analysis
from sma_laguerre_control.nodes.graph import Graph

NODES = ('recorder', 'identifier', 'controller', 'reference_generator')


def rss_mb(pid: int) -> float:
    """Return a process's resident memory, MB (nan once it is gone)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


def endurance(seconds: float, every: float, domain: int) -> None:
    """Run the lockstep graph for ``seconds`` of simulated time; print memory and counts."""
    folder = Path(tempfile.mkdtemp(prefix='sma_endurance_'))
    bag = folder / 'bag'
    series: dict[str, list[tuple[float, float]]] = {}
    start = time.monotonic()
    with Graph(domain, Graph.config('single_wire'), log_dir=folder / 'logs') as graph:
        for name in NODES:
            params = {'time_mode': 'lockstep'}
            if name == 'recorder':
                params.update(output=str(bag), use_sim_time=True)
            if name == 'reference_generator':
                params.update(levels=[1e-3, 3e-3, 2e-3, 4e-3], step_duration=30.0)
            graph.start(name, params)
        plant = graph.start('plant', {'time_mode': 'lockstep', 'duration': seconds,
                                      'wait_for_subscribers': 4, 'start_delay': 1.0})
        while plant.poll() is None:
            time.sleep(every)
            t = time.monotonic() - start
            for label, process in graph.processes.items():
                series.setdefault(label, []).append((t, rss_mb(process.pid)))
        codes = graph.stop()
    wall = time.monotonic() - start
    samples = int(round(seconds * 1000)) + 1
    print(f'endurance: {seconds:g} s simulated ({samples} samples) in {wall:.0f} s of wall '
          f'time ({1e3 * wall / samples:.2f} ms per sample); exit codes {codes}')
    for label, points in series.items():
        data = np.array([p for p in points if np.isfinite(p[1])])
        if data.shape[0] < 3:
            continue
        # wall time to samples: the run is steady, so its rate maps one onto the other
        x = data[:, 0] / wall * samples / 1e5
        skip = data.shape[0] // 10  # start-up (imports, discovery) is not growth
        slope = float(np.polyfit(x[skip:], data[skip:, 1], 1)[0])
        print(f'  {label:20s} RSS {data[skip, 1]:7.1f} -> {data[-1, 1]:7.1f} MB '
              f'({data[-1, 1] - data[skip, 1]:+.1f} MB after the first 10 %); slope '
              f'{slope:+.2f} MB per 100 000 samples')
    signals = analysis.read_bag(bag)
    # reference_stamped: one per sample, and sample 0's own reference
    expected = {'/joint_states': samples, '/voltage_command': samples,
                '/laguerre_weights': samples, '/reference_stamped': samples + 1}
    for topic, wanted in expected.items():
        count = signals.topics.get(topic, 0)
        print(f'  bag {topic:20s} {count} of {wanted} ({wanted - count} lost)')


def cycles(count: int, domain: int) -> None:
    """Start and stop the realtime graph ``count`` times; print the exit codes that were not 0."""
    failures = []
    start = time.monotonic()
    folder = Path(tempfile.mkdtemp(prefix='sma_cycles_'))
    for cycle in range(count):
        with Graph(domain, Graph.config('single_wire'),
                   log_dir=folder / f'logs{cycle}') as graph:
            graph.start('recorder', {'output': str(folder / f'bag{cycle}')})
            for name in NODES[1:] + ('plant',):
                graph.start(name)
            # stop once every node has started (its first log line), and 1 s later: a SIGINT
            # during Python's imports is Python's KeyboardInterrupt, not the node's
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and not all(
                    graph.log_tail(label, 1) for label in graph.processes):
                time.sleep(0.1)
            time.sleep(1.0)
            codes = graph.stop()
        bad = {label: code for label, code in codes.items() if code != 0}
        if bad:
            failures.append((cycle, bad))
            print(f'  cycle {cycle}: {bad}; logs in {folder / f"logs{cycle}"}', flush=True)
        if (cycle + 1) % 20 == 0:
            print(f'  {cycle + 1} cycles, {len(failures)} with a non-zero exit code '
                  f'({time.monotonic() - start:.0f} s)', flush=True)
    print(f'cycles: {count} start/stop cycles of the five-node realtime graph, '
          f'{len(failures)} with a non-zero exit code')


def main() -> int:
    """Parse the command line and run the chosen benchmarks."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seconds', type=float, default=0.0, help='simulated seconds')
    parser.add_argument('--every', type=float, default=5.0, help='RSS sampling period, s')
    parser.add_argument('--cycles', type=int, default=0, help='start/stop cycles')
    parser.add_argument('--domain-id', type=int, default=140)
    args = parser.parse_args()
    if not args.seconds and not args.cycles:
        parser.error('give --seconds and/or --cycles')
    if args.seconds:
        endurance(args.seconds, args.every, args.domain_id)
    if args.cycles:
        cycles(args.cycles, args.domain_id + 1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
