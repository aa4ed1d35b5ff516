"""Which discovery a run takes, where its server listens, and how a participant joins it."""

import os

from platoon_ros.graph import discovery
from platoon_ros.graph.discovery import Discovery
import pytest
from rclpy.node import Node
from std_msgs.msg import String


def test_auto_takes_the_server_once_simple_discovery_would_leave_too_few_participants_free():
    free = discovery.SIMPLE_PARTICIPANTS - discovery.SPARE_PARTICIPANTS
    assert discovery.choose('auto', free) == 'simple'
    assert discovery.choose('auto', free + 1) == 'server'
    assert discovery.choose('server', 3) == 'server'
    assert discovery.choose('simple', discovery.SIMPLE_PARTICIPANTS) == 'simple'


def test_simple_discovery_refuses_more_participants_than_it_connects():
    with pytest.raises(ValueError, match='at most 32 participants, this run has 41'):
        discovery.choose('simple', 41)
    with pytest.raises(ValueError, match='expected one of'):
        discovery.choose('multicast', 3)


def test_the_server_port_is_in_the_domain_range_below_its_first_participant():
    for domain_id in (1, 17, 100):
        base = 7400 + 250 * domain_id
        assert base + 2 <= discovery.server_port(domain_id) < base + 10
    assert discovery.server_port(100) < 32768, 'below the ephemeral ports'


def test_a_client_environment_names_the_server_and_a_simple_one_drops_it():
    base = {
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_SUPER_CLIENT': 'TRUE',
        'PATH': '/bin',
    }
    served = Discovery('server', port=7652)
    client = served.environment(base)
    assert client['ROS_DISCOVERY_SERVER'] == '127.0.0.1:7652'
    assert client['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert 'ROS_SUPER_CLIENT' not in client
    assert served.environment(base, super_client=True)['ROS_SUPER_CLIENT'] == 'TRUE'
    simple = Discovery('simple').environment({**client, 'ROS_SUPER_CLIENT': 'TRUE'})
    assert not set(discovery.CLIENT_VARIABLES) & set(simple)
    assert base['ROS_SUPER_CLIENT'] == 'TRUE', 'the given environment is not modified'
    assert 'ROS_DISCOVERY_SERVER=127.0.0.1:7652' in served.describe()


def test_the_server_command_is_the_shipped_executable():
    command = discovery.server_command('127.0.0.1', 7652)
    assert command[0].endswith(discovery.SERVER_EXECUTABLE)
    assert command[1:] == ['-i', '0', '-l', '127.0.0.1', '-p', '7652']
    env = discovery.server_environment(
        {'ROS_DISCOVERY_SERVER': 'x', 'LD_LIBRARY_PATH': '/opt/lib'}
    )
    assert 'ROS_DISCOVERY_SERVER' not in env and env['LD_LIBRARY_PATH'].endswith('/opt/lib')


def test_an_endpoint_s_guid_names_its_process(rclpy_context):
    # What platoon run uses to tell a node of its own being discovered, and the discovery data of
    # a process that has ended, from a foreign node (graph/foreign.py, ForeignWatch.publishers).
    node = Node('guid_probe', context=rclpy_context)
    try:
        node.create_publisher(String, '/guid_probe', 1)
        (info,) = node.get_publishers_info_by_topic('/guid_probe')
        host, pid16 = discovery.participant_process(info.endpoint_gid)
        assert pid16 == os.getpid() & 0xFFFF and len(host) == 2
    finally:
        node.destroy_node()
    assert os.getpid() & 0xFFFF in discovery.live_pid16s()
    assert discovery.participant_process(bytes(16)) is None, 'not a Fast DDS GUID'
