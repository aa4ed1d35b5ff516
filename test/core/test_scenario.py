"""
Scenario schema: every shipped scenario loads.

Invalid ones fail with the field and what was expected.
"""
import copy
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.core.scenario import load_scenario, read_raw, scenario_from_dict, ScenarioError
import pytest
import yaml

PAPER = [
    'paper_baseline', 'paper_no_feedforward', 'paper_heterogeneous',
    'paper_heterogeneous_uncompensated', 'paper_delay', 'paper_delay_naive'
]


@pytest.mark.parametrize('name', PAPER)
def test_paper_scenarios_load(name):
    scenario = load_scenario(SCENARIO_DIR / f'{name}.yaml')
    assert scenario.name == name and scenario.n_vehicles == 6
    assert np.all(scenario.gains.beta == 100.0)


def test_the_paper_settings_are_what_section_vi_says():
    delay = load_scenario(SCENARIO_DIR / 'paper_delay.yaml')
    assert delay.theta_s == 0.2 and delay.delay_periods == 20 and delay.terms.delay_compensation
    assert list(delay.model.drag) == [0.3, 0.4, 0.45, 0.5, 0.6, 0.7]
    assert list(delay.model.gamma) == [0.003, 0.007, 0.011, 0.015, 0.019, 0.023]
    assert not load_scenario(SCENARIO_DIR / 'paper_delay_naive.yaml').terms.delay_compensation
    assert not load_scenario(SCENARIO_DIR / 'paper_no_feedforward.yaml').terms.feedforward
    assert not load_scenario(
        SCENARIO_DIR / 'paper_heterogeneous_uncompensated.yaml').terms.heterogeneity_compensation
    base = load_scenario(SCENARIO_DIR / 'paper_baseline.yaml')
    assert base.alphas()[0] == pytest.approx(55.56) and base.equilibrium_gap_m == pytest.approx(
        10.954, abs=5e-4)
    assert base.leader.gain == pytest.approx(3.6)


def test_equilibrium_start_and_positions():
    sc = scenario_from_dict(
        _with(read_raw(SCENARIO_DIR / 'paper_baseline.yaml'), 'vehicles.initial_gap_m',
              'equilibrium'))
    assert np.allclose(sc.initial_gaps_m, np.sqrt(120.0))
    assert np.allclose(np.diff(-sc.initial_positions_m()), np.sqrt(120.0))


def _with(raw, dotted, value):
    raw = copy.deepcopy(raw)
    *path, last = dotted.split('.')
    node = raw
    for key in path:
        node = node[key]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value
    return raw


class _Delete:
    """The value of a case that deletes its key (the test id says 'deleted')."""

    def __repr__(self):
        return 'deleted'


_DELETE = _Delete()

