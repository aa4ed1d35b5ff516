"""
Environment, ROS domain ids and config files for the processes that make up a platoon run.

Everything here is plain Python (no rclpy import), so the launcher and the tests can prepare a
child's environment before any ROS library is loaded.

- :func:`ros_environment` builds the environment of a child process: Fast DDS on loopback only
  (``config/fastdds_localhost.xml``), a given ROS domain id, a headless matplotlib.
- The ROS domain id itself is leased by platoon_ros.graph.domains (one run per id on a machine).
- :func:`config_path` finds a file under the package's ``config/`` directory, in the source tree
  or in the installed share directory.
- :func:`host_profile_xml` / :func:`write_host_profile` and :func:`host_environment` are the
  cross-host variant (docs/hosts.md): one Fast DDS profile per host, UDPv4 on the host's own
  address only, discovery by unicast to the other hosts, no shared memory and no multicast.

What the loopback setup does (rmw_fastrtps_cpp 8.4.3, Fast DDS 2.14; see
test/graph/test_ros_env.py): the profile takes effect, its UDPv4 transport is whitelisted to
127.0.0.1 and binds the participant's RTPS discovery port there (with a shared-memory-only
control profile that port is bound on 0.0.0.0). ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST makes
rmw_fastrtps append a shared-memory and a UDPv4 transport of its own to the profile's, with
127.0.0.1 as initial peer and multicast off. That UDPv4 transport has no whitelist: it opens send
sockets bound to 0.0.0.0 and to each interface's address, and may bind a user-data port on
0.0.0.0. Every datagram the participants sent went to 127.0.0.1 (traced with strace).
"""
from collections.abc import Iterable, Mapping
import ipaddress
import os
from pathlib import Path
import sys

PACKAGE = 'platoon_ros'
FASTDDS_PROFILE = 'fastdds_localhost.xml'

# The repository root when this module runs from a source checkout or an editable install.
_SOURCE_ROOT = Path(__file__).resolve().parents[2]


def config_path(*parts: str) -> Path:
    """
    Return the path of a file under the package's ``config/`` directory.

    Looks in the source tree first (a checkout or an editable install), then in the installed
    share directory ``<prefix>/share/platoon_ros/config`` found through the ament index
    (AMENT_PREFIX_PATH), then in ``<sys.prefix>/share/platoon_ros/config`` (a pip install).

    :param parts: path components below ``config/``, e.g. ``('scenarios', 'paper_delay.yaml')``.
    :return: the absolute path of the first existing candidate.
    :raises FileNotFoundError: naming the file and every place that was looked in.
    """
    if not parts:
        raise ValueError('config_path() needs at least one path component')
    candidates = [config_dir / Path(*parts) for config_dir in config_dirs()]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    looked_in = ', '.join(str(c) for c in candidates)
    raise FileNotFoundError(
        f'{PACKAGE} config file {Path(*parts)} not found; looked in: {looked_in}')


def config_dirs() -> list[Path]:
    """Candidate ``config/`` directories, most specific first (see :func:`config_path`)."""
    dirs = []
    if (_SOURCE_ROOT / 'package.xml').is_file():
        dirs.append(_SOURCE_ROOT / 'config')
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory(PACKAGE, print_warning=False)) / 'config')
    except (ImportError, LookupError, OSError):
        # ament_index_python missing, package not in the index, or AMENT_PREFIX_PATH unset.
        pass
    dirs.append(Path(sys.prefix) / 'share' / PACKAGE / 'config')
    return list(dict.fromkeys(dirs))


def _has_ament_index(prefix_path: str) -> bool:
    """Whether any entry of an AMENT_PREFIX_PATH value holds a ``share/ament_index``."""
    return any(
        entry and (Path(entry) / 'share' / 'ament_index').is_dir()
        for entry in prefix_path.split(os.pathsep))


