"""Running a node as a process: signals, the spin loop, main(), a teardown that cannot hang."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
import faulthandler
import gc
import os
import signal
import sys
import threading
from time import monotonic
from typing import Any, cast

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from .parameters import ConfigurationError
from .schema import usage


_STOP = threading.Event()
"""Set by SIGINT or SIGTERM (see main_for); the node loops end at their next spin."""


def _request_stop(signum: int, _frame: Any) -> None:
    _STOP.set()


def stop_requested() -> bool:
    """
    Return True once SIGINT or SIGTERM has arrived or ROS has been shut down.

    ``main_for_all`` has the context set the flag at its shutdown, so that this is one flag
    test per spin: asking ``rclpy.ok()`` each time is a call into rcl, and a composed lockstep
    run spins several times per sample.
    """
    return _STOP.is_set() or (not _WATCHED and not rclpy.ok())


_WATCHED = False
"""Whether the default context sets ``_STOP`` at its shutdown (``main_for_all``)."""


def spin_once(executor: SingleThreadedExecutor, timeout: float) -> bool:
    """
    Spin once; return False once a stop is requested (SIGINT, SIGTERM or shutdown).

    A shutdown by another thread can land between the check and the wait; the error rclpy then
    raises means "stop", not a failure.
    """
    return _spin(executor.spin_once, timeout)


def spin_until(executor: Any, future: Future, timeout: float) -> bool:
    """
    Spin until ``future`` is done or ``timeout`` s pass; False once a stop is requested.

    Every event that comes in the meantime is run without coming back to Python between
    them; the callback that completes the future ends the spin. A shutdown is "stop", as in
    ``spin_once``.
    """
    return _spin(executor.spin_until_future_complete, future, timeout)


def _spin(spin: Callable[..., Any], *args: Any) -> bool:
    """Call an executor's spin with ``args``, unless stopped; False once a stop is requested."""
    if stop_requested():
        return False
    try:
        spin(*args)
    except Exception:  # noqa: B902 (RCLError is not importable as a public name)
        if rclpy.ok():
            raise
        return False
    return True


EXECUTORS = ('events', 'single')
"""``SMA_EXECUTOR``: rclpy's EventsExecutor (the default) or its SingleThreadedExecutor."""


def events_executor() -> bool:
    """
    Return whether the nodes spin on rclpy's EventsExecutor (``SMA_EXECUTOR``, default events).

    *Decision*: the EventsExecutor (rclpy.experimental, C++) takes much less CPU per message
    than the SingleThreadedExecutor, and the lockstep graph runs faster on it
    (docs/benchmarks.md), to the same samples bit for bit (test_nodes).
    ``SMA_EXECUTOR=single`` goes back to the SingleThreadedExecutor, should the experimental
    one misbehave somewhere.
    """
    choice = os.environ.get('SMA_EXECUTOR', 'events')
    if choice not in EXECUTORS:
        raise ConfigurationError(f'SMA_EXECUTOR must be one of {", ".join(EXECUTORS)}, got '
                                 f'{choice!r}')
    return choice == 'events'


@contextmanager
def executor_for(node: Node, others: Sequence[Node] = (),
                 events: bool = True) -> Iterator[Any]:
    """
    Yield one executor spinning ``node`` and ``others``; shut it down on the way out.

    The EventsExecutor unless ``events`` is False (a node that needs a guard condition, which
    the EventsExecutor does not take) or ``SMA_EXECUTOR=single``.
    """
    if events and events_executor():
        from rclpy.experimental import EventsExecutor
        executor: Any = EventsExecutor()
    else:
        executor = SingleThreadedExecutor()
    for each in (node, *others):
        executor.add_node(each)
    try:
        yield executor
    finally:
        executor.shutdown(timeout_sec=1.0)


def spin(nodes: Sequence[Node]) -> None:
    """Spin until a stop is requested, with a loop that SIGINT and SIGTERM can end."""
    with executor_for(nodes[0], nodes[1:]) as executor:
        while spin_once(executor, 0.1):
            pass


TEARDOWN_LIMIT = 5.0
"""Wall time the node's teardown (destroy_node, shutdown) may take before the process exits."""
ACK_LIMIT = 1.0
"""Wall time a stopping process waits for its reliable subscribers to acknowledge what it
published (a subscriber that is gone never does: this only bounds the wait)."""


def main_for(node_class: type[Node], args: Sequence[str] | None = None) -> int:
    """Run a node until SIGINT or SIGTERM; return the process exit code (``main_for_all``)."""
    argv = sys.argv[1:] if args is None else list(args)
    if argv and argv[0] in ('-h', '--help'):
        description = sys.modules[node_class.__module__].__doc__ or ''
        print(usage(description, getattr(node_class, 'PARAMS', ())))
        return 0
    return main_for_all((node_class,), args)


