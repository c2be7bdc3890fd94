"""The process frame of the nodes (nodes/process.py), run in the test process itself."""

import gc

from rclpy.node import Node
from sma_laguerre_control.nodes.process import main_for_all


def test_what_the_nodes_are_made_of_is_frozen_out_of_the_garbage_collector():
    """A full collection while the nodes run looks only at what was made since they started."""
    seen = {}

    class Runner(Node):
        def __init__(self):
            super().__init__('process_test_runner')
            self.kept = [object() for _ in range(1000)]  # made at start: frozen

        def run(self, others):
            seen['frozen'] = gc.get_freeze_count()
            seen['mine'] = any(x is self.kept for x in gc.get_objects())

    gc.unfreeze()
    try:
        assert main_for_all([Runner], ['process_test', '--ros-args']) == 0
    finally:
        gc.unfreeze()
    assert seen['frozen'] > 1000
    assert not seen['mine']  # the node's list is no longer tracked by the collections


def test_realtime_scheduling_sets_the_calling_thread_or_says_why_not():
    """SCHED_FIFO for the thread that asks (and what it starts); 0 leaves it alone."""
    import os
    import threading

    from sma_laguerre_control.nodes.process import realtime_scheduling
    seen = {}

    def ask(priority):
        seen[priority] = (realtime_scheduling(priority), os.sched_getscheduler(0))
    for priority in (0, 30):
        thread = threading.Thread(target=ask, args=(priority,))
        thread.start()
        thread.join()
    assert seen[0] == (('the normal scheduler (realtime_priority 0)', None), os.SCHED_OTHER)
    (what, refused), policy = seen[30]
    if refused is None:  # root or CAP_SYS_NICE (CI runs as root)
        assert what == 'SCHED_FIFO 30' and policy == os.SCHED_FIFO
    else:
        assert what == 'the normal scheduler' and policy == os.SCHED_OTHER
        assert 'SCHED_FIFO 30 refused' in refused and 'rtprio' in refused
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # this thread was never touched


def test_realtime_scheduling_without_the_privilege_is_refused_with_a_reason():
    """An unprivileged process (rtprio limit 0) keeps the normal scheduler and is told why."""
    import os
    import resource

    import pytest

    from sma_laguerre_control.nodes.process import realtime_scheduling
    if os.geteuid() != 0 and resource.getrlimit(resource.RLIMIT_RTPRIO)[0] > 0:
        pytest.skip('this user may set SCHED_FIFO (an rtprio limit) and cannot drop it')
    read, write = os.pipe()
    child = os.fork()
    if child == 0:  # the child: drop root (and any rtprio limit), ask, say, leave
        try:
            resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
            if os.geteuid() == 0:
                os.setgid(65534)
                os.setuid(65534)  # nobody: no CAP_SYS_NICE
            answer = f'{realtime_scheduling(40)!r} {os.sched_getscheduler(0)}'
            os.write(write, answer.encode())
        finally:
            os._exit(0)
    os.close(write)
    os.waitpid(child, 0)
    with os.fdopen(read) as pipe:
        answer = pipe.read()
    assert answer.startswith(repr(('the normal scheduler', 'SCHED_FIFO 40 refused (Operation not '
                                   'permitted): allow it with an rtprio limit'))[:-2])
    assert answer.endswith(f' {os.SCHED_OTHER}')
