"""
A vehicle's input checks.

What is rejected never reaches the law, and a bad reading cannot stall it.
"""
import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
from platoon_ros.core.controller import ControlTerms, FollowerGains
from platoon_ros.core.follower import Follower
from platoon_ros.core.inputs import MAX_AHEAD_PERIODS, period_of, PeriodInputs, REJECTIONS
from platoon_ros.core.vehicle_model import VehicleModel

PERIOD_NS = 10_000_000
T0_NS = 5 * 10**9
KEYS = ('gap', 'rate', 'speed')


def full_period(inputs, n, gap=12.0, rate=0.0, speed=20.0):
    stamp = T0_NS + n * PERIOD_NS
    return [
        inputs.offer(stamp, 'gap', gap),
        inputs.offer(stamp, 'rate', rate),
        inputs.offer(stamp, 'speed', speed)
    ]


def test_period_of_is_exact_on_the_grid_and_none_off_it():
    assert period_of(T0_NS + 7 * PERIOD_NS, T0_NS, PERIOD_NS) == 7
    assert period_of(T0_NS + 7 * PERIOD_NS + 1, T0_NS, PERIOD_NS) is None
    assert period_of(T0_NS - PERIOD_NS, T0_NS, PERIOD_NS) is None


def test_each_rejection_is_counted_and_the_accepted_values_are_taken():
    inputs = PeriodInputs(PERIOD_NS, KEYS)
    inputs.start(T0_NS)
    assert full_period(inputs, 0) == [None, None, None]
    assert inputs.offer(T0_NS, 'gap', 99.0) == 'duplicate'
    assert inputs.offer(T0_NS + 1, 'gap', 12.0) == 'off_grid'
    assert inputs.offer(T0_NS + (MAX_AHEAD_PERIODS + 1) * PERIOD_NS, 'gap', 12.0) == 'ahead'
    assert inputs.offer(T0_NS + PERIOD_NS, 'gap', float('nan')) == 'non_finite'
    assert inputs.take(0) == {'gap': 12.0, 'rate': 0.0, 'speed': 20.0}
    assert inputs.offer(T0_NS, 'speed', 21.0) == 'stale'
    assert inputs.rejected == {
        'non_finite': 1,
        'off_grid': 1,
        'stale': 1,
        'duplicate': 1,
        'ahead': 1
    }


def test_a_non_finite_reading_is_replaced_by_the_previous_periods_value():
    inputs = PeriodInputs(PERIOD_NS, KEYS)
    inputs.start(T0_NS)
    full_period(inputs, 0, gap=12.0)
    inputs.take(0)
    assert full_period(inputs, 1, gap=float('inf')) == ['non_finite', None, None]
    assert inputs.complete(1)
    assert inputs.take(1)['gap'] == 12.0 and inputs.substituted == 1


def test_a_valid_reading_after_a_non_finite_one_is_used():
    inputs = PeriodInputs(PERIOD_NS, KEYS)
    inputs.start(T0_NS)
    full_period(inputs, 0, gap=float('nan'))
    assert not inputs.complete(0)  # nothing to substitute in period 0: wait for a valid reading
    assert inputs.offer(T0_NS, 'gap', 11.5) is None
    assert inputs.take(0)['gap'] == 11.5 and inputs.substituted == 0


def test_inputs_before_the_start_time_are_judged_once_it_is_known_and_a_second_one_is_refused():
    inputs = PeriodInputs(PERIOD_NS, KEYS)
    assert full_period(inputs, 0) == [None, None, None]
    assert inputs.offer(T0_NS + 3, 'gap', 1.0) is None
    assert not inputs.complete(0)
    assert inputs.start(T0_NS)
    assert inputs.complete(0) and inputs.rejected['off_grid'] == 1
    assert inputs.start(T0_NS) and not inputs.start(T0_NS + PERIOD_NS)
    assert inputs.t0_ns == T0_NS


def make_follower(theta_periods=2):
    follower = Follower(VehicleModel(0.011, 0.463), FollowerGains(beta=100.0), ControlTerms(),
                        theta_periods, 0.01, 'frozen')
    follower.predecessor = VehicleModel(0.011, 0.463)
    return follower


def test_the_follower_rejects_bad_predecessor_controls():
    follower = make_follower(theta_periods=0)
    assert follower.add_predecessor_control(0, float('nan')) == 'non_finite'
    assert follower.add_predecessor_control(None, 1.0) == 'off_grid'
    assert follower.add_predecessor_control(MAX_AHEAD_PERIODS + 1, 1.0) == 'ahead'
    assert follower.add_predecessor_control(0, 0.5) is None
    assert follower.add_predecessor_control(0, 0.7) == 'duplicate'
    u, u_local, *_ = follower.control(0, 12.0, 0.0, 20.0)
    assert u == 0.5 + u_local
    assert follower.add_predecessor_control(0, 0.9) == 'stale'
    assert {k: follower.counts[k]
            for k in ('non_finite', 'off_grid', 'ahead', 'duplicate', 'stale')} == \
        dict.fromkeys(('non_finite', 'off_grid', 'ahead', 'duplicate', 'stale'), 1)


# A message: (kind, period offset from the next period, value kind, sub-period jitter in ns).
_VALUES = st.sampled_from(['ok', 'nan', 'inf', '-inf', 'huge'])
_MESSAGES = st.lists(st.tuples(st.sampled_from(KEYS + ('control',)), st.integers(-5, 8), _VALUES,
                               st.sampled_from([0, 0, 0, 1, PERIOD_NS // 2])), max_size=400)


def _value(kind, rng):
    return {
        'ok': float(rng.normal(10.0, 5.0)),
        'nan': math.nan,
        'inf': math.inf,
        '-inf': -math.inf,
        'huge': 1e300
    }[kind]


@settings(max_examples=150, deadline=None)
@given(_MESSAGES, st.integers(0, 3), st.integers(0, 2**32 - 1))
def test_random_out_of_order_and_non_finite_inputs_never_give_a_non_finite_law_input(
        messages, theta, seed):
    """
    Whatever arrives, in whatever order.

    Everything that reaches the law is finite and in order.
    """
    rng = np.random.default_rng(seed)
    inputs = PeriodInputs(PERIOD_NS, KEYS)
    inputs.start(T0_NS)
    follower = make_follower(theta)
    taken = []
    for key, ahead, kind, jitter in messages:
        n = inputs.next_period + ahead
        stamp = T0_NS + n * PERIOD_NS + jitter
        if key == 'control':
            reason = follower.add_predecessor_control(period_of(stamp, T0_NS, PERIOD_NS),
                                                      _value(kind, rng))
            assert reason in (None,) + REJECTIONS
        else:
            reason = inputs.offer(stamp, key, _value(kind, rng))
            assert reason in (None,) + REJECTIONS
        assert all(math.isfinite(u) for u in follower._controls._values.values())
        while inputs.complete(inputs.next_period):
            m = inputs.next_period
            readings = inputs.take(m)
            assert all(math.isfinite(v) for v in readings.values()), readings
            taken.append(m)
            follower.control(m, readings['gap'], readings['rate'], readings['speed'])
    assert taken == list(range(len(taken)))
