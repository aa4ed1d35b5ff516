"""
The lane: which vehicles drive in the string, in which order, and how it changes at run time.

The paper's footnote on merging and exit: since each follower's law needs only its predecessor's
model and control, a vehicle that leaves or merges reconfigures only the vehicles next to it.

A scenario's ``events`` change the lane order at whole control periods (:class:`LaneEvent`):

``leave``
    Vehicle K leaves the lane at the start of period N. Its follower F (if any) now has K's
    predecessor ahead: from period N on its LIDAR measures the gap to it, and its predecessor
    model and control link are those of K's predecessor.
``merge`` (``behind: J``)
    Vehicle K, outside the lane until then, enters the gap behind vehicle J at the start of
    period N. It is placed in the middle of the gap between J and J's follower F, at F's speed
    (and F's applied input, with an actuation lag). K then follows J and F follows K.

Only the vehicles whose predecessor changes reconfigure (``Follower.retarget``): the others'
readings, models and links stay as they were.

A vehicle outside the lane (one listed in ``vehicles.outside`` before it merges, or one that left)
gets no readings and computes no control; the plant moves it on at constant speed (its last
speed; ``y += v * period``), outside the RK4 integration, so its motion cannot touch the lane.
"""
from dataclasses import dataclass

import numpy as np

LEAVE, MERGE = 'leave', 'merge'


@dataclass(frozen=True)
class LaneEvent:
    """
    Vehicle ``vehicle`` leaves, or merges behind ``behind``.

    At the start of period ``period``.
    """

    at_s: float
    period: int
    kind: str
    vehicle: int
    behind: int = -1


class Lane:
    """The lane order (vehicle indices, leader first) and its events, period by period."""

    def __init__(self, n_vehicles, outside=(), events=()):
        """
        Create the lane.

        :param n_vehicles: number of vehicles, leader included.
        :param outside: vehicles outside the lane at the start.
        :param events: LaneEvents, in time order.
        """
        self.n_vehicles = int(n_vehicles)
        self.order = [k for k in range(self.n_vehicles) if k not in set(outside)]
        self.events = tuple(events)
        self._next_event = 0

    def predecessors(self):
        """Per follower index k = 1..n: its predecessor in the lane, -1 when k is outside."""
        pred = np.full(self.n_vehicles - 1, -1, dtype=int)
        for ahead, k in zip(self.order[:-1], self.order[1:]):
            pred[k - 1] = ahead
        return pred

    def in_lane(self):
        """Mask of the vehicles in the lane, leader first."""
        mask = np.zeros(self.n_vehicles, dtype=bool)
        mask[self.order] = True
        return mask

    def follower_of(self, k):
        """Return the vehicle behind k in the lane, or None."""
        i = self.order.index(k)
        return self.order[i + 1] if i + 1 < len(self.order) else None

    def due(self, period):
        """
        Return the events of ``period`` (and any earlier not yet applied).

        Each applied to the order; returns ``[(index in events, event, follower before the event),
        ...]``.
        """
        applied = []
        while self._next_event < len(
                self.events) and self.events[self._next_event].period <= period:
            i, event = self._next_event, self.events[self._next_event]
            self._next_event += 1
            applied.append((i, event, self.apply(event)))
        return applied

    def apply(self, event):
        """
        Change the order for one event.

        Returns the vehicle whose predecessor it changes besides the merged one (the leaving
        vehicle's follower, J's old follower) or None.
        """
        if event.kind == LEAVE:
            follower = self.follower_of(event.vehicle)
            self.order.remove(event.vehicle)
            return follower
        follower = self.follower_of(event.behind)
        self.order.insert(self.order.index(event.behind) + 1, event.vehicle)
        return follower

    def readings(self, y, v):
        """
        Return true ``(gaps, rel_speeds)`` of followers 1..n to their lane predecessors (m, m/s).

        For follower k, ``y_pred - y_k`` and ``v_pred - v_k``; NaN for a vehicle outside the lane.
        """
        pred = self.predecessors()
        inside = pred >= 0
        gaps = np.full(self.n_vehicles - 1, np.nan)
        rel = np.full(self.n_vehicles - 1, np.nan)
        gaps[inside] = y[pred[inside]] - y[1:][inside]
        rel[inside] = v[pred[inside]] - v[1:][inside]
        return gaps, rel


