"""
Benchmark: the node graph in realtime mode at 1 kHz, on this machine.

Starts rig A's graph (identifier, controller, reference_generator, plant; with ``--recorder``
the recorder too), or with ``--rig hand`` the hand's (config/hand.yaml: five joints, ten
wires, the antagonistic_split too), on an isolated domain, lets the plant run ``--seconds``
of wall time (its ``duration``), and prints:

- the plant's late ticks (a timer firing that found more than one sample period elapsed) and
  missed periods (the periods it integrated over without publishing a sample), achieved rate
  and worst period, from its final /diagnostics;
- the controller's missed samples and latency (receipt of a sample to its command published);
- with the recorder: the samples in the bag against the samples the plant published (a gap
  in the bag's sample stamps that the plant did not miss is a sample the recorder lost);
- CPU per process (user + system time over the run, in % of one core): per node with
  ``--processes separate``, and the whole graph's.

``--processes``: ``separate`` (one process per node, as ``ros2 run``), ``composed`` (all in one
process on one executor), or ``plant-apart`` (the plant alone, the others composed).
``--criteria`` records the run, analyses the bag and prints the criteria beside the offline
loop's for the same protocol and seconds. Asserts nothing. ``--json FILE`` also writes the
figures to FILE (bench/common.py).
"""

import argparse
import os
from pathlib import Path
import tempfile
import time

import common
from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sma_laguerre_control.contract import header_stamp, nanoseconds
from sma_laguerre_control.nodes.graph import Graph, RIG_NODES

