"""
Every process of a run ends in bounded time, also when its DDS teardown never returns.

platoon_ros.nodes.shutdown: a teardown that blocks is left behind and the process exits with the
status it had decided; the launcher's stop escalates SIGINT, SIGTERM, SIGKILL. The blocking
teardowns are forced from outside the product: a wrapper that replaces ``destroy_node``, and a
``sitecustomize`` module on ``PYTHONPATH`` that does it in every process of a ``platoon run``.
"""
import json
import os
import signal
import subprocess
import sys
from test.cli.test_run_graph import PLATOON
from test.nodes.test_node_shutdown import topic_has_publisher
from test.procs import wait_until
import textwrap
import threading
import time

from platoon_ros.graph import launcher
from platoon_ros.graph.launcher import processes_whose_command
from platoon_ros.nodes import shutdown
from platoon_ros.nodes.shutdown import HARD_EXIT_AFTER_S, TEARDOWN_TIMEOUT_S
import pytest

#: Replaces a teardown by one that never returns.
NEVER = 'def never(*args, **kwargs):\n    threading.Event().wait()\n'


def test_a_teardown_that_returns_or_raises_is_waited_for(monkeypatch):
    monkeypatch.setattr(shutdown, 'abandoned', [])
    done = []
    assert shutdown.within(lambda: done.append(1), 'a teardown', timeout_s=5.0) is True
    assert done == [1]
    with pytest.raises(RuntimeError, match='middleware'):
        shutdown.within(lambda: (_ for _ in ()).throw(RuntimeError('middleware')), 'a teardown')
    assert shutdown.abandoned == []
    assert shutdown.exit_status(4) == 4


def test_a_teardown_that_never_returns_is_left_after_its_deadline(monkeypatch, capsys):
    monkeypatch.setattr(shutdown, 'abandoned', [])
    release = threading.Event()
    started = time.monotonic()
    assert shutdown.within(release.wait, 'the test teardown', timeout_s=0.3) is False
    took = time.monotonic() - started
    release.set()
    assert 0.3 <= took < 0.3 + HARD_EXIT_AFTER_S
    assert shutdown.abandoned == ['the test teardown']
    assert 'the test teardown did not end within 0.3 s' in capsys.readouterr().err


def test_a_bad_deadline_is_refused_naming_it():
    with pytest.raises(ValueError, match='timeout_s: expected a number of seconds > 0'):
        shutdown.within(lambda: None, 'a teardown', timeout_s=0)


def test_a_process_whose_teardown_blocks_prints_what_it_decided_and_exits_with_its_status():
    script = ('import threading\nfrom platoon_ros.nodes import shutdown\n'
              "shutdown.within(threading.Event().wait, 'a DDS teardown', timeout_s=0.5)\n"
              "print('the summary')\nshutdown.exit_status(3)\nprint('never printed')\n")
    started = time.monotonic()
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=30.0)
    assert done.returncode == 3, done.stderr
    assert done.stdout == 'the summary\n'
    assert 'a DDS teardown did not end within 0.5 s' in done.stderr
    assert time.monotonic() - started < 20.0


def test_the_launcher_kills_a_process_that_ignores_sigint_and_sigterm():
    stubborn = subprocess.Popen(
        [sys.executable, '-c', 'import signal, time\n'
         'for s in (signal.SIGINT, signal.SIGTERM):\n    signal.signal(s, signal.SIG_IGN)\n'
         'print("ignoring", flush=True)\ntime.sleep(600)\n'],
        stdout=subprocess.PIPE, start_new_session=True, text=True)
    try:
        assert stubborn.stdout.readline() == 'ignoring\n'
        started = time.monotonic()
        launcher._stop([stubborn], 0.5)
        took = time.monotonic() - started
        assert stubborn.poll() == -signal.SIGKILL
        assert took < 0.5 + 2 * launcher.TERM_TIMEOUT_S + 1.0
    finally:
        stubborn.kill()
        stubborn.wait()
        stubborn.stdout.close()


@pytest.mark.slow
def test_a_node_whose_destroy_never_returns_exits_0_within_the_bound(process_group,
                                                                     rclpy_context):
    wrapper = ('import sys, threading\nfrom platoon_ros.nodes import vehicle\n' + NEVER
               + 'vehicle.VehicleNode.destroy_node = never\nvehicle.main()\n')
    child = process_group.start('vehicle', [
        sys.executable, '-c', wrapper, '--ros-args', '-r', '__ns:=/vehicle_1', '-p', 'index:=1'])
    topic_has_publisher(rclpy_context, '/vehicle_1/model')
    sent = time.monotonic()
    child.send_signal(signal.SIGINT)
    assert child.wait(TEARDOWN_TIMEOUT_S + HARD_EXIT_AFTER_S + 20.0) == 0, child.output_tail()
    took = time.monotonic() - sent
    assert took < TEARDOWN_TIMEOUT_S + 10.0, f'{took:.1f} s after SIGINT'
    assert 'the DDS teardown of its nodes did not end within' in child.stderr()
    assert 'Traceback' not in child.stderr()


def write_sitecustomize(directory):
    """Write a ``sitecustomize`` that makes the vehicles' destroy and the monitor's close block."""
    directory.mkdir()
    (directory / 'sitecustomize.py').write_text(
        '"""Test only: the vehicles\' destroy_node and the run monitor\'s close block."""\n'
        'import threading\n' + NEVER + textwrap.dedent("""\
        from platoon_ros.graph import monitor
        from platoon_ros.nodes import vehicle
        vehicle.VehicleNode.destroy_node = never
        monitor.RunMonitor.close = never
        """))


@pytest.mark.slow
def test_platoon_run_whose_teardowns_never_return_prints_its_summary_and_exits_in_time(
        process_group, tmp_path):
    hooks = tmp_path / 'hooks'
    write_sitecustomize(hooks)
    env = {'PYTHONPATH': os.pathsep.join(
        [str(hooks), *filter(None, [os.environ.get('PYTHONPATH')])])}
    run_dir, summary = tmp_path / 'run', tmp_path / 'summary.json'
    run = process_group.start('run', PLATOON + [
        'run', 'compare_base', '--duration', '1', '--composed', '--run-dir', str(run_dir),
        '--json', str(summary), '--quiet'], env=env)
    container_log = run_dir / 'logs' / 'composed.log'

    def said(path, words):
        return path.exists() and words in path.read_text(errors='replace')
    wait_until(lambda: said(container_log, 'did not end within') or run.popen.poll() is not None,
               240.0, 'the container leaving its teardown behind')
    assert said(container_log, 'did not end within'), run.output_tail(40)
    node_left = time.monotonic()
    wait_until(lambda: "the run monitor's DDS teardown did not end" in run.stderr()
               or run.popen.poll() is not None, 60.0, 'the monitor leaving its teardown behind')
    monitor_left = time.monotonic()
    assert run.wait(20.0) == 0, run.output_tail(40)
    exited = time.monotonic()
    assert "the run monitor's DDS teardown did not end within" in run.stderr()
    assert monitor_left - node_left < launcher.STOP_TIMEOUT_S + TEARDOWN_TIMEOUT_S + 15.0
    assert exited - monitor_left < 10.0
    assert 'min gap (m)' in run.stdout() and 'real-time factor' in run.stdout()
    assert json.loads(summary.read_text())['collision'] is False
    assert processes_whose_command(lambda args: any(str(run_dir) in arg for arg in args)) == []
    assert 'Traceback' not in run.stderr() + container_log.read_text(errors='replace')