# (field to change, new value, field named in the error, words the message must contain)
INVALID = [
    ('duration_s', -1.0, 'duration_s', 'expected a number > 0.0'),
    ('duration_s', float('nan'), 'duration_s', 'finite'),
    ('duration_s', 'long', 'duration_s', 'expected a number'),
    ('control_period_s', 0.0, 'control_period_s', '> 0.0'),
    ('theta_s', -0.1, 'theta_s', '>= 0.0'),
    ('theta_s', 0.015, 'theta_s', 'whole number of control periods'),
    ('theta_s', float('inf'), 'theta_s', 'finite'),
    ('history', 'later', 'history', "one of ['frozen', 'moving']"),
    ('seed', 1.5, 'seed', 'integer'),
    ('seed', True, 'seed', 'integer'),
    ('seed', 2**31, 'seed', 'expected an integer in [0, 2.14748e+09]'),
    ('colour', 'red', 'colour', 'unknown key'),
    ('vehicles.count', 1, 'vehicles.count', '>= 2'),
    ('vehicles.count', _DELETE, 'vehicles.count', 'missing'),
    ('vehicles.drag', [0.3, 0.4], 'vehicles.drag', 'expected 6 values'),
    ('vehicles.drag', -0.4, 'vehicles.drag', '>= 0.0'),
    ('vehicles.gamma', [0.003, 0.007, None, 0.015, 0.019,
                        0.023], 'vehicles.gamma[2]', 'expected a number'),
    ('vehicles.initial_gap_m', -2.0, 'vehicles.initial_gap_m', '> 0.0'),
    ('vehicles.initial_gap_m', [2.0, 2.0, 0.0, 2.0, 2.0], 'vehicles.initial_gap_m[2]', '> 0.0'),
    ('vehicles.initial_speed_mps', float('nan'), 'vehicles.initial_speed_mps', 'finite'),
    ('vehicles.wheels', 4, 'vehicles.wheels', 'unknown key'),
    ('follower.beta', 50.0, 'follower.beta', 'Theorem 1'),
    ('follower.beta', [100.0, 100.0, 30.0, 100.0, 100.0], 'follower.beta[2]', 'Theorem 1'),
    ('follower.beta', 0.0, 'follower.beta', '> 0.0'),
    ('follower.sigma', 0.0, 'follower.sigma', '> 0.0'),
    ('follower.feedforward', 'yes', 'follower.feedforward', 'true or false'),
    ('follower.gain', 3.0, 'follower.gain', 'unknown key'),
    ('leader.profile', 'zigzag', 'leader.profile',
     "one of ['constant', 'pulses', 'brake', 'sinusoid']"),
    ('leader.pulses_s', [[10.0, 5.0]], 'leader.pulses_s[0][1]', '> 10.0'),
    ('leader.pulses_s', [[10.0]], 'leader.pulses_s[0]', '[start_s, end_s]'),
    ('leader.pulses_s', [], 'leader.pulses_s', 'list of [start_s, end_s] pairs'),
    ('leader.torque_nm', 20.0, 'leader.torque_nm', 'unknown key'),
    ('leader.high_nm', _DELETE, 'leader.high_nm', 'missing'),
    ('limits.u_min_mps2', 2000.0, 'limits.u_min_mps2', 'expected less than u_max_mps2 = 1000.0'),
    ('sensors.gap_std_m', -0.1, 'sensors.gap_std_m', '>= 0.0'),
    ('follower', 'beta=100', 'follower', 'expected a mapping'),
    ('links', {
        'delay_model': 'uniform',
        'delay_s': 0.1,
        'jitter_s': 0.3
    }, 'links.jitter_s', 'at most delay_s'),
    ('links', {
        'loss_probability': 1.5
    }, 'links.loss_probability', '[0, 1]'),
    ('links', {
        'delay_model': 'pareto'
    }, 'links.delay_model', "one of ['constant', 'uniform', 'normal']"),
    ('links', {
        'ge_p_bad_to_good': 1.5
    }, 'links.ge_p_bad_to_good', 'expected a number in [0, 1], got 1.5'),
    ('links', {
        'ge_p_good_to_bad': -0.1
    }, 'links.ge_p_good_to_bad', '[0, 1]'),
    ('links', {
        'ge_loss_bad': True
    }, 'links.ge_loss_bad', 'expected a number'),
    ('links', {
        'spike_probability': 'often'
    }, 'links.spike_probability', 'expected a number'),
    ('links', {
        'spike_delay_s': -1.0
    }, 'links.spike_delay_s', 'expected a number in [0, 60], got -1.0'),
    ('links', {
        'reorder_probability': 0.1
    }, 'links.reorder_delay_s', 'duration > 0 s'),
    ('links', {
        'duplicate_probability': float('nan')
    }, 'links.duplicate_probability', 'finite'),
    ('links', {
        'duplicate_delay_s': float('inf')
    }, 'links.duplicate_delay_s', 'finite'),
    ('links', {
        'outages_s': [[2.0, 1.0]]
    }, 'links.outages_s[0][1]', '> 2.0'),
    ('links', {
        'outages_s': [[0.5, 1.0], [-1.0, 1.0]]
    }, 'links.outages_s[1][0]', '>= 0.0'),
    ('links', {
        'outages_s': [[1.0]]
    }, 'links.outages_s[0]', '[start_s, end_s]'),
    ('links', {
        'outages_s': 1.0
    }, 'links.outages_s', 'list of [start_s, end_s] pairs'),
    ('links', {
        'burst': 5
    }, 'links.burst', 'unknown key'),
    ('controller', {
        'law': 'pid'
    }, 'controller.law', "one of ['paper', 'acc', 'ploeg', 'path']"),
    ('controller', {
        'law': 'acc',
        'gain': 1.0
    }, 'controller.gain', 'unknown key'),
    ('controller', 'ploeg', 'controller', 'expected a mapping'),
    ('controller', {
        'acc': {
            'headway_s': 0.0
        }
    }, 'controller.acc.headway_s', '> 0.0'),
    ('controller', {
        'acc': {
            'headway': 1.0
        }
    }, 'controller.acc.headway', 'unknown key'),
    ('controller', {
        'ploeg': {
            'kp': 'high'
        }
    }, 'controller.ploeg.kp', 'expected a number'),
    ('controller', {
        'ploeg': {
            'kd': float('nan')
        }
    }, 'controller.ploeg.kd', 'finite'),
    ('controller', {
        'ploeg': {
            'standstill_m': -1.0
        }
    }, 'controller.ploeg.standstill_m', '>= 0.0'),
    ('controller', {
        'path': {
            'xi': 0.5
        }
    }, 'controller.path.xi', '>= 1.0'),
    ('controller', {
        'path': {
            'c1': 1.5
        }
    }, 'controller.path.c1', 'expected a number in [0, 1], got 1.5'),
    ('controller', {
        'path': {
            'omega_n': float('inf')
        }
    }, 'controller.path.omega_n', 'finite'),
    ('controller', {
        'path': []
    }, 'controller.path', 'expected a mapping'),
    ('plant', {
        'actuation_lag_s': -0.1
    }, 'plant.actuation_lag_s', '>= 0.0'),
    ('plant', {
        'actuation_lag_s': True
    }, 'plant.actuation_lag_s', 'expected a number'),
    ('plant', {
        'lag': 0.1
    }, 'plant.lag', 'unknown key'),
    ('manoeuvres', {
        'wave': {
            'profile': 'sinusoid',
            'torque_nm': 1.0,
            'amplitude_nm': 1.0
        }
    }, 'manoeuvres.wave.frequency_hz', 'missing'),
    ('manoeuvres', {
        'hop': {
            'profile': 'pulses',
            'low_nm': 1.0,
            'high_nm': 2.0,
            'pulses_s': [[3.0, 1.0]]
        }
    }, 'manoeuvres.hop.pulses_s[0][1]', '> 3.0'),
    ('manoeuvres', [1, 2], 'manoeuvres', 'expected a mapping'),
]


