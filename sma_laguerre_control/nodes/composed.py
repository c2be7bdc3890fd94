"""
Several of the package's nodes in one process, on one executor (manual composition).

``composed recorder identifier controller reference_generator plant --ros-args
--params-file config/single_wire.yaml`` runs those nodes as one process: the same node
classes, names, parameters, topics and services as when each runs alone (``ros2 run``), on one
EventsExecutor that the plant's loop drives. Messages between them still go through the
middleware (rclpy has no intra-process transport), but no sample waits for another process to
be scheduled, so a lockstep run takes less wall time than with separate processes
(docs/benchmarks.md), bit for bit the same samples. ``make demo`` runs its graph composed
(``make demo PROCESSES=separate`` starts each node as a process of its own). Parameters apply
per node name, as from a parameter file; a ``__node:=`` remapping would rename every node of
the process, so it is not for this. The process ends when the plant does (its
``duration``), or at SIGINT or SIGTERM; exit code 2 for a node name it does not know, or for a
node's bad parameter.
"""

from __future__ import annotations

import importlib
import sys

from .process import main_for_all

NODES = {
    'plant': 'plant:PlantNode',
    'identifier': 'identifier:IdentifierNode',
    'controller': 'controller:ControllerNode',
    'antagonistic_split': 'antagonistic_split:AntagonisticSplitNode',
    'reference_generator': 'reference_generator:ReferenceGeneratorNode',
    'recorder': 'recorder:RecorderNode',
}
"""The nodes that can share a process: name -> module:class in nodes/."""


def node_class(name: str) -> type:
    """Return the class of a node of ``NODES``."""
    module, _, attribute = NODES[name].partition(':')
    return getattr(importlib.import_module(f'{__package__}.{module}'), attribute)


def main(args: list[str] | None = None) -> int:
    """Run the nodes named before ``--ros-args`` in one process; 2 for a bad name."""
    argv = sys.argv[1:] if args is None else list(args)
    cut = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    names, ros = argv[:cut], argv[cut:]
    if not names or names[0] in ('-h', '--help'):
        print(__doc__.strip() + '\n\nnodes: ' + ', '.join(NODES))
        return 0 if names else 2
    unknown = [name for name in names if name not in NODES]
    if unknown or len(set(names)) != len(names):
        what = f'unknown node(s) {", ".join(unknown)}' if unknown else 'a node named twice'
        print(f'composed: {what}; the nodes are {", ".join(NODES)}', file=sys.stderr)
        return 2
    return main_for_all([node_class(name) for name in names], ['composed', *ros])


if __name__ == '__main__':
    sys.exit(main())
