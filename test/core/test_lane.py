"""
Join and leave at run time (the paper's footnote on merging and exit).

Scenario events, the lane order, and the reconfiguration of only the vehicles next to the event.
"""
from dataclasses import replace
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.core.controller import ControlTerms, FollowerGains
from platoon_ros.core.follower import Follower, HISTORY, RECEIVED
from platoon_ros.core.lane import Lane, LaneEvent
from platoon_ros.core.scenario import load_scenario, read_raw, scenario_from_dict, ScenarioError
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.core.vehicle_model import VehicleModel
import pytest

#: Largest relative speed (m/s) between any two lane neighbours 40 s after the event.
END_REL_SPEED_MPS = 0.05
EVENT_PERIOD = 2000


def _run(name, **changes):
    scenario = load_scenario(SCENARIO_DIR / f'{name}.yaml')
    return scenario, simulate_sampled(replace(scenario, **changes) if changes else scenario)


def _lane_rel_speeds(result, i):
    pred = result.predecessors[i]
    inside = pred >= 0
    return result.v[i][pred[inside]] - result.v[i][1:][inside]


def test_lane_order_follows_the_events():
    lane = Lane(7, outside=(6, ), events=(LaneEvent(1.0, 100, 'merge', 6,
                                                    2), LaneEvent(2.0, 200, 'leave', 4)))
    assert lane.predecessors().tolist() == [0, 1, 2, 3, 4, -1]
    assert [(i, follower) for i, _, follower in lane.due(100)] == [(0, 3)]
    assert lane.order == [0, 1, 2, 6, 3, 4, 5]
    assert [(i, follower) for i, _, follower in lane.due(200)] == [(1, 5)]
    assert lane.predecessors().tolist() == [0, 1, 6, -1, 3, 2]


def test_leave_closes_the_string_and_reconfigures_only_the_follower():
    scenario, result = _run('paper_leave')
    _, plain = _run('paper_leave', events=())
    assert not result.collision
    assert np.all(result.min_gaps_m > 0.0) and np.nanmin(result.gaps_m) > 0.0
    # Ahead of the event nothing changes, bit for bit; behind it nothing before the event.
    assert np.array_equal(result.y[:, :3], plain.y[:, :3]) and np.array_equal(
        result.u[:, :3], plain.u[:, :3])
    assert np.array_equal(result.u[:EVENT_PERIOD], plain.u[:EVENT_PERIOD])
    assert result.predecessors[-1].tolist() == [0, 1, -1, 2, 4]
    reasons = [mode[2] for mode in result.extra['modes']]
    assert reasons[3] == 'vehicle 3 left at period 2000: following vehicle 2'
    assert all(r == 'start' for k, r in enumerate(reasons) if k != 3)
    # The new string: velocity matching, and vehicle 4's regulated gap shrinking towards the
    # others'.
    assert np.abs(_lane_rel_speeds(result, -1)).max() < END_REL_SPEED_MPS
    assert np.isnan(result.rel_speeds_mps[-1, 2]) and np.nanmax(np.abs(
        result.rel_speeds_mps[-1])) < END_REL_SPEED_MPS
    z4 = result.z_reg[EVENT_PERIOD + 500:, 3]
    assert np.all(np.diff(z4[::100]) < 0.0) and z4[-1] > result.z_reg[-1, 4]
    # The leaving vehicle goes on at constant speed outside the lane.
    assert np.all(result.v[EVENT_PERIOD:, 3] == result.v[EVENT_PERIOD, 3])


def test_merge_opens_the_gap_and_reconfigures_only_the_merged_vehicle_and_its_follower():
    scenario, result = _run('paper_merge')
    _, plain = _run('paper_merge', events=())
    assert not result.collision
    assert np.all(result.min_gaps_m > 0.0) and np.nanmin(result.gaps_m) > 0.0
    assert np.array_equal(result.y[:, :3], plain.y[:, :3]) and np.array_equal(
        result.u[:, :3], plain.u[:, :3])
    assert np.array_equal(result.u[:EVENT_PERIOD], plain.u[:EVENT_PERIOD])
    # Placed in the middle of the gap behind vehicle 2, at vehicle 3's speed.
    y, v = result.y[EVENT_PERIOD], result.v[EVENT_PERIOD]
    assert y[6] == y[3] + 0.5 * (y[2] - y[3]) and v[6] == v[3]
    assert result.predecessors[-1].tolist() == [0, 1, 6, 3, 4, 2]
    reasons = [mode[2] for mode in result.extra['modes']]
    assert reasons[2] == 'vehicle 6 merged ahead at period 2000'
    assert reasons[5] == 'merged behind vehicle 2 at period 2000'
    assert all(r == 'start' for k, r in enumerate(reasons) if k not in (2, 5))
    assert np.abs(_lane_rel_speeds(result, -1)).max() < END_REL_SPEED_MPS
    for i in (2, 5):  # the two new gaps open again towards the equilibrium
        z = result.z_reg[EVENT_PERIOD + 500:, i]
        assert np.all(np.diff(z[::100]) > 0.0) and z[-1] < result.z_reg[-1, 0]


