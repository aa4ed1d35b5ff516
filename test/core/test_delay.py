"""
platoon_ros.core.delay: link models and faults, and link statistics.

platoon_ros.core.delay: link models and faults (bounds, rates, seeded reproducibility, fates of
existing configurations kept, validation) and link statistics.
"""
import math
import re

import numpy as np
from platoon_ros.core.delay import (DELAY_MODELS, Fate, FAULT_COUNTS, LINK_COUNTS, LINK_DELAYS,
                                    LINK_ENDPOINTS, LINK_SETTINGS, link_status_values, LinkConfig,
                                    LinkModel, LinkStatistics, parse_link_status, summarize_delays)
import pytest

DRAWS = 20_000
PERIOD_S = 0.01  # between the send times of consecutive messages in the fault tests


def draws(config: LinkConfig, seed: int = 1, n: int = DRAWS):
    """``(lost, delay_s)`` arrays of n fates."""
    model = LinkModel(config, seed)
    fates = [model.draw() for _ in range(n)]
    return (np.array([fate.lost for fate in fates]), np.array([fate.delay_s for fate in fates]))


def fates(config: LinkConfig, seed: int = 1, n: int = DRAWS) -> list[Fate]:
    """Return n fates of messages sent every PERIOD_S from link time 0."""
    model = LinkModel(config, seed)
    return [model.draw(i * PERIOD_S) for i in range(n)]


def test_constant_delay_is_exact_and_nothing_is_lost_by_default():
    lost, delays = draws(LinkConfig(delay_s=0.2))
    assert not lost.any()
    assert (delays == 0.2).all()


def test_uniform_delays_fill_their_interval_below_delay_s():
    _, delays = draws(LinkConfig(delay_model='uniform', delay_s=0.05, jitter_s=0.03))
    assert delays.min() >= 0.02 and delays.max() <= 0.05
    assert delays.min() < 0.0201 and delays.max() > 0.0499
    assert delays.mean() == pytest.approx(0.035, abs=3 * 0.03 / math.sqrt(12 * DRAWS))


def test_normal_delays_have_their_mean_and_std_and_are_clipped():
    config = LinkConfig(delay_model='normal', delay_s=0.1, jitter_s=0.01, min_delay_s=0.0,
                        max_delay_s=1.0)
    _, delays = draws(config)
    assert delays.mean() == pytest.approx(0.1, abs=4 * 0.01 / math.sqrt(DRAWS))
    assert delays.std() == pytest.approx(0.01, rel=0.05)

    clipped = LinkConfig(delay_model='normal', delay_s=0.1, jitter_s=0.05, min_delay_s=0.08,
                         max_delay_s=0.11)
    _, delays = draws(clipped)
    assert delays.min() == 0.08 and delays.max() == 0.11
    assert 0.0 < np.mean(delays == 0.11) < 1.0


@pytest.mark.parametrize('model', DELAY_MODELS)
def test_same_seed_gives_the_same_fates_bit_for_bit(model):
    config = LinkConfig(delay_model=model, delay_s=0.2, jitter_s=0.05, max_delay_s=0.3,
                        loss_probability=0.3)
    lost_a, delays_a = draws(config, seed=42, n=2000)
    lost_b, delays_b = draws(config, seed=42, n=2000)
    assert (lost_a == lost_b).all()
    assert delays_a.tobytes() == delays_b.tobytes()
    lost_c, delays_c = draws(config, seed=43, n=2000)
    assert (lost_a != lost_c).any()
    if model != 'constant':
        assert delays_a.tobytes() != delays_c.tobytes()


def test_loss_does_not_change_the_delays_of_the_messages():
    base = {'delay_model': 'uniform', 'delay_s': 0.2, 'jitter_s': 0.1}
    _, without_loss = draws(LinkConfig(**base), seed=5, n=1000)
    _, with_loss = draws(LinkConfig(**base, loss_probability=0.5), seed=5, n=1000)
    assert without_loss.tobytes() == with_loss.tobytes()


