"""
``platoon rejoin RUN_DIR NODE``.

The command line of a node of a run, refused where it cannot work.
"""
import json
import subprocess
import sys
from test.procs import wait_until

from platoon_ros.cli.common import CliError
from platoon_ros.cli.rejoin import node_command
from platoon_ros.graph.launcher import processes_whose_command
import pytest
import yaml


def run_dir(tmp_path, mode='realtime', composed=False):
    """
    Return a run directory as the launcher leaves it.

    With vehicle_3.vehicle's parameter file.
    """
    params = tmp_path / 'params' / 'vehicle_3.vehicle.yaml'
    params.parent.mkdir(parents=True)
    params.write_text(
        yaml.safe_dump({'/**': {
            'ros__parameters': {
                'mode': mode,
                'run_id': 'abc',
                'index': 3
            }
        }}))
    argv = [
        sys.executable, '-m', 'platoon_ros.nodes.vehicle', '--ros-args', '--params-file',
        str(params)
    ]
    (tmp_path / 'commands.json').write_text(
        json.dumps({
            'domain_id': 17,
            'composed': composed,
            'nodes': {
                'vehicle_3.vehicle': argv,
                'plant': ['x']
            }
        }))
    return tmp_path, argv


@pytest.mark.parametrize('node', ['vehicle_3.vehicle', '/vehicle_3/vehicle'])
def test_the_command_and_domain_of_the_node(tmp_path, node):
    directory, argv = run_dir(tmp_path)
    command, env, parameters = node_command(directory, node)
    assert command == argv and env['ROS_DOMAIN_ID'] == '17'
    assert parameters['mode'] == 'realtime'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


@pytest.mark.parametrize('kwargs,node,words', [
    ({}, 'vehicle_9.vehicle',
     'no node vehicle_9.vehicle; expected one of plant, vehicle_3.vehicle'),
    ({
        'composed': True
    }, 'vehicle_3.vehicle', 'a composed run'),
    ({
        'mode': 'lockstep'
    }, 'vehicle_3.vehicle', 'a lockstep run: only a realtime run'),
])
def test_refused_with_a_clear_message(tmp_path, kwargs, node, words):
    directory, _ = run_dir(tmp_path, **kwargs)
    with pytest.raises(CliError, match=words):
        node_command(directory, node)


def test_refused_without_a_run_directory(tmp_path):
    with pytest.raises(CliError, match='no commands.json: not the run directory of a platoon run'):
        node_command(tmp_path, 'vehicle_3.vehicle')


def test_refused_while_the_node_still_runs(tmp_path):
    directory, argv = run_dir(tmp_path)
    params = argv[-1]
    sleeper = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)', params])
    try:
        # Until the child has exec'd, its command line is still this process's.
        wait_until(lambda: sleeper.pid in processes_whose_command(lambda args: params in args),
                   10.0, 'the sleeper to show its command line')
        with pytest.raises(
                CliError,
                match=rf'vehicle_3.vehicle is still running \(pid [0-9, ]*\b{sleeper.pid}\b'):
            node_command(directory, 'vehicle_3.vehicle')
    finally:
        sleeper.kill()
        sleeper.wait()
