"""
The comparison laws (ACC, Ploeg's CACC, PATH CACC) through the ROS graph.

Against the offline simulator bit for bit; ``platoon compare --ros`` against the offline
comparison; the vehicle node's controller parameters.

The graph runs are lockstep and short (2 s, 200 periods), on heterogeneous vehicles and a fast
sinusoidal leader so that every control moves. Most run composed (one process, the same node
classes); one runs one process per node.
"""
import json
import sys
from test.cli.test_run_graph import PLATOON, platoon_run, RUN_TIMEOUT_S
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.core.scenario import load_scenario, read_raw
from platoon_ros.core.simulator import simulate_sampled
import pytest
import yaml

pytestmark = pytest.mark.slow

GAMMA = [0.003, 0.007, 0.011, 0.015, 0.019, 0.023]
DRAG = [0.3, 0.4, 0.45, 0.5, 0.6, 0.7]
FAST_SINUSOID = {
    'profile': 'sinusoid',
    'torque_nm': 15.0,
    'amplitude_nm': 3.0,
    'frequency_hz': 0.5
}


def law_scenario(tmp_path, law, theta_s, lag_s=0.0, vehicles=6, **overrides):
    """
    compare_base with ``law``, theta = the links' constant delay.

    Heterogeneous vehicles and the fast sinusoid, 2 s; written as one self-contained YAML file.
    """
    raw = read_raw(SCENARIO_DIR / 'compare_base.yaml')
    raw.pop('extends', None)
    name = f'{law}_theta{theta_s:g}_lag{lag_s:g}_n{vehicles}'
    raw.update(name=name, duration_s=2.0, theta_s=theta_s, links={'delay_s': theta_s},
               plant={'actuation_lag_s': lag_s}, leader=FAST_SINUSOID, **overrides)
    raw['controller'] = {**raw['controller'], 'law': law}
    raw['vehicles'] = {
        **raw['vehicles'], 'count': vehicles,
        'gamma': GAMMA[:vehicles],
        'drag': DRAG[:vehicles]
    }
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def assert_bit_for_bit(truth, path):
    expected = simulate_sampled(load_scenario(path))
    assert truth['y'].shape == expected.y.shape == (201, load_scenario(path).n_vehicles)
    assert np.array_equal(truth['u'][:-1], expected.u[:-1]), 'controls differ from the oracle'
    assert np.array_equal(truth['y'], expected.y) and np.array_equal(truth['v'], expected.v)
    assert np.ptp(
        expected.u[:, 1:]) > 0.05, 'the controls must move for the comparison to mean something'


@pytest.mark.parametrize('law,theta_s,lag_s', [
    ('acc', 0.0, 0.0), ('acc', 0.05, 0.1),
    ('ploeg', 0.0, 0.0), ('ploeg', 0.05, 0.1),
    ('path', 0.0, 0.0), ('path', 0.05, 0.1),
])
def test_lockstep_composed_run_of_a_comparison_law_is_the_offline_run(
        process_group, tmp_path, law, theta_s, lag_s):
    path = law_scenario(tmp_path, law, theta_s, lag_s)
    summary, truth = platoon_run(process_group, tmp_path, 'composed', path, '--composed')
    assert_bit_for_bit(truth, path)
    assert summary['collision'] is False


def test_path_with_one_process_per_node_and_jittered_links_is_the_offline_run(
        process_group, tmp_path):
    """
    Three relays per follower (predecessor, leader control, leader speed).

    Each drawing its own delays below theta: the stamps and watermarks make the run exactly the
    offline one.
    """
    path = law_scenario(tmp_path, 'path', 0.05, 0.1, vehicles=4)
    raw = yaml.safe_load(path.read_text())
    raw['links'] = {'delay_model': 'uniform', 'delay_s': 0.05, 'jitter_s': 0.04}
    path.write_text(yaml.safe_dump(raw))
    _, truth = platoon_run(process_group, tmp_path, 'separate', path)
    assert_bit_for_bit(truth, path)
    logs = sorted(p.name for p in (tmp_path / 'separate' / 'logs').iterdir())
    assert 'vehicle_3.leader_speed_relay.log' in logs
    assert 'vehicle_3.leader_control_relay.log' in logs


def test_compare_ros_agrees_with_the_offline_comparison(process_group, tmp_path):
    options = [
        'compare', 'compare_base', '--controllers', 'paper,ploeg,path', '--delays', '0.05',
        '--leader', 'sinusoid', '--duration', '3', '--vehicles', '4', '--settle', '0.5',
        '--record-every', '2'
    ]
    offline_out, ros_out = tmp_path / 'offline', tmp_path / 'ros'
    for name, out, extra in (('offline', offline_out, []), ('ros', ros_out, ['--ros'])):
        child = process_group.start(name, PLATOON + options + ['--out', str(out)] + extra)
        child.wait(RUN_TIMEOUT_S)
        assert child.popen.returncode == 0, child.output_tail(40)
    offline = json.loads((offline_out / 'comparison.json').read_text())['combinations']
    ros = json.loads((ros_out / 'comparison.json').read_text())['combinations']
    assert [r['runner'] for r in offline] == ['offline'] * 3
    assert [r['runner'] for r in ros] == ['ros-lockstep-composed'] * 3
    for a, b in zip(offline, ros):
        assert {**a, 'runner': 'ros-lockstep-composed'} == b, a['law']
    assert '| ros-lockstep-composed |' in (ros_out / 'comparison.md').read_text()
    assert sorted(p.name for p in (ros_out / 'runs').iterdir()) == [
        '00_paper_theta0.05', '01_ploeg_theta0.05', '02_path_theta0.05'
    ]


@pytest.mark.parametrize('parameters,named', [
    ({'controller': 'pid'}, 'controller'),
    ({'controller': 'acc', 'acc.headway_s': 0.0}, 'acc.headway_s'),
    ({'controller': 'path', 'path.xi': 0.5}, 'path.xi'),
    ({'controller': 'path', 'path.c1': 1.5}, 'path.c1'),
    ({'controller': 'ploeg', 'ploeg.kd': -0.7}, 'ploeg.kd'),
])
def test_a_bad_controller_parameter_exits_2_naming_it(process_group, parameters, named):
    args = [f'{key}:={value}' for key, value in {'index': 1, **parameters}.items()]
    argv = [sys.executable, '-m', 'platoon_ros.nodes.vehicle', '--ros-args']
    for arg in args:
        argv += ['-p', arg]
    vehicle = process_group.start('vehicle', argv)
    assert vehicle.wait(15.0) == 2, vehicle.output_tail()
    err = vehicle.stderr()
    assert f'vehicle: parameter {named}: expected' in err and 'Traceback' not in err, \
        vehicle.output_tail()
