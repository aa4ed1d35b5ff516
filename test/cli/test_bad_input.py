"""
Malformed scenario and parameter files.

One clear line naming the field, exit status 2, no traceback.

The scenario cases go through ``platoon sim`` (in process); the node parameter files through the
node executables, as ``ros2 run ... --ros-args --params-file`` would start them.
"""
import copy
import math
import subprocess
import sys
from test.core.scenarios import SCENARIO_DIR

from platoon_ros.cli.main import main
from platoon_ros.core.scenario import read_raw
import pytest
import yaml

BASE = read_raw(SCENARIO_DIR / 'paper_baseline.yaml')


def edited(path, value):
    """paper_baseline with ``path`` (dotted; a trailing ``-`` deletes the key) set to ``value``."""
    raw = copy.deepcopy(BASE)
    *parents, last = path.split('.')
    node = raw
    for part in parents:
        node = node[part]
    if last.endswith('-'):
        del node[last[:-1]]
    else:
        node[last] = value
    return yaml.safe_dump(raw)


#: (case id, scenario text, words the one error line must contain)
SCENARIOS = [
    ('unknown top key', edited('colour', 'red'), 'colour: unknown key'),
    ('unknown vehicle key', edited('vehicles.mass_kg', 1200), 'vehicles.mass_kg: unknown key'),
    ('unknown follower key', edited('follower.gain', 1.0), 'follower.gain: unknown key'),
    ('unknown link key', edited('links', {'latency_s': 0.1}), 'links.latency_s: unknown key'),
    ('duration a string', edited('duration_s', 'long'), 'duration_s: expected a number'),
    ('duration nan', edited('duration_s', math.nan), 'duration_s'),
    ('duration inf', edited('duration_s', math.inf), 'duration_s'),
    ('duration negative', edited('duration_s', -1.0), 'duration_s'),
    ('period zero', edited('control_period_s', 0.0), 'control_period_s'),
    ('theta negative', edited('theta_s', -0.1), 'theta_s'),
    ('theta not whole periods', edited('theta_s', 0.015), 'theta_s'),
    ('theta nan', edited('theta_s', math.nan), 'theta_s'),
    ('seed negative', edited('seed', -3), 'seed'),
    ('seed a float', edited('seed', 1.5), 'seed'),
    ('history unknown', edited('history', 'rewind'), 'history'),
    ('substeps zero', edited('integration_substeps', 0), 'integration_substeps'),
    ('vehicles missing', edited('vehicles-', None), 'vehicles'),
    ('one vehicle', edited('vehicles.count', 1), 'vehicles.count'),
    ('count a string', edited('vehicles.count', 'six'), 'vehicles.count'),
    ('gamma list too short', edited('vehicles.gamma', [0.01, 0.01]), 'vehicles.gamma'),
    ('gamma negative', edited('vehicles.gamma', -0.01), 'vehicles.gamma'),
    ('drag inf', edited('vehicles.drag', math.inf), 'vehicles.drag'),
    ('gap negative', edited('vehicles.initial_gap_m', -2.0), 'vehicles.initial_gap_m'),
    ('gap zero in a list', edited('vehicles.initial_gap_m',
                                  [2.0, 2.0, 0.0, 2.0, 2.0]), 'vehicles.initial_gap_m'),
    ('gap a word', edited('vehicles.initial_gap_m', 'far'), 'vehicles.initial_gap_m'),
    ('speed nan', edited('vehicles.initial_speed_mps', math.nan), 'vehicles.initial_speed_mps'),
    ('beta below alpha', edited('follower.beta', 20.0), 'follower.beta: vehicle 1 has beta = 20'),
    ('beta zero', edited('follower.beta', 0.0), 'follower.beta'),
    ('beta missing', edited('follower.beta-', None), 'follower.beta'),
    ('sigma negative', edited('follower.sigma', -1.0), 'follower.sigma'),
    ('feedforward a string', edited('follower.feedforward', 'yes please'), 'follower.feedforward'),
    ('hold limit negative', edited('follower.hold_limit_s', -0.1), 'follower.hold_limit_s'),
    ('limits reversed', edited('limits', {
        'u_min_mps2': 5.0,
        'u_max_mps2': -5.0
    }), 'limits'),
    ('leader profile unknown', edited('leader.profile', 'warp'), 'leader.profile'),
    ('pulse ends before it starts', edited('leader.pulses_s',
                                           [[20.0, 10.0]]), 'leader.pulses_s[0][1]'),
    ('sensor noise negative', edited('sensors', {'gap_std_m': -0.1}), 'sensors.gap_std_m'),
    ('loss above one', edited('links', {'loss_probability': 1.5}), 'links.loss_probability'),
    ('outage reversed', edited('links', {'outages_s': [[3.0, 1.0]]}), 'links.outages_s[0][1]'),
    ('law unknown', edited('controller', {'law': 'magic'}), 'controller.law'),
    ('not a mapping', '- just\n- a list\n', 'expected a mapping'),
    ('not YAML', 'name: [unclosed\n', 'YAML'),
    ('empty file', '', 'expected a mapping'),
]


