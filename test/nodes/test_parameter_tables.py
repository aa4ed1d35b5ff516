"""
The parameter tables of docs/interfaces.md against what the nodes declare.

And the settings dataclasses of core against the parameters derived from them.
"""
import re

from platoon_ros.core.baselines import GAIN_SECTIONS
from platoon_ros.core.controller import ControlTerms, FollowerGains
from platoon_ros.core.delay import LinkConfig
from platoon_ros.core.fields import key, settings
from platoon_ros.core.follower import FollowerOptions
from platoon_ros.core.leader import LeaderProfile
from platoon_ros.core.plant import ActuatorLimits
from platoon_ros.core.scenario import PlantSettings
from platoon_ros.core.sensors import SensorNoise
from platoon_ros.graph.plan import node_plan
from platoon_ros.graph.scenarios import load
from platoon_ros.nodes import parameter_tables
from platoon_ros.nodes.delay_relay import DelayRelay
from platoon_ros.nodes.parameters import _text, parameter_rows, ParameterError
from platoon_ros.nodes.plant import PlantNode
from platoon_ros.nodes.vehicle import VehicleNode
import pytest
from rclpy.parameter import Parameter


def doc_table(text, node):
    """
    Return the rows ``{name: (type, default, range, meaning)}`` of a node's table.

    The rows ``{name: (type, default, range, meaning)}`` of a node's table in the document.
    """
    body = re.search(rf'<!-- parameters: {node} -->\n(.*?)\n<!-- end parameters: {node} -->', text,
                     re.S).group(1)
    rows = {}
    for line in body.splitlines()[2:]:
        cells = [cell.strip() for cell in re.split(r'(?<!\\)\|', line)[1:-1]]
        rows[cells[0].strip('`')] = tuple(cells[1:])
    return rows


def test_the_documents_tables_are_what_the_nodes_declare(rclpy_context):
    text = parameter_tables.DOC.read_text()
    generated = parameter_tables.tables(rclpy_context)
    assert parameter_tables.render(text, generated) == text, \
        ('docs/interfaces.md: parameter tables not current; run '
         'python -m platoon_ros.nodes.parameter_tables')
    for node, instances in parameter_tables.INSTANCES.items():
        documented = doc_table(text, node)
        declared = {}
        for _, cls, namespace, overrides in instances:
            for name, kind, default, limits, description in parameter_tables.node_rows(
                    rclpy_context, cls, namespace, overrides):
                declared.setdefault(name, (kind, default, limits, description))
        assert set(documented) == set(declared), node
        for name, (kind, default, limits, description) in declared.items():
            assert documented[name][:3] == (kind, default, limits), (node, name)
            assert documented[name][3].endswith(description.replace('|', '\\|')), (node, name)


@pytest.mark.parametrize('cls,prefix,instance', [
    (LeaderProfile, 'leader.', ('leader', {'index': 0})),
    (FollowerGains, '', ('follower', {})),
    (ControlTerms, '', ('follower', {})),
    (FollowerOptions, '', ('follower', {})),
    *[(gains, f'{law}.', ('follower', {})) for law, gains in GAIN_SECTIONS.items()],
    (LinkConfig, '', ('relay', {})),
    (ActuatorLimits, '', ('plant', {})),
    (SensorNoise, '', ('plant', {})),
    (PlantSettings, '', ('plant', {})),
])
def test_every_setting_is_a_parameter_with_the_dataclass_default(rclpy_context, cls, prefix,
                                                                 instance):
    role, overrides = instance
    node_class, namespace = {'relay': (DelayRelay, '/vehicle_1'), 'plant': (PlantNode, '/')}.get(
        role, (VehicleNode, '/vehicle_1'))
    rows = {
        row[0]: row
        for row in parameter_tables.node_rows(rclpy_context, node_class, namespace, overrides)
    }
    for spec in settings(cls):
        name, kind, default, _, description = rows[prefix + key(spec)]
        assert description.startswith(spec.metadata['description'])
        if not spec.metadata.get('windows'):
            assert default == _text(spec.default), name