def true_readings(plant, lane=None):
    """
    Return true ``(gaps, rel_speeds)`` (m, m/s) of followers 1..n of a core Plant.

    To the vehicle ahead in index order, or with a :class:`Lane` to the lane predecessor (NaN
    outside the lane).
    """
    if lane is None:
        return plant.gaps(), plant.rel_speeds()
    return lane.readings(plant.y, plant.v)


def apply_events(lane, plant, n):
    """
    Apply the lane events of period n to the lane order and to a core Plant.

    A merging vehicle is placed with :func:`merge_state`, with its new follower's applied input.
    What the offline simulator and the plant node both do; returns the events as :meth:`Lane.due`
    does.
    """
    applied = lane.due(n)
    for _, event, follower in applied:
        if event.kind == MERGE:
            k = event.vehicle
            plant.y[k], plant.v[k] = merge_state(plant.y, plant.v, event.behind, follower)
            plant.u_act[k] = plant.u_act[follower]
    return applied


def merge_state(y, v, behind, follower):
    """
    Position and speed (m, m/s) of a vehicle merging behind ``behind``.

    The middle of the gap to ``follower``, at the follower's speed.
    """
    return y[follower] + 0.5 * (y[behind] - y[follower]), v[follower]


def predecessor_schedules(n_vehicles, outside, events):
    """
    Per follower k = 1..n.

    Its predecessors over the run as ``[(from_period, predecessor), ...]`` (predecessor -1: outside
    the lane), the lane replayed through ``events``: what a vehicle node and its relay follow in
    the ROS graph.
    """
    lane = Lane(n_vehicles, outside, events)
    schedules = {k: [(0, int(p))] for k, p in enumerate(lane.predecessors(), start=1)}
    for event in lane.events:
        lane.apply(event)
        for k, p in enumerate(lane.predecessors(), start=1):
            if schedules[k][-1][1] != p:
                schedules[k].append((event.period, int(p)))
    return schedules


def schedule_from_flat(flat):
    """
    Return a schedule ``((from_period, predecessor), ...)`` from its flat form.

    A schedule ``((from_period, predecessor), ...)`` from its flat parameter form ``[0, J, N, J',
    ...]`` (what a vehicle node and its relay are given); ``()`` for an empty one.

    :raises ValueError: unless it is pairs that start at period 0 with increasing periods.
    """
    flat = list(flat)
    if len(flat) % 2 or (flat and flat[0] != 0) or any(b <= a
                                                       for a, b in zip(flat[:-2:2], flat[2::2])):
        raise ValueError(
            'expected pairs [0, vehicle, from_period, vehicle, ...] with increasing periods, got '
            f'{flat}'
        )
    return tuple(zip(flat[::2], flat[1::2]))


def predecessor_at(schedule, n):
    """Return the predecessor a schedule of :func:`predecessor_schedules` gives for period n."""
    current = schedule[0][1]
    for start, predecessor in schedule:
        if start > n:
            break
        current = predecessor
    return current


def next_in_lane(schedule, n):
    """
    Return the first period >= n at which a schedule gives a predecessor, or None.

    The first period >= n at which a schedule gives a predecessor (the vehicle is in the lane), or
    None if it never does again.
    """
    if predecessor_at(schedule, n) >= 0:
        return n
    later = [start for start, predecessor in schedule if start > n and predecessor >= 0]
    return later[0] if later else None


def periods_in_lane(n_vehicles, outside, events, periods):
    """Per vehicle (leader first), how many of periods 0..periods-1 it drives in the lane."""
    counts = [periods]
    for k, schedule in sorted(predecessor_schedules(n_vehicles, outside, events).items()):
        edges = [start for start, _ in schedule[1:]] + [periods]
        counts.append(
            sum(
                max(0,
                    min(end, periods) - min(start, periods))
                for (start, predecessor), end in zip(schedule, edges) if predecessor >= 0))
    return counts
