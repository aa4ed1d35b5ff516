"""The run monitor's diagnostics: the last status of each node, and each follower's detections."""
import math
from types import SimpleNamespace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from platoon_ros.graph.diagnostics import detections_of, Diagnostics, refused_messages
from platoon_ros.graph.foreign import admitted_topics
from platoon_ros.graph.plan import NodeSpec


class _Node:
    """The one call of an rclpy node that Diagnostics makes: it keeps the callback."""

    def create_subscription(self, msg_type, topic, callback, qos):
        self.callback = callback
        return SimpleNamespace(topic=topic)


def _status(name, **values):
    return DiagnosticStatus(name=name, values=[KeyValue(key=k, value=str(v))
                                               for k, v in values.items()])


def test_a_status_published_at_the_detection_gives_its_period_residual_and_threshold():
    values = {'period': '201', 'detector_last_detection_period': '200',
              'detector_residual_mps2': '0.875', 'detector_threshold_mps2': '0.625'}
    assert detections_of({k: str(v) for k, v in values.items()}) == (200, 0.875, 0.625)


def test_a_later_status_gives_the_period_only_and_none_without_a_detection():
    period, residual, threshold = detections_of(
        {'period': '250', 'detector_last_detection_period': '200',
         'detector_residual_mps2': '0.1', 'detector_threshold_mps2': '0.6'})
    assert period == 200 and math.isnan(residual) and math.isnan(threshold)
    assert detections_of({'period': '3', 'detector_last_detection_period': '-1'}) is None
    assert detections_of({'period': '3', 'mode': 'cooperative'}) is None  # check off


def test_each_detection_is_kept_once_in_order_with_the_last_status_of_each_node():
    node = _Node()
    diagnostics = Diagnostics(node)
    name = 'platoon/vehicle_3'
    statuses = [
        _status(name, period=100, detector_last_detection_period=-1),
        _status(name, period=201, detector_last_detection_period=200,
                detector_residual_mps2=0.9, detector_threshold_mps2=0.6),
        _status(name, period=300, detector_last_detection_period=200,
                detector_residual_mps2=0.1, detector_threshold_mps2=0.6),
        _status(name, period=901, detector_last_detection_period=900,
                detector_residual_mps2=-0.7, detector_threshold_mps2=0.6),
        _status('platoon/plant', period=950),
    ]
    for status in statuses:
        node.callback(DiagnosticArray(status=[status]))
    assert diagnostics.detections == {name: [(200, 0.9, 0.6), (900, -0.7, 0.6)]}
    assert diagnostics.statuses[name]['period'] == '901'
    assert set(diagnostics.statuses) == {name, 'platoon/plant'}


def test_the_first_status_of_each_node_from_the_settle_period_is_kept():
    node = _Node()
    diagnostics = Diagnostics(node)
    diagnostics.settle_period = 50
    for status in [_status('platoon/plant', period=0, late_controls=[1, 1]),
                   _status('platoon/vehicle_1', period=25, slipped=3),
                   _status('platoon/plant', period=100, late_controls=[4, 5]),
                   _status('platoon/vehicle_1', period=51, slipped=4),
                   _status('platoon/plant', period=200, late_controls=[4, 6]),
                   _status('foreign/node', period='soon')]:
        node.callback(DiagnosticArray(status=[status]))
    assert diagnostics.settled == {
        'platoon/plant': {'period': '100', 'late_controls': '[4, 5]'},
        'platoon/vehicle_1': {'period': '51', 'slipped': '4'}}, 'a period that is no number: none'
    assert diagnostics.statuses['platoon/plant']['period'] == '200'


def test_no_status_is_kept_from_a_settle_without_its_period():
    node = _Node()
    diagnostics = Diagnostics(node)
    node.callback(DiagnosticArray(status=[_status('platoon/plant', period=100)]))
    assert diagnostics.settled == {}


def test_refused_messages_count_the_foreign_keys_of_the_plant_and_the_followers():
    statuses = {
        'platoon/plant': {'period': '600', 'foreign_controls': '[0, 0, 4, 0]',
                          'refused_ahead': '2'},
        'platoon/vehicle_3': {'foreign_predecessor_control': '40', 'rejected_encoding': '1'},
        'platoon/vehicle_1': {'foreign_predecessor_control': '0'},
        'platoon/link_1': {'dropped': '3'},
    }
    assert refused_messages(statuses) == {'platoon/plant': 4, 'platoon/vehicle_3': 40}
    assert refused_messages({'platoon/plant': {'foreign_controls': '[]'}}) == {}


def test_the_admitted_topics_are_the_controls_and_the_built_in_followers_links():
    specs = [NodeSpec('plant', 'plant', '/plant', {}),
             NodeSpec('vehicle', 'vehicle', '/vehicle_0', {}),
             NodeSpec('vehicle', 'vehicle', '/vehicle_1', {}),
             NodeSpec('vehicle', 'vehicle', '/vehicle_2', {}, external=True),
             NodeSpec('delay_relay', 'delay_relay', '/vehicle_1', {})]
    links = ('predecessor_control', 'leader_control', 'leader_speed')
    assert admitted_topics(specs) == (
        {f'/vehicle_{k}/control' for k in range(3)}
        | {f'/vehicle_{k}/{link}' for k in (0, 1) for link in links})