@pytest.mark.parametrize('probability', [0.0, 0.05, 0.2, 0.5, 1.0])
def test_loss_rate_is_close_to_the_probability(probability):
    lost, _ = draws(LinkConfig(loss_probability=probability))
    tolerance = 4 * math.sqrt(probability * (1 - probability) / DRAWS)
    assert lost.mean() == pytest.approx(probability, abs=tolerance)


# Fates drawn by the link model before the faults existed (seed 2024), delays as float.hex: the
# faults' draws come after these and only when enabled, so these stay bit for bit.
PINNED = [
    ({
        'delay_model': 'uniform',
        'delay_s': 0.2,
        'jitter_s': 0.05,
        'loss_probability': 0.3
    }, [(False, '0x1.49258ddb3ca80p-3'), (False, '0x1.8510b95b29d95p-3'),
        (False, '0x1.41c3b8c13b3e0p-3'), (True, '0x1.45b76345aa98ep-3'),
        (False, '0x1.4491aab74e376p-3'), (False, '0x1.725c705b1ebd7p-3')]),
    ({
        'delay_model': 'normal',
        'delay_s': 0.1,
        'jitter_s': 0.02,
        'max_delay_s': 0.15,
        'loss_probability': 0.1
    }, [(False, '0x1.100d94592c384p-3'), (False, '0x1.49e08bdc20bc9p-4'),
        (False, '0x1.9f1acf48c7f2ap-4'), (True, '0x1.c350056926adfp-4'),
        (False, '0x1.d71bedcd50c8cp-4'), (False, '0x1.5db0a7b5eadfdp-4')]),
]


@pytest.mark.parametrize(('arguments', 'pinned'), PINNED, ids=['uniform', 'normal'])
def test_configurations_without_faults_keep_their_fates(arguments, pinned):
    drawn = fates(LinkConfig(**arguments), seed=2024, n=len(pinned))
    assert [(fate.lost, fate.delay_s.hex()) for fate in drawn] == pinned
    assert all(fate.duplicate_delay_s is None
               and not (fate.spiked or fate.reordered or fate.lost_burst or fate.lost_outage)
               for fate in drawn)
    # An outage draws nothing: the other messages keep their fates.
    with_outage = fates(LinkConfig(**arguments, outages_s=((0.015, 0.035), )), seed=2024,
                        n=len(pinned))
    assert [fate.lost_outage for fate in with_outage] == [False, False, True, True, False, False]
    assert [fate.delay_s.hex() for fate in with_outage] == [delay for _, delay in pinned]


ALL_FAULTS = {
    'delay_model': 'uniform',
    'delay_s': 0.05,
    'jitter_s': 0.02,
    'loss_probability': 0.05,
    'ge_p_good_to_bad': 0.05,
    'ge_p_bad_to_good': 0.2,
    'spike_probability': 0.1,
    'spike_delay_s': 0.5,
    'reorder_probability': 0.1,
    'reorder_delay_s': 0.03,
    'duplicate_probability': 0.1,
    'duplicate_delay_s': 0.01,
    'outages_s': ((10.0, 11.0), )
}


def test_faults_are_reproducible_bit_for_bit_from_the_seed():
    first, second = fates(LinkConfig(**ALL_FAULTS), seed=9), fates(LinkConfig(**ALL_FAULTS),
                                                                   seed=9)
    assert first == second
    assert [f.delay_s.hex() for f in first] == [f.delay_s.hex() for f in second]
    other = fates(LinkConfig(**ALL_FAULTS), seed=10)
    for flag in ('lost_burst', 'spiked', 'reordered'):
        assert [getattr(f, flag) for f in first] != [getattr(f, flag) for f in other], flag
    assert [f.duplicate_delay_s for f in first] != [f.duplicate_delay_s for f in other]