def main_for_all(node_classes: Sequence[type[Node]], args: Sequence[str] | None = None) -> int:
    """
    Run nodes in this process on one executor until SIGINT or SIGTERM; return the exit code.

    The node that has a ``run`` method (the plant) drives the executor, which spins the others
    too (manual composition: ``nodes.composed``); without one, the executor spins them all.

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

    Once the nodes are made, what the process holds so far (rclpy, numpy, the nodes: some
    hundred thousand objects) is frozen out of the garbage collector (``gc.freeze``): a full
    collection then looks only at what was made since; a full collection of the startup's
    objects would take longer than several 1 kHz periods of a realtime plant.
    """
    faulthandler.enable()  # a crash in the middleware prints the Python stack to the log
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # so does a hang (Graph.stop)
    _STOP.clear()  # (a process runs this once; a test may run it again)
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    # rclpy takes a list only (a tuple raises TypeError); the callers pass a list or None.
    rclpy.init(args=cast('list[str] | None', args),
               signal_handler_options=SignalHandlerOptions.NO)
    global _WATCHED
    rclpy.get_default_context().on_shutdown(_STOP.set)
    _WATCHED = True
    nodes: list[Node] = []
    code = 1  # until the nodes have run and stopped as they should (an exception keeps it)
    making = node_classes[0]
    try:
        for making in node_classes:
            nodes.append(making())  # type: ignore[call-arg]  # the node classes take no argument
        gc.collect()
        gc.freeze()
        runners = [node for node in nodes if hasattr(node, 'run')]
        if runners:
            others = [node for node in nodes if node is not runners[0]]
            runners[0].run(others)  # type: ignore[attr-defined]
        else:
            spin(nodes)
        code = 0
    except ExternalShutdownException:
        code = 0
    except ConfigurationError as error:
        print(f'{making.__name__}: {error}', file=sys.stderr)
        code = 2
    finally:
        _teardown(nodes, code)
        _WATCHED = False
    return code


def _teardown(nodes: Sequence[Node], code: int) -> None:
    """Destroy the nodes (the last made first) and shut ROS down; exit with ``code`` on a hang."""
    def give_up() -> None:
        print(f'teardown still running after {TEARDOWN_LIMIT:g} s (rclpy/middleware); '
              f'exiting with code {code}', file=sys.stderr, flush=True)
        faulthandler.dump_traceback(all_threads=True)
        os._exit(code)

    watchdog = threading.Timer(TEARDOWN_LIMIT, give_up)
    watchdog.daemon = True
    watchdog.start()
    try:
        delivered(nodes)
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        watchdog.cancel()


def delivered(nodes: Sequence[Node], limit: float = ACK_LIMIT) -> bool:
    """
    Wait until every reliable subscriber has acknowledged what the nodes published; True if so.

    A node that stops, its last samples or commands published, lets its subscribers have
    them: an acknowledged message is in the subscriber's middleware history, where a recorder
    stopped after it still takes it (``RecorderNode.close``). Bounded by ``limit`` s in all.
    """
    deadline = monotonic() + limit
    for node in nodes:
        for publisher in list(node.publishers):
            left = deadline - monotonic()
            try:
                if left <= 0.0 or not publisher.wait_for_all_acked(Duration(seconds=left)):
                    return False
            except Exception:  # noqa: B902 (rclpy raises RCLError, InvalidHandle: a stop)
                return False
    return True


def realtime_scheduling(priority: int) -> tuple[str, str | None]:
    """
    Put the calling thread under SCHED_FIFO at ``priority`` (1-99; 0: leave it as it is).

    Return (what the thread runs under, why not, or None). Threads it creates afterwards
    inherit the policy (Linux). Refused without the privilege (root, CAP_SYS_NICE, or an
    ``rtprio`` limit in /etc/security/limits.conf, as ros2_control's realtime threads need);
    the thread then stays under the normal scheduler, and the caller says so.
    """
    if priority <= 0:
        return 'the normal scheduler (realtime_priority 0)', None
    if not hasattr(os, 'sched_setscheduler'):
        return 'the normal scheduler', 'this system has no sched_setscheduler'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as error:
        return 'the normal scheduler', (f'SCHED_FIFO {priority} refused ({error.strerror}): '
                                        'allow it with an rtprio limit (docs/nodes.md, '
                                        '"Realtime scheduling")')
    return f'SCHED_FIFO {priority}', None


def wall_timer(node: Node, period: float, callback: Callable[[], None]) -> Any:
    """
    Create a timer on the steady (wall) clock, whatever the node's use_sim_time.

    For what must go on while simulated time waits: diagnostics, watchdogs, discovery, and
    repeats a late subscriber needs.
    """
    return node.create_timer(period, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))
