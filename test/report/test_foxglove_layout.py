"""
Test platoon_ros.report.foxglove_layout.

config/foxglove_layout.json is current, and every series it plots is a field of its topic's
message type.
"""
import json

from platoon_ros.nodes import interfaces as ifc
from platoon_ros.report import foxglove_layout


def test_the_shipped_layout_is_current():
    assert foxglove_layout.main(['--check']) == 0, \
        'config/foxglove_layout.json: run python -m platoon_ros.report.foxglove_layout'


def _message_type(topic):
    return ifc.MESSAGE_TYPES.get(topic) or ifc.MESSAGE_TYPES[topic.rsplit('/', 1)[1]]


def test_every_series_is_a_field_of_its_topic():
    panels = json.loads(foxglove_layout.render())['configById']
    paths = [p['value'] for key, panel in panels.items() if key.startswith('Plot!')
             for p in panel['paths']]
    assert len(paths) == 3 * foxglove_layout.VEHICLES - 2  # gaps, rates of followers; controls
    for path in paths:
        topic, *fields = path.split('.')
        value = _message_type(topic)()
        for name in fields:
            value = getattr(value, name)
        assert isinstance(value, float), path
    assert set(panels['3D!scene']['topics']) == {ifc.MARKERS}
    assert panels['DiagnosticSummary!diagnostics']['topicToRender'] == ifc.DIAGNOSTICS
