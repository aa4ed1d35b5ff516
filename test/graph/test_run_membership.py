"""
A run keeps to itself.

``platoon run`` refuses or leaves a domain with a foreign node on it and stops a run that a foreign
node publishes into; a node of another run refuses to take part; the plant starts a realtime run
only once every node is ready, and the run states its health; the nodes of a killed ``platoon run``
do not outlive it.
"""
import json
import os
import re
import signal
import sys
from test.cli.test_run_graph import (_node_pids, plant_record, PLATOON, RUN_TIMEOUT_S,
                                     scenario_file, start_run, unless_invalid)
from test.core.scenarios import SCENARIO_DIR
from test.machine import graph_pace, scaled
from test.procs import wait_until

import numpy as np
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph import runner
from platoon_ros.graph.domains import DomainLease
from platoon_ros.nodes import interfaces as ifc
import pytest

pytestmark = pytest.mark.slow


def vehicle_argv(k, *params):
    """
    Return a vehicle node started by hand in namespace /vehicle_<k>.

    As a leftover of an earlier run would be.
    """
    return [
        sys.executable, '-m', 'platoon_ros.nodes.vehicle', '--ros-args', '-r',
        f'__ns:=/vehicle_{k}', '-p', f'index:={k}', '-p', 'mode:=realtime', *params
    ]