def test_faults_leave_the_i_i_d_losses_and_the_drawn_delays_alone():
    base = {'delay_model': 'uniform', 'delay_s': 0.05, 'jitter_s': 0.02, 'loss_probability': 0.05}
    plain, faulty = fates(LinkConfig(**base), seed=4), fates(LinkConfig(**ALL_FAULTS), seed=4)
    assert [f.lost_random for f in plain] != [f.lost_random for f in faulty]  # draws interleave
    # ...but with the same faults and another probability of each, the base draws are the same.
    changed = dict(ALL_FAULTS, ge_p_good_to_bad=0.3, spike_probability=0.5,
                   reorder_probability=0.5, duplicate_probability=0.5)
    again = fates(LinkConfig(**changed), seed=4)
    assert [f.lost_random for f in faulty] == [f.lost_random for f in again]
    for a, b in zip(faulty, again):
        extra_a = a.spiked * 0.5 + a.reordered * 0.03
        extra_b = b.spiked * 0.5 + b.reordered * 0.03
        assert a.delay_s - extra_a == pytest.approx(b.delay_s - extra_b, abs=1e-12)


def burst_lengths(lost: np.ndarray) -> np.ndarray:
    """Lengths of the runs of consecutive True in ``lost``."""
    edges = np.diff(np.concatenate(([0], lost.astype(int), [0])))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


def test_bursty_loss_has_its_stationary_rate_and_mean_burst():
    config = LinkConfig.bursty(mean_loss=0.2, mean_burst=5.0)
    assert config.ge_p_bad_to_good == pytest.approx(
        0.2) and config.ge_p_good_to_bad == pytest.approx(0.05)
    assert (config.ge_loss_good, config.ge_loss_bad) == (0.0, 1.0) and config.bursty_loss
    n = 100_000
    drawn = fates(config, seed=3, n=n)
    lost = np.array([fate.lost for fate in drawn])
    assert (lost == np.array([fate.lost_burst for fate in drawn])).all()
    # Losses are correlated: the variance of the mean grows by (1 + l) / (1 - l), l = 1 - p_gb -
    # p_bg.
    correlation = 1.0 - 0.05 - 0.2
    assert lost.mean() == pytest.approx(
        0.2, abs=4 * math.sqrt(0.16 * (1 + correlation) / (1 - correlation) / n))
    bursts = burst_lengths(lost)
    # Burst lengths are geometric with mean 1 / p_bg = 5 and std sqrt(1 - p_bg) / p_bg.
    assert bursts.mean() == pytest.approx(5.0,
                                          abs=4 * math.sqrt(0.8) / 0.2 / math.sqrt(bursts.size))
    # i.i.d. loss at the same rate has bursts of 1 / (1 - 0.2) = 1.25 messages on average.
    iid = np.array([fate.lost for fate in fates(LinkConfig(loss_probability=0.2), seed=3, n=n)])
    assert burst_lengths(iid).mean() == pytest.approx(1.25, abs=0.05)


def test_gilbert_elliott_with_losses_in_both_states():
    config = LinkConfig(ge_p_good_to_bad=0.1, ge_p_bad_to_good=0.3, ge_loss_good=0.05,
                        ge_loss_bad=0.6)
    lost = np.array([fate.lost_burst for fate in fates(config, seed=8, n=50_000)])
    bad_fraction = 0.1 / (0.1 + 0.3)
    assert lost.mean() == pytest.approx(bad_fraction * 0.6 + (1 - bad_fraction) * 0.05, abs=0.015)


@pytest.mark.parametrize(('mean_loss', 'mean_burst', 'named'), [
    (1.0, 5.0, 'mean_loss'), (-0.1, 5.0, 'mean_loss'), (0.2, 0.5, 'mean_burst'),
    (0.2, math.inf, 'mean_burst'), (0.8, 2.0, 'mean_burst'),
])
def test_bursty_refuses_impossible_loss_and_burst(mean_loss, mean_burst, named):
    with pytest.raises(ValueError, match=f'^{named}: expected'):
        LinkConfig.bursty(mean_loss, mean_burst)


def test_spikes_add_their_delay_to_a_fraction_of_the_messages():
    drawn = fates(LinkConfig(delay_s=0.05, spike_probability=0.1, spike_delay_s=0.4))
    spiked = np.array([fate.spiked for fate in drawn])
    delays = np.array([fate.delay_s for fate in drawn])
    assert spiked.mean() == pytest.approx(0.1, abs=4 * math.sqrt(0.09 / DRAWS))
    assert (delays[spiked] == pytest.approx(0.45)) and (delays[~spiked] == 0.05).all()