@pytest.mark.parametrize('text,words', [case[1:] for case in SCENARIOS],
                         ids=[case[0] for case in SCENARIOS])
def test_a_malformed_scenario_is_one_clear_line_and_exit_2(tmp_path, capsys, text, words):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    assert main(['sim', str(path)]) == 2
    err = capsys.readouterr().err
    assert words in err, err
    assert 'Traceback' not in err and err.count('\n') == 1, err


def test_the_table_is_at_least_thirty_distinct_cases():
    assert len(SCENARIOS) >= 30 and len({case[1] for case in SCENARIOS}) == len(SCENARIOS)


#: (executable module, namespace, parameters, words of the error line)
PARAMETER_FILES = [
    ('vehicle', '/vehicle_1', {'index': -1}, 'index'),
    ('vehicle', '/vehicle_1', {'theta_s': 0.015}, 'theta_s'),
    ('vehicle', '/vehicle_1', {'mode': 'turbo'}, 'mode'),
    ('vehicle', '/vehicle_1', {'hold_limit_s': -1.0}, 'hold_limit_s'),
    ('vehicle', '/vehicle_0', {'index': 0, 'leader.profile': 'warp'}, 'leader.profile'),
    ('delay_relay', '/vehicle_1', {'loss_probability': 2.0}, 'loss_probability'),
    ('delay_relay', '/vehicle_1', {'outages_s': [1.0]}, 'outages_s'),
    ('plant', '/', {'vehicle_count': 1}, 'vehicle_count'),
    ('plant', '/', {'initial_gaps_m': [2.0, -1.0]}, 'initial_gaps_m'),
]


@pytest.mark.parametrize('module,namespace,parameters,words', PARAMETER_FILES,
                         ids=[f'{c[0]}:{next(iter(c[2]))}' for c in PARAMETER_FILES])
def test_a_malformed_parameter_file_stops_the_node_with_one_line_and_exit_2(
        tmp_path, ros_domain, module, namespace, parameters, words):
    from platoon_ros.graph.ros_env import ros_environment
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': parameters}}))
    done = subprocess.run([
        sys.executable, '-m', f'platoon_ros.nodes.{module}', '--ros-args', '-r',
        f'__ns:={namespace}', '--params-file',
        str(params)
    ], env=ros_environment(ros_domain), capture_output=True, text=True, timeout=30)
    assert done.returncode == 2, done.stderr
    assert words in done.stderr and 'Traceback' not in done.stderr, done.stderr


@pytest.mark.parametrize('command', [['sim', 'paper_delay'],
                                     ['compare', 'paper_delay', '--delays', '0.1']])
@pytest.mark.parametrize('every', ['0', '-2', '1.5'])
def test_record_every_below_1_is_refused_naming_the_option(capsys, command, every):
    with pytest.raises(SystemExit) as exit_:
        main([*command, '--record-every', every])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert f'--record-every: expected an integer >= 1, got {every!r}' in err, err
