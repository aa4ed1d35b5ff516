"""The run monitor's diagnostics: the last status of each node, and each follower's detections."""
import math
from types import SimpleNamespace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from platoon_ros.graph.diagnostics import detections_of, Diagnostics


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
