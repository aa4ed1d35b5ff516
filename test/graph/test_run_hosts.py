"""
The platoon spread over separate hosts, and one host cut off mid-run (docs/hosts.md).

Four test hosts (network namespaces on one switch, test/hosts.py), each with its own Fast DDS
profile (platoon_ros.graph.ros_env.write_host_profile: UDPv4 on the host's address only, no shared
memory), every process a client of one discovery server on host 0 (platoon_ros.graph.discovery, as
``platoon run`` uses for a large plan; the plant a super client)::

    host 0  10.213.0.1  the discovery server, plant, vehicle_0 (leader), the diagnostics probe
    host k  10.213.0.k+1  vehicle_k and its delay relay (k = 1, 2, 3)

The run is realtime (in lockstep the plant would wait forever for the cut vehicle's control), at
the pace this machine holds (test.machine.graph_pace: every node's timing in simulated time, which
runs at that pace of the wall clock). Mid-run host 1 loses its link for CUT_S of simulated time
(CUT_S / pace of wall time): vehicle_1 gets no readings and the plant applies its last
control; vehicle_2 still gets its readings from the plant but no control of vehicle_1: it holds
the last one for hold_limit_s, then drives autonomously (the degraded modes of
platoon_ros.core.follower, on /diagnostics). When the link is back, reliable DDS delivers what
was queued, vehicle_1 catches up, fresh controls reach vehicle_2, it is cooperative again and its
degraded count stops growing. No collision.
"""

import os
from pathlib import Path
import sys
from test.core.scenarios import shipped
from test.diagnostics_probe import read_statuses
from test.hosts import HostNetwork, HostsUnavailable
from test.machine import graph_pace, scaled
from test.procs import wait_until
import time

import numpy as np
from platoon_ros.graph.discovery import Discovery, DiscoveryServer, server_command, server_port
from platoon_ros.graph.plan import node_plan, SUPER_CLIENTS
from platoon_ros.graph.recorded import plant_output
from platoon_ros.graph.result import truth_result
from platoon_ros.graph.ros_env import host_environment, write_host_profile
import pytest

pytestmark = pytest.mark.slow

VEHICLES = 4
#: The run's length, when host 1 is cut (after the plant's start) and for how long (s, simulated).
DURATION_S = 8.0
CUT_AT_S = 3.0
CUT_S = 1.0
CUT_HOST = 1
#: The follower whose predecessor (vehicle CUT_HOST) is cut off.
WATCHED = CUT_HOST + 1
#: Time after the link is back that vehicle_1's backlog takes to drain (s, wall on the reference
#: machine: reliable DDS resends what the link lost).
RECOVERY_S = 2.0
#: How long the graph may take to connect across the hosts (s, wall on the reference machine).
CONNECT_TIMEOUT_S = 60.0
PROBE = str(Path(__file__).resolve().parents[1] / 'diagnostics_probe.py')
_HOST_VARIABLES = (
    'FASTDDS_DEFAULT_PROFILES_FILE',
    'FASTRTPS_DEFAULT_PROFILES_FILE',
    'ROS_AUTOMATIC_DISCOVERY_RANGE',
    'ROS_DISCOVERY_SERVER',
    'ROS_SUPER_CLIENT',
)


@pytest.fixture
def hosts():
    """
    VEHICLES test hosts.

    Removed after the test (after process_group has stopped its children).
    """
    try:
        network = HostNetwork.create(VEHICLES)
    except HostsUnavailable as err:
        pytest.skip(f'separate hosts need network namespaces: {err}')
    try:
        yield network
    finally:
        network.close()


def host_of(spec):
    """
    Where a node runs.

    The plant with the leader on host 0, vehicle_k and its relay on host k.
    """
    return 0 if spec.namespace == '/' else int(spec.namespace.rsplit('_', 1)[1])


def counts(status):
    """Periods degraded (held or autonomous) and cooperative with a received control."""
    values = status['values']
    degraded = int(values['predecessor_held']) + int(values['predecessor_autonomous'])
    return degraded, int(values['predecessor_received'])


# hosts before process_group: the children are stopped before their namespaces are deleted.
@pytest.mark.realtime
def test_a_host_cut_off_mid_run_degrades_its_follower_and_recovers(hosts, process_group,
                                                                   ros_domain, tmp_path):
    scenario = shipped('paper_baseline', duration_s=DURATION_S, vehicles__count=VEHICLES)
    truth_path = tmp_path / 'ground_truth'
    pace = graph_pace()
    plan = node_plan(scenario, 'realtime', output_path=truth_path, pace=pace)
    discovery = Discovery('server', hosts.address(0), server_port(ros_domain))
    envs, super_envs = [], []
    for i, address in enumerate(hosts.addresses):
        profile = write_host_profile(
            tmp_path / 'profiles' / f'host_{i}.xml',
            address,
            hosts.addresses,
            discovery_server=True,
        )
        for kind, into in ((False, envs), (True, super_envs)):
            env = host_environment(
                ros_domain, profile, discovery_server=discovery.server, super_client=kind
            )
            into.append({name: env[name] for name in _HOST_VARIABLES if name in env})
    (tmp_path / 'params').mkdir()
    server = DiscoveryServer(
        discovery,
        {**os.environ, **envs[0]},
        tmp_path / 'discovery_server.log',
        hosts.command(0, server_command(discovery.address, discovery.port)),
    )
    with server:
        run_across_hosts(
            hosts, process_group, tmp_path, scenario, plan, pace, truth_path, envs, super_envs
        )


