"""The node plan shared by ``platoon run`` and launch/platoon.launch.py."""
import importlib.util
from pathlib import Path
import sys
from test.core.scenarios import SCENARIO_DIR, shipped
import types

from platoon_ros.core.scenario import load_scenario, read_raw, scenario_from_dict
from platoon_ros.graph.plan import container_names, container_plans, node_plan, recorder_spec
import pytest
import yaml

LAUNCH_FILE = Path(__file__).resolve().parents[2] / 'launch' / 'platoon.launch.py'


def test_plan_of_paper_delay():
    scenario = load_scenario(SCENARIO_DIR / 'paper_delay.yaml')
    plan = node_plan(scenario, 'lockstep', output_path='/tmp/truth.npz')
    fqns = [spec.fqn for spec in plan]
    assert fqns[0] == '/plant' and len(plan) == 1 + 6 + 5
    assert '/vehicle_3/vehicle' in fqns and '/vehicle_3/delay_relay' in fqns
    assert '/vehicle_0/delay_relay' not in fqns
    plant = plan[0].parameters
    assert plant['vehicle_count'] == 6 and plant['drag'] == [0.3, 0.4, 0.45, 0.5, 0.6, 0.7]
    assert plant['clock_subscribers'] == 5 and plant['output_path'] == '/tmp/truth.npz'
    follower = next(s for s in plan if s.fqn == '/vehicle_3/vehicle')
    assert follower.parameters['theta_s'] == 0.2 and follower.parameters['drag'] == 0.5
    assert follower.parameters['beta'] == 100.0 and follower.parameters['history'] == 'frozen'
    assert follower.remappings == [('predecessor_model', '/vehicle_2/model')]
    # Each vehicle gets its own model, never its predecessor's: that it learns from the latched
    # topic.
    assert 'predecessor_drag' not in follower.parameters
    relay = next(s for s in plan if s.fqn == '/vehicle_3/delay_relay')
    assert relay.remappings == [('input', '/vehicle_2/control'),
                                ('output', '/vehicle_3/predecessor_control')]
    assert relay.parameters['delay_s'] == 0.2 and relay.parameters['mode'] == 'lockstep'
    leader = next(s for s in plan if s.fqn == '/vehicle_0/vehicle').parameters
    assert leader['leader.profile'] == 'pulses' and leader['leader.pulses_s'] == [
        10.0, 20.0, 35.0, 45.0, 60.0, 70.0
    ]
    realtime = node_plan(scenario, 'realtime')
    assert realtime[0].parameters['clock_subscribers'] == 0
    assert all(s.parameters.get('use_sim_time', False) is False for s in realtime)


def test_recording_adds_a_recorder_that_the_plant_waits_for():
    scenario = load_scenario(SCENARIO_DIR / 'paper_baseline.yaml')
    assert node_plan(scenario)[0].parameters['recorders'] == 0
    assert node_plan(scenario, recorders=1)[0].parameters['recorders'] == 1
    recorder = recorder_spec('/tmp/bag', 'lockstep')
    assert recorder.fqn == '/recorder' and recorder.module == 'platoon_ros.nodes.recorder'
    assert recorder.parameters == {'output_dir': '/tmp/bag', 'discovery_period_s': 0.1,
                                   'use_sim_time': True, 'pace': 1.0}
    realtime = recorder_spec('/tmp/bag', 'realtime')
    assert realtime.parameters['use_sim_time'] is False, 'receive times'
    assert recorder_spec('/tmp/bag', 'realtime', 0.4).parameters['pace'] == 0.4, 'paced log times'


def test_a_paced_plan_gives_every_node_its_pace():
    scenario = load_scenario(SCENARIO_DIR / 'paper_delay.yaml')
    plan = node_plan(scenario, 'realtime', pace=0.25)
    assert {spec.parameters['pace'] for spec in plan} == {0.25}
    assert {spec.parameters['pace'] for spec in node_plan(scenario, 'realtime')} == {1.0}
    with pytest.raises(ValueError, match='pace: expected 1 in lockstep'):
        node_plan(scenario, 'lockstep', pace=0.5)
    with pytest.raises(ValueError, match='pace'):
        node_plan(scenario, 'realtime', pace=1.5)


def test_ros_arguments_and_params_file(tmp_path):
    spec = node_plan(load_scenario(SCENARIO_DIR / 'paper_baseline.yaml'))[3]
    args = spec.ros_arguments(tmp_path / 'p.yaml')
    assert args[:5] == [
        '--ros-args', '-r', f'__node:={spec.name}', '-r', f'__ns:={spec.namespace}'
    ]
    params = yaml.safe_load(spec.params_yaml())
    assert params == {'/**': {'ros__parameters': spec.parameters}}


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match='mode'):
        node_plan(load_scenario(SCENARIO_DIR / 'paper_baseline.yaml'), 'turbo')


