"""
Benchmark: the node graph in realtime mode at 1 kHz, on this machine.

Starts rig A's graph (identifier, controller, reference_generator, plant; optionally the
recorder) as processes on an isolated domain, lets it run, and prints what the nodes report on
/diagnostics: the plant's missed sample periods (the wire integrates over them), achieved
rate and worst period, the controller's missed samples and latency (receipt of a sample to its
command published). ``--criteria`` records the run (the recorder is added), analyses the bag
and prints the criteria beside the offline loop's for the same protocol and seconds (the
offline loop is the lockstep graph, bit for bit: test_nodes.py). Asserts nothing.
"""

import argparse
from pathlib import Path
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sma_laguerre_control import analysis
from sma_laguerre_control.nodes.graph import Graph


def main() -> None:
    """Run the graph and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--recorder', action='store_true', help='also record a bag')
    parser.add_argument('--domain-id', type=int, default=130)
    parser.add_argument('--profile', choices=('robust', 'paper'), default='robust')
    parser.add_argument('--criteria', action='store_true',
                        help='record, analyse, and compare with the offline loop')
    args = parser.parse_args()
    bag = Path(tempfile.mkdtemp(prefix='bench_realtime_')) / 'bag'
    if args.criteria:
        args.recorder = True
    latest = {}
    files = [Graph.config('single_wire')]
    if args.profile == 'paper':
        files.append(Graph.config('paper'))
    with Graph(args.domain_id, files) as graph:
        if args.recorder:
            graph.start('recorder', {'output': str(bag)})
        for name in ('identifier', 'controller', 'reference_generator', 'plant'):
            graph.start(name)
        context = Context()
        rclpy.init(context=context, domain_id=args.domain_id)
        node = rclpy.create_node('bench', context=context)

        def on_diagnostics(message):
            for status in message.status:
                latest[status.name] = {kv.key: kv.value for kv in status.values}
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        end = time.monotonic() + args.seconds
        worst_latency = 0.0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
            if 'controller' in latest:
                worst_latency = max(worst_latency,
                                    float(latest['controller']['latency max s']))
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    plant, controller = latest.get('plant', {}), latest.get('controller', {})
    samples = int(plant.get('samples', 0))
    missed = int(plant.get('missed samples', 0))
    print(f'realtime, rig A, {args.seconds:g} s{" with recorder" if args.recorder else ""}:')
    print(f'  plant: {samples} sample periods simulated, {samples - missed} published '
          f'({plant.get("achieved rate Hz")} per s), missed periods {missed} '
          f'({100 * missed / max(samples, 1):.2f} %), worst period '
          f'{float(plant.get("max period s", "nan")) * 1e3:.2f} ms')
    print(f'  controller: {controller.get("samples")} commands, missed samples '
          f'{controller.get("missed samples")}, latency mean '
          f'{float(controller.get("latency mean s", "nan")) * 1e6:.0f} us (last second), '
          f'worst seen {worst_latency * 1e6:.0f} us')
    if args.criteria:
        compare(bag, args.seconds, args.profile)


def compare(bag: Path, seconds: float, profile: str) -> None:
    """Print the realtime bag's criteria beside the offline loop's."""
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


if __name__ == '__main__':
    main()
