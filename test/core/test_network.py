"""
The links offline: degraded modes under loss and outages, reproducible, recovering.

And a follower's law replayed over what a lockstep bag holds (replay_follower), as the report
replays the own-sensor check.
"""
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.core.delay import link_seed, LinkModel
from platoon_ros.core.network import LinkedString, replay_follower
from platoon_ros.core.scenario import load_scenario, read_raw, scenario_from_dict
from platoon_ros.core.simulator import SampledDataLoop, simulate_sampled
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


class _RecordingString(LinkedString):
    """
    The offline string that also keeps what a bag of its lockstep run would hold per follower.

    Its readings by period, and its relay's messages in publishing order: each call's releases,
    then its watermarks (platoon_ros.core.link).
    """

    def __init__(self, scenario):
        super().__init__(scenario)
        self.readings = [{} for _ in self.followers]
        self.streams = [[] for _ in self.followers]
        self.u = [[] for _ in self.followers]

    def controls(self, n, u_leader, gaps, rel, speeds, lane=None):
        for i, readings in enumerate(self.readings):
            readings[n] = [('gap', gaps[i]), ('rate', rel[i]), ('speed', speeds[i + 1])]
        out = super().controls(n, u_leader, gaps, rel, speeds, lane)
        for i, u in enumerate(self.u):
            u.append(out[0][i + 1])
        return out

    def _send(self, i, n, u):
        link, stream, tick_ns = self.links[i], self.streams[i], n * self.period_ns
        for output in (link.on_tick(tick_ns), link.on_input(tick_ns, (n, u))):
            for stamp_period, value in output.released:
                stream.append((stamp_period, value, False))
                self.followers[i].add_predecessor_control(stamp_period, value)
            stream += [(mark // self.period_ns, float('nan'), True) for mark in output.watermarks]


def test_a_replay_of_the_recorded_inputs_gives_every_period_s_control_and_residual():
    """
    replay_follower over an attacked string's readings and relay messages: bit for bit.

    Its links lose bursts (paper_delay_bursty) and deliver some controls later than theta.
    """
    raw = read_raw(SCENARIO_DIR / 'paper_delay_bursty.yaml')
    scenario = scenario_from_dict({
        **raw, 'duration_s': 4.0, 'seed': 3, 'links': {**raw['links'], 'delay_s': 0.3},
        'follower': {**raw.get('follower', {}), 'detector': True},
        'sensors': {'gap_std_m': 0.02, 'rel_speed_std_mps': 0.02, 'speed_std_mps': 0.02},
        'attacks': [{'kind': 'bias', 'link': 3, 'start_s': 2.0, 'duration_s': 1.0, 'value': 5.0}]})
    loop = SampledDataLoop(scenario)
    string = loop.network = _RecordingString(scenario)
    for n in range(401):
        u = loop.controls()[0]
        if n < 400:
            loop.advance(u)
    offline = string.residuals()
    assert any(s['held'] and s['autonomous'] for s in string.sources())  # losses to decide on
    assert string.detections()[2], 'the bias is detected'
    for i in range(5):
        replayed = replay_follower(scenario, i + 1, 401, string.readings[i], string.streams[i])
        assert np.array_equal(replayed.u, string.u[i])
        assert np.array_equal(replayed.residual_mps2, offline.residual_mps2[:, i], equal_nan=True)
        assert np.array_equal(replayed.threshold_mps2, offline.threshold_mps2[:, i],
                              equal_nan=True)
        assert replayed.detections == string.detections()[i]
    # Without the watermarks (a realtime bag has none) the replay reads on until the needed
    # control comes, late or not: not what the follower computed.
    eager = replay_follower(scenario, 3, 401, string.readings[2],
                            [m for m in string.streams[2] if not m[2]])
    assert not np.array_equal(eager.u, string.u[2])
