"""The links offline: degraded modes under loss and outages, reproducible, recovering."""
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.core.delay import link_seed, LinkModel
from platoon_ros.core.scenario import load_scenario, read_raw, scenario_from_dict
from platoon_ros.core.simulator import simulate_sampled
import pytest

#: Smallest physical gap paper_delay_bursty may reach (m); docs/experiments.md. paper_delay starts
#: at 2 m gaps and its faultless minimum is that start.
BURSTY_MIN_GAP_M = 1.5


def test_ideal_links_keep_the_vectorised_string():
    scenario = load_scenario(SCENARIO_DIR / 'paper_delay.yaml').with_duration(2.0)
    assert scenario.links.always_within(scenario.theta_s)
    assert 'link_sources' not in simulate_sampled(scenario).extra


def test_jitter_within_theta_gives_the_result_of_constant_theta_through_the_emulated_links():
    raw = read_raw(SCENARIO_DIR / 'paper_delay.yaml')
    constant = simulate_sampled(scenario_from_dict({**raw, 'duration_s': 3.0}))
    # Losing nothing but sending through the emulation: a tiny outage after the end of the run.
    jitter = scenario_from_dict({**raw, 'duration_s': 3.0, 'links': {
        'delay_model': 'uniform', 'delay_s': 0.2, 'jitter_s': 0.2, 'outages_s': [[50.0, 51.0]]}})
    assert not jitter.links.always_within(jitter.theta_s)
    emulated = simulate_sampled(jitter)
    assert np.array_equal(emulated.u, constant.u) and np.array_equal(emulated.y, constant.y)
    assert all(s['held'] == s['autonomous'] == 0 for s in emulated.extra['link_sources'])


@pytest.mark.parametrize('seed', range(10))
def test_bursty_loss_never_collides_and_keeps_the_documented_gap(seed):
    scenario = scenario_from_dict({
        **read_raw(SCENARIO_DIR / 'paper_delay_bursty.yaml'), 'seed': seed
    })
    result = simulate_sampled(scenario, record_every=50)
    assert not result.collision
    assert result.min_gaps_m.min() > BURSTY_MIN_GAP_M, result.min_gaps_m
    sources = result.extra['link_sources']
    assert all(s['held'] > 0 and s['autonomous'] > 0 for s in sources), sources  # the faults bite
    # The losses are the relay's: 20 % of the controls, in bursts.
    link = LinkModel(scenario.links, link_seed(seed, 1))
    lost = [link.draw().lost for _ in range(10_000)]
    assert np.mean(lost) == pytest.approx(0.2, abs=0.03)


def test_an_outage_degrades_then_the_string_recovers():
    scenario = load_scenario(SCENARIO_DIR / 'paper_delay_outage.yaml')
    faultless = simulate_sampled(load_scenario(SCENARIO_DIR / 'paper_delay.yaml'), record_every=10)
    result = simulate_sampled(scenario, record_every=10)
    assert not result.collision and result.min_gaps_m.min() > 0.0
    for s in result.extra['link_sources']:
        # 100 controls lost per link: hold_limit_s (0.1 s) held, the rest autonomous, then back.
        assert s['held'] == 10 and s['autonomous'] == 90, s
    deviation = np.abs(result.gaps_m - faultless.gaps_m).max(axis=1)
    t = result.t
    assert deviation[t < 30.0].max() == 0.0
    peak = deviation.max()
    assert 0.1 < peak and deviation[-1] < 0.6 * peak  # the outage shows, and then fades
    assert np.all(np.diff(deviation[t > 45.0]) <= 1e-3)  # and keeps fading


def test_emulated_links_are_reproducible():
    scenario = load_scenario(SCENARIO_DIR / 'paper_delay_bursty.yaml').with_duration(5.0)
    assert np.array_equal(simulate_sampled(scenario).u, simulate_sampled(scenario).u)
