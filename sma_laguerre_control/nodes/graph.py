"""
Start the node graph as separate processes, isolated, without ros2 launch.

Where ros2 launch exists, launch/*.launch.py start the same graph. Here (and in the tests,
and for ``make demo``) ``Graph`` starts each executable with ``--ros-args``, the rig's
parameter file from config/, and per-node overrides, on a ROS domain of its own with
localhost-only discovery, optionally in a namespace (one graph per actuator, side by side on
one domain), and stops them with SIGINT (then SIGKILL if one hangs).
ROS-free: it only runs processes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, IO

from ..resources import package_directory

RIG_NODES = {
    'single_wire': ('recorder', 'identifier', 'controller', 'reference_generator', 'plant'),
    'antagonistic': ('recorder', 'identifier', 'controller', 'antagonistic_split',
                     'reference_generator', 'plant'),
    'hand': ('recorder', 'identifier', 'controller', 'antagonistic_split',
             'reference_generator', 'plant'),
}
"""The executables of each rig's graph, in start order (the plant last)."""


def executable(name: str) -> str:
    """
    Return the path of one of the package's executables by its short name (``controller``).

    The console script ``sma-<name>`` (dashes for underscores): next to this Python, or on
    PATH.
    """
    script = 'sma-' + name.replace('_', '-')
    beside = Path(sys.executable).parent / script
    if beside.exists():
        return str(beside)
    found = shutil.which(script)
    if found is None:
        raise FileNotFoundError(f'executable {script!r} not found; install the package first')
    return found


