"""
Progress on stderr: shown on a terminal, not in a pipe nor with --quiet.

The terminal is a pseudo-terminal; stdout is the same either way.
"""
import os
import pty
import select
import subprocess
import sys
from test.cli.platoon_bags import write_simulated_bag
from test.core.scenarios import SCENARIO_DIR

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