NODES = ('recorder', 'identifier', 'controller', 'reference_generator', 'plant')
TICKS = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid):
    """Return a process's user + system CPU time so far, s (None once it is gone)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICKS


def bag_samples(bag):
    """Return the joint_states sample stamps in a bag, ns, sorted (read raw: any joints)."""
    from rosbags.highlevel import AnyReader
    stamps = []
    with AnyReader([bag]) as reader:
        wanted = [c for c in reader.connections if c.topic == '/joint_states']
        for _, _, raw in reader.messages(connections=wanted):
            stamp = header_stamp(bytes(raw))
            if stamp is not None:
                stamps.append(nanoseconds(*stamp))
    return sorted(stamps)


def main() -> None:
    """Run the graph and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--recorder', action='store_true', help='also record a bag')
    parser.add_argument('--processes', choices=('separate', 'composed', 'plant-apart'),
                        default='separate')
    parser.add_argument('--domain-id', type=int, default=130)
    parser.add_argument('--profile', choices=('robust', 'paper'), default='robust')
    parser.add_argument('--rig', choices=('single_wire', 'hand'), default='single_wire',
                        help="rig A's graph, or the hand's (five joints, ten wires)")
    parser.add_argument('--criteria', action='store_true',
                        help='record, analyse, and compare with the offline loop')
    common.add_json_option(parser)
    args = parser.parse_args()
    started = common.now()
    folder = Path(tempfile.mkdtemp(prefix='bench_realtime_'))
    bag = folder / 'bag'
    if args.criteria:
        args.recorder = True
        if args.rig != 'single_wire':
            parser.error('--criteria: rig A only')
    latest = {}
    files = [Graph.config(args.rig)]
    if args.profile == 'paper':
        files.append(Graph.config('paper'))
    graph_nodes = NODES if args.rig == 'single_wire' else RIG_NODES[args.rig]
    nodes = {name: {} for name in graph_nodes if args.recorder or name != 'recorder'}
    if args.recorder:
        nodes['recorder'] = {'output': str(bag)}
    nodes['plant'] = {'duration': args.seconds}
    with Graph(args.domain_id, files, log_dir=folder / 'logs') as graph:
        context = Context()
        rclpy.init(context=context, domain_id=args.domain_id)
        node = rclpy.create_node('bench', context=context)

        def on_diagnostics(message):
            for status in message.status:
                latest[status.name] = {kv.key: kv.value for kv in status.values}
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def spin(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
        others = {name: params for name, params in nodes.items() if name != 'plant'}
        if args.processes == 'composed':
            plant = graph.start_composed(nodes, label='composed')
        else:
            if args.processes == 'separate':
                for name, params in others.items():
                    graph.start(name, params)
            else:
                graph.start_composed(others, label='others')
            spin(3.0)  # the others up and discovered before the plant's first sample
            plant = graph.start('plant', nodes['plant'])
        start_cpu = {label: cpu_seconds(p.pid) for label, p in graph.processes.items()}
        start = time.monotonic()
        worst_latency = 0.0
        cpu, sampled = dict(start_cpu), start
        while plant.poll() is None:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() - sampled > 0.5:  # the last reading before a process ends
                sampled = time.monotonic()
                now = {label: cpu_seconds(p.pid) for label, p in graph.processes.items()}
                cpu.update({label: value for label, value in now.items() if value is not None})
            if 'controller' in latest:
                worst_latency = max(worst_latency,
                                    float(latest['controller']['latency max s']))
        spin(0.3)  # the plant's final /diagnostics
        wall = sampled - start
        graph.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    plant_status, controller = latest.get('plant', {}), latest.get('controller', {})
    samples = int(plant_status.get('samples', 0))
    missed = int(plant_status.get('missed samples', 0))
    late = int(plant_status.get('late samples', 0))
    ticks = samples - missed
    rig = 'rig A' if args.rig == 'single_wire' else 'the hand (5 joints, 10 wires)'
    print(f'realtime, {rig}, {args.seconds:g} s{" with recorder" if args.recorder else ""}, '
          f'{args.processes}:')
    print(f'  plant: {samples} sample periods, {ticks} published '
          f'({plant_status.get("achieved rate Hz")} per s); late ticks {late} '
          f'({100 * late / max(ticks, 1):.3f} %), missed periods {missed} '
          f'({100 * missed / max(samples, 1):.3f} %), worst period '
          f'{float(plant_status.get("max period s", "nan")) * 1e3:.2f} ms')
    print(f'  controller: {controller.get("samples")} commands, missed samples '
          f'{controller.get("missed samples")}, latency mean '
          f'{float(controller.get("latency mean s", "nan")) * 1e6:.0f} us (last second), '
          f'worst seen {worst_latency * 1e6:.0f} us')
    cpu_percent = {label: 100 * (cpu[label] - start_cpu[label]) / wall
                   for label in cpu if cpu[label] is not None and start_cpu[label] is not None}
    total = sum(cpu_percent.values())
    print('  CPU over the run (% of one core): ' + ', '.join(
        f'{label} {value:.0f}' for label, value in cpu_percent.items())
        + f'; the graph {total:.0f}')
    results = {
        'seconds': args.seconds, 'processes': args.processes, 'recorder': args.recorder,
        'profile': args.profile, 'rig': args.rig, 'cpu_percent_total': total,
        'plant': {'sample_periods': samples, 'published': ticks,
                  'achieved_rate_hz': number(plant_status.get('achieved rate Hz')),
                  'late_ticks': late, 'late_ticks_percent': 100 * late / max(ticks, 1),
                  'missed_periods': missed,
                  'missed_periods_percent': 100 * missed / max(samples, 1),
                  'worst_period_ms': number(plant_status.get('max period s'), 1e3),
                  'scheduling': plant_status.get('scheduling')},
        'controller': {'commands': count(controller.get('samples')),
                       'missed_samples': count(controller.get('missed samples')),
                       'latency_mean_us': number(controller.get('latency mean s'), 1e6),
                       'latency_worst_us': worst_latency * 1e6},
        'cpu_percent_of_one_core': cpu_percent}
    if args.recorder:
        stamps = bag_samples(bag)
        span = round((stamps[-1] - stamps[0]) * 1e-6) + 1 if stamps else 0
        lost = span - len(stamps) - missed
        print(f'  recorder: {len(stamps)} samples in the bag of {ticks} published; '
              f'{span - len(stamps)} gaps in its span of {span} periods, of which the plant '
              f'missed {missed}: {max(lost, 0)} lost by the recorder')
        results['bag'] = {'samples': len(stamps), 'published': ticks,
                          'span_periods': span, 'gaps': span - len(stamps),
                          'lost': max(lost, 0)}
    if args.criteria:
        results['criteria'] = compare(bag, args.seconds, args.profile)
    common.write_json(args.json, 'realtime', started, results)


def number(value: str | None, scale: float = 1.0) -> float | None:
    """Return a diagnostics value as a number times scale (None if absent or not a number)."""
    try:
        return float(value) * scale if value is not None else None
    except ValueError:
        return None


def count(value: str | None) -> int | None:
    """Return a diagnostics value as an integer (None if absent or not a number)."""
    figure = number(value)
    return None if figure is None else round(figure)


def compare(bag: Path, seconds: float, profile: str) -> dict[str, dict[str, float | int]]:
    """Print the realtime bag's criteria beside the offline loop's; return them."""
    from sma_laguerre_control import analysis
    from sma_laguerre_control.experiments import runs as ex
    signals = analysis.read_bag(bag)
    start = signals.time[0]
    realtime = analysis.means(analysis.steps(signals.time - start, signals.reference,
                                             signals.output))
    offline = ex.run(ex.Spec('bench', 'A N=5 Hp=3', profile=profile, duration=seconds)).means
    print(f'  bag: {signals.time.size} samples; criteria MO / MST / MSSE / MOS:')
    for name, m in (('realtime', realtime), ('offline (= lockstep)', offline)):
        print(f'    {name:22s} {m.MO:.3f} / {m.MST:.3f} / {m.MSSE:.3f} / {m.MOS:.3f} '
              f'({m.unsettled} not settled)')
    print(f'  MSSE difference {realtime.MSSE - offline.MSSE:+.3f} percentage points')
    return {name: {'MO_percent': m.MO, 'MST_s': m.MST, 'MSSE_percent': m.MSSE,
                   'MOS_percent': m.MOS, 'unsettled': m.unsettled}
            for name, m in (('realtime', realtime), ('offline', offline))}


if __name__ == '__main__':
    main()
