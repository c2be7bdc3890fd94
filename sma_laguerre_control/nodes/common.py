"""
What every node of the package shares: QoS profiles, parameters, diagnostics, main().

QoS (README, "Topics and QoS", says why):

- ``SAMPLE_QOS`` for joint_states, voltage_command, voltage_left/right, laguerre_weights,
  reference_stamped and recorder/progress: reliable, keep last 100, volatile. Lockstep runs
  need every sample and a bag must hold every sample; on loopback reliable costs little. The
  depth covers a subscriber whose middleware thread lags by up to 100 messages on a loaded
  machine (the lockstep nodes never lag by more than one sample, and the lockstep plant
  waits for a recorder that falls ``recorder_window`` samples behind, so a keep-last history
  never overwrites a message someone still needs). A best-effort subscriber (rqt,
  plotjuggler) is still compatible.
- ``REFERENCE_QOS`` for reference subscriptions: reliable, volatile, depth 10, so that
  ``ros2 topic pub`` (reliable, volatile) matches; the reference_generator offers transient
  local (``LATCHED_QOS``) so late subscribers that ask for it get the last value.
- /clock: reliable, depth 1 (rclpy's time source subscribes best effort, which matches).
- /diagnostics: reliable, depth 10.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
import faulthandler
import math
import os
import signal
import sys
import threading
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult)
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

SAMPLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
REFERENCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE)
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE)

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


class ConfigurationError(Exception):
    """A node cannot start with its parameters; the message says which and why."""


@dataclass(frozen=True)
class Param:
    """One parameter: declared once, with its description and range."""

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    """Read-only parameters are set at start (command line or YAML) and never after."""

    def descriptor(self) -> ParameterDescriptor:
        """Return the ROS descriptor of the parameter."""
        descriptor = ParameterDescriptor(name=self.name, description=self.description,
                                         read_only=self.read_only)
        if isinstance(self.default, bool):
            descriptor.type = ParameterType.PARAMETER_BOOL
        elif isinstance(self.default, int):
            descriptor.type = ParameterType.PARAMETER_INTEGER
            if self.low is not None:
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=1)]
        elif isinstance(self.default, float):
            descriptor.type = ParameterType.PARAMETER_DOUBLE
            if self.low is not None:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
        elif isinstance(self.default, str):
            descriptor.type = ParameterType.PARAMETER_STRING
        elif isinstance(self.default, list):
            descriptor.type = (ParameterType.PARAMETER_DOUBLE_ARRAY
                               if not self.default or isinstance(self.default[0], float)
                               else ParameterType.PARAMETER_STRING_ARRAY)
        if self.choices:
            descriptor.additional_constraints = 'one of: ' + ', '.join(self.choices)
        return descriptor


SHARED = (
    Param('sample_rate', 1000.0, 'sample rate, Hz (paper: 1 kHz)', 1.0, 10000.0, read_only=True),
    Param('time_mode', 'realtime',
          'realtime: wall clock; lockstep: simulated time on /clock, one sample at a time',
          choices=('realtime', 'lockstep'), read_only=True),
)
"""Parameters every node on the sample stream needs: set once for all (the /** of config/)."""


def stamp_nanoseconds(stamp: Any) -> int:
    """Return a builtin_interfaces/Time as integer nanoseconds (model ticks use these)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class ParameterizedNode(Node):
    """
    A node whose parameters are declared from ``Param`` lists and checked when set.

    A batch of changes (``ros2 param set``, ``set_parameters_atomically``, a YAML load) is
    validated on the *merged* values: the values in force, overlaid with the whole batch; so
    a pair that only works together (voltage_min 4 with voltage_max 5 over [0, 3]) is
    accepted, and a pair that does not is refused. Only an accepted batch is applied, after
    rclpy has stored it (its post-set callback), so that a refused batch changes nothing: not
    the parameters, not the objects the node runs. rclpy itself enforces the types, ranges
    and read-only flags.

    ``checks`` are functions of the merged values that return the reason a batch is refused,
    or None. ``on_change`` maps a run-time-changeable parameter to a function that applies
    its new value (``values`` already holds the whole batch when it runs).
    """

    def __init__(self, name: str, params: Sequence[Param],
                 defaults: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
                 **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._params: dict[str, Param] = {}
        self.on_change: dict[str, Callable[[Any], None]] = {}
        self.checks: list[Callable[[Mapping[str, Any]], str | None]] = []
        self.values: dict[str, Any] = {}
        if defaults is None:
            self.declare(params)
        else:  # the first parameter chooses the defaults of the others (control_profile)
            self.declare(params[:1])
            chosen = defaults(self.values)
            self.declare([replace(p, default=chosen[p.name]) if p.name in chosen else p
                          for p in params[1:]])
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)

    def declare(self, params: Sequence[Param]) -> None:
        """Declare parameters (from overrides, else defaults) and check them."""
        for p in params:
            try:
                declared = self.declare_parameter(p.name, p.default, p.descriptor())
            except (InvalidParameterTypeException, InvalidParameterValueException) as error:
                raise ConfigurationError(f'parameter {p.name}: {error}') from None
            reason = self._check(p, declared.value)
            if reason:
                raise ConfigurationError(f'parameter {p.name}: {reason}')
            self._params[p.name] = p
            self.values[p.name] = declared.value

    def check_values(self) -> None:
        """Run ``checks`` on the declared values; raise ConfigurationError with the reason."""
        for check in self.checks:
            reason = check(self.values)
            if reason:
                raise ConfigurationError(reason)

    @staticmethod
    def _check(p: Param, value: Any) -> str | None:
        if p.choices and value not in p.choices:
            return f'{value!r} is not one of {", ".join(p.choices)}'
        if isinstance(value, float) and not math.isfinite(value):
            return f'{value!r} is not a finite number'
        return None

    def _on_set(self, parameters: list[rclpy.parameter.Parameter]) -> SetParametersResult:
        """Validate a batch on the merged values; apply nothing (see _post_set)."""
        merged = dict(self.values)
        for parameter in parameters:
            p = self._params.get(parameter.name)
            if p is None:
                continue  # not one of ours (use_sim_time) or being declared
            reason = self._check(p, parameter.value)
            if reason is None and not p.read_only and parameter.name not in self.on_change:
                reason = 'this parameter cannot change while the node runs'
            if reason:
                return SetParametersResult(successful=False,
                                           reason=f'{parameter.name}: {reason}')
            merged[parameter.name] = parameter.value
        for check in self.checks:
            reason = check(merged)
            if reason:
                names = ', '.join(p.name for p in parameters)
                return SetParametersResult(successful=False,
                                           reason=f'{names}: {reason}; nothing changed')
        return SetParametersResult(successful=True)

    def _post_set(self, parameters: list[rclpy.parameter.Parameter]) -> None:
        """Apply an accepted batch: first all values, then each change."""
        changed = [p for p in parameters if p.name in self._params]
        for parameter in changed:
            self.values[parameter.name] = parameter.value
        for parameter in changed:
            apply = self.on_change.get(parameter.name)
            if apply is not None:
                apply(parameter.value)


class Diagnostics:
    """
    Publish one DiagnosticStatus of a node on /diagnostics at 1 Hz of wall time.

    ``report`` returns (level, message, {key: value}); values are formatted here, once a
    second, never in the 1 kHz paths.
    """

    def __init__(self, node: Node, report: Callable[[], tuple[bytes, str, dict[str, Any]]],
                 period: float = 1.0) -> None:
        self._node = node
        self._report = report
        self._name = f'{node.get_name()}'
        self._hardware = node.get_fully_qualified_name()
        self._publisher = node.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
        self._timer = wall_timer(node, period, self.publish)

    def publish(self) -> None:
        """Publish the node's status now."""
        level, message, values = self._report()
        status = DiagnosticStatus(level=level, name=self._name, message=message,
                                  hardware_id=self._hardware)
        status.values = [KeyValue(key=k, value=_format(v)) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def stamp_seconds(stamp: Any) -> float:
    """Return a builtin_interfaces/Time as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


_STOP = threading.Event()
"""Set by SIGINT or SIGTERM (see main_for); the node loops end at their next spin."""


def _request_stop(signum: int, _frame: Any) -> None:
    _STOP.set()


def stop_requested() -> bool:
    """Return True once SIGINT or SIGTERM has arrived or ROS has been shut down."""
    return _STOP.is_set() or not rclpy.ok()


def spin_once(executor: SingleThreadedExecutor, timeout: float) -> bool:
    """
    Spin once; return False once a stop is requested (SIGINT, SIGTERM or shutdown).

    A shutdown by another thread can land between the check and the wait; the error rclpy then
    raises means "stop", not a failure.
    """
    if stop_requested():
        return False
    try:
        executor.spin_once(timeout_sec=timeout)
    except Exception:  # noqa: B902 (RCLError is not importable as a public name)
        if rclpy.ok():
            raise
        return False
    return True


@contextmanager
def executor_for(node: Node) -> Iterator[SingleThreadedExecutor]:
    """Yield a single-threaded executor spinning ``node``; shut it down on the way out."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        yield executor
    finally:
        executor.shutdown(timeout_sec=1.0)


def spin(node: Node) -> None:
    """Spin until a stop is requested, with a loop that SIGINT and SIGTERM can end."""
    with executor_for(node) as executor:
        while spin_once(executor, 0.1):
            pass


def usage(node_class: type[Node], params: Sequence[Param]) -> str:
    """Return the ``--help`` text of a node: its description and its parameters."""
    module = sys.modules[node_class.__module__]
    lines = [(module.__doc__ or '').strip(), '', 'parameters (--ros-args -p name:=value):']
    for p in params:
        bounds = f' [{p.low:g}, {p.high:g}]' if p.low is not None else ''
        choices = f' {{{", ".join(p.choices)}}}' if p.choices else ''
        access = ' (read-only)' if p.read_only else ''
        lines.append(f'  {p.name} = {p.default!r}{bounds}{choices}{access}: {p.description}')
    return '\n'.join(lines)


TEARDOWN_LIMIT = 5.0
"""Wall time the node's teardown (destroy_node, shutdown) may take before the process exits."""


def main_for(node_class: type[Node], args: Sequence[str] | None = None) -> int:
    """
    Run a node until SIGINT or SIGTERM; return the process exit code.

    The signals only set a flag that the node's loop polls (every 0.1 s at most); the loop then
    returns, the node is destroyed (the recorder closes its bag) and ROS is shut down, all on
    the main thread. rclpy's own handlers are not installed: they shut the context down from a
    thread of their own while the main thread may be taking a message, and a recorder stopped
    that way in the middle of a run died of SIGSEGV (once in CI, exit code -11).

    The teardown may take ``TEARDOWN_LIMIT`` s. On a loaded machine rclpy's
    ``destroy_node`` was seen to hang in the middleware for good (twice, in
    ``Node.destroy_node``: the stacks that Graph.stop's SIGUSR1 wrote to the log), after the
    node had done its work and the recorder had closed its bag. Then the process says so on
    stderr, writes every thread's stack, and exits with its code anyway.
    """
    argv = sys.argv[1:] if args is None else list(args)
    if argv and argv[0] in ('-h', '--help'):
        print(usage(node_class, getattr(node_class, 'PARAMS', ())))
        return 0
    faulthandler.enable()  # a crash in the middleware prints the Python stack to the log
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # so does a hang (Graph.stop)
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 1  # until the node has run and stopped as it should (an exception keeps it)
    try:
        node = node_class()
        runner = getattr(node, 'run', None)
        if runner is not None:
            runner()
        else:
            spin(node)
        code = 0
    except ExternalShutdownException:
        code = 0
    except ConfigurationError as error:
        print(f'{node_class.__name__}: {error}', file=sys.stderr)
        code = 2
    finally:
        _teardown(node, code)
    return code


def _teardown(node: Node | None, code: int) -> None:
    """Destroy the node and shut ROS down; exit with ``code`` if that hangs."""
    def give_up() -> None:
        print(f'teardown still running after {TEARDOWN_LIMIT:g} s (rclpy/middleware); '
              f'exiting with code {code}', file=sys.stderr, flush=True)
        faulthandler.dump_traceback(all_threads=True)
        os._exit(code)

    watchdog = threading.Timer(TEARDOWN_LIMIT, give_up)
    watchdog.daemon = True
    watchdog.start()
    try:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        watchdog.cancel()


def wall_timer(node: Node, period: float, callback: Callable[[], None]) -> Any:
    """
    Create a timer on the steady (wall) clock, whatever the node's use_sim_time.

    For what must go on while simulated time waits: diagnostics, watchdogs, discovery, and
    repeats a late subscriber needs.
    """
    return node.create_timer(period, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


def weights_layout(message: Any, order: int) -> None:
    """
    Label a Float64MultiArray for laguerre_weights: data = [t, c_0 .. c_(N-1)].

    Float64MultiArray has no header, so ``layout.data_offset = 1`` skips one leading element,
    which carries the time (s, the joint_states stamp) of the sample the weights were
    identified from; dimension 0, labelled ``laguerre_weight``, holds the N weights. Generic
    consumers that honour data_offset read the weights alone.
    """
    from std_msgs.msg import MultiArrayDimension
    message.layout.dim = [MultiArrayDimension(label='laguerre_weight', size=order, stride=order)]
    message.layout.data_offset = 1
    message.data = [0.0] * (order + 1)


def read_weights(message: Any) -> tuple[float, Sequence[float]]:
    """Return (sample time s, weights) of a laguerre_weights message (see weights_layout)."""
    offset = message.layout.data_offset
    data = message.data
    stamp = float(data[0]) if offset >= 1 else math.nan
    return stamp, data[offset:]