@pytest.mark.parametrize('dotted,value,field,words', INVALID,
                         ids=[f'{i[0]}={i[1]!r}' for i in INVALID])
def test_invalid_scenarios_name_the_field(dotted, value, field, words):
    raw = _with(read_raw(SCENARIO_DIR / 'paper_heterogeneous.yaml'), dotted, value)
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(raw, source='bad.yaml')
    assert err.value.field == field
    assert words in str(err.value)
    assert str(err.value).startswith(f'bad.yaml: {field}: ')


def test_controller_defaults_are_the_papers_law_and_plexes_gains():
    sc = load_scenario(SCENARIO_DIR / 'paper_baseline.yaml')
    assert sc.controller.law == 'paper' and sc.actuation_lag_s == 0.0 and sc.manoeuvres == {}
    raw = _with(read_raw(SCENARIO_DIR / 'paper_baseline.yaml'), 'controller', {'law': 'ploeg'})
    ploeg = scenario_from_dict(raw).controller
    assert (ploeg.law, ploeg.ploeg.headway_s, ploeg.ploeg.kp, ploeg.ploeg.kd,
            ploeg.ploeg.standstill_m) == \
        ('ploeg', 0.5, 0.2, 0.7, 2.0)
    assert (ploeg.path.c1, ploeg.path.xi, ploeg.path.omega_n, ploeg.path.spacing_m) == (0.5, 1.0,
                                                                                        0.2, 5.0)
    assert ploeg.acc.lambda_per_s == 0.1


@pytest.mark.parametrize('law,gap', [('paper', np.sqrt(120.0)), ('acc', 2.0 + 1.2 * 10.0),
                                     ('ploeg', 7.0), ('path', 5.0)])
def test_an_equilibrium_start_is_each_laws_desired_gap(law, gap):
    raw = _with(read_raw(SCENARIO_DIR / 'paper_baseline.yaml'), 'vehicles.initial_gap_m',
                'equilibrium')
    sc = scenario_from_dict(_with(raw, 'controller', {'law': law}))
    assert np.allclose(sc.initial_gaps_m, gap)


def test_compare_scenarios_carry_the_three_manoeuvres():
    for name in ('compare_base', 'compare_car', 'compare_car_short_headway'):
        sc = load_scenario(SCENARIO_DIR / f'{name}.yaml')
        assert sorted(sc.manoeuvres) == ['brake', 'pulses', 'sinusoid']
        assert sc.manoeuvres['sinusoid'].frequency_hz == 0.2
    assert load_scenario(SCENARIO_DIR / 'compare_car_short_headway.yaml').actuation_lag_s == 0.5


def test_beta_below_alpha_runs_when_asked_explicitly():
    raw = _with(read_raw(SCENARIO_DIR / 'paper_baseline.yaml'), 'follower.beta', 50.0)
    raw['follower']['allow_beta_below_alpha'] = True
    assert scenario_from_dict(raw).gains.beta[0] == 50.0


