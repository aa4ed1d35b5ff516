"""Every node of the graph exits within 2 s of SIGINT or SIGTERM, also while it waits for input
that never comes (a follower without a predecessor, a plant without vehicles)."""
import signal
import sys
import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from test.procs import wait_until

pytestmark = pytest.mark.slow

NODES = {
    'follower': ('platoon_ros.nodes.vehicle', ['-r', '__ns:=/vehicle_1', '-p', 'index:=1'], '/vehicle_1/model'),
    'leader': ('platoon_ros.nodes.vehicle', ['-r', '__ns:=/vehicle_0', '-p', 'index:=0'], '/vehicle_0/model'),
    'plant': ('platoon_ros.nodes.plant', ['-p', 'vehicle_count:=3'], '/vehicle_2/gap'),
}


def topic_has_publisher(context, topic):
    node = Node('shutdown_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        wait_until(lambda: node.count_publishers(topic) > 0, 30.0, f'a publisher on {topic}',
                   step=lambda: executor.spin_once(timeout_sec=0.05))
    finally:
        executor.shutdown()
        node.destroy_node()


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('which', sorted(NODES))
def test_node_exits_within_2_s_of_the_signal_while_waiting(which, signum, process_group, rclpy_context):
    module, ros_args, topic = NODES[which]
    child = process_group.start(which, [sys.executable, '-m', module, '--ros-args', *ros_args])
    topic_has_publisher(rclpy_context, topic)
    sent = time.monotonic()
    child.send_signal(signum)
    child.wait(5.0)
    assert time.monotonic() - sent < 2.0, f'{which} took too long to exit:\n{child.output_tail()}'
    assert child.popen.returncode in (0, -signum), child.output_tail()
    assert 'Traceback' not in child.stderr()


@pytest.mark.parametrize('argv,words', [
    (['platoon_ros.nodes.vehicle', '-p', 'mode:=fast'], "parameter mode: expected one of ['lockstep', 'realtime']"),
    (['platoon_ros.nodes.vehicle', '-p', 'theta_s:=0.015'], 'parameter theta_s: expected a whole number'),
    (['platoon_ros.nodes.vehicle', '-p', 'index:=0', '-p', 'leader.profile:=zigzag'], 'parameter leader.profile'),
    (['platoon_ros.nodes.vehicle', '-p', 'beta:=-3.0'], 'parameter beta'),
    (['platoon_ros.nodes.plant', '-p', 'vehicle_count:=3', '-p', 'drag:=[0.4, 0.5]'],
     'parameter drag: expected 3 values'),
    (['platoon_ros.nodes.plant', '-p', 'initial_gaps_m:=[2.0, -1.0]', '-p', 'vehicle_count:=3'],
     'parameter initial_gaps_m: expected values > 0'),
    (['platoon_ros.nodes.plant', '-p', 'u_min_mps2:=5.0', '-p', 'u_max_mps2:=1.0'], 'parameter u_min_mps2'),
])
def test_bad_parameters_exit_2_naming_the_parameter(argv, words, process_group):
    module, *params = argv
    child = process_group.start('bad', [sys.executable, '-m', module, '--ros-args', *params])
    child.wait(20.0)
    assert child.popen.returncode == 2, child.output_tail()
    assert words in child.stderr() and 'Traceback' not in child.stderr()
