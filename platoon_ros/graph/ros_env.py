"""
Environment, ROS domain ids and config files for the processes that make up a platoon run.

Everything here is plain Python (no rclpy import), so the launcher and the tests can prepare a
child's environment before any ROS library is loaded.

- :func:`ros_environment` builds the environment of a child process: Fast DDS on loopback only
  (``config/fastdds_localhost.xml``), a given ROS domain id, a headless matplotlib.
- :class:`DomainLease` (from :func:`allocate_domain_id`) reserves a ROS domain id that no other
  run on this machine holds at the same time, so parallel test runs and demos cannot cross-talk:
  an exclusive ``flock`` that the kernel releases when its process ends, however it ends.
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
import fcntl
import ipaddress
import os
from pathlib import Path
import random
import sys
import tempfile

PACKAGE = 'platoon_ros'
FASTDDS_PROFILE = 'fastdds_localhost.xml'

#: Domain ids handed out by :func:`allocate_domain_id`, inclusive. 0 (everyone's default) is left
#: out; Fast DDS's UDP ports for ids up to 101 stay below Linux's ephemeral range (32768 and up).
FIRST_DOMAIN_ID = 1
LAST_DOMAIN_ID = 100

#: Where the domain lock files live: shared by every user and run on this machine.
DEFAULT_LOCK_DIR = Path(tempfile.gettempdir()) / 'platoon_ros_domains'
#: The file of DEFAULT_LOCK_DIR that names the id the next lease starts its search at.
NEXT_FILE = 'next'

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


class DomainLease:
    """
    A ROS domain id reserved for one run; a context manager that releases it on exit.

    The reservation is an exclusive ``flock`` of the file ``<lock_dir>/domain_<id>.lock``, held on
    a file descriptor that stays open for the lease's lifetime. The kernel drops the lock when the
    descriptor is closed, which happens when the process exits however it ends (SIGKILL
    included), so a lease never outlives its process and nothing has to be reclaimed. The file
    names the holder's pid, for people only: the allocation looks at the lock, not at the pid. Use
    :func:`allocate_domain_id` to get one.

    The lease belongs to the process that allocated it: the descriptor is not inherited by the
    children it starts (close-on-exec), so stop them before the allocating process exits.

    :param domain_id: the reserved ROS domain id.
    :param lock_path: the lock file that holds the reservation.
    :param fd: the open descriptor that holds the ``flock`` (None: the lease holds no lock).
    """

    def __init__(self, domain_id: int, lock_path: Path, fd: int | None = None) -> None:
        self.domain_id = domain_id
        self.lock_path = lock_path
        self._fd = fd
        self._pid = os.getpid()

    def release(self) -> None:
        """
        Give the domain id back.

        Idempotent. The lock file is removed while the lock is still held (a process that opened
        it meanwhile sees that and opens the new one), unless it no longer names this process; so
        are the other lock files nobody holds (:func:`_remove_stale_locks`: a SIGKILLed
        holder's), and the directory too once it is empty, so that nothing stays behind in the
        temp directory (a process about to create a lock in it makes it again,
        :func:`_try_lock`).
        """
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            if os.getpid() == self._pid and _lock_owner(self.lock_path) == self._pid and \
                    os.stat(self.lock_path).st_ino == os.fstat(fd).st_ino:
                self.lock_path.unlink()
        except (FileNotFoundError, PermissionError):
            pass  # gone already, or another user's file in the sticky directory
        finally:
            os.close(fd)  # releases the flock (in a forked child only its copy of the descriptor)
        lock_dir = self.lock_path.parent
        _remove_stale_locks(lock_dir, self.lock_path)
        try:
            if not any(lock_dir.glob('domain_*.lock')):  # the last lease: nothing stays behind
                (lock_dir / NEXT_FILE).unlink()
            lock_dir.rmdir()
        except OSError:
            pass  # other leases in it, or another user's directory

    def __enter__(self) -> 'DomainLease':
        return self

    def __exit__(self, *exc_info) -> None:
        self.release()

    def __repr__(self) -> str:
        return f'DomainLease(domain_id={self.domain_id}, lock_path={str(self.lock_path)!r})'


def allocate_domain_id(first: int = FIRST_DOMAIN_ID, last: int = LAST_DOMAIN_ID,
                       lock_dir: Path | None = None) -> DomainLease:
    """
    Reserve a ROS domain id in ``first..last`` that no live process holds.

    The first free one after the id handed out last on this machine (``<lock_dir>/next``, kept
    while any lease is held; without it, from a random id), so that a domain just given back is
    the last to be handed out again: the discovery data of a process that ended without saying so
    (SIGKILL) stays in Fast DDS for its participant's lease duration, and a run started on the same
    domain within it would take that process for a foreign node.

    :param first: lowest id to hand out (inclusive).
    :param last: highest id to hand out (inclusive).
    :param lock_dir: directory of the lock files; :data:`DEFAULT_LOCK_DIR` by default, which
        every run on the machine shares (pass another one only to test this function).
    :return: the lease; release it (or use it as a context manager) when the run is over.
    :raises RuntimeError: if every id in the range is held by a live process.
    """
    if not 0 <= first <= last <= 232:
        raise ValueError(f'need 0 <= first <= last <= 232, got first={first}, last={last}')
    lock_dir = DEFAULT_LOCK_DIR if lock_dir is None else Path(lock_dir)
    _make_shared_dir(lock_dir)
    count = last - first + 1
    start = _next_domain_id(lock_dir, first, last)
    for i in range(count):
        domain_id = first + (start - first + i) % count
        lock_path = lock_dir / f'domain_{domain_id}.lock'
        fd = _try_lock(lock_path)
        if fd is not None:
            _write_next(lock_dir, first + (domain_id - first + 1) % count)
            return DomainLease(domain_id, lock_path, fd)
    raise RuntimeError(
        f'no free ROS domain id in {first}..{last}: every lock in {lock_dir} is held by a live '
        'process')


def _next_domain_id(lock_dir: Path, first: int, last: int) -> int:
    """Return the id the next lease starts at: ``<lock_dir>/next`` if in range, else at random."""
    try:
        next_id = int((lock_dir / NEXT_FILE).read_text())
    except (OSError, ValueError):
        next_id = -1
    # Not a run's randomness: only where the search for a free domain starts.
    return next_id if first <= next_id <= last else random.SystemRandom().randint(first, last)


def _write_next(lock_dir: Path, next_id: int) -> None:
    """
    Write ``next_id`` into ``<lock_dir>/next``.

    A reader that meets it half written starts from a random id (:func:`_next_domain_id`).
    """
    try:
        (lock_dir / NEXT_FILE).write_text(f'{next_id}\n')
    except OSError:
        pass  # another user's file in the sticky directory: the search then starts elsewhere


def _make_shared_dir(path: Path) -> None:
    """Create ``path`` writable by every user (sticky, like /tmp) if it does not exist."""
    try:
        path.mkdir(parents=True)
    except FileExistsError:
        return
    try:
        path.chmod(0o1777)
    except PermissionError:
        pass


def _try_lock(lock_path: Path) -> int | None:
    """
    Take the exclusive ``flock`` of ``lock_path`` without waiting.

    Return the descriptor that holds it, with this pid written into the file, or None if another
    open descriptor (a live process) holds it. A file that its holder removed between this
    process's open and lock is not the lease any more: the new one at the path is tried.
    """
    while True:
        try:
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except FileNotFoundError:  # the last lease of the directory removed it meanwhile
            _make_shared_dir(lock_path.parent)
            continue
        except PermissionError as error:  # another user's file: flock works read-only too
            try:
                fd = os.open(lock_path, os.O_RDONLY | os.O_CLOEXEC)
            except FileNotFoundError:
                if not os.access(lock_path.parent, os.W_OK):
                    raise error from None
                continue  # its holder just removed it: create it
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:
            current = os.stat(lock_path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f'{os.getpid()}\n'.encode(), 0)
    except OSError:
        pass  # read-only descriptor of another user's file: the lock is what counts
    return fd


def _remove_stale_locks(lock_dir: Path, own: Path) -> None:
    """
    Remove the lock files of ``lock_dir`` but ``own`` that no live process holds (a killed one's).

    Each is removed while this process holds its lock, as :meth:`DomainLease.release` removes its
    own: an allocator that opened it meanwhile finds it gone after its lock and opens a new one.
    """
    for lock_path in lock_dir.glob('domain_*.lock'):
        if lock_path == own:
            continue
        try:
            fd = os.open(lock_path, os.O_RDONLY | os.O_CLOEXEC)
        except OSError:
            continue  # removed meanwhile, or not readable
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if os.stat(lock_path).st_ino == os.fstat(fd).st_ino:
                lock_path.unlink()
        except OSError:
            pass  # held by a live process, gone meanwhile, or another user's file
        finally:
            os.close(fd)


def _lock_owner(lock_path: Path) -> int | None:
    """Return the pid written in a lock file, or None if it is missing or holds no pid."""
    try:
        text = lock_path.read_text().strip()
    except (FileNotFoundError, PermissionError):
        return None
    return int(text) if text.isdigit() else None


def pid_alive(pid: int) -> bool:
    """Whether a process with this pid exists (a zombie counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, owned by another user
    return True
