"""platoon_ros.core.delay: link models (bounds, seeded reproducibility, loss rate, validation)."""
import math

import numpy as np
import pytest

from platoon_ros.core.delay import (DELAY_MODELS, LinkConfig, LinkModel, LinkStatistics,
                                    summarize_delays)

DRAWS = 20_000


def draws(config: LinkConfig, seed: int = 1, n: int = DRAWS):
    """``(lost, delay_s)`` arrays of n fates."""
    model = LinkModel(config, seed)
    fates = [model.draw() for _ in range(n)]
    return (np.array([fate.lost for fate in fates]), np.array([fate.delay_s for fate in fates]))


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
    base = dict(delay_model='uniform', delay_s=0.2, jitter_s=0.1)
    _, without_loss = draws(LinkConfig(**base), seed=5, n=1000)
    _, with_loss = draws(LinkConfig(**base, loss_probability=0.5), seed=5, n=1000)
    assert without_loss.tobytes() == with_loss.tobytes()


@pytest.mark.parametrize('probability', [0.0, 0.05, 0.2, 0.5, 1.0])
def test_loss_rate_is_close_to_the_probability(probability):
    lost, _ = draws(LinkConfig(loss_probability=probability))
    tolerance = 4 * math.sqrt(probability * (1 - probability) / DRAWS)
    assert lost.mean() == pytest.approx(probability, abs=tolerance)


@pytest.mark.parametrize(('arguments', 'named'), [
    (dict(delay_model='pareto'), 'delay_model'),
    (dict(delay_s=-0.01), 'delay_s'),
    (dict(delay_s=math.inf), 'delay_s'),
    (dict(delay_s=math.nan), 'delay_s'),
    (dict(jitter_s=-1.0), 'jitter_s'),
    (dict(min_delay_s=-0.1), 'min_delay_s'),
    (dict(min_delay_s=0.5, max_delay_s=0.4), 'max_delay_s'),
    (dict(delay_model='uniform', delay_s=0.1, jitter_s=0.2), 'jitter_s'),
    (dict(delay_model='normal', delay_s=0.5, max_delay_s=0.4), 'delay_s'),
    (dict(delay_model='normal', delay_s=0.1, min_delay_s=0.2, max_delay_s=0.4), 'delay_s'),
    (dict(loss_probability=1.5), 'loss_probability'),
    (dict(loss_probability=-0.1), 'loss_probability'),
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
    assert all(math.isnan(value) for value in (empty.mean_s, empty.p50_s, empty.p99_s, empty.max_s))


def test_link_statistics_count_and_summarise_the_latest_deliveries():
    stats = LinkStatistics(window=3)
    assert not stats.degraded
    for lost in (False, True, False, False, False):
        stats.record_received(lost)
    for achieved_s in (0.5, 0.21, 0.2, 0.22):
        stats.record_delivery(achieved_s, drawn_delay_s=0.2, late=achieved_s > 0.4)
    assert (stats.received, stats.dropped, stats.delivered, stats.late) == (5, 1, 4, 1)
    assert stats.degraded
    assert stats.achieved_delays().count == 3
    assert stats.achieved_delays().max_s == pytest.approx(0.22)
    assert stats.delivery_errors().max_s == pytest.approx(0.02)
    with pytest.raises(ValueError, match='^window: expected'):
        LinkStatistics(window=0)