def test_initial_regulated_gap_must_be_positive():
    raw = read_raw(SCENARIO_DIR / 'paper_delay.yaml')
    raw['history'] = 'moving'  # 2 m gaps at 10 m/s with theta = 0.2 s: regulated gap exactly 0
    with pytest.raises(ScenarioError, match='initial regulated gap') as err:
        scenario_from_dict(raw)
    assert err.value.field == 'vehicles.initial_gap_m'


def test_extends_looks_next_to_the_file_first_then_in_the_library(tmp_path):
    own, library = tmp_path / 'own', tmp_path / 'library'
    own.mkdir()
    library.mkdir()
    (library / 'base.yaml').write_text((SCENARIO_DIR / 'paper_baseline.yaml').read_text())
    (own / 'mine.yaml').write_text(yaml.safe_dump({'extends': 'base', 'name': 'mine'}))
    assert load_scenario(own / 'mine.yaml', [library]).gains.beta[0] == 100.0
    local = read_raw(SCENARIO_DIR / 'paper_baseline.yaml')
    local['follower']['beta'] = 150.0
    (own / 'base.yaml').write_text(yaml.safe_dump(local))
    mine = load_scenario(own / 'mine.yaml', [library])
    assert mine.gains.beta[0] == 150.0, 'the file next to it wins'


def test_extends_of_a_name_found_nowhere_names_both_places(tmp_path):
    (tmp_path / 'mine.yaml').write_text(yaml.safe_dump({'extends': 'nowhere', 'name': 'mine'}))
    with pytest.raises(ScenarioError) as err:
        load_scenario(tmp_path / 'mine.yaml', [SCENARIO_DIR])
    assert err.value.field == 'extends'
    for place in (tmp_path, SCENARIO_DIR):
        assert str(place / 'nowhere.yaml') in str(err.value)


def test_extends_and_file_errors(tmp_path):
    (tmp_path / 'base.yaml').write_text((SCENARIO_DIR / 'paper_baseline.yaml').read_text())
    (tmp_path / 'child.yaml').write_text(yaml.safe_dump({'extends': 'base', 'name': 'child',
                                                        'follower': {'beta': 120.0}}))
    child = load_scenario(tmp_path / 'child.yaml')
    assert child.name == 'child' and child.gains.beta[0] == 120.0 and child.gains.sigma == 1.0
    (tmp_path / 'loop.yaml').write_text('extends: loop\nname: loop\n')
    with pytest.raises(ScenarioError, match='cycle'):
        load_scenario(tmp_path / 'loop.yaml')
    (tmp_path / 'broken.yaml').write_text('name: [unclosed\n')
    with pytest.raises(ScenarioError, match='not valid YAML'):
        load_scenario(tmp_path / 'broken.yaml')
    with pytest.raises(ScenarioError, match='no such scenario file'):
        load_scenario(tmp_path / 'missing.yaml')
    (tmp_path / 'list.yaml').write_text('- 1\n- 2\n')
    with pytest.raises(ScenarioError, match='mapping at the top level'):
        load_scenario(tmp_path / 'list.yaml')


def test_link_faults_load_into_the_link_config():
    raw = read_raw(SCENARIO_DIR / 'paper_delay.yaml')
    raw['links'] = {
        'delay_model': 'uniform',
        'delay_s': 0.2,
        'jitter_s': 0.1,
        'ge_p_good_to_bad': 0.05,
        'ge_p_bad_to_good': 0.2,
        'spike_probability': 0.01,
        'spike_delay_s': 0.3,
        'reorder_probability': 0.02,
        'reorder_delay_s': 0.05,
        'duplicate_probability': 0.03,
        'duplicate_delay_s': 0.01,
        'outages_s': [[20.0, 21.0]],
        'ge_loss_good': 0,
        'ge_loss_bad': 1
    }
    links = scenario_from_dict(raw).links
    assert (links.ge_p_good_to_bad, links.ge_p_bad_to_good, links.ge_loss_good,
            links.ge_loss_bad) == (0.05, 0.2, 0.0, 1.0)
    assert (links.spike_probability, links.spike_delay_s) == (0.01, 0.3)
    assert (links.reorder_probability, links.reorder_delay_s) == (0.02, 0.05)
    assert (links.duplicate_probability, links.duplicate_delay_s) == (0.03, 0.01)
    assert links.outages_s == ((20.0, 21.0),)
    assert scenario_from_dict(read_raw(SCENARIO_DIR / 'paper_delay.yaml')).links.outages_s == ()
