"""test.machine: which failed calibration is measured again."""
import subprocess
import sys
from test.machine import _teardown_hung


def test_only_a_process_ended_by_the_bounded_teardowns_hard_exit_is_a_hung_teardown():
    # A teardown that holds the interpreter lock in C (a regular expression that backtracks for
    # minutes, as a DDS teardown stuck in rclpy's C code does): faulthandler's hard exit ends it.
    hung = subprocess.run([sys.executable, '-c', (
        'import re\n'
        'from platoon_ros.nodes import shutdown\n'
        'shutdown.HARD_EXIT_AFTER_S = 0.2\n'
        "shutdown.within(lambda: re.match(r'(a+)+$', 'a' * 40 + 'b'), 'a teardown', "
        'timeout_s=0.1)\n')], capture_output=True, text=True, timeout=60, check=False)
    assert hung.returncode == 1 and _teardown_hung(hung.stderr), hung.stderr
    assert not _teardown_hung('Traceback (most recent call last):\n  ...\nValueError: pace')
    assert not _teardown_hung('platoon: the run monitor did not end within 5 s; leaving')