def test_reordering_delivers_a_message_after_later_ones():
    drawn = fates(LinkConfig(delay_s=0.05, reorder_probability=0.1, reorder_delay_s=0.035))
    reordered = np.array([fate.reordered for fate in drawn])
    assert reordered.mean() == pytest.approx(0.1, abs=4 * math.sqrt(0.09 / DRAWS))
    arrivals = np.array([i * PERIOD_S + fate.delay_s for i, fate in enumerate(drawn)])
    # Message i is overtaken if a message sent after it arrives first.
    earliest_later = np.minimum.accumulate(arrivals[::-1])[::-1]
    overtaken = set(np.flatnonzero(arrivals[:-1] > earliest_later[1:]))
    # Held back 35 ms, a message arrives after those sent up to 30 ms after it, unless they were
    # held back too.
    assert overtaken == {i for i in np.flatnonzero(reordered)
                         if not reordered[i + 1:i + 4].all()}
    assert len(overtaken) > 0.08 * DRAWS
    with pytest.raises(ValueError, match='^reorder_delay_s: expected a duration > 0'):
        LinkConfig(reorder_probability=0.1)


def test_duplicates_have_their_own_delay_and_never_copy_a_lost_message():
    config = LinkConfig(delay_model='uniform', delay_s=0.05, jitter_s=0.04, loss_probability=0.2,
                        duplicate_probability=0.3, duplicate_delay_s=0.1)
    drawn = fates(config)
    kept = [fate for fate in drawn if not fate.lost]
    copies = np.array(
        [fate.duplicate_delay_s for fate in kept if fate.duplicate_delay_s is not None])
    assert all(fate.duplicate_delay_s is None for fate in drawn if fate.lost)
    assert copies.size / len(kept) == pytest.approx(0.3, abs=4 * math.sqrt(0.21 / len(kept)))
    assert copies.min() >= 0.11 and copies.max() <= 0.15 and copies.min() < 0.111
    assert len(set(copies)) == copies.size  # each copy its own draw


def test_outages_lose_the_messages_sent_in_their_windows():
    config = LinkConfig(delay_s=0.5, outages_s=[[1.0, 1.5], (3.0, 3.25)])
    assert config.outages_s == ((1.0, 1.5), (3.0, 3.25))
    drawn = fates(config, n=500)
    lost = [i for i, fate in enumerate(drawn) if fate.lost]
    assert lost == list(range(100, 150)) + list(range(300, 325))
    assert all(drawn[i].lost_outage and not drawn[i].lost_random for i in lost)


@pytest.mark.parametrize(('arguments', 'named'), [
    ({'delay_model': 'pareto'}, 'delay_model'),
    ({'delay_s': -0.01}, 'delay_s'),
    ({'delay_s': math.inf}, 'delay_s'),
    ({'delay_s': math.nan}, 'delay_s'),
    ({'jitter_s': -1.0}, 'jitter_s'),
    ({'min_delay_s': -0.1}, 'min_delay_s'),
    ({'min_delay_s': 0.5, 'max_delay_s': 0.4}, 'max_delay_s'),
    ({'delay_model': 'uniform', 'delay_s': 0.1, 'jitter_s': 0.2}, 'jitter_s'),
    ({'delay_model': 'normal', 'delay_s': 0.5, 'max_delay_s': 0.4}, 'delay_s'),
    ({'delay_model': 'normal', 'delay_s': 0.1, 'min_delay_s': 0.2, 'max_delay_s': 0.4}, 'delay_s'),
    ({'loss_probability': 1.5}, 'loss_probability'),
    ({'loss_probability': -0.1}, 'loss_probability'),
    ({'ge_p_good_to_bad': 1.5}, 'ge_p_good_to_bad'),
    ({'ge_p_bad_to_good': -0.2}, 'ge_p_bad_to_good'),
    ({'ge_loss_good': math.nan}, 'ge_loss_good'),
    ({'ge_loss_bad': 2.0}, 'ge_loss_bad'),
    ({'spike_probability': 1.01}, 'spike_probability'),
    ({'spike_delay_s': -0.5}, 'spike_delay_s'),
    ({'spike_delay_s': math.inf}, 'spike_delay_s'),
    ({'reorder_probability': -1.0}, 'reorder_probability'),
    ({'reorder_probability': 0.1, 'reorder_delay_s': 0.0}, 'reorder_delay_s'),
    ({'reorder_delay_s': math.nan}, 'reorder_delay_s'),
    ({'duplicate_probability': 3.0}, 'duplicate_probability'),
    ({'duplicate_delay_s': -0.01}, 'duplicate_delay_s'),
    ({'outages_s': ((2.0, 1.0),)}, r'outages_s\[0\]'),
    ({'outages_s': ((0.0, 1.0), (-1.0, 1.0))}, r'outages_s\[1\]'),
    ({'outages_s': ((1.0, math.inf),)}, r'outages_s\[0\]'),
    ({'outages_s': ((1.0,),)}, r'outages_s\[0\]'),
    ({'outages_s': (('a', 'b'),)}, r'outages_s\[0\]'),
])
def test_invalid_configuration_names_the_argument(arguments, named):
    with pytest.raises(ValueError, match=f'^{named}: expected'):
        LinkConfig(**arguments)


