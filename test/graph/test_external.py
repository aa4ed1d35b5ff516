"""
``platoon run --external K``: a vehicle node that is not platoon_ros's takes follower K's place.

The external node (test/cli/external_paper_node.py) is written from docs/controller_contract.md
alone and started from the command line ``platoon run`` prints, as a user would.
"""
import json
from pathlib import Path
import shlex
import sys
from test.cli.test_run_graph import plant_record, PLATOON, RUN_TIMEOUT_S, scenario_file
from test.procs import wait_until

import numpy as np
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.launcher import processes_whose_command
import pytest

pytestmark = pytest.mark.slow

PAPER_NODE = Path(__file__).parents[1] / 'cli' / 'external_paper_node.py'
EXAMPLE = Path(__file__).resolve().parents[2] / 'examples' / 'platoon_cacc'
#: The start of the command line ``platoon run --external`` prints for the user's node.
COMMAND_PREFIX = 'ros2 run YOUR_PACKAGE YOUR_EXECUTABLE '


def printed_ros_args(child):
    """Return the ``--ros-args ...`` of the command line printed for the external node."""
    def find():
        for line in child.stdout().splitlines():
            if line.strip().startswith(COMMAND_PREFIX):
                return shlex.split(line.strip()[len(COMMAND_PREFIX):])
        return None

    def still_running():
        if child.popen.poll() is not None:
            pytest.fail(child.output_tail(40))
    return wait_until(find, 60.0, 'the external vehicle command line on stdout',
                      step=still_running)


def start_external_run(process_group, tmp_path, path, *options, node=(), name='run'):
    """
    ``platoon run PATH --external 3`` and, once it says how, the node ``node`` (argv) as vehicle 3.

    Returns both children.
    """
    run_dir = tmp_path / name
    run = process_group.start(name, PLATOON + [
        'run', str(path), '--external', '3', '--run-dir', str(run_dir),
        '--json', str(run_dir / 'summary.json'), *options])
    vehicle = None
    if node:
        vehicle = process_group.start(f'{name}_vehicle_3', [*node, *printed_ros_args(run)])
    return run, vehicle, run_dir


def test_an_external_paper_law_node_gives_the_built_in_lockstep_run(process_group, tmp_path):
    path = scenario_file(tmp_path, 'delay_2s', extends='paper_delay', duration_s=2.0)
    run, vehicle, run_dir = start_external_run(process_group, tmp_path, path,
                                               node=[sys.executable, str(PAPER_NODE)])
    assert run.wait(RUN_TIMEOUT_S) == 0, run.output_tail(40)
    assert vehicle.wait(10.0) == 0, vehicle.output_tail()
    assert 'external vehicle 3: start its node now' in run.stdout()
    truth = plant_record(run_dir, path).truth
    expected = simulate_sampled(load_scenario(path))
    assert truth.y.shape == expected.y.shape
    assert np.max(np.abs(truth.y - expected.y)) < 1e-9
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['collision'] is False


def test_an_external_node_that_never_starts_ends_the_run_with_a_clear_message(
        process_group, tmp_path):
    path = scenario_file(tmp_path, 'delay_1s', extends='paper_delay', duration_s=1.0)
    run, _, run_dir = start_external_run(process_group, tmp_path, path, '--external-timeout', '3')
    assert run.wait(RUN_TIMEOUT_S) != 0
    assert 'external vehicle 3: no node has published /vehicle_3/model' in run.stderr()
    assert '--external-timeout' in run.stderr()
    assert not processes_whose_command(lambda args: str(run_dir) in ' '.join(args)), 'orphans left'


@pytest.fixture(scope='module')
def cacc_script(tmp_path_factory):
    """
    examples/platoon_cacc installed as a user would (pip, into its own target).

    Its ``cacc`` console script and the environment that finds the package.
    """
    import shutil
    import subprocess
    target = tmp_path_factory.mktemp('cacc_install')
    source = shutil.copytree(EXAMPLE, target / 'src')  # setuptools builds in the source tree
    subprocess.run([sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps',
                    '--no-build-isolation', '--disable-pip-version-check',
                    '--target', str(target / 'lib'), str(source)],
                   check=True, capture_output=True, timeout=120)
    return target / 'lib' / 'bin' / 'cacc', {'PYTHONPATH': str(target / 'lib')}


def test_the_example_cacc_completes_paper_delay_in_lockstep_without_collision(
        process_group, tmp_path, cacc_script):
    script, env = cacc_script
    path = scenario_file(tmp_path, 'delay_2s', extends='paper_delay', duration_s=2.0)
    run_dir = tmp_path / 'run'
    run = process_group.start('run', PLATOON + [
        'run', str(path), '--external', '3', '--run-dir', str(run_dir),
        '--json', str(run_dir / 'summary.json')])
    vehicle = process_group.start('cacc', [str(script), *printed_ros_args(run)], env=env)
    assert run.wait(RUN_TIMEOUT_S) == 0, run.output_tail(40)
    assert vehicle.wait(10.0) == 0, vehicle.output_tail()
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['collision'] is False and summary['min_gap_m'] > 0.0
    # The CACC, not the paper's law, drove vehicle 3: the run differs from the oracle's.
    truth = plant_record(run_dir, path).truth
    assert np.max(np.abs(truth.y[:, 3] - simulate_sampled(load_scenario(path)).y[:, 3])) > 1e-3
