"""
Whether a recorded run's bag is whole: every message the run published is in it.

:func:`missing_messages` counts each topic against what a run of so many periods publishes;
:func:`bag_problems` is the check ``platoon run --record`` (and :func:`platoon_ros.graph.run`)
makes of its bag.
"""
from platoon_ros.bag.reader import BagReader
from platoon_ros.core.lane import periods_in_lane
from platoon_ros.core.scenario import ScenarioError
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.recorded import recorded_scenario, start_time_ns
from platoon_ros.nodes import _cdr
from platoon_ros.nodes import interfaces as ifc


def bag_problems(bag, scenario, mode, periods):
    """
    Return what the bag of a run of ``scenario`` lacks (:func:`missing_messages`); empty if whole.

    :param bag: the bag (a BagReader), read back after the recorder finished it.
    :param mode: ``lockstep`` or ``realtime``.
    :param periods: control periods the plant integrated.
    """
    in_lane = None
    if scenario.has_lane_events:
        in_lane = periods_in_lane(scenario.n_vehicles, scenario.outside, scenario.events, periods)
    lockstep = mode == 'lockstep'
    return missing_messages(bag, scenario.n_vehicles, periods, lockstep, in_lane,
                            relay_lag_periods=relay_lag_periods(scenario, lockstep))


def missing_messages(bag: BagReader, vehicles: int, periods: int, lockstep: bool,
                     in_lane: list[int] | None = None,
                     relay_lag_periods: int | None = None) -> list[str]:
    """
    Return what the bag of a recorded run lacks, one line per topic; empty if it has it all.

    A run of ``periods`` control periods publishes ``periods + 1`` ground-truth messages (the last
    one is the state at the end), one reading of each kind per period and vehicle in the lane, one
    latched model per vehicle, its start time and its scenario; in lockstep /clock ticks once a
    period (``periods + 1`` ticks) and every vehicle in the lane publishes one control per period
    (in realtime the last ones may not be computed). Each line says how many messages of the topic
    are in the bag against how many the run published and, for a per-period topic, which periods
    the bag holds (:func:`recorded_periods`).

    :param bag: the bag, read back after the recorder finished it.
    :param vehicles: vehicles of the run, leader included.
    :param periods: control periods the plant integrated.
    :param lockstep: whether the run was in lockstep mode.
    :param in_lane: with lane events, per vehicle the number of those periods it drove in the lane
        (platoon_ros.core.lane); None: every vehicle, every period.
    :param relay_lag_periods: m if every relay publishes each control once, within m periods, and
        no watermark (:func:`relay_lag_periods`); then each follower's ``predecessor_control``
        holds at least the controls stamped before period ``periods - m``, which the relay released
        at a tick before the plant's last period. None: the relays' outputs are not checked.
    """
    expected = {ifc.GROUND_TRUTH: periods + 1, ifc.START_TIME: 1, ifc.SCENARIO: 1}
    per_period = {ifc.GROUND_TRUTH, ifc.CLOCK}
    if lockstep:
        expected[ifc.CLOCK] = periods + 1  # the plant's tick of every period, the last one's too
    for k in range(vehicles):
        ns = ifc.vehicle_namespace(k)
        driven = periods if in_lane is None else in_lane[k]
        expected[f'{ns}/{ifc.SPEED}'] = driven
        expected[f'{ns}/{ifc.MODEL}'] = 1
        if k > 0:
            expected[f'{ns}/{ifc.GAP}'] = driven
            expected[f'{ns}/{ifc.GAP_RATE}'] = driven
        if lockstep:
            expected[f'{ns}/{ifc.CONTROL}'] = driven
        if relay_lag_periods is not None and k > 0:
            expected[f'{ns}/{ifc.PREDECESSOR_CONTROL}'] = max(0, periods - relay_lag_periods)
        per_period.update(f'{ns}/{topic}' for topic in (ifc.SPEED, ifc.GAP, ifc.GAP_RATE,
                                                        ifc.CONTROL, ifc.PREDECESSOR_CONTROL))
    problems = []
    for topic, count in expected.items():
        recorded = bag.topics[topic].message_count if topic in bag.topics else 0
        if recorded < count:
            problem = f'{topic}: {recorded} messages recorded, the run published {count}'
            if topic in per_period and recorded:
                problem += f'; periods in the bag: {recorded_periods(bag, topic)}'
            problems.append(problem)
    return problems


def relay_lag_periods(scenario, lockstep: bool) -> int | None:
    """
    Return theta in periods if every relay of a run of ``scenario`` publishes each control once.

    At most theta after its stamp, and no watermark: lockstep, the paper's law, no lane events,
    links that lose nothing, duplicate nothing and deliver within theta
    (core.delay.LinkConfig.always_within), so that a watermark is never due
    (core.link.LockstepLink). None otherwise.
    """
    if (lockstep and scenario.controller.law == 'paper' and not scenario.has_lane_events
            and scenario.links.always_within(scenario.theta_s)
            and scenario.links.duplicate_probability == 0.0):
        return scenario.delay_periods
    return None


def recorded_periods(bag: BagReader, topic: str) -> str:
    """
    Return the periods of a per-period topic's messages in the bag.

    As ranges (``0-1233, 1236-9999``), from their stamps, the run's start time (/plant/start_time)
    and control period (the scenario on /platoon/scenario); ``unknown`` if the bag lacks either.
    """
    try:
        t0_ns, period_ns = start_time_ns(bag), ifc.seconds_to_ns(
            recorded_scenario(bag).control_period_s)
    except (GraphError, ScenarioError):
        return 'unknown'
    found = sorted({(_cdr.stamp_ns(m.data) - t0_ns) // period_ns for m in bag.messages([topic])})
    ranges, start = [], found[0]
    for before, after in zip(found, found[1:] + [None]):
        if after != before + 1:
            ranges.append(f'{start}' if start == before else f'{start}-{before}')
            start = after
    return ', '.join(ranges)
