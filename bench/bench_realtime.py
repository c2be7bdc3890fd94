"""
Benchmark: the node graph in realtime mode at 1 kHz, on this machine.

Starts rig A's graph (identifier, controller, reference_generator, plant; optionally the
recorder) as processes on an isolated domain, lets it run, and prints what the nodes report on
/diagnostics: the plant's late ticks and worst period, the controller's missed samples and
latency (receipt of a sample to its command published). Asserts nothing.
"""

import argparse
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sma_laguerre_control.graph import Graph


def main() -> None:
    """Run the graph and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--recorder', action='store_true', help='also record a bag')
    parser.add_argument('--domain-id', type=int, default=130)
    parser.add_argument('--profile', choices=('robust', 'paper'), default='robust')
    args = parser.parse_args()
    latest = {}
    files = [Graph.config('single_wire')]
    if args.profile == 'paper':
        files.append(Graph.config('paper'))
    with Graph(args.domain_id, files) as graph:
        if args.recorder:
            graph.start('recorder', {'output': f'/tmp/bench_realtime_{time.time():.0f}'})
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
    late = int(plant.get('late samples', 0))
    print(f'realtime, rig A, {args.seconds:g} s{" with recorder" if args.recorder else ""}:')
    print(f'  plant: {samples} samples ({samples / args.seconds:.0f} per s), late ticks '
          f'(> 1.5 ms) {late} ({100 * late / max(samples, 1):.2f} %), worst period '
          f'{float(plant.get("max period s", "nan")) * 1e3:.2f} ms')
    print(f'  controller: {controller.get("samples")} commands, missed samples '
          f'{controller.get("missed samples")}, latency mean '
          f'{float(controller.get("latency mean s", "nan")) * 1e6:.0f} us (last second), '
          f'worst seen {worst_latency * 1e6:.0f} us')


if __name__ == '__main__':
    main()