#: The plant parameters of a plan that wire the graph (how many nodes it waits for), not the plant.
GRAPH_WIRING = {'clock_subscribers', 'ready_nodes'}


def test_the_plants_defaults_are_paper_baselines_plant(rclpy_context):
    """
    Check that the plant's defaults are config/scenarios/paper_baseline.yaml's.

    The plant's per-vehicle and run defaults (6 vehicles, gamma 0.011, drag 0.463, 2 m gaps, 10
    m/s, 0.01 s for 100 s ...) are config/scenarios/paper_baseline.yaml's: every parameter the plan
    gives that scenario's plant but the graph's wiring is the node's default.
    """
    plant, = (spec for spec in node_plan(load('paper_baseline', None))
              if spec.executable == 'plant')
    node = PlantNode(context=rclpy_context)
    try:
        defaults = {
            name: parameter.value
            for name, parameter in node.get_parameters_by_prefix('').items()
        }
    finally:
        node.destroy_node()
    assert set(plant.parameters) - GRAPH_WIRING <= set(defaults)
    for name in set(plant.parameters) - GRAPH_WIRING:
        default = defaults[name]
        assert (list(default) if isinstance(plant.parameters[name], list) else
                default) == plant.parameters[name], name


def test_a_bad_setting_names_its_parameter_and_the_open_bound_is_checked(rclpy_context):
    for overrides, named, words in (
            ((('sigma', 0.0),), 'sigma', 'expected a number > 0.0, got 0.0'),
            ((('leader.pulses_s', [1.0, 2.0, 3.0]), ('index', 0)), 'leader.pulses_s', 'pairs'),
            ((('path.xi', 0.5),), 'path.xi', 'expected a float >= 1.0')):
        with pytest.raises(ParameterError, match=re.escape(words)) as err:
            VehicleNode(
                context=rclpy_context, namespace='/vehicle_1',
                parameter_overrides=[Parameter(name, value=value) for name, value in overrides])
        assert err.value.parameter == named


@pytest.mark.parametrize('overrides,named,words', [
    ((('u_min_mps2', 5.0),
      ('u_max_mps2', 1.0)), 'u_min_mps2', 'expected less than u_max_mps2 = 1.0, got 5.0'),
    ((('speed_std_mps', -0.1), ), 'speed_std_mps', '>= 0.0'),
    ((('integration_substeps', 0), ), 'integration_substeps', '[1, 10000]'),
    ((('actuation_lag_s', -1.0), ), 'actuation_lag_s', 'expected a float >= 0.0'),
    ((('seed', -1), ), 'seed', '[0, 2147483647]'),
])
def test_a_bad_plant_setting_names_its_parameter(rclpy_context, overrides, named, words):
    """
    Check that a bad plant setting names its parameter.

    The plant's settings are checked by their dataclasses (u_min_mps2 < u_max_mps2 in
    ActuatorLimits) and ranges, as the scenario schema checks them.
    """
    with pytest.raises(ParameterError, match=re.escape(words)) as err:
        PlantNode(context=rclpy_context,
                  parameter_overrides=[Parameter(name, value=value) for name, value in overrides])
    assert err.value.parameter == named


def test_a_node_built_with_overrides_holds_them(rclpy_context):
    node = VehicleNode(
        context=rclpy_context, namespace='/vehicle_0', parameter_overrides=[
            Parameter('index', value=0),
            Parameter('leader.profile', value='brake'),
            Parameter('leader.ramp_s', value=2.5)
        ])
    try:
        rows = {row[0]: row for row in parameter_rows(node)}
        assert rows['leader.ramp_s'][2] == '2.5' and node.law.profile.ramp_s == 2.5
        assert node.law.profile.kind == 'brake' and node.law.status(
        ).message == 'leader, profile brake'
    finally:
        node.destroy_node()
