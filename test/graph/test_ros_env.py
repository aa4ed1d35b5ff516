"""platoon_ros.graph.ros_env: child environment, config files, loopback Fast DDS."""
import ipaddress
import os
from pathlib import Path
import re
import shutil
import socket
import sys
from test.machine import scaled
from test.procs import SPIN_PROBE, wait_until

from platoon_ros.graph import ros_env
from platoon_ros.graph.ros_env import config_path, ros_environment
import pytest

REPO_CONFIG = Path(__file__).resolve().parents[2] / 'config'


# --- ros_environment ---------------------------------------------------------------------------

def test_environment_has_every_variable_and_keeps_the_rest():
    base = {'PATH': '/usr/bin', 'HOME': '/home/platoon'}
    env = ros_environment(42, base)
    profile = str(REPO_CONFIG / 'fastdds_localhost.xml')
    assert env == {
        'PATH': '/usr/bin',
        'HOME': '/home/platoon',
        'AMENT_PREFIX_PATH': sys.prefix,
        'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
        'FASTDDS_DEFAULT_PROFILES_FILE': profile,
        'FASTRTPS_DEFAULT_PROFILES_FILE': profile,
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_DOMAIN_ID': '42',
        'MPLBACKEND': 'Agg',
        'PYTHONUNBUFFERED': '1',
    }
    assert base == {'PATH': '/usr/bin', 'HOME': '/home/platoon'}


def test_environment_starts_from_os_environ(monkeypatch):
    monkeypatch.setenv('PLATOON_TEST_MARKER', 'kept')
    monkeypatch.setenv('ROS_DOMAIN_ID', '0')
    env = ros_environment(7)
    assert env['PLATOON_TEST_MARKER'] == 'kept'
    assert env['ROS_DOMAIN_ID'] == '7'
    assert os.environ['ROS_DOMAIN_ID'] == '0'


def test_environment_keeps_a_real_ament_prefix_and_appends_the_venv(tmp_path):
    assert (Path(sys.prefix) / 'share' / 'ament_index').is_dir(), 'the venv ships an ament index'
    ros_install = tmp_path / 'opt_ros'
    (ros_install / 'share' / 'ament_index').mkdir(parents=True)
    env = ros_environment(1, {'AMENT_PREFIX_PATH': str(ros_install)})
    assert env['AMENT_PREFIX_PATH'] == f'{ros_install}{os.pathsep}{sys.prefix}'
    both = f'{ros_install}{os.pathsep}{sys.prefix}'
    assert ros_environment(1, {'AMENT_PREFIX_PATH': both})['AMENT_PREFIX_PATH'] == both


def test_environment_replaces_an_ament_prefix_without_index(tmp_path):
    env = ros_environment(1, {'AMENT_PREFIX_PATH': str(tmp_path / 'nothing_here')})
    assert env['AMENT_PREFIX_PATH'] == sys.prefix


@pytest.mark.parametrize('domain_id', [-1, 233])
def test_environment_rejects_domain_ids_outside_fast_dds_range(domain_id):
    with pytest.raises(ValueError, match='domain_id'):
        ros_environment(domain_id, {})


# --- config_path -------------------------------------------------------------------------------

def test_config_path_finds_the_source_tree_file_first():
    assert config_path('fastdds_localhost.xml') == REPO_CONFIG / 'fastdds_localhost.xml'


