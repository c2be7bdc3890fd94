"""
The main job (``make demo``): the paper-style step protocol on a simulated rig, over ROS 2.

Starts the nodes on an isolated ROS domain with localhost-only discovery (recorder,
identifier, controller, [antagonistic_split,] reference_generator, plant), runs the protocol
in lockstep, records a bag under runs/, stops everything with SIGINT, then reads the bag back
and prints the tracking per step. ``--processes composed`` (the default) runs the nodes in one
process on one executor (``composed``: about three times faster, the same samples bit for
bit); ``separate`` runs each as a process of its own, as ``ros2 run`` does.

``--profile`` robust (the default) or paper (the article's settings: config/paper.yaml after
the rig's file). ``--rig`` a shipped rig (single_wire, antagonistic) or any rig file: its kind
picks the graph and config/<kind>.yaml, the plant runs the file, and with the robust profile
the rig-dependent settings are ``tune``'s for it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from datetime import datetime
import os
from pathlib import Path
import sys
import time
from typing import Any

from . import analyze, common as cli
from ..experiments.tuning import tune_rig
from ..nodes.graph import Graph, RIG_NODES
from ..scenario.files import ScenarioError
from ..scenario.references import load_reference
from ..scenario.rigs import load_rig


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = cli.Parser(prog='demo', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--rig', default='single_wire', metavar='NAME_OR_FILE',
                        help='a rig in sim/rigs (single_wire, antagonistic) or a rig file')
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
        args = parse_args(argv)
    except cli.UsageError as error:
        return cli.fail('demo', error)
    try:
        rig = cli.load_rig(args.rig)
        args.runs.mkdir(parents=True, exist_ok=True)
    except ScenarioError as error:
        return cli.fail('demo', error)
    except OSError as error:
        return cli.fail('demo', f'--runs {args.runs}: {error.strerror or error}')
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
                       '--model-period', repr(tuned['model_period'])]
        if rig.path.resolve() != load_rig(rig.kind).path.resolve():  # config/ has the shipped
            shared.update(laguerre_time_constant=tuned['laguerre_time_constant'],
                          model_period=tuned['model_period'], static_gain=tuned['static_gain'])
            print('demo: tuned for this rig: '
                  + ', '.join(f'{k} {v:g}' for k, v in tuned.items()))
    listeners = 4  # joint_states subscribers: recorder, identifier, controller, reference
    start = time.monotonic()
    with Graph(args.domain_id, files, log_dir=run / 'logs') as graph:
        nodes = {}
        for name in RIG_NODES[rig.kind]:
            params = dict(shared)
            if name == 'recorder':
                params.update(output=str(bag), use_sim_time=True)
            elif name == 'plant':
                params.update(rig=str(rig.path), duration=float(duration),
                              wait_for_subscribers=listeners, start_delay=0.5)
            nodes[name] = params
        if args.processes == 'composed':
            graph.start_composed(nodes, label='plant')  # one process: it ends with the plant
        else:
            for name, params in nodes.items():
                graph.start(name, params)
        last = start
        while graph.processes['plant'].poll() is None:
            time.sleep(0.5)
            if time.monotonic() - last >= 30.0:
                last = time.monotonic()
                print(f'  ... running, {last - start:.0f} s', flush=True)
            if any(p.poll() not in (None, 0) for label, p in graph.processes.items()
                   if label != 'plant'):
                print('demo: a node died; see its log in', run / 'logs', file=sys.stderr)
                break
        codes = graph.stop()  # an exited process keeps its exit code; a running one gets SIGINT
    elapsed = time.monotonic() - start
    failed = {label: code for label, code in codes.items() if code != 0}
    print(f'{duration:g} s simulated in {elapsed:.0f} s of wall time; exit codes: '
          + ', '.join(f'{label} {code}' for label, code in codes.items()))
    if failed or not bag.exists():
        print(f'demo: failed ({failed}); logs in {run / "logs"}', file=sys.stderr)
        print(graph.failures(codes), file=sys.stderr)
        return 1
    print(f'analyze {bag}:', flush=True)
    return analyze.main([str(bag), *model_args])


if __name__ == '__main__':
    sys.exit(main())