@pytest.mark.parametrize('seed', [-1, 1.5, True, '3'])
def test_invalid_seed_names_the_argument(seed):
    with pytest.raises(ValueError, match='^seed: expected an integer >= 0'):
        LinkModel(LinkConfig(), seed)


def test_summarize_delays():
    summary = summarize_delays([0.1, 0.2, 0.3, 0.4])
    assert summary.count == 4
    assert summary.mean_s == pytest.approx(0.25)
    assert summary.p50_s == pytest.approx(0.25)
    assert summary.p99_s == pytest.approx(0.397)
    assert summary.max_s == 0.4
    empty = summarize_delays([])
    assert empty.count == 0
    assert all(
        math.isnan(value) for value in (empty.mean_s, empty.p50_s, empty.p99_s, empty.max_s))


def test_link_statistics_count_and_summarise_the_latest_deliveries():
    stats = LinkStatistics(window=3)
    assert not stats.degraded
    for lost in (False, True, False, False, False):
        stats.record_received(Fate(lost=lost, delay_s=0.2, lost_random=lost))
    for stamp_ns, achieved_s in enumerate((0.5, 0.21, 0.2, 0.22)):
        stats.record_delivery(achieved_s, drawn_delay_s=0.2, late=achieved_s > 0.4,
                              stamp_ns=stamp_ns)
    assert (stats.received, stats.dropped, stats.delivered, stats.late) == (5, 1, 4, 1)
    assert stats.degraded
    assert stats.fault_counts() == dict.fromkeys(FAULT_COUNTS, 0) | {'lost_random': 1}
    assert stats.achieved_delays().count == 3
    assert stats.achieved_delays().max_s == pytest.approx(0.22)
    assert stats.delivery_errors().max_s == pytest.approx(0.02)
    with pytest.raises(ValueError, match='^window: expected'):
        LinkStatistics(window=0)


def test_link_statistics_count_each_fault_and_deliveries_out_of_order():
    stats = LinkStatistics()
    stats.record_received(Fate(lost=False, delay_s=0.1, reordered=True, spiked=True))
    assert stats.degraded
    stats.record_received(Fate(lost=True, delay_s=0.1, lost_burst=True, lost_outage=True,
                               spiked=True))  # faults of a lost message's delay do not count
    stats.record_received(Fate(lost=False, delay_s=0.1, duplicate_delay_s=0.3))
    for stamp_ns in (2, 3, 1, 3, 2, 4):
        stats.record_delivery(0.1, 0.1, late=False, stamp_ns=stamp_ns)
    assert stats.dropped == 1
    assert stats.fault_counts() == {
        'lost_random': 0,
        'lost_burst': 1,
        'lost_outage': 1,
        'spiked': 1,
        'reordered': 1,
        'duplicated': 1,
        'out_of_order': 2
    }


# --- a link's status on /diagnostics -------------------------------------------------------------

