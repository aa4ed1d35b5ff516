"""
Progress on stderr: shown on a terminal, not in a pipe nor with --quiet.

The terminal is a pseudo-terminal; stdout is the same either way.
"""
import io
import os
import pty
import select
import subprocess
import sys
from test.cli.platoon_bags import write_simulated_bag
from test.core.scenarios import SCENARIO_DIR

from platoon_ros.cli.progress import (_Bar, ESTIMATE_AFTER_FRACTION, ESTIMATE_AFTER_S,
                                      estimated_rate)
import pytest

PLATOON = [sys.executable, '-m', 'platoon_ros.cli.main']
TIMEOUT_S = 120.0
TUNE = ['tune', 'paper_baseline', '--cost', 'g1', '--grid', '2', '--duration', '2']


def on_a_terminal(argv):
    """
    Run ``platoon ARGV`` with stderr on a pseudo-terminal.

    Returns (status, stdout, what the terminal showed).
    """
    master, slave = pty.openpty()
    child = subprocess.Popen(PLATOON + argv, stdout=subprocess.PIPE, stderr=slave,
                             stdin=subprocess.DEVNULL)
    os.close(slave)
    shown = b''
    try:
        while True:
            ready, _, _ = select.select([master], [], [], TIMEOUT_S)
            assert ready, f'platoon {" ".join(argv)} showed nothing for {TIMEOUT_S:g} s'
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the child closed the terminal: it exited
                break
            if not chunk:
                break
            shown += chunk
        out, _ = child.communicate(timeout=TIMEOUT_S)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        os.close(master)
    return child.returncode, out.decode(), shown.decode(errors='replace')


def piped(argv):
    """Run ``platoon ARGV`` with stdout and stderr in pipes; returns (status, stdout, stderr)."""
    done = subprocess.run(PLATOON + argv, capture_output=True, text=True, timeout=TIMEOUT_S,
                          stdin=subprocess.DEVNULL)
    return done.returncode, done.stdout, done.stderr


def test_tune_shows_its_runs_on_a_terminal_and_nothing_in_a_pipe():
    status, out, shown = on_a_terminal(TUNE)
    assert status == 0, shown
    assert '0/2 [' in shown and 'runs/s' in shown, shown
    piped_status, piped_out, piped_err = piped(TUNE)
    assert piped_status == 0 and 'runs' not in piped_err, piped_err
    assert piped_out == out, 'stdout is the same with and without progress'


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('progress') / 'bag'
    write_simulated_bag(path, SCENARIO_DIR / 'paper_delay.yaml', 1.0)
    return path


def test_report_counts_the_messages_it_reads_on_a_terminal(bag):
    status, out, shown = on_a_terminal(['report', str(bag)])
    assert status == 0, shown
    assert 'reading the bag' in shown and ' messages' in shown, shown


def test_quiet_shows_nothing_on_a_terminal(bag):
    status, out, shown = on_a_terminal(['report', str(bag), '--quiet'])
    assert status == 0 and 'head-to-tail' in out
    assert shown.strip() == '', shown


def test_an_estimate_waits_for_time_and_progress_after_the_first_step():
    first = (2, 100.0)  # 2 steps counted at 100 s, e.g. after a 14 s start-up
    assert estimated_rate(None, 0, 800, 100.0) == 0.0
    assert estimated_rate(first, 2, 800, 100.0 + ESTIMATE_AFTER_S + 60) == 0.0, 'nothing since'
    soon = ESTIMATE_AFTER_S / 2
    assert estimated_rate(first, 402, 800, 100.0 + soon) == 0.0, 'too soon'
    few = int(ESTIMATE_AFTER_FRACTION * 800) - 1
    assert estimated_rate(first, 2 + few, 800, 100.0 + ESTIMATE_AFTER_S) == 0.0, 'too few'
    assert estimated_rate(first, 202, 800, 110.0) == pytest.approx(20.0)  # from the first step
    assert estimated_rate(first, 52, None, 110.0) == pytest.approx(5.0)


def test_a_bar_shows_no_time_left_during_start_up():
    shown = io.StringIO()
    clock = [0.0]
    bar = _Bar(total=800, file=shown, mininterval=0, ncols=100)
    bar._time = lambda: clock[0]
    clock[0] = 14.0  # a start-up of 14 s, then the first two periods
    bar.update(2)
    bar.refresh()
    assert '<?' in shown.getvalue().rsplit('\r', 1)[-1]
    clock[0] = 24.0  # 200 periods in 10 s: 20 periods/s, 598 periods left
    bar.update(200)
    bar.refresh()
    assert '<00:29' in shown.getvalue().rsplit('\r', 1)[-1]
    bar.close()
