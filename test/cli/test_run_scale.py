"""
Large plans: one process per node for 20 vehicles through a discovery server.

50 vehicles in two containers and in one, and the discovery server's life with ``platoon run``.

Simple discovery on loopback connects 32 participants (platoon_ros.graph.discovery); a 20-vehicle
run has 40 node processes. Lockstep runs of a second of simulated time, each compared bit for bit
with ``platoon sim`` (final gaps) and with each other (every period). A 50-vehicle run of one
process per node (100 processes) did not reach period 0 on this 2-core machine under load (issue
14, open): it is the benchmark's row (bench/bench_scale.py), not a test.
"""

import json
import os
import signal
from test.cli.test_run_graph import (_node_pids, _started, oracle, plant_record, PLATOON,
                                     scenario_file)
from test.procs import wait_until

import numpy as np
from platoon_ros.graph.discovery import SERVER_EXECUTABLE, server_port
from platoon_ros.graph.launcher import processes_whose_command
import pytest

pytestmark = pytest.mark.slow

#: Simulated time of each large run (s): 100 periods.
DURATION_S = 1.0
#: How long a large run may take (s, wall): platoon run waits 60 s + 1.5 s per process for the
#: graph.
LARGE_RUN_TIMEOUT_S = 600.0
#: How long ``platoon run`` takes to leave after SIGINT, and its discovery server to go (s, wall).
EXIT_TIMEOUT_S = 30.0


def servers(domain_id):
    """Return the PIDs of the discovery servers listening on ROS domain ``domain_id``'s port."""
    port = str(server_port(domain_id))
    return processes_whose_command(
        lambda args: any(a.endswith(SERVER_EXECUTABLE) for a in args) and port in args
    )


def run_domain(run_dir):
    """Return the ROS domain of a run, from its commands file."""
    return json.loads((run_dir / 'commands.json').read_text())['domain_id']


def large(tmp_path, vehicles):
    """paper_baseline with ``vehicles`` vehicles and theta 0.2 s on every link, DURATION_S long."""
    return scenario_file(
        tmp_path,
        f'delay_{vehicles}',
        extends='paper_baseline',
        duration_s=DURATION_S,
        theta_s=0.2,
        vehicles={'count': vehicles},
    )


def platoon_run(process_group, tmp_path, name, scenario, *options):
    """
    ``platoon run`` to completion within LARGE_RUN_TIMEOUT_S.

    (summary dict, ground truth dict).
    """
    run_dir = tmp_path / name
    child = process_group.start(
        name,
        PLATOON
        + [
            'run',
            str(scenario),
            '--run-dir',
            str(run_dir),
            '--json',
            str(run_dir / 'summary.json'),
            *options,
        ],
    )
    child.wait(LARGE_RUN_TIMEOUT_S)
    assert child.popen.returncode == 0, child.output_tail(40)
    summary = json.loads((run_dir / 'summary.json').read_text())
    return summary, plant_record(run_dir, scenario).truth._asdict()


def final_gaps(truth):
    y = truth['y'][-1]
    return y[:-1] - y[1:]


@pytest.mark.extended  # test_run_graph's bit-for-bit path at 20 vehicles
def test_20_vehicles_one_process_per_node_equal_platoon_sim(process_group, tmp_path):
    path = large(tmp_path, 20)
    summary, truth = platoon_run(process_group, tmp_path, 'per_node_20', path, '--per-node')
    timing = summary['timing']
    assert timing['discovery'] == 'server' and timing['processes'] == 40
    assert np.array_equal(final_gaps(truth), oracle(path).gaps_m[-1]), \
        'final gaps differ from platoon sim'
    assert not servers(run_domain(tmp_path / 'per_node_20')), \
        'the discovery server outlived the run'


@pytest.mark.extended  # the same at 50 vehicles in two containers
def test_50_vehicles_in_two_containers_equal_the_composed_run_and_platoon_sim(
        process_group, tmp_path):
    path = large(tmp_path, 50)
    summary, contained = platoon_run(process_group, tmp_path, 'containers_50', path,
                                     '--containers', '2')
    assert summary['timing']['processes'] == 2
    _, composed = platoon_run(process_group, tmp_path, 'composed_50', path, '--composed')
    assert np.array_equal(contained['y'], composed['y'])
    assert np.array_equal(contained['u'], composed['u'], equal_nan=True)
    assert np.array_equal(final_gaps(contained), oracle(path).gaps_m[-1])


def test_the_discovery_server_ends_with_the_run_after_ctrl_c_and_sigkill(process_group, tmp_path):
    path = scenario_file(
        tmp_path, 'long', extends='paper_baseline', duration_s=120.0, vehicles={'count': 3}
    )
    for how in (signal.SIGINT, signal.SIGKILL):
        run_dir = tmp_path / how.name
        run = process_group.start(
            how.name,
            PLATOON + ['run', str(path), '--discovery', 'server', '--run-dir', str(run_dir)],
        )
        wait_until(
            lambda: _started(run_dir), 120.0, f'the plant to start the run\n{run.output_tail()}'
        )
        domain_id = run_domain(run_dir)
        assert len(servers(domain_id)) == 1
        os.kill(run.pid, how)  # Ctrl-C reaches platoon run's process group; the server has its own
        wait_until(
            lambda: not servers(domain_id),
            EXIT_TIMEOUT_S,
            f'the discovery server to go after {how.name}',
        )
        wait_until(
            lambda: not _node_pids(run_dir),
            EXIT_TIMEOUT_S,
            f'every node to leave after {how.name}',
        )
        run.wait(EXIT_TIMEOUT_S)
        assert run.popen.returncode != 0
        assert f'discovery server 127.0.0.1:{server_port(domain_id)}' in run.stdout()
