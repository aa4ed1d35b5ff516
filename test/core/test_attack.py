"""Attacks on a link's values (platoon_ros.core.attack), applied inside the core link."""
from pathlib import Path
import re

import numpy as np
from platoon_ros.core.attack import Attack, attack_seed, from_text, Tamper, to_text
from platoon_ros.core.delay import LinkConfig
from platoon_ros.core.link import LockstepLink
from platoon_ros.core.network import forged_pair
from platoon_ros.core.scenario import read_raw, scenario_from_dict, ScenarioError
import pytest

PERIOD_NS = 10_000_000


def forged(attack, values, seed=0):
    """Return what a Tamper with ``attack`` carries for ``values`` sent every 10 ms from t = 0."""
    tamper = Tamper([attack], attack_seed(seed))
    return np.array([tamper.value(n * PERIOD_NS, u) for n, u in enumerate(values)]), tamper


def test_each_kind_forges_only_inside_its_window():
    u = np.arange(100, dtype=float)  # 1 m/s^2 more every period
    window = {'start_s': 0.2, 'duration_s': 0.3}  # periods 20..49
    inside = np.zeros(100, dtype=bool)
    inside[20:50] = True
    cases = {
        'bias': ({'value': 2.0}, u + 2.0),
        'scale': ({'value': 1.5}, u * 1.5),
        'ramp': ({'value': 10.0}, u + 10.0 * (np.arange(100) * 0.01 - 0.2)),
        'replay': ({'lag_s': 0.1}, u - 10.0),
        'freeze': ({}, np.full(100, 19.0)),
        'collision': ({'value': 5.0}, 2.0 * 19.0 - u + 5.0),
    }
    for kind, (extra, expected) in cases.items():
        out, tamper = forged(Attack(kind=kind, **window, **extra), u)
        np.testing.assert_allclose(out[inside], expected[inside], rtol=0, atol=1e-9, err_msg=kind)
        np.testing.assert_array_equal(out[~inside], u[~inside], err_msg=kind)
        assert tamper.forged == 30, kind


def test_noise_is_seeded_and_drawn_only_while_forging():
    attack = Attack(kind='bias', start_s=0.1, duration_s=0.2, value=0.0, noise_std_mps2=1.0)
    a, _ = forged(attack, np.zeros(50), seed=3)
    b, _ = forged(attack, np.zeros(50), seed=3)
    c, _ = forged(attack, np.zeros(50), seed=4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.count_nonzero(a) == 20 and 0.3 < np.std(a[10:30]) < 3.0


def test_the_relay_parameter_reads_back_bit_for_bit():
    attacks = (Attack(kind='ramp', link=2, start_s=1.0 / 3.0, duration_s=2.5, value=0.1),
               Attack(kind='replay', link=2, lag_s=7.25, noise_std_mps2=0.01))
    assert from_text(to_text(attacks), link=2) == attacks
    assert from_text('', link=1) == ()


@pytest.mark.parametrize('text, field', [
    ('shove,1,1,1,1,0', 'attacks[0].kind'),
    ('bias,1,0,1,1,0', 'attacks[0].duration_s'),
    ('bias,1,1,1', 'attacks[0]'),
    ('bias,x,1,1,1,0', 'attacks[0]'),
    ('bias,1,1,1,1,-1', 'attacks[0].noise_std_mps2'),
])
def test_bad_attacks_name_the_field(text, field):
    with pytest.raises(ValueError, match='^' + re.escape(field)):
        from_text(text, link=1)


def test_attack_link_must_be_a_follower():
    with pytest.raises(ValueError, match='^link: expected a follower index >= 1'):
        Attack(link=0)


def test_the_link_forges_before_the_fate_so_a_duplicate_carries_the_forged_value():
    config = LinkConfig(duplicate_probability=1.0)
    tamper = Tamper([Attack(kind='bias', start_s=0.0, duration_s=1.0, value=1.0)], 0)
    link = LockstepLink(config, 5, PERIOD_NS, 0, forged_pair(tamper))
    out = link.on_input(0, (0, 2.0)).released + link.on_tick(0).released
    assert out == [(0, 3.0), (0, 3.0)]
    assert link.stats.duplicated == 1


SCENARIOS = Path(__file__).resolve().parents[2] / 'config' / 'scenarios'


@pytest.mark.parametrize('attacks, law, field', [
    ([{'kind': 'bias', 'link': 6}], 'paper', 'attacks[0].link'),
    ([{'kind': 'drift'}], 'paper', 'attacks[0].kind'),
    ([{'kind': 'bias', 'duration_s': 0.0}], 'paper', 'attacks[0].duration_s'),
    ([{'kind': 'bias', 'when': 1.0}], 'paper', 'attacks[0].when'),
    ({'kind': 'bias'}, 'paper', 'attacks'),
    ([{'kind': 'bias'}], 'acc', 'attacks'),
])
def test_a_scenario_refuses_bad_attacks_naming_the_field(attacks, law, field):
    raw = read_raw(SCENARIOS / 'paper_delay.yaml')
    raw['attacks'], raw['controller'] = attacks, {'law': law}
    with pytest.raises(ScenarioError) as error:
        scenario_from_dict(raw)
    assert error.value.field == field


def test_a_scenario_reads_its_attacks_and_derives_the_detector_noise():
    raw = read_raw(SCENARIOS / 'paper_delay.yaml')
    raw['attacks'] = [{'kind': 'ramp', 'link': 2, 'start_s': 3.0, 'value': 0.5}]
    raw['sensors'] = {'speed_std_mps': 0.03, 'rel_speed_std_mps': 0.04}
    scenario = scenario_from_dict(raw)
    assert scenario.attacks == (Attack(kind='ramp', link=2, start_s=3.0, value=0.5), )
    assert scenario.options.detector_speed_std_mps == pytest.approx(0.05)