def run_across_hosts(hosts, process_group, tmp_path, scenario, plan, pace, truth_path, envs,
                     super_envs):
    """Start the plan at ``pace`` on the hosts, cut host CUT_HOST off and back, check the run."""
    probe = process_group.start('diagnostics_probe', hosts.command(0, [sys.executable, PROBE]),
                                env=envs[0])
    wait_until(lambda: 'listening' in probe.stdout(), 30.0, 'the diagnostics probe to subscribe')
    nodes = {}
    for spec in plan:
        name = spec.fqn.strip('/').replace('/', '.')
        params = tmp_path / 'params' / f'{name}.yaml'
        params.write_text(spec.params_yaml())
        argv = [sys.executable, '-m', spec.module, *spec.ros_arguments(params)]
        host_envs = super_envs if spec.executable in SUPER_CLIENTS else envs
        nodes[name] = process_group.start(
            name, hosts.command(host_of(spec), argv), env=host_envs[host_of(spec)]
        )
    plant = nodes['plant']

    def started():
        for name, child in nodes.items():
            assert child.running() or name == 'plant', child.output_tail()
        return 'run starts' in plant.stderr() + plant.stdout()

    wait_until(started, scaled(CONNECT_TIMEOUT_S),
               'the graph to connect across the hosts (the plant starts the run)')
    start_s = time.time()

    wait_until(lambda: time.time() >= start_s + CUT_AT_S / pace, CUT_AT_S / pace + 1.0,
               'the time to cut the link')
    cut_s = time.time()
    hosts.cut(CUT_HOST)
    try:
        assert not hosts.link_up(CUT_HOST)
        time.sleep(CUT_S / pace)  # the deliberate outage (s, wall)
    finally:
        hosts.restore(CUT_HOST)
    restored_s = time.time()

    assert plant.wait(DURATION_S / pace + scaled(60.0)) == 0, plant.output_tail(30)
    for name, child in nodes.items():
        assert child.running(
        ) or name == 'plant', f'{name} exited during the run\n{child.output_tail()}'

    record = plant_output(truth_path, scenario)
    y, late = record.truth.y, record.per_vehicle('late_controls')
    assert not truth_result(scenario, record.truth, 'realtime').collision
    assert np.min(y[:, :-1] - y[:, 1:]) > 0.0, 'every gap stays positive'
    # The plant heard nothing from vehicle_1 during the cut and applied its last control.
    assert late[CUT_HOST] >= 0.5 * CUT_S / scenario.control_period_s, late

    statuses = read_statuses(probe.stdout_path, f'platoon/vehicle_{WATCHED}')
    before = [s for s in statuses if s['wall_s'] < cut_s]
    after = [s for s in statuses if s['wall_s'] > restored_s + scaled(RECOVERY_S)]
    assert before and len(after) >= 2, \
        f'diagnostics of vehicle_{WATCHED}: {len(before)} before the cut, ' \
        f'{len(after)} after the recovery'
    held_before, received_before = counts(before[-1])
    held_recovered, received_recovered = counts(after[0])
    held_end, received_end = counts(after[-1])
    cut_periods = CUT_S / scenario.control_period_s
    # Degraded during the cut: vehicle_2 held vehicle_1's last control, then drove autonomously.
    assert held_recovered - held_before >= 0.5 * cut_periods, (before[-1], after[0])
    during = [s for s in statuses if cut_s < s['wall_s'] < restored_s]
    assert any(s['values']['mode'] == 'autonomous'
               for s in during), [s['values']['mode'] for s in during]
    assert after[-1]['values']['mode'] == 'cooperative', after[-1]
    # Recovered: fresh controls flow again and the follower degrades no more than it did before
    # the cut (5 % of the periods; a machine loaded by the other pytest worker holds a share of
    # them throughout, half as much again is tolerated).
    periods_end = int(after[-1]['values']['period']) - int(after[0]['values']['period'])
    degraded_before = held_before / int(before[-1]['values']['period'])
    tolerated = max(0.05, 1.5 * degraded_before)
    assert received_end - received_recovered >= (1.0 - 2 * tolerated) * periods_end, \
        (degraded_before, after[0], after[-1])
    assert held_end - held_recovered <= tolerated * periods_end, \
        (degraded_before, after[0], after[-1])
