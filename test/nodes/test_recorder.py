"""The recorder's topic selection and its log times under use_sim_time."""
from test.procs import wait_until

from platoon_ros.bag.reader import BagReader
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.recorder import Recorder
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

PLATOON_TOPICS = ('/vehicle_0/speed', '/vehicle_12/predecessor_control', '/vehicle_3/model',
                  '/plant/ground_truth', '/plant/start_time', '/platoon/scenario', '/clock',
                  '/diagnostics')
OTHER_TOPICS = ('/rosout', '/parameter_events', '/chatter', '/vehicle_x/gap', '/plantation/gap',
                '/clock2')


@pytest.fixture
def recorder(rclpy_context, tmp_path):
    """
    Return a recorder node with parameter overrides (name -> value).

    Closed and destroyed after the test.
    """
    nodes = []

    def make(**parameters):
        overrides = [Parameter('output_dir', value=str(tmp_path / f'bag_{len(nodes)}'))]
        overrides += [Parameter(name, value=value) for name, value in parameters.items()]
        nodes.append(Recorder(context=rclpy_context, parameter_overrides=overrides))
        return nodes[-1]
    yield make
    for node in nodes:
        node.close()
        node.destroy_node()


def test_default_selection_is_the_platoon_graph(recorder):
    config = recorder().config
    assert all(config.selects(topic) for topic in PLATOON_TOPICS)
    assert not any(config.selects(topic) for topic in OTHER_TOPICS)


def test_explicit_selections(recorder):
    every = recorder(topic_regex='.*', exclude_regex='/vehicle_.*').config
    assert every.selects('/rosout') and every.selects('/plant/ground_truth')
    assert not every.selects('/vehicle_1/gap') and not every.selects('/_hidden/topic')
    named = recorder(topics=['/chatter', '/_hidden/topic']).config
    assert named.selects('/chatter') and named.selects(
        '/_hidden/topic') and not named.selects('/clock')


def test_under_use_sim_time_log_times_are_the_last_clock(recorder, rclpy_context):
    """
    Log messages before the first /clock at 0, later ones at the last /clock.

    Discovery runs on the system clock meanwhile (sim time stands still until /clock starts).
    """
    node = recorder(topics=['/clock', '/chatter'], use_sim_time=True, discovery_period_s=0.05)
    talker = Node('talker', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    try:
        chatter = talker.create_publisher(String, '/chatter', ifc.LATCHED_QOS)
        clock = talker.create_publisher(Clock, '/clock', ifc.CLOCK_QOS)

        def spin_until(condition, what):
            wait_until(lambda: executor.spin_once(timeout_sec=0.01) or condition(), 20, what)
        chatter.publish(String(data='before'))
        spin_until(lambda: node.message_count == 1 and clock.get_subscription_count() >= 1,
                   'the recorder subscribed to /chatter and /clock')
        clock.publish(Clock(clock=ifc.to_stamp(5_000_000_000)))
        spin_until(lambda: node.message_count == 2, 'the /clock tick recorded')
        chatter.publish(String(data='after'))
        spin_until(lambda: node.message_count == 3, 'the second /chatter recorded')
    finally:
        executor.shutdown()
        talker.destroy_node()
    node.close()
    logged = [(m.topic, m.log_time_ns) for m in BagReader(node.config.output_dir).messages()]
    assert logged == [('/chatter', 0), ('/clock', 5_000_000_000), ('/chatter', 5_000_000_000)]