def _plain(value: Any) -> Any:
    """Return a parameter value as YAML can write it (numpy scalars and arrays, tuples)."""
    if hasattr(value, 'tolist'):  # numpy scalars and arrays
        return value.tolist()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def isolated_environment(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Return an environment with its own ROS domain and localhost-only discovery."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env


class Graph:
    """
    A set of node processes sharing a domain.

    Parameters
    ----------
    domain_id:
        The ROS domain of the graph (0-101 or 215-232 with Fast DDS's default ports).
    params_file:
        A parameter file for every node (e.g. config/single_wire.yaml), several (applied in
        order, a later one overriding: e.g. the rig's, then config/paper.yaml), or None.
    log_dir:
        Where each process's output goes (``<name>.log``); None: discarded.
    namespace:
        The namespace of every node (``/w1``: ``-r __ns:=/w1``, so that the relative topics
        are ``/w1/joint_states``, ...); empty: the root namespace. The sections of config/
        name their nodes in any namespace (``/**/plant``).

    """

    def __init__(self, domain_id: int,
                 params_file: str | os.PathLike[str] | Sequence[str | os.PathLike[str]]
                 | None = None, log_dir: str | os.PathLike[str] | None = None,
                 namespace: str = '') -> None:
        if namespace and (not namespace.startswith('/') or namespace.endswith('/')):
            raise ValueError(f'namespace {namespace!r}: absolute, without a trailing slash '
                             "('/w1'), or empty for the root")
        self.namespace = namespace
        self.env = isolated_environment(domain_id)
        if params_file is None:
            self.params_files: list[str] = []
        elif isinstance(params_file, (str, os.PathLike)):
            self.params_files = [os.fspath(params_file)]
        else:
            self.params_files = [os.fspath(path) for path in params_file]
        self.log_dir = Path(log_dir) if log_dir else None
        self.processes: dict[str, subprocess.Popen] = {}
        self.recorders: set[str] = set()
        """The labels of the processes that run a recorder (``stop`` stops them last)."""
        self._logs: list[IO[bytes]] = []
        self._scratch: tempfile.TemporaryDirectory | None = None

    @staticmethod
    def config(rig: str) -> Path:
        """Return a packaged parameter file (config/<name>.yaml: a rig's, or 'paper')."""
        return package_directory('config', f'{rig}.yaml') / f'{rig}.yaml'

    def command(self, name: str, params: Mapping[str, Any] | None = None,
                node_name: str | None = None, label: str | None = None) -> list[str]:
        """
        Return the command line of one node.

        The overrides go into a parameter file of their own, for this node by its fully
        qualified name (``_overrides``), given after the others. A ``-p`` override applies to
        every node (``/**``), and rclpy lets a node's own entry in a file win over it, so
        ``-p scale:=1.0`` would lose to the ``/**/reference_generator: scale: 0.5`` of
        config/antagonistic.yaml. ``node_name`` renames the node (``-r __node:=``): it then
        gets the ``/**`` values of the files, not the sections of the name it had.
        """
        command = [executable(name), '--ros-args', *self._remaps()]
        for path in self.params_files:
            command += ['--params-file', path]
        if params:
            command += ['--params-file', str(self._overrides(label or name, node_name or name,
                                                             params))]
        if node_name:
            command += ['-r', f'__node:={node_name}']
        return command

    def _remaps(self) -> list[str]:
        """Return the remapping arguments of the graph's namespace (none for the root)."""
        return ['-r', f'__ns:={self.namespace}'] if self.namespace else []

    def _overrides(self, label: str, node_name: str, params: Mapping[str, Any]) -> Path:
        """
        Write a node's overrides as a parameter file; return its path.

        The section is the node's fully qualified name (``/w1/plant``, ``/plant``): no file of
        config/ has it, so it comes after their sections, and rclpy applies the sections that
        match a node in the order they first appear (not the most specific last): it wins over
        ``/**`` and ``/**/plant``. (A bare ``plant`` would reach only the root's plant.)
        """
        import yaml
        if self.log_dir is not None:
            folder = self.log_dir
        else:
            if self._scratch is None:
                self._scratch = tempfile.TemporaryDirectory(prefix='sma_graph_')
            folder = Path(self._scratch.name)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f'{label}.params.yaml'
        values = {key: _plain(value) for key, value in params.items()}
        section = f'{self.namespace}/{node_name}'
        path.write_text(yaml.safe_dump({section: {'ros__parameters': values}}))
        return path

    def start(self, name: str, params: Mapping[str, Any] | None = None,
              label: str | None = None) -> subprocess.Popen:
        """Start one node process."""
        label = label or name
        if name == 'recorder':
            self.recorders.add(label)
        return self._spawn(self.command(name, params, label=label), label)

    def _spawn(self, command: list[str], label: str) -> subprocess.Popen:
        """Start a process logging to ``<label>.log``; keep it as ``self.processes[label]``."""
        if self.log_dir:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out: Any = open(self.log_dir / f'{label}.log', 'wb')  # noqa: SIM115 (kept open)
            self._logs.append(out)
        else:
            out = subprocess.DEVNULL
        process = subprocess.Popen(command, env=self.env, stdout=out, stderr=subprocess.STDOUT)
        self.processes[label] = process
        return process

    def start_composed(self, nodes: Mapping[str, Mapping[str, Any] | None],
                       label: str = 'composed') -> subprocess.Popen:
        """
        Start several nodes in one process (``nodes.composed``): {name: overrides or None}.

        Each node's overrides go into a parameter file of their own for it by name, as with
        ``start``; the process is ``self.processes[label]``; the nodes are in the graph's
        namespace.
        """
        if 'recorder' in nodes:
            self.recorders.add(label)
        command = [executable('composed'), *nodes, '--ros-args', *self._remaps()]
        for path in self.params_files:
            command += ['--params-file', path]
        for name, params in nodes.items():
            if params:
                command += ['--params-file', str(self._overrides(name, name, params))]
        return self._spawn(command, label)

    def wait(self, label: str, timeout: float) -> int:
        """Wait for one process to exit; return its exit code."""
        return self.processes[label].wait(timeout=timeout)

    def stop(self, labels: Sequence[str] | None = None, sig: int = signal.SIGINT,
             timeout: float = 20.0) -> dict[str, int]:
        """
        Signal processes (all by default), wait for them, kill any that hang; exit codes.

        The recorders go last: the others first stop and wait until their subscribers have
        acknowledged what they published (``process.delivered``), and a recorder then takes
        all of it from its middleware before it closes the bag, so that a bag ends with what
        the graph published, however loaded the machine. One that hangs gets SIGUSR1 first:
        the nodes then write every thread's Python stack to their log (faulthandler), so that
        the hang can be told from the log. (``ros2 launch`` stops every node at once: there the
        recorder's drain alone takes what reached it.)
        """
        chosen = list(labels or self.processes)
        first = [label for label in chosen if label not in self.recorders]
        codes = self._stop(first, sig, timeout)
        codes.update(self._stop([label for label in chosen if label in self.recorders], sig,
                                timeout))
        return {label: codes[label] for label in chosen}

    def _stop(self, chosen: Sequence[str], sig: int, timeout: float) -> dict[str, int]:
        """Signal these processes, wait for them, kill any that hang; exit codes."""
        for label in chosen:
            if self.processes[label].poll() is None:
                self.processes[label].send_signal(sig)
        codes = {}
        deadline = time.monotonic() + timeout
        for label in chosen:
            process = self.processes[label]
            try:
                codes[label] = process.wait(timeout=max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                process.send_signal(signal.SIGUSR1)  # the nodes print their stacks to the log
                time.sleep(0.5)
                process.kill()
                codes[label] = process.wait()
        return codes

    def log_tail(self, label: str, lines: int = 40) -> str:
        """Return the last lines of one process's log ('' without a log directory)."""
        if self.log_dir is None:
            return ''
        path = self.log_dir / f'{label}.log'
        if not path.exists():
            return ''
        text = path.read_bytes().decode(errors='replace')
        return '\n'.join(text.splitlines()[-lines:])

    def failures(self, codes: Mapping[str, int]) -> str:
        """Describe the processes that exited with a code other than 0, with their logs."""
        return '\n'.join(f'{label} exited with {code}:\n{self.log_tail(label)}'
                         for label, code in codes.items() if code != 0)

    def close(self) -> None:
        """Stop everything still running and close the logs."""
        running = [label for label, p in self.processes.items() if p.poll() is None]
        if running:
            self.stop(running)
        for log in self._logs:
            log.close()
        if self._scratch is not None:
            self._scratch.cleanup()
            self._scratch = None

    def __enter__(self) -> 'Graph':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