def test_launch_file_builds_the_same_nodes_as_the_plan(monkeypatch):
    """
    Check that the launch and launch_ros packages are not installable here.

    Minimal stand-ins record what the file builds.
    """
    class Action:

        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration:
        values = {
            'scenario': 'paper_delay',
            'mode': 'realtime',
            'duration': '12',
            'output_path': ''
        }

        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return self.values[self.name]

    fake = {
        'launch': types.ModuleType('launch'),
        'launch.actions': types.ModuleType('launch.actions'),
        'launch.substitutions': types.ModuleType('launch.substitutions'),
        'launch_ros': types.ModuleType('launch_ros'),
        'launch_ros.actions': types.ModuleType('launch_ros.actions')
    }
    fake['launch'].LaunchDescription = lambda actions: actions
    fake['launch.actions'].DeclareLaunchArgument = Action
    fake['launch.actions'].OpaqueFunction = Action
    fake['launch.substitutions'].LaunchConfiguration = LaunchConfiguration
    fake['launch_ros.actions'].Node = Action
    for name, module in fake.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('platoon_launch', LAUNCH_FILE)
    launch = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch)
    actions = launch.generate_launch_description()
    declared = {a.args[0] for a in actions[:-1]}
    assert declared == {'scenario', 'mode', 'duration', 'output_path'}
    nodes = actions[-1].kwargs['function'](context=None)
    expected = node_plan(
        load_scenario(SCENARIO_DIR / 'paper_delay.yaml').with_duration(12.0), 'realtime')
    assert [(n.kwargs['executable'], n.kwargs['namespace'], n.kwargs['name']) for n in nodes] == \
        [(s.executable, s.namespace, s.name) for s in expected]
    assert [n.kwargs['parameters'][0] for n in nodes] == [s.parameters for s in expected]
    assert [n.kwargs['remappings'] for n in nodes] == [s.remappings for s in expected]
    assert all(n.kwargs['package'] == 'platoon_ros' for n in nodes)


def test_link_faults_reach_every_relay_with_its_own_seed():
    raw = read_raw(SCENARIO_DIR / 'paper_delay.yaml')
    raw['links'] = {
        'ge_p_good_to_bad': 0.05,
        'ge_p_bad_to_good': 0.2,
        'duplicate_probability': 0.1,
        'outages_s': [[20.0, 21.0], [30.0, 30.5]]
    }
    relays = [
        spec for spec in node_plan(scenario_from_dict(raw)) if spec.executable == 'delay_relay'
    ]
    assert [relay.parameters['seed']
            for relay in relays] == [raw.get('seed', 0) * 1000 + k for k in range(1, 6)]
    for relay in relays:
        assert relay.parameters['ge_p_good_to_bad'] == 0.05 and relay.parameters[
            'ge_p_bad_to_good'] == 0.2
        assert relay.parameters['duplicate_probability'] == 0.1 and relay.parameters[
            'spike_probability'] == 0.0
        assert relay.parameters['outages_s'] == [20.0, 21.0, 30.0, 30.5]
        assert yaml.safe_load(relay.params_yaml())['/**']['ros__parameters']['outages_s'] == [
            20.0, 21.0, 30.0, 30.5
        ]
    # No outages: no outages_s parameter (an empty list has no parameter type).
    assert 'outages_s' not in next(
        s for s in node_plan(load_scenario(SCENARIO_DIR / 'paper_delay.yaml'))
        if s.executable == 'delay_relay').parameters


