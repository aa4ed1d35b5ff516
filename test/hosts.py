"""
Test hosts: network namespaces joined by veth links to a bridge, created and removed by a test.

:class:`HostNetwork` creates, for the test process ``<pid>``::

    pt<pid>_sw            the switch: bridge br0, one port h<i> per host
    pt<pid>_h<i>          host i: lo up, eth0 (veth peer of h<i>) with <subnet>.<i + 1>/24

Nothing is added to the test's own network namespace: every address lives on a veth inside the
namespaces, so DDS traffic between the hosts never leaves them. :meth:`HostNetwork.cut` and
:meth:`HostNetwork.restore` take a host's eth0 down and up (``ip link set``), which cuts it from
every other host. :meth:`HostNetwork.close` kills whatever still runs inside a namespace and
deletes the namespaces (their veths go with them); namespaces left by a test process that died
are deleted by the next :meth:`HostNetwork.create`.
"""
from collections.abc import Sequence
import os
import re
import shutil
import signal
import subprocess

from platoon_ros.graph.domains import pid_alive

#: The /24 the hosts' addresses come from: private, and only ever on veths inside the namespaces.
DEFAULT_SUBNET = '10.213.0'
#: Name of each host's link to the switch, inside its namespace.
HOST_LINK = 'eth0'
#: How long one ``ip`` command may take (s).
IP_TIMEOUT_S = 10.0

_NAME = re.compile(r'^pt(\d+)_(sw|h\d+)$')


class HostsUnavailable(RuntimeError):
    """
    Network namespaces cannot be created here.

    Network namespaces cannot be created here (no ``ip``, or not root: no CAP_SYS_ADMIN,
    CAP_NET_ADMIN).
    """


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run ``ip *args``; on failure (``check``) raise naming the command and its stderr."""
    done = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=IP_TIMEOUT_S)
    if check and done.returncode != 0:
        raise RuntimeError(
            f"ip {' '.join(args)} failed ({done.returncode}): {done.stderr.strip()}")
    return done

    return True


class HostNetwork:
    """
    ``count`` test hosts on one switch; use :meth:`create`, and :meth:`close` on every path.

    :param prefix: the namespaces' common prefix, ``pt<pid>``.
    :param count: number of hosts.
    :param subnet: the first three octets of the hosts' /24.
    """

    def __init__(self, prefix: str, count: int, subnet: str) -> None:
        self.prefix = prefix
        self.count = count
        self.subnet = subnet
        self.switch = f'{prefix}_sw'
        self.namespaces = [f'{prefix}_h{i}' for i in range(count)]
        self._created: list[str] = []

    @classmethod
    def create(cls, count: int, subnet: str = DEFAULT_SUBNET) -> 'HostNetwork':
        """
        Create the switch and ``count`` hosts, each with its address and link up.

        :raises HostsUnavailable: if ``ip`` is missing or a namespace cannot be created (the
            reason, for a skip message); anything created so far is removed.
        """
        if not 1 <= count <= 250:
            raise ValueError(f'count must be in 1..250, got {count}')
        if shutil.which('ip') is None:
            raise HostsUnavailable('the ip command (iproute2) is not installed')
        remove_stale_namespaces()
        network = cls(f'pt{os.getpid()}', count, subnet)
        try:
            network._add_namespace(network.switch)
        except RuntimeError as err:
            raise HostsUnavailable('cannot create a network namespace (needs root: CAP_SYS_ADMIN '
                                   f'and CAP_NET_ADMIN): {err}') \
                from None
        try:
            network._build()
        except BaseException:
            network.close()
            raise
        return network

    def _add_namespace(self, name: str) -> None:
        _ip('netns', 'add', name)
        self._created.append(name)
        _ip('-n', name, 'link', 'set', 'lo', 'up')

    def _build(self) -> None:
        _ip('-n', self.switch, 'link', 'add', 'br0', 'type', 'bridge')
        _ip('-n', self.switch, 'link', 'set', 'br0', 'up')
        for i, namespace in enumerate(self.namespaces):
            self._add_namespace(namespace)
            port = f'h{i}'
            _ip('link', 'add', HOST_LINK, 'netns', namespace, 'type', 'veth', 'peer', 'name', port,
                'netns', self.switch)
            _ip('-n', self.switch, 'link', 'set', port, 'master', 'br0')
            _ip('-n', self.switch, 'link', 'set', port, 'up')
            _ip('-n', namespace, 'addr', 'add', f'{self.address(i)}/24', 'dev', HOST_LINK)
            _ip('-n', namespace, 'link', 'set', HOST_LINK, 'up')

    def address(self, i: int) -> str:
        """Host ``i``'s IPv4 address."""
        return f'{self.subnet}.{i + 1}'

    @property
    def addresses(self) -> list[str]:
        return [self.address(i) for i in range(self.count)]

    def command(self, i: int, argv: Sequence[str]) -> list[str]:
        """``argv`` run inside host ``i`` (``ip netns exec`` execs it: the pid stays the same)."""
        return ['ip', 'netns', 'exec', self.namespaces[i], *argv]

    def cut(self, i: int) -> None:
        """Take host ``i``'s link down: it can reach no other host, and no other host it."""
        _ip('-n', self.namespaces[i], 'link', 'set', HOST_LINK, 'down')

    def restore(self, i: int) -> None:
        """Bring host ``i``'s link back up (its address and route come back with it)."""
        _ip('-n', self.namespaces[i], 'link', 'set', HOST_LINK, 'up')

    def link_up(self, i: int) -> bool:
        """Whether host ``i``'s link is administratively up."""
        flags = _ip('-n', self.namespaces[i], '-o', 'link', 'show', HOST_LINK).stdout
        return bool(re.search(r'<[^>]*\bUP\b[^>]*>', flags))

    def close(self) -> None:
        """
        Kill every process still inside the namespaces and delete them.

        Idempotent.
        """
        for namespace in reversed(self._created):
            _delete_namespace(namespace)
        self._created = []

    def __enter__(self) -> 'HostNetwork':
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def _delete_namespace(namespace: str) -> None:
    """
    SIGKILL the processes in ``namespace`` and delete it.

    SIGKILL the processes in ``namespace`` (a safety net: tests stop theirs first) and delete it.
    """
    pids = _ip('netns', 'pids', namespace, check=False).stdout.split()
    for pid in pids:
        try:
            os.kill(int(pid), signal.SIGKILL)
        except ProcessLookupError:
            pass
    _ip('netns', 'del', namespace, check=False)


def remove_stale_namespaces() -> list[str]:
    """
    Delete the ``pt<pid>_*`` namespaces of test processes that no longer run.

    Returns their names.
    """
    listed = _ip('netns', 'list', check=False).stdout.split('\n')
    stale = []
    for line in listed:
        name = line.split(' ', 1)[0]
        match = _NAME.match(name)
        if match and not pid_alive(int(match.group(1))):
            _delete_namespace(name)
            stale.append(name)
    return stale
