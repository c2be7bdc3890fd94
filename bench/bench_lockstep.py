"""
Lockstep speed of the graph: ms of wall time per simulated sample, per graph.

Rig A and rig B, with and without the recorder, each as separate processes (``ros2 run``'s
way) and composed in one process (``nodes.composed``); ``--duration`` simulated seconds each
(default 20). The time counts from the plant's start to its exit, less its 0.5 s start delay:
discovery and the nodes' start are in it, so a longer run comes out a little cheaper per
sample. ``SMA_EXECUTOR=single`` measures the SingleThreadedExecutor instead.

``--protocol`` then runs the whole 240 s protocol on rig A, composed, without and with the
recorder, and prints its wall time (the target: under 80 s, three times real time).
``--hand`` runs the hand's 240 s protocol (five joints, ten wires, config/hand.yaml) composed
with the recorder, prints its wall time (the target: under 240 s) and whether every sample of
every joint is the offline hand loop's (``experiments.hands.run_hand``), to the bit.
``--json FILE`` also writes the figures to FILE (bench/common.py).
"""

import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

import common
from sma_laguerre_control.nodes.graph import Graph, RIG_NODES

START_DELAY = 0.5


def graph_nodes(rig: str, recorder: bool) -> list[str]:
    """Return the nodes of a rig's graph, with or without the recorder."""
    return [n for n in RIG_NODES[rig] if recorder or n != 'recorder']


def run(rig, recorder, composed, duration, domain, folder=None):
    """Return the wall time of one lockstep run, s (less the start delay)."""
    folder = folder or Path(tempfile.mkdtemp(prefix='bench_lockstep_'))
    names = graph_nodes(rig, recorder)
    listeners = len([n for n in names if n in ('recorder', 'identifier', 'controller',
                                               'reference_generator')])
    nodes = {}
    for name in names:
        params = {'time_mode': 'lockstep'}
        if name == 'recorder':
            params.update(output=str(folder / 'bag'), use_sim_time=True)
        elif name == 'plant':
            params.update(duration=duration, wait_for_subscribers=listeners,
                          start_delay=START_DELAY)
        nodes[name] = params
    with Graph(domain, Graph.config(rig), log_dir=folder / 'logs') as graph:
        if composed:
            start = time.monotonic()
            process = graph.start_composed(nodes, label='plant')
        else:
            for name, params in nodes.items():
                if name != 'plant':
                    graph.start(name, params)
            start = time.monotonic()
            process = graph.start('plant', nodes['plant'])
        code = process.wait(timeout=3600)
        wall = time.monotonic() - start - START_DELAY
        codes = graph.stop()
    if code != 0 or any(codes.values()):
        sys.exit(f'{rig}: a node failed ({codes}); logs in {folder / "logs"}')
    return wall


def main():
    """Print the figures (and write them with ``--json``)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--protocol', action='store_true',
                        help='also the whole protocol on rig A, composed (about 3 minutes)')
    parser.add_argument('--only-protocol', action='store_true',
                        help='the whole protocol only')
    parser.add_argument('--hand', action='store_true',
                        help="also the hand's protocol, composed, with the recorder (about 5 "
                             'minutes, the offline comparison included)')
    common.add_json_option(parser)
    args = parser.parse_args()
    started = common.now()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    executor = os.environ.get('SMA_EXECUTOR', 'events')
    print(f'lockstep, {args.duration:g} s simulated per graph, {executor} executor')
    results = {'executor': executor, 'graph_simulated_s': args.duration, 'graphs': []}
    domain = 90
    for rig in () if args.only_protocol else ('single_wire', 'antagonistic'):
        for recorder in (False, True):
            for composed in (False, True):
                wall = run(rig, recorder, composed, args.duration, domain)
                domain += 1
                samples = args.duration * 1000 + 1
                print(f'  {rig:12s} {"with" if recorder else "without"} recorder, '
                      f'{"composed " if composed else "separate "}: {1e3 * wall / samples:.3f} ms '
                      f'per sample ({args.duration / wall:.1f} x real time)', flush=True)
                results['graphs'].append({
                    'rig': rig, 'recorder': recorder, 'nodes': graph_nodes(rig, recorder),
                    'processes': 'composed' if composed else 'separate', 'wall_s': wall,
                    'ms_per_sample': 1e3 * wall / samples,
                    'times_real_time': args.duration / wall})
    if args.protocol or args.only_protocol:
        from sma_laguerre_control.scenario.references import load_reference
        seconds = load_reference('variable_steps').duration
        print(f'the whole protocol ({seconds:g} s simulated), rig A, composed:')
        results['protocol_simulated_s'] = seconds
        results['protocol'] = []
        for recorder in (False, True):
            wall = run('single_wire', recorder, True, seconds, domain)
            domain += 1
            print(f'  {"with" if recorder else "without"} recorder: {wall:.1f} s of wall time '
                  f'({seconds / wall:.2f} x real time, {1e3 * wall / (seconds * 1000 + 1):.3f} '
                  'ms per sample)', flush=True)
            results['protocol'].append({
                'rig': 'single_wire', 'recorder': recorder,
                'nodes': graph_nodes('single_wire', recorder), 'processes': 'composed',
                'wall_s': wall, 'ms_per_sample': 1e3 * wall / (seconds * 1000 + 1),
                'times_real_time': seconds / wall})
    if args.hand:
        results['hand_protocol'] = hand_protocol(domain)
    common.write_json(args.json, 'lockstep', started, results)


def hand_protocol(domain):
    """Run the hand's protocol in lockstep, composed, recorded; compare it with offline."""
    import numpy as np
    from sma_laguerre_control import analysis
    from sma_laguerre_control.experiments.hands import run_hand
    from sma_laguerre_control.scenario.references import load_joints_reference
    seconds = load_joints_reference('hand_steps').duration
    folder = Path(tempfile.mkdtemp(prefix='bench_lockstep_hand_'))
    print(f"the hand's protocol ({seconds:g} s simulated, 5 joints, 10 wires), composed, with "
          'the recorder:', flush=True)
    wall = run('hand', True, True, seconds, domain, folder)
    hand = analysis.read_joints(folder / 'bag')
    offline = run_hand(duration=seconds)
    n = offline.output.shape[0]
    equal = hand.time.size == n + 1 and all(
        np.array_equal(hand.joints[name].output[:n], offline.output[:, k])
        and np.array_equal(hand.joints[name].applied[1:], offline.command[:, k])
        and np.array_equal(hand.joints[name].weights[:n], offline.weights[:, k])
        for k, name in enumerate(hand.names))
    print(f'  {wall:.1f} s of wall time ({seconds / wall:.2f} x real time, '
          f'{1e3 * wall / (seconds * 1000 + 1):.3f} ms per sample); every sample of every joint '
          f'the offline hand loop\'s, to the bit: {"yes" if equal else "NO"}', flush=True)
    return {'rig': 'hand', 'recorder': True, 'nodes': graph_nodes('hand', True),
            'processes': 'composed', 'simulated_s': seconds, 'wall_s': wall,
            'ms_per_sample': 1e3 * wall / (seconds * 1000 + 1),
            'times_real_time': seconds / wall, 'bit_for_bit': bool(equal),
            'samples': int(hand.time.size)}


if __name__ == '__main__':
    main()