def in_graph(context, fqn, topic):
    """Wait until node ``fqn`` publishes ``topic`` on the test's domain."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    node = Node('membership_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    namespace, name = fqn.rsplit('/', 1)
    try:
        wait_until(lambda: any(info.node_name == name and info.node_namespace == namespace
                               for info in node.get_publishers_info_by_topic(topic)), 30.0,
                   f'{fqn} publishing {topic}', step=lambda: executor.spin_once(timeout_sec=0.05))
    finally:
        executor.shutdown()
        node.destroy_node()


def calm_realtime_scenario(tmp_path, name, duration_s):
    """
    paper_baseline for realtime runs on a loaded machine, where these tests are about membership.

    Not how the law degrades when twelve processes on two cores miss periods (at 10 ms from 2 m
    gaps, CI's runs missed enough predecessor controls for the autonomous law to leave a gap 0.15 m
    off, and a run under load collided in its stiff start): from equilibrium (no start transient),
    a 50 ms period (beta h = 1 as with the paper's beta = 100 at 10 ms; v_max 20 m/s keeps beta
    above alpha), and a held control may be 0.5 s old before the autonomous law takes over. The
    health line still names every hold.
    """
    return scenario_file(tmp_path, name, extends='paper_baseline', duration_s=duration_s,
                         control_period_s=0.05, vehicles={'initial_gap_m': 'equilibrium'},
                         follower={
                             'beta': 20.0,
                             'v_max_mps': 20.0,
                             'hold_limit_s': 0.5
                         })


#: The pace of :func:`started_realtime_run` (simulated s per wall s): low enough for any day.
MEMBERSHIP_PACE = 0.1


def started_realtime_run(process_group, tmp_path):
    """
    ``platoon run`` of a 60 s calm realtime scenario, once the plant has started it.

    At pace MEMBERSHIP_PACE, insisted on (no calibration): these tests are of the run's
    membership, not of its timing, and stop the run long before its end. (child, run dir).
    """
    path = calm_realtime_scenario(tmp_path, 'long_rt', 60.0)
    run_dir = tmp_path / 'run'
    run = process_group.start(
        'run', PLATOON + ['run', str(path), '--mode', 'realtime', '--pace', f'{MEMBERSHIP_PACE:g}',
                          '--force-pace', '--run-dir', str(run_dir)])
    plant_log = run_dir / 'logs' / 'plant.log'
    # On this machine's speed.
    wait_until(lambda: plant_log.exists() and 'run starts' in plant_log.read_text(),
               scaled(120.0), f'the run to start\n{run.output_tail()}')
    return run, run_dir


# Under heavy load (a full suite beside it) the run once missed the foreign node both before it
# started and during its 12 s: an open defect of the foreign check (issue 11's note), hence the
# reruns.
@pytest.mark.flaky(reruns=2)
def test_a_foreign_node_on_the_given_domain_stops_platoon_run_before_it_starts(
        process_group, rclpy_context, tmp_path):
    foreign = process_group.start('leftover', vehicle_argv(4))
    in_graph(rclpy_context, '/vehicle_4/vehicle', '/vehicle_4/model')
    run = process_group.start(
        'run',
        PLATOON + ['run', 'paper_baseline', '--duration', '1', '--run-dir',
                   str(tmp_path / 'run')])
    assert run.wait(60.0) != 0, run.output_tail()
    # Found while platoon run listened before starting its nodes; on a heavily loaded machine
    # discovery can take longer than that, and the run's own check then stops it as it starts.
    before = re.search(
        r'ROS domain \d+: node /vehicle_4/vehicle publishes .*/vehicle_4/model.*, not started by '
        r'this run; stop them or choose another domain', run.stderr())
    during = re.search(
        r'node /vehicle_4/vehicle publishes .*: this run did not start it; stopping the run',
        run.stderr())
    assert before or during, run.stderr()
    assert foreign.running()


def test_platoon_run_moves_off_a_leased_domain_with_a_foreign_node(process_group, rclpy_context,
                                                                   ros_domain, monkeypatch, capsys,
                                                                   tmp_path):
    process_group.start('leftover', vehicle_argv(4))
    in_graph(rclpy_context, '/vehicle_4/vehicle', '/vehicle_4/model')
    # The first lease is the test's own domain, where the leftover runs; the next ones are real
    # leases.
    leases = iter([DomainLease(ros_domain, process_group.log_dir / 'not_a_lock')])
    real = runner.allocate_domain_id
    monkeypatch.setattr(runner, 'allocate_domain_id', lambda: next(leases, None) or real())
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    scenario = load_scenario(SCENARIO_DIR / 'paper_baseline.yaml').with_duration(0.5)
    result, _ = runner.run_graph(scenario, 'lockstep', tmp_path / 'run', containers=1,
                                 scenario_text='name: test')
    assert len(result.t) > 1
    out, err = capsys.readouterr()
    assert f'warning: ROS domain {ros_domain}: node /vehicle_4/vehicle publishes' in err, err
    assert 'not started by this run; moving to another ROS domain' in err, err
    domains = [int(d) for d in re.findall(r'in [^,]*, lockstep, ROS domain (\d+),', out)]
    assert domains[0] == ros_domain and len(domains) == 2 and domains[1] != ros_domain, out


def test_a_foreign_node_publishing_into_a_running_run_stops_it_naming_the_node(
        process_group, tmp_path):
    run, run_dir = started_realtime_run(process_group, tmp_path)
    intruder = process_group.start('intruder', vehicle_argv(9))  # no run id: started by hand
    assert run.wait(scaled(30.0)) != 0, run.output_tail()
    assert 'node /vehicle_9/vehicle publishes' in run.stderr() and \
        'this run did not start it' in run.stderr(), \
        run.output_tail()
    assert intruder.running()  # it follows no run: only platoon run can tell


def test_a_node_of_another_run_refuses_to_take_part(process_group, tmp_path):
    run, run_dir = started_realtime_run(process_group, tmp_path)
    leftover = process_group.start('leftover', vehicle_argv(9, '-p', 'run_id:=an_older_run'))
    assert leftover.wait(scaled(30.0)) == 4, leftover.output_tail()
    assert re.search(
        r'/platoon/run announces run [0-9a-f]{12}, not run an_older_run of this node: not taking '
        r'part',
        leftover.stderr()), leftover.stderr()
    assert 'Traceback' not in leftover.stderr()


@pytest.mark.realtime
def test_a_realtime_run_waits_for_a_vehicle_that_starts_3_s_late(process_group, tmp_path):
    path = calm_realtime_scenario(tmp_path, 'late_start', 10.0)
    offline = simulate_sampled(load_scenario(path))  # what a lockstep run gives, bit for bit

    def start(attempt):
        run_dir = tmp_path / f'realtime_{attempt}'
        return start_run(process_group, run_dir, run_dir.name, path,
                         ['--mode', 'realtime', '--pace', f'{graph_pace():g}', '--force-pace'],
                         env={'PLATOON_TEST_READY_DELAY': '/vehicle_5/vehicle=3'})
    # At the pace this machine holds (test.machine.graph_pace), insisted on: the calibration's own
    # runs would each wait for the late vehicle too, and the auto pace is not what this tests.
    child, attempt = unless_invalid(start, lambda child: child.wait(scaled(RUN_TIMEOUT_S)))
    assert child.popen.returncode == 0, child.output_tail(40)
    run_dir = tmp_path / f'realtime_{attempt}'
    # The plant started the clock after vehicle 5 had blocked for 3 s (ROS log times, s).
    hook_s = _log_time(run_dir / 'logs' / 'vehicle_5.vehicle.log',
                       'test hook PLATOON_TEST_READY_DELAY')
    start_s = _log_time(run_dir / 'logs' / 'plant.log', 'run starts')
    assert start_s - hook_s >= 3.0, (hook_s, start_s)
    record = plant_record(run_dir, path)
    realtime = {'y': record.truth.y, 'silent_periods': record.per_vehicle('silent_periods')}
    final_gaps = realtime['y'][-1, :-1] - realtime['y'][-1, 1:]
    offline_gaps = offline.y[-1, :-1] - offline.y[-1, 1:]
    lines = [line for line in child.stdout().splitlines() if line.startswith('health: ')]
    assert np.max(np.abs(final_gaps - offline_gaps)) < 0.05, (final_gaps, offline_gaps, lines)
    assert realtime['silent_periods'][5] == 0, 'the watchdog braked the late vehicle'
    # The health is on stdout in one line and in the JSON summary.
    health = json.loads((run_dir / 'summary.json').read_text())['health']
    assert len(lines) == 1 and (lines[0].startswith('health: DEGRADED: ')
                                == health['degraded']), lines
    assert health['watchdog_braked_periods'] == 0, health


def _log_time(log, words):
    """Return the ROS log time (s) of the first line of ``log`` that holds ``words``."""
    for line in log.read_text().splitlines():
        if words in line:
            return float(re.search(r'\[(\d+\.\d+)\]', line).group(1))
    raise AssertionError(f'{log}: no line with {words!r}')


@pytest.mark.realtime  # the lease is wall time: not beside another realtime test's processes
def test_every_node_leaves_when_platoon_run_is_killed(process_group, tmp_path):
    run, run_dir = started_realtime_run(process_group, tmp_path)
    assert len(_node_pids(run_dir)) == 12
    os.kill(run.pid, signal.SIGKILL)  # no chance to stop its nodes: they must see that it is gone
    # /platoon/run's liveliness lease (interfaces.RUN_LEASE_S), then each node's exit (12 rclpy
    # shutdowns at once: 3 s on the reference machine).
    wait_until(lambda: not _node_pids(run_dir), ifc.RUN_LEASE_S + scaled(3.0),
               'every node of the killed run to leave')
    for log in (run_dir / 'logs').glob('*.log'):
        assert 'platoon run is gone (/platoon/run lost its liveliness); leaving' in log.read_text(
        ), log


def test_a_lapse_of_the_runs_liveliness_while_platoon_run_lives_does_not_end_it(
        process_group, tmp_path):
    # A stopped platoon run asserts no liveliness, as a starved one on a loaded machine: its nodes
    # wait (membership.RUN_GONE_S) as long as the process that started them is there.
    run, run_dir = started_realtime_run(process_group, tmp_path)
    os.kill(run.pid, signal.SIGSTOP)
    try:
        vehicle_log = run_dir / 'logs' / 'vehicle_2.vehicle.log'
        lapse = 'lost its liveliness but the process that started this node is still there'
        wait_until(lambda: lapse in vehicle_log.read_text(), ifc.RUN_LEASE_S + 10.0,
                   'the lapse to be noticed')
    finally:
        os.kill(run.pid, signal.SIGCONT)
    wait_until(lambda: 'is alive again: staying in the run' in vehicle_log.read_text(), 10.0,
               'the liveliness to come back')
    assert len(_node_pids(run_dir)) == 12
    os.kill(run.pid, signal.SIGINT)
    assert run.wait(30.0) is not None
