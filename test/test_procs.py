"""The suite's child processes (test/procs.py): SIGINT at its default, the niceness asked for."""
import os
import signal
import sys
from test.procs import ProcessGroup, REALTIME_NICENESS

import pytest

SHOW = ('import os, signal; '
        'print(os.getpriority(os.PRIO_PROCESS, 0), signal.getsignal(signal.SIGINT) is '
        'signal.default_int_handler)')


def shown(group, name):
    child = group.start(name, [sys.executable, '-c', SHOW])
    assert child.wait(30) == 0, child.output_tail()
    niceness, handler = child.stdout().split()
    return int(niceness), handler == 'True'


@pytest.mark.parametrize('niceness', [0, 5, -10])
def test_children_get_the_niceness_and_the_default_sigint_handler(tmp_path, niceness):
    group = ProcessGroup(os.environ, tmp_path)
    group.niceness = niceness
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as under a background shell job
    try:
        got, handler = shown(group, 'show')
    finally:
        signal.signal(signal.SIGINT, previous)
        group.stop_all()
    allowed = niceness >= 0 or os.geteuid() == 0
    assert got == (niceness if allowed else os.getpriority(os.PRIO_PROCESS, 0))
    assert handler, 'SIGINT is ignored in the child'


@pytest.mark.realtime
def test_the_children_of_a_realtime_test_run_at_the_raised_priority(process_group):
    got, _ = shown(process_group, 'show')
    assert got == (REALTIME_NICENESS if os.geteuid() == 0 else 0)