def test_an_outside_vehicle_does_not_touch_the_lane():
    _, plain = _run('paper_merge', events=())
    raw = read_raw(SCENARIO_DIR / 'paper_leave.yaml')
    six = simulate_sampled(replace(scenario_from_dict(raw), events=()))  # the vectorised path
    assert np.array_equal(plain.y[:, :6], six.y) and np.array_equal(plain.u[:, :6], six.u)


def test_retarget_restarts_the_history_and_the_link():
    follower = Follower(VehicleModel(0.01, 0.4), FollowerGains(100.0, 1.0, 100.0), ControlTerms(),
                        2, 0.01, 'frozen')
    follower.predecessor = VehicleModel(0.01, 0.4)
    for n in range(5):
        follower.add_predecessor_control(n, 0.1)
        follower.control(n, 10.0, 0.0, 10.0)
    follower.retarget(5, VehicleModel(0.02, 0.5))
    assert follower.history == 'moving' and follower.mode_reason == 'new predecessor from period 5'
    assert follower.add_predecessor_control(4, 0.2) == 'stale'
    sources = []
    for n in range(5, 9):
        assert follower.add_predecessor_control(n, 0.2) is None
        sources.append(follower.control(n, 20.0, 0.0, 10.0).source)
    assert sources == [HISTORY, HISTORY, RECEIVED, RECEIVED]


def _raw(name='paper_merge', **top):
    raw = read_raw(SCENARIO_DIR / f'{name}.yaml')
    raw.update(top)
    return raw


@pytest.mark.parametrize('events, field', [
    ([{'at_s': 20.0, 'leave': 0}], 'events[0].leave'),
    ([{'at_s': 20.0, 'leave': 6}], 'events[0].leave'),
    ([{'at_s': 20.0, 'merge': 3, 'behind': 1}], 'events[0].merge'),
    ([{'at_s': 20.0, 'merge': 6, 'behind': 5}], 'events[0].behind'),
    ([{'at_s': 20.0, 'merge': 6, 'behind': 6}], 'events[0].behind'),
    ([{'at_s': 20.0, 'merge': 6, 'behind': 9}], 'events[0].behind'),
    ([{'at_s': 20.0, 'merge': 6}], 'events[0].behind'),
    ([{'at_s': 60.0, 'leave': 2}], 'events[0].at_s'),
    ([{'at_s': 0.0, 'leave': 2}], 'events[0].at_s'),
    ([{'at_s': 20.005, 'leave': 2}], 'events[0].at_s'),
    ([{'at_s': 20.0, 'leave': 2}, {'at_s': 10.0, 'leave': 3}], 'events[1].at_s'),
    ([{'at_s': 20.0, 'leave': 2}, {'at_s': 30.0, 'leave': 2}], 'events[1].leave'),
    ([{'at_s': 20.0, 'leave': 2, 'behind': 1}], 'events[0].behind'),
    ([{'at_s': 20.0}], 'events[0]'),
    (['leave 2'], 'events[0]'),
    ({'at_s': 20.0, 'leave': 2}, 'events'),
])
def test_bad_events_name_the_field(events, field):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_raw(events=events))
    assert err.value.field == field, err.value


def test_a_gap_too_small_for_a_merge_is_refused():
    raw = _raw()
    raw['vehicles'] = {**raw['vehicles'], 'initial_gap_m': 3.0}
    with pytest.raises(ScenarioError, match='too small') as err:
        scenario_from_dict(raw)
    assert err.value.field == 'events[0].behind'


@pytest.mark.parametrize('outside, field', [([0], 'vehicles.outside[0]'),
                                            ([6, 6], 'vehicles.outside[1]'),
                                            (6, 'vehicles.outside')])
def test_bad_outside_names_the_field(outside, field):
    raw = _raw()
    raw['vehicles'] = {**raw['vehicles'], 'outside': outside}
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(raw)
    assert err.value.field == field


def test_events_need_the_papers_law():
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_raw(controller={'law': 'acc'}))
    assert err.value.field == 'events'


def test_periods_in_lane_count_what_each_vehicle_publishes():
    from platoon_ros.core.lane import LaneEvent, periods_in_lane
    leave = LaneEvent(at_s=1.0, period=100, kind='leave', vehicle=2)
    merge = LaneEvent(at_s=2.0, period=200, kind='merge', vehicle=3, behind=1)
    assert periods_in_lane(4, (3,), (leave, merge), 300) == [300, 300, 100, 100]


def test_a_schedule_from_its_parameter_form_and_its_queries():
    from platoon_ros.core.lane import next_in_lane, predecessor_at, schedule_from_flat
    schedule = schedule_from_flat([0, -1, 200, 2, 500, -1])
    assert schedule == ((0, -1), (200, 2), (500, -1))
    assert [predecessor_at(schedule, n) for n in (0, 199, 200, 499, 500)] == [-1, -1, 2, 2, -1]
    assert [next_in_lane(schedule, n) for n in (0, 300, 500)] == [200, 300, None]
    assert schedule_from_flat([]) == ()
    for bad in ([0, 1, 2], [5, 1], [0, 1, 300, 2, 300, 3]):
        with pytest.raises(ValueError, match='increasing periods'):
            schedule_from_flat(bad)