def test_config_path_falls_back_to_the_ament_share_directory(tmp_path, monkeypatch):
    prefix = tmp_path / 'install'
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'platoon_ros').touch()
    installed = prefix / 'share' / 'platoon_ros' / 'config' / 'scenarios' / 'only_installed.yaml'
    installed.parent.mkdir(parents=True)
    installed.write_text('{}\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    assert config_path('scenarios', 'only_installed.yaml') == installed


def test_config_path_names_the_file_and_every_place_it_looked(monkeypatch):
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    with pytest.raises(FileNotFoundError) as error:
        config_path('scenarios', 'no_such_scenario.yaml')
    message = str(error.value)
    assert 'scenarios/no_such_scenario.yaml' in message
    assert str(REPO_CONFIG / 'scenarios' / 'no_such_scenario.yaml') in message
    assert str(Path(sys.prefix) / 'share' / 'platoon_ros' / 'config') in message


def test_config_path_needs_a_name():
    with pytest.raises(ValueError):
        config_path()


# --- the Fast DDS profile ----------------------------------------------------------------------

SHM_ONLY_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor><transport_id>shm</transport_id><type>SHM</type></transport_descriptor>
    </transport_descriptors>
    <participant profile_name="shm_only" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>shm</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def udp_bindings(pid: int) -> set[tuple[str, int]]:
    """Return the (address, port) pairs that the UDP sockets of process ``pid`` are bound to."""
    inodes = set()
    for fd in os.listdir(f'/proc/{pid}/fd'):
        try:
            match = re.fullmatch(r'socket:\[(\d+)\]', os.readlink(f'/proc/{pid}/fd/{fd}'))
        except FileNotFoundError:
            continue
        if match:
            inodes.add(match.group(1))
    bindings = set()
    for table, family in (('udp', socket.AF_INET), ('udp6', socket.AF_INET6)):
        for line in Path(f'/proc/{pid}/net/{table}').read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] not in inodes:
                continue
            address_hex, port_hex = fields[1].split(':')
            # /proc prints each 32-bit word of the address in host (little-endian) order.
            raw = b''.join(int(address_hex[i:i + 8], 16).to_bytes(4, 'little')
                           for i in range(0, len(address_hex), 8))
            bindings.add((socket.inet_ntop(family, raw), int(port_hex, 16)))
    return bindings


def rtps_metatraffic_unicast_ports(domain_id: int) -> set[int]:
    """RTPS discovery unicast ports of a domain (RTPS 9.6.1.1: PB + DG*d + d1 + PG*participant)."""
    return {7400 + 250 * domain_id + 10 + 2 * participant for participant in range(120)}


@pytest.mark.slow
def test_profile_binds_discovery_to_loopback_where_an_other_profile_does_not(
        process_group, ros_domain, tmp_path):
    control_profile = tmp_path / 'shm_only.xml'
    control_profile.write_text(SHM_ONLY_PROFILE)
    ours = process_group.start_python('ours', str(SPIN_PROBE))
    control = process_group.start_python(
        'control', str(SPIN_PROBE), '--ros-args', '-r', '__node:=control',
        env={'FASTDDS_DEFAULT_PROFILES_FILE': str(control_profile),
             'FASTRTPS_DEFAULT_PROFILES_FILE': str(control_profile)})
    for child in (ours, control):
        wait_until(lambda c=child: 'spinning' in c.stdout(), 15.0,
                   f'{child.name} spinning\n{child.output_tail()}')
    discovery_ports = rtps_metatraffic_unicast_ports(ros_domain)

    def discovery_addresses(child):
        return {address for address, port in udp_bindings(child.pid) if port in discovery_ports}

    # The profile's whitelisted UDPv4 transport binds the participant's discovery port on
    # 127.0.0.1. The control profile has no UDP transport, so that port is bound by the UDPv4
    # transport rmw_fastrtps adds for ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, on 0.0.0.0.
    assert discovery_addresses(ours) == {'127.0.0.1'}, udp_bindings(ours.pid)
    assert discovery_addresses(control) == {'0.0.0.0'}, udp_bindings(control.pid)


STRACE_ADDRESS = re.compile(
    r'sin_addr=inet_addr\("(?P<v4>[0-9.]+)"\)|inet_pton\(AF_INET6, "(?P<v6>[0-9a-fA-F:.]+)"')


