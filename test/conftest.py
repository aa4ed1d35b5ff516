"""
Fixtures shared by the suite: a ROS domain per test, child process groups, rclpy contexts.

The test process joins ROS graphs itself (``rclpy_context``), so the loopback Fast DDS setup of
``ros_environment`` is put into its own environment here, before any test imports rclpy: the
suite stays on 127.0.0.1 even when pytest was started without ``scripts/ros_env.sh``.
"""
import os
from test.procs import ProcessGroup
import warnings

from platoon_ros.cli.ros_env import allocate_domain_id, ros_environment
import pytest

_PROCESS_WIDE_ROS_VARS = (
    'AMENT_PREFIX_PATH', 'RMW_IMPLEMENTATION', 'FASTDDS_DEFAULT_PROFILES_FILE',
    'FASTRTPS_DEFAULT_PROFILES_FILE', 'ROS_AUTOMATIC_DISCOVERY_RANGE')
os.environ.update(
    {name: value for name, value in ros_environment(0).items() if name in _PROCESS_WIDE_ROS_VARS})


@pytest.fixture
def ros_domain():
    """
    Return a ROS domain id that no other test or run on this machine uses.

    A ROS domain id that no other test or run on this machine uses until the test ends.
    """
    with allocate_domain_id() as lease:
        yield lease.domain_id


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