def _busy_link_statistics():
    """Statistics of a faulty link: every count non-zero and different, delays with many digits."""
    model = LinkModel(
        LinkConfig(delay_model='normal', delay_s=0.1, jitter_s=0.03, max_delay_s=0.3,
                   loss_probability=0.1, spike_probability=0.2, spike_delay_s=0.05,
                   reorder_probability=0.1, reorder_delay_s=0.02, duplicate_probability=0.1),
        seed=4)
    stats = LinkStatistics()
    for i in range(500):
        fate = model.draw(i * 0.01)
        stats.record_received(fate)
        if not fate.lost:
            stats.record_delivery(fate.delay_s + 1e-4 / 3, fate.delay_s, i % 7 == 0,
                                  (i * 37) % 500)
    return stats


def test_a_link_status_reads_back_exactly_what_the_relay_wrote():
    config = LinkConfig(delay_model='uniform', delay_s=0.1 / 3, jitter_s=0.01,
                        loss_probability=1 / 7, ge_p_good_to_bad=0.01, ge_p_bad_to_good=0.3,
                        spike_probability=0.2, spike_delay_s=0.05,
                        outages_s=((1.0 / 3, 2.5), (10.0, 10.125)))
    stats = _busy_link_statistics()
    values = link_status_values(
        stats, config, held=3, mode='lockstep', seed=1004, rejected_encoding=2, endpoints={
            'input_publishers': 1,
            'output_subscribers': 2,
            'clock_publishers': 1
        })
    assert all(isinstance(value, str) for value in values.values())
    assert list(values) == [*LINK_COUNTS, *LINK_ENDPOINTS, *LINK_DELAYS, *LINK_SETTINGS]
    status = parse_link_status(values)
    expected_counts = {
        'received': stats.received,
        'delivered': stats.delivered,
        'dropped': stats.dropped,
        'late': stats.late,
        'held': 3,
        **stats.fault_counts(), 'rejected_encoding': 2
    }
    assert status.counts == expected_counts and all(
        status.counts[name] > 0 for name in ('received', 'dropped', 'late', 'spiked'))
    achieved, errors = stats.achieved_delays(), stats.delivery_errors()
    assert status.delays_s == {
        'delay_mean_s': achieved.mean_s,
        'delay_p50_s': achieved.p50_s,
        'delay_p99_s': achieved.p99_s,
        'delay_max_s': achieved.max_s,
        'delivery_error_p50_s': errors.p50_s,
        'delivery_error_p99_s': errors.p99_s,
        'delivery_error_max_s': errors.max_s
    }
    assert status.endpoints == {
        'input_publishers': 1,
        'output_subscribers': 2,
        'clock_publishers': 1
    }
    assert status.config == config and (status.mode, status.seed) == ('lockstep', 1004)
    # A bag reader that turned the values into numbers gives the same status.
    numbers = {key: float(value) if key.endswith('_s') and key != 'outages_s' else value
               for key, value in values.items()}
    assert parse_link_status(numbers) == status


def test_a_link_status_before_any_delivery_has_nan_delays_and_no_clock():
    values = link_status_values(LinkStatistics(), LinkConfig(), held=0, mode='realtime', seed=0)
    status = parse_link_status(values)
    assert all(math.isnan(d) for d in status.delays_s.values()) and status.endpoints == {}
    assert values['outages_s'] == '' and status.config == LinkConfig()


@pytest.mark.parametrize('key, value, message', [
    ('late', 'many', "late: expected int, got 'many'"),
    ('delay_p99_s', '', "delay_p99_s: expected float, got ''"),
    ('outages_s', '[1, 2] ', "outages_s: expected a value, got '[1, 2] '"),
    ('loss_probability', '2.0', 'loss_probability: expected a probability in [0, 1], got 2.0'),
])
def test_a_bad_link_status_value_is_named(key, value, message):
    values = link_status_values(LinkStatistics(), LinkConfig(), held=0, mode='realtime', seed=0)
    with pytest.raises(ValueError, match=re.escape(message)):
        parse_link_status({**values, key: value})
    del values[key]
    with pytest.raises(ValueError, match=rf'{key}: missing from the link status'):
        parse_link_status(values)