def ros_environment(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """
    Return the environment for a child process that joins ROS domain ``domain_id``.

    A copy of ``base`` (``os.environ`` by default) with:

    - AMENT_PREFIX_PATH: kept when it already names a prefix with a ``share/ament_index`` (a
      user's ROS install or colcon workspace), with ``sys.prefix`` appended when that holds an
      ament index too; otherwise ``sys.prefix`` (the venv that ships rclpy and the RMW).
    - RMW_IMPLEMENTATION=rmw_fastrtps_cpp.
    - FASTDDS_DEFAULT_PROFILES_FILE and FASTRTPS_DEFAULT_PROFILES_FILE: the shipped loopback
      profile ``config/fastdds_localhost.xml`` (shared memory plus UDPv4 whitelisted to
      127.0.0.1; see the module docstring for what rmw_fastrtps adds).
    - ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_DOMAIN_ID=``domain_id``.
    - MPLBACKEND=Agg (no display needed), PYTHONUNBUFFERED=1 (logs reach files as written).

    :param domain_id: ROS domain id, 0..232 (see :func:`allocate_domain_id` for a free one).
    :param base: environment to start from; not modified.
    :raises ValueError: if ``domain_id`` is out of range.
    :raises FileNotFoundError: if the Fast DDS profile cannot be found.
    """
    if not 0 <= domain_id <= 232:
        raise ValueError(f'domain_id must be in 0..232 (Fast DDS UDP port range), got {domain_id}')
    env = dict(os.environ if base is None else base)
    prefix_path = env.get('AMENT_PREFIX_PATH', '')
    if not _has_ament_index(prefix_path):
        env['AMENT_PREFIX_PATH'] = sys.prefix
    elif _has_ament_index(sys.prefix) and sys.prefix not in prefix_path.split(os.pathsep):
        env['AMENT_PREFIX_PATH'] = prefix_path + os.pathsep + sys.prefix
    profile = str(config_path(FASTDDS_PROFILE))
    env.update({
        'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
        'FASTDDS_DEFAULT_PROFILES_FILE': profile,
        'FASTRTPS_DEFAULT_PROFILES_FILE': profile,
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_DOMAIN_ID': str(domain_id),
        'MPLBACKEND': 'Agg',
        'PYTHONUNBUFFERED': '1',
    })
    return env


def command_rcl_arguments(env: Mapping[str, str] | None = None) -> list[str]:
    """
    Return the ``rclpy.init`` arguments of a ``platoon`` command's own ROS process (record, play).

    rcl writes a log file per process, into ``~/.ros/log`` unless ROS_LOG_DIR says where. Without
    ROS_LOG_DIR (in ``env``, ``os.environ`` by default) the command's process writes none
    (``--disable-external-lib-logs``; its log messages still reach stderr), so that nothing of it
    stays in the home directory; with it, rcl's own behaviour (no arguments).
    """
    env = os.environ if env is None else env
    if env.get('ROS_LOG_DIR'):
        return []
    return ['platoon', '--ros-args', '--disable-external-lib-logs']


#: Default of ``participants_per_host`` in :func:`host_profile_xml`: DDS participants (node
#: processes) on one host that the others must discover.
HOST_PARTICIPANTS = 8


def host_profile_xml(
    own_address: str,
    peer_addresses: Iterable[str],
    participants_per_host: int = HOST_PARTICIPANTS,
    discovery_server: bool = False,
) -> str:
    """
    Return a Fast DDS profile for the processes of one host of a platoon spread over several hosts.

    - One UDPv4 transport whitelisted to ``own_address``, builtin transports off: no shared
      memory (processes on hosts that share /dev/shm, such as network namespaces, would talk
      through it past the network) and nothing on any other interface.
    - Discovery by unicast only: the metatraffic unicast locator is ``own_address`` and the
      initial peers are ``own_address`` and every peer, each on the discovery ports of
      participant ids 0 .. ``participants_per_host - 1``. With a metatraffic locator set, Fast
      DDS adds no multicast locator, so nothing is sent to 239.255.0.1.

    - With ``discovery_server``: no initial peers; the processes are clients of a discovery server
      (platoon_ros.graph.discovery, ROS_DISCOVERY_SERVER from :func:`host_environment`), which
      connects any number of participants per host.

    Use it with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT`` (:func:`host_environment`):
    LOCALHOST would add rmw_fastrtps's own shared-memory transport, SUBNET its multicast.

    :param own_address: this host's IPv4 address on the network that joins the hosts.
    :param peer_addresses: the other hosts' IPv4 addresses (``own_address`` may be among them).
    :param participants_per_host: most DDS participants (one per node process) on any host.
    :param discovery_server: discovery through a server instead of the initial peers.
    :return: the profile as an XML document.
    :raises ValueError: naming the argument, for an address that is not a unicast IPv4 address
        other than loopback, or a participant count outside 1..120.
    """
    own = _host_address('own_address', own_address)
    peers = [_host_address('peer_addresses', address) for address in peer_addresses]
    if not 1 <= participants_per_host <= 120:
        raise ValueError(f'participants_per_host must be in 1..120 (Fast DDS participant ids), '
                         f'got {participants_per_host}')
    initial_peers = '\n'.join(
        f'            <locator><udpv4><address>{address}</address></udpv4></locator>'
        for address in dict.fromkeys([own, *peers]))
    initial_peers = (
        ''
        if discovery_server
        else f"""
          <initialPeersList>
{initial_peers}
          </initialPeersList>"""
    )
    how = (
        'clients of a discovery server'
        if discovery_server
        else 'discovery by unicast to the\n  initial peers'
    )
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<!--
  platoon_ros cross-host Fast DDS profile for the host {own} (platoon_ros.graph.ros_env,
  docs/hosts.md). UDPv4 on {own} only, no shared memory, {how}.
  Use with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>platoon_udp_host</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>{participants_per_host}</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>{own}</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="platoon_host" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>platoon_udp_host</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>{own}</address></udpv4></locator>
          </metatrafficUnicastLocatorList>{initial_peers}
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def write_host_profile(
    path: Path,
    own_address: str,
    peer_addresses: Iterable[str],
    participants_per_host: int = HOST_PARTICIPANTS,
    discovery_server: bool = False,
) -> Path:
    """Write :func:`host_profile_xml` to ``path`` (parents created) and return the path."""
    path = Path(path)
    xml = host_profile_xml(own_address, peer_addresses, participants_per_host, discovery_server)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(xml)
    return path


def host_environment(
    domain_id: int,
    profile: Path,
    base: Mapping[str, str] | None = None,
    discovery_server: str | None = None,
    super_client: bool = False,
) -> dict[str, str]:
    """
    :func:`ros_environment` for a process on one host of a multi-host platoon.

    The same as ``ros_environment(domain_id, base)`` but with FASTDDS_DEFAULT_PROFILES_FILE and
    FASTRTPS_DEFAULT_PROFILES_FILE set to ``profile`` (from :func:`write_host_profile`) and
    ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT, so that rmw_fastrtps adds no transport and no
    peer of its own to the profile's. With ``discovery_server`` (``address:port``, a profile
    written with ``discovery_server``) ROS_DISCOVERY_SERVER too, and ROS_SUPER_CLIENT=TRUE for a
    ``super_client`` (a process that looks at the whole graph: platoon_ros.graph.discovery).

    :raises FileNotFoundError: if ``profile`` does not exist.
    """
    profile = Path(profile).resolve()
    if not profile.is_file():
        raise FileNotFoundError(
            f'Fast DDS host profile {profile} not found (write_host_profile writes one)')
    env = ros_environment(domain_id, base)
    env.update({
        'FASTDDS_DEFAULT_PROFILES_FILE': str(profile),
        'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
    })
    for name in ('ROS_DISCOVERY_SERVER', 'ROS_SUPER_CLIENT'):
        env.pop(name, None)
    if discovery_server:
        env['ROS_DISCOVERY_SERVER'] = discovery_server
        if super_client:
            env['ROS_SUPER_CLIENT'] = 'TRUE'
    return env


def _host_address(argument: str, address: str) -> str:
    """``address`` in canonical form if it is a unicast IPv4 address other than loopback."""
    try:
        ip = ipaddress.IPv4Address(address)
    except ValueError:
        raise ValueError(f'{argument}: expected an IPv4 address, got {address!r}') from None
    if ip.is_loopback or ip.is_multicast or ip.is_unspecified or ip == ipaddress.IPv4Address(
            '255.255.255.255'):
        raise ValueError(
            f'{argument}: expected the unicast address of a network interface that joins the '
            f'hosts, got {address}')
    return str(ip)