@pytest.mark.slow
@pytest.mark.skipif(shutil.which('strace') is None, reason='needs strace to see every datagram')
def test_participants_with_the_profile_talk_and_send_only_to_loopback(
        process_group, rclpy_context, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Int64

    trace = tmp_path / 'sends.strace'
    talker = process_group.start(
        'talker', ['strace', '-f', '--seccomp-bpf', '-e', 'trace=sendto,sendmsg,sendmmsg,connect',
                   '-o', str(trace), sys.executable, str(SPIN_PROBE),
                   '--ros-args', '-p', 'stop_after:=150'])
    node = Node('profile_listener', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    counts = []
    node.create_subscription(Int64, 'count', lambda m: counts.append(m.data), 10)
    try:
        # Under strace, on this machine's speed (it took more than 20 s once in make test).
        wait_until(lambda: len(counts) >= 20, scaled(20.0), f'20 counts\n{talker.output_tail()}',
                   step=lambda: executor.spin_once(timeout_sec=0.02))
    finally:
        executor.shutdown()
        node.destroy_node()
    assert talker.wait(20.0) == 0, talker.output_tail()

    destinations = [match.group('v4') or match.group('v6')
                    for line in trace.read_text().splitlines()
                    if 'AF_INET' in line for match in STRACE_ADDRESS.finditer(line)]
    assert len(destinations) > 50, 'expected RTPS datagrams in the trace'
    assert all(ipaddress.ip_address(address).is_loopback for address in destinations), (
        sorted(set(destinations)))


# --- cross-host profiles -------------------------------------------------------------------------

FASTDDS_NS = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _addresses(element, path):
    return [a.text for a in element.findall(path, FASTDDS_NS)]


def test_host_profile_uses_only_the_own_address_and_unicast_peers():
    import xml.etree.ElementTree as ET
    root = ET.fromstring(
        ros_env.host_profile_xml('10.213.0.2', ['10.213.0.1', '10.213.0.2', '10.213.0.3'],
                                 participants_per_host=5))
    transports = root.findall('.//dds:transport_descriptor', FASTDDS_NS)
    assert [t.findtext('dds:type', namespaces=FASTDDS_NS) for t in transports] == ['UDPv4']
    (udp,) = transports
    assert _addresses(udp, 'dds:interfaceWhiteList/dds:address') == ['10.213.0.2']
    assert udp.findtext('dds:maxInitialPeersRange', namespaces=FASTDDS_NS) == '5'
    (participant,) = root.findall('.//dds:participant', FASTDDS_NS)
    assert participant.get('is_default_profile') == 'true'
    rtps = participant.find('dds:rtps', FASTDDS_NS)
    assert rtps.findtext('dds:useBuiltinTransports', namespaces=FASTDDS_NS) == 'false'
    assert _addresses(rtps, 'dds:userTransports/dds:transport_id') == [
        udp.findtext('dds:transport_id', namespaces=FASTDDS_NS)
    ]
    builtin = rtps.find('dds:builtin', FASTDDS_NS)
    assert _addresses(builtin, 'dds:metatrafficUnicastLocatorList//dds:address') == ['10.213.0.2']
    assert builtin.find('dds:metatrafficMulticastLocatorList', FASTDDS_NS) is None
    # The own address first (the host's other processes), each peer once, no port: Fast DDS tries
    # the discovery port of each participant id below maxInitialPeersRange.
    assert _addresses(builtin, 'dds:initialPeersList//dds:address') == [
        '10.213.0.2', '10.213.0.1', '10.213.0.3'
    ]
    assert root.findall('.//dds:port', FASTDDS_NS) == []


@pytest.mark.parametrize('own, peers, message', [
    ('127.0.0.1', ['10.213.0.1'], 'own_address: expected the unicast address'),
    ('10.213.0.1', ['224.0.0.1'], 'peer_addresses: expected the unicast address'),
    ('10.213.0.1', ['0.0.0.0'], 'peer_addresses: expected the unicast address'),
    ('host-a', [], "own_address: expected an IPv4 address, got 'host-a'"),
    ('10.213.0.1', ['fe80::1'], "peer_addresses: expected an IPv4 address, got 'fe80::1'"),
])
def test_host_profile_rejects_addresses_that_are_not_a_host_on_the_network(own, peers, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ros_env.host_profile_xml(own, peers)


def test_host_profile_rejects_a_participant_count_beyond_fast_dds_ids():
    with pytest.raises(ValueError, match='participants_per_host must be in 1..120'):
        ros_env.host_profile_xml('10.213.0.1', [], participants_per_host=0)


def test_host_environment_points_at_the_written_profile(tmp_path):
    profile = ros_env.write_host_profile(tmp_path / 'hosts' / 'a.xml', '192.168.213.10',
                                         ['192.168.213.11'])
    assert '192.168.213.11' in profile.read_text()
    env = ros_env.host_environment(9, profile, {'PATH': '/usr/bin'})
    assert env['FASTDDS_DEFAULT_PROFILES_FILE'] == env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(
        profile)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert env['ROS_DOMAIN_ID'] == '9' and env['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp'
    with pytest.raises(FileNotFoundError, match='missing.xml not found'):
        ros_env.host_environment(9, tmp_path / 'missing.xml')
