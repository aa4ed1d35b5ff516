"""
What the commands leave on the machine: nothing in the temp directory, nothing in ``~/.ros``.

run (recording), report, play, record, check and compare --ros, each as a user starts it: with a
HOME and a TMPDIR of the test's own and no ROS_LOG_DIR, on the test's leased ROS domain
(``ROS_DOMAIN_ID``, so that no run leases a domain from the test's empty temp directory, which
other runs on the machine do not see; test/cli/test_ros_env.py checks that the last lease removes
the leases' directory). Afterwards the temp directory is empty and HOME has no ``.ros``.
"""
import signal
import sys
from test.cli.test_check import PAPER_NODE
from test.cli.test_run_graph import PLATOON
from test.procs import wait_until

import pytest

pytestmark = pytest.mark.slow

#: Longest wait for one command (s, wall): a 1 s lockstep run starts 12 processes.
COMMAND_TIMEOUT_S = 300.0


def test_no_command_leaves_anything_in_the_temp_directory_or_in_home(process_group, tmp_path):
    home, temp, work = tmp_path / 'home', tmp_path / 'tmp', tmp_path / 'work'
    for directory in (home, temp, work):
        directory.mkdir()
    env = {'HOME': str(home), 'TMPDIR': str(temp), 'ROS_LOG_DIR': None, 'ROS_HOME': None}

    def platoon(name, *argv):
        child = process_group.start(name, PLATOON + list(argv), env=env, cwd=work)
        assert child.wait(COMMAND_TIMEOUT_S) == 0, child.output_tail(30)
        return child

    platoon('run', 'run', 'paper_delay', '--duration', '1', '--record', 'bag', '--json',
            'run.json')
    platoon('report', 'report', 'bag', '--json', 'report.json')
    recorder = process_group.start('record', PLATOON + ['record', '--output', 'live'], env=env,
                                   cwd=work)
    wait_until(lambda: 'recording into' in recorder.stdout() or not recorder.running(), 60,
               f'the recorder to start\n{recorder.output_tail()}')
    platoon('play', 'play', 'bag', '--rate', '10')  # what the recorder records
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(30) == 0, recorder.output_tail()
    assert (work / 'live' / 'metadata.yaml').is_file(), recorder.output_tail()
    platoon('check', 'check', '--scenarios', 'no_delay', '--duration', '1', '--out', 'check',
            '--', sys.executable, str(PAPER_NODE))
    platoon('compare', 'compare', 'compare_car', '--controllers', 'paper', '--delays', '0',
            '--duration', '1', '--ros', '--out', 'compare')
    assert sorted(p.name for p in temp.iterdir()) == [], 'left in the temp directory'
    assert not (home / '.ros').exists(), sorted(str(p) for p in (home / '.ros').rglob('*'))