def test_a_path_plan_adds_two_leader_links_per_follower_with_the_law_and_its_gains():
    raw = read_raw(SCENARIO_DIR / 'compare_base.yaml')
    raw.update(controller={'law': 'path', 'path': {'c1': 0.4}}, theta_s=0.02, seed=3,
               plant={'actuation_lag_s': 0.1}, links={'delay_s': 0.02, 'loss_probability': 0.01})
    scenario = scenario_from_dict(raw, source='compare_base')
    plan = node_plan(scenario, 'lockstep')
    n = scenario.n_vehicles
    relays = [spec for spec in plan if spec.executable == 'delay_relay']
    assert len(plan) == 1 + n + 3 * (n - 1) and len(relays) == 3 * (n - 1)
    plant = plan[0].parameters
    assert plant['actuation_lag_s'] == 0.1 and plant['clock_subscribers'] == 3 * (n - 1)
    by_fqn = {spec.fqn: spec for spec in plan}
    control = by_fqn['/vehicle_3/leader_control_relay']
    speed = by_fqn['/vehicle_3/leader_speed_relay']
    assert control.remappings == [('input', '/vehicle_0/control'),
                                  ('output', '/vehicle_3/leader_control')]
    assert speed.remappings == [('input', '/vehicle_0/speed'),
                                ('output', '/vehicle_3/leader_speed')]
    assert speed.parameters['message_type'] == 'geometry_msgs/msg/TwistStamped'
    assert control.parameters['message_type'] == 'geometry_msgs/msg/AccelStamped'
    assert 'message_type' not in by_fqn['/vehicle_3/delay_relay'].parameters
    predecessor = by_fqn['/vehicle_3/delay_relay'].parameters
    for relay in (control.parameters, speed.parameters):  # the same link, seeded apart
        assert {key: relay[key] for key in ('delay_s', 'loss_probability', 'mode')} == \
            {key: predecessor[key] for key in ('delay_s', 'loss_probability', 'mode')}
    assert control.parameters['link_name'] == 'leader_control_0_3'
    assert speed.parameters['link_name'] == 'leader_speed_0_3'
    seeds = [relay.parameters['seed'] for relay in relays]
    assert len(set(seeds)) == len(seeds) and predecessor['seed'] == 3003
    follower = by_fqn['/vehicle_3/vehicle']
    assert follower.parameters['controller'] == 'path' and follower.parameters['path.c1'] == 0.4
    assert follower.parameters['path.xi'] == 1.0 and 'ploeg.kp' not in follower.parameters
    assert follower.parameters['leader_initial_speed_mps'] == float(scenario.initial_speeds_mps[0])
    assert follower.remappings == [('predecessor_model', '/vehicle_2/model'),
                                   ('leader_model', '/vehicle_0/model')]
    assert 'controller' not in by_fqn['/vehicle_0/vehicle'].parameters


@pytest.mark.parametrize('law', ['acc', 'ploeg'])
def test_acc_and_ploeg_plans_keep_one_relay_per_follower(law):
    scenario = scenario_from_dict({
        **read_raw(SCENARIO_DIR / 'compare_base.yaml'), 'controller': {
            'law': law
        }
    })
    plan = node_plan(scenario, 'lockstep')
    assert len(plan) == 1 + 2 * scenario.n_vehicles - 1
    follower = next(spec for spec in plan if spec.fqn == '/vehicle_1/vehicle').parameters
    assert follower['controller'] == law and f'{law}.headway_s' in follower
    assert plan[0].parameters['actuation_lag_s'] == 0.0
    assert node_plan(load_scenario(SCENARIO_DIR /
                                   'paper_delay.yaml'))[2].parameters['controller'] == 'paper'


def test_an_external_vehicle_stays_in_the_plan_for_the_plant_to_wait_for():
    scenario = load_scenario(SCENARIO_DIR / 'paper_delay.yaml')
    plan = node_plan(scenario, 'lockstep', external=(3,))
    external = [spec for spec in plan if spec.external]
    assert [spec.fqn for spec in external] == ['/vehicle_3/vehicle']
    assert '/vehicle_3/vehicle' in plan[0].parameters['ready_nodes']
    assert external[0].parameters == next(spec for spec in node_plan(scenario, 'lockstep')
                                          if spec.fqn == '/vehicle_3/vehicle').parameters
    from platoon_ros.graph.errors import GraphError
    with pytest.raises(GraphError, match='--external 0: expected a follower, 1..5'):
        node_plan(scenario, 'lockstep', external=(0,))


def test_a_replaced_law_takes_the_gains_of_the_scenarios_controller_section():
    from platoon_ros.graph.errors import GraphError
    from platoon_ros.graph.plan import replace_law
    scenario = load_scenario(SCENARIO_DIR / 'compare_base.yaml')
    plan = node_plan(scenario, 'lockstep')
    replace_law(plan, scenario, 2, 'ploeg')
    vehicle = next(spec for spec in plan if spec.fqn == '/vehicle_2/vehicle').parameters
    assert vehicle['controller'] == 'ploeg' and vehicle['ploeg.kd'] == 0.7
    with pytest.raises(GraphError, match="law 'path'"):
        replace_law(plan, scenario, 2, 'path')


def test_containers_keep_each_namespace_together_in_plan_order_and_share_the_nodes():
    plan = node_plan(shipped('paper_baseline', vehicles__count=20))
    for count in (1, 2, 3, 7, 20):
        containers = container_plans(plan, count)
        assert len(containers) == count and all(containers)
        assert [spec.fqn for c in containers for spec in c] == [spec.fqn for spec in plan]
        homes = {spec.namespace: i for i, c in enumerate(containers) for spec in c}
        assert all(homes[spec.namespace] == i for i, c in enumerate(containers) for spec in c)
        sizes = [len(c) for c in containers]
        assert max(sizes) - min(sizes) <= 3, sizes
    assert [name for name, _ in container_names(container_plans(plan, 2))] == [
        'container_0',
        'container_1',
    ]
    assert [name for name, _ in container_names(container_plans(plan, 1))] == ['composed']
    with pytest.raises(ValueError, match='containers: expected 1..21'):
        container_plans(plan, 22)
