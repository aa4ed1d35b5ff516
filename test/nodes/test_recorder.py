"""The recorder's topic selection: by default every platoon topic, /clock and /diagnostics."""
from platoon_ros.nodes.recorder import Recorder
import pytest
from rclpy.parameter import Parameter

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
