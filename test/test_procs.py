"""
The suite's child processes (test/procs.py): SIGINT at its default, the niceness of the test.

And test.cli.test_run_graph.unless_invalid, which repeats a realtime run once if it ended INVALID.
"""
import os
import signal
import sys
from test.cli.test_run_graph import unless_invalid
from test.procs import ProcessGroup, REALTIME_NICENESS, session_niceness

import pytest

SHOW = ('import os, signal; '
        'print(os.getpriority(os.PRIO_PROCESS, 0), signal.getsignal(signal.SIGINT) is '
        'signal.default_int_handler)')


def shown(group, name):
    """Return the niceness of a child of ``group`` and whether Python handles its SIGINT."""
    child = group.start(name, [sys.executable, '-c', SHOW])
    assert child.wait(30) == 0, child.output_tail()
    niceness, handler = child.stdout().split()
    return int(niceness), handler == 'True'


def test_children_get_python_s_sigint_handler_also_when_pytest_ignores_sigint(tmp_path):
    group = ProcessGroup(os.environ, tmp_path)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as under a background shell job
    try:
        _, handler = shown(group, 'show')
    finally:
        signal.signal(signal.SIGINT, previous)
        group.stop_all()
    assert handler, 'SIGINT is ignored in the child'


@pytest.mark.realtime
def test_a_realtime_test_and_its_children_run_at_the_raised_priority(process_group):
    expected = REALTIME_NICENESS if os.geteuid() == 0 else 0
    assert os.getpriority(os.PRIO_PROCESS, 0) == expected
    assert shown(process_group, 'show')[0] == expected
    # The child's session too, once start() returns: Linux shares the CPU out by session first
    # (autogroups).
    child = process_group.start('autogroup', [sys.executable, '-c', 'import time; time.sleep(60)'])
    assert session_niceness(child.pid) in (expected, None)


def test_the_children_of_other_tests_run_at_the_test_s_priority(process_group):
    assert shown(process_group, 'show')[0] == os.getpriority(os.PRIO_PROCESS, 0)


def exiting(group, status):
    """Return a ``start(attempt)`` for unless_invalid whose run ``attempt`` exits ``status[i]``."""
    def start(attempt):
        return group.start(f'run_{attempt}',
                           [sys.executable, '-c', f'raise SystemExit({status[attempt]})'])
    return start


@pytest.mark.parametrize('status, ended', [((0,), (0, 0)), ((1,), (1, 0)), ((5, 0), (0, 1))])
def test_a_run_is_repeated_only_if_it_ended_invalid(process_group, status, ended):
    child, attempt = unless_invalid(exiting(process_group, status), lambda child: child.wait(30))
    assert (child.popen.returncode, attempt) == ended
    assert sorted(process_group.children) == [f'run_{i}' for i in range(len(status))]


def test_a_second_invalid_run_fails_the_test_with_both_runs(process_group):
    with pytest.raises(AssertionError, match='INVALID twice; the first run:'):
        unless_invalid(exiting(process_group, (5, 5)), lambda child: child.wait(30))
