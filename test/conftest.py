"""
Fixtures shared by the suite: a ROS domain per test, child process groups, rclpy contexts.

The test process joins ROS graphs itself (``rclpy_context``), so the loopback Fast DDS setup of
``ros_environment`` is put into its own environment here, before any test imports rclpy: the
suite stays on 127.0.0.1 even when pytest was started without ``scripts/ros_env.sh``.

The suite writes only under pytest's tmp_path: a session that leaves new ``platoon_*`` or
``launch_params_*`` entries in the system temp directory fails, naming them (the domain leases'
``platoon_ros_domains`` excepted, and those of another run on the machine: named by a running
process, or the run directory of another checkout).
"""
import json
import os
from pathlib import Path
import sys
import tempfile
from test.machine import scaled
from test.procs import ProcessGroup, REALTIME_NICENESS
import warnings

from platoon_ros.graph.domains import allocate_domain_id
from platoon_ros.graph.ros_env import ros_environment
import pytest

_PROCESS_WIDE_ROS_VARS = (
    'AMENT_PREFIX_PATH', 'RMW_IMPLEMENTATION', 'FASTDDS_DEFAULT_PROFILES_FILE',
    'FASTRTPS_DEFAULT_PROFILES_FILE', 'ROS_AUTOMATIC_DISCOVERY_RANGE')
os.environ.update(
    {name: value for name, value in ros_environment(0).items() if name in _PROCESS_WIDE_ROS_VARS})


#: What the suite must not leave in the system temp directory (glob patterns), and what may stay.
LEFT_BEHIND = ('platoon_*', 'launch_params_*')
SHARED = ('platoon_ros_domains',)
_TEMP_BEFORE = pytest.StashKey[set]()


def temp_entries():
    """Return the LEFT_BEHIND entries of the system temp directory, the SHARED ones left out."""
    temp = Path(tempfile.gettempdir())
    return {path for pattern in LEFT_BEHIND for path in temp.glob(pattern)
            if path.name not in SHARED}


def foreign(path):
    """
    Return whether ``path`` belongs to another run on the machine, not to this session.

    It does if a running process names it on its command line or works in it (this session has
    stopped every process it started by its end), or if it is the run directory of a ``platoon
    run`` from another checkout (its commands.json starts the nodes with another interpreter).
    """
    try:
        commands = json.loads((path / 'commands.json').read_text())
        if any(argv[0] != sys.executable for argv in commands['nodes'].values()):
            return True
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        pass
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmdline = (proc / 'cmdline').read_bytes().decode(errors='replace')
            cwd = os.readlink(proc / 'cwd')
        except OSError:  # gone, or not ours to read
            continue
        if str(path) in cmdline or cwd == str(path) or cwd.startswith(f'{path}/'):
            return True
    return False


@pytest.hookimpl(trylast=True)  # after pytest's tmp_path plugin has configured its factory
def pytest_configure(config):
    """
    Put the ROS log files of this process and of its children under pytest's base temp directory.

    rcl writes one file per process, into ~/.ros/log unless ROS_LOG_DIR says otherwise.
    """
    os.environ.setdefault('ROS_LOG_DIR', str(config._tmp_path_factory.getbasetemp() / 'ros_log'))


#: The pytest-xdist group of the ``realtime`` tests (``--dist loadgroup``: one worker runs them).
WALL_CLOCK_GROUP = 'wall_clock'


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist reads the xdist_group marks
def pytest_collection_modifyitems(config, items):
    """
    Put the ``realtime`` tests on one worker, and give each pytest-timeout's limit scaled.

    One after another: each runs its processes at REALTIME_NICENESS, so two of them at once would
    compete at that priority for the 2 cores, and each measured the other (a paced outage run
    slipped to a real-time factor of 0.20 at pace 0.225 beside the killed-run test). Beside one of
    them the other worker runs a lockstep or offline test, whose results do not depend on time.
    pytest.ini's ``timeout`` is for the reference machine; a paced run lasts its simulated time
    over the pace this machine holds (test.machine), so its bound stretches with it. The speed is
    measured only when such a test is selected.
    """
    realtime = [item for item in items if item.get_closest_marker('realtime') is not None]
    for item in realtime:
        item.add_marker(pytest.mark.xdist_group(WALL_CLOCK_GROUP))
    unbounded = [item for item in realtime if item.get_closest_marker('timeout') is None]
    if not unbounded or not config.getini('timeout'):
        return
    limit_s = scaled(float(config.getini('timeout')))
    for item in unbounded:
        item.add_marker(pytest.mark.timeout(limit_s))


def pytest_sessionstart(session):
    session.stash[_TEMP_BEFORE] = temp_entries()


@pytest.hookimpl(tryfirst=True)
def pytest_sessionfinish(session, exitstatus):
    """
    Fail the session if it left new entries in the temp directory.

    This runs before pytest's own clean-up of tmp_path, which depends on the exit status.
    """
    if _TEMP_BEFORE not in session.stash:
        return
    left = sorted(p for p in temp_entries() - session.stash[_TEMP_BEFORE] if not foreign(p))
    if left:
        reporter = session.config.pluginmanager.get_plugin('terminalreporter')
        message = (f'the test session left {len(left)} entries in {tempfile.gettempdir()} (tests '
                   f'write under tmp_path): {", ".join(p.name for p in left)}')
        if reporter is not None:
            reporter.write_line('')
            reporter.write_line(f'ERROR: {message}', red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture
def ros_domain():
    """Return a ROS domain id that no other test or run on this machine uses during the test."""
    with allocate_domain_id() as lease:
        yield lease.domain_id


@pytest.fixture(autouse=True)
def realtime_priority(request):
    """
    Run a test marked ``realtime`` at niceness REALTIME_NICENESS (test.procs), and its children.

    Before any other fixture of the test: the threads that rclpy starts for it and the processes
    it starts inherit the niceness of the test's thread (Linux keeps one per thread). Without root
    the test runs at the niceness it has. Restored after the test.
    """
    if request.node.get_closest_marker('realtime') is None:
        yield
        return
    before = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, REALTIME_NICENESS)
    except PermissionError:
        pass
    try:
        yield
    finally:
        os.setpriority(os.PRIO_PROCESS, 0, before)


@pytest.fixture
def process_group(ros_domain, tmp_path):
    """
    Return a :class:`test.procs.ProcessGroup` on the test's ROS domain, logging under tmp_path.

    At teardown every child still running gets SIGINT, then SIGKILL after
    ``procs.STOP_TIMEOUT_S``; a child that had to be killed is reported as a warning.
    """
    group = ProcessGroup(ros_environment(ros_domain), tmp_path / 'procs')
    try:
        yield group
    finally:
        group.stop_all()
        if group.killed:
            warnings.warn(f'killed after ignoring SIGINT: {", ".join(group.killed)} '
                          f'(output in {group.log_dir})')


@pytest.fixture
def busy_cores(process_group):
    """Start a CPU-bound process on each core for the test (stopped with the process group)."""
    for i in range(os.cpu_count()):
        process_group.start_python(f'busy_{i}', '-c', 'while True: pass')


@pytest.fixture
def rclpy_context(ros_domain):
    """
    Return an initialised rclpy Context on the test's ROS domain, shut down after the test.

    No signal handlers are installed for it. Create nodes with ``Node(name, context=...)`` and
    executors with ``SingleThreadedExecutor(context=...)``, and destroy the nodes in the test.
    """
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        yield context
    finally:
        context.try_shutdown()
