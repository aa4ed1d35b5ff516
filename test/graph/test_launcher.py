"""
How ``platoon run`` starts its processes (platoon_ros/graph/launcher.py).

Each in a session of its own, the session at the niceness of the thread that started it (Linux
autogroups).
"""
import os
from pathlib import Path
import subprocess
import sys
from test.procs import session_niceness
import threading

from platoon_ros.graph.launcher import share_niceness
import pytest

pytestmark = pytest.mark.skipif(not Path('/proc/self/autogroup').is_file(),
                                reason='this kernel has no autogroups')


def started_at(niceness):
    """
    Start a child in a new session from a thread at ``niceness`` and share it.

    :return: ``(child, what share_niceness returned)``; the child exits when its stdin closes.
    """
    started = {}

    def start():
        os.setpriority(os.PRIO_PROCESS, 0, niceness)  # this thread only (Linux)
        child = subprocess.Popen([sys.executable, '-c', 'import sys; sys.stdin.read()'],
                                 stdin=subprocess.PIPE, start_new_session=True)
        started['child'], started['shared'] = child, share_niceness(child.pid)

    thread = threading.Thread(target=start)
    thread.start()
    thread.join()
    return started['child'], started['shared']


def test_a_new_session_gets_the_niceness_of_the_thread_that_started_it():
    child, shared = started_at(7)  # raising the niceness needs no privilege
    try:
        assert shared
        assert session_niceness(child.pid) == 7
    finally:
        child.communicate(timeout=30)


def test_at_niceness_0_the_session_is_left_as_it_starts():
    child, shared = started_at(0)
    try:
        assert not shared
        assert session_niceness(child.pid) == 0
    finally:
        child.communicate(timeout=30)
