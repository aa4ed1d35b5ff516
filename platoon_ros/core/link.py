"""
One link's messages between receipt and release.

The rule of the delay relay (platoon_ros.nodes.delay_relay) and of the offline string
(platoon_ros.core.network), in one place.

A :class:`Link` draws the :class:`~platoon_ros.core.delay.Fate` of every message that reaches it
with a :class:`~platoon_ros.core.delay.LinkModel`, counts it in
:class:`~platoon_ros.core.delay.LinkStatistics`, and holds the copies that arrive (the message,
and its duplicate if the fate has one) until they are due: a copy whose delay is d (s, rounded to
integer ns) is due at its *origin* + d. Link time, for the outages, is the origin minus the origin
of the first message the link received (s). Times are integer nanoseconds of the caller's clock;
the payload is opaque (the serialized message in the relay, ``(period, u)`` offline).

Attacks (platoon_ros.core.attack): a link given a ``forge`` callable passes every message that
reaches it through ``forge(stamp_ns, payload)`` before its fate is drawn, so that the original and
its duplicate carry the same forged value; the relay and the offline string give one that applies
the link's :class:`~platoon_ros.core.attack.Tamper` to the value in their payload.

:class:`LockstepLink` (sim time: /clock ticks)
    The origin is the message's stamp. A tick t releases, in stamp order (a copy after its
    original), every held copy due at or before t: due times round up to the next tick. A copy
    of delay 0 is released on receipt, without waiting for a tick, and is never late; a copy
    that arrives when a tick at or after its due time already went is released on receipt, and
    is late if even the tick before that one was at or past its due time. Achieved delay =
    release tick - stamp.

    Watermarks. Once the link has both the tick t and the message stamped t (messages come in
    stamp order, so every one stamped up to t is in), everything due by t has been released; a
    watermark is due for t if the message stamped t - theta is not among the released ones
    (lost, or due later), and at every tick with theta < 0. The relay publishes it after the
    releases of the same call, so that the follower learns the control will not come in time.
:class:`RealtimeLink` (wall clock)
    The origin is the time of receipt, so no copy is ever late. A copy of delay 0 is released on
    receipt; the others by :meth:`RealtimeLink.release_due`, in due-time order, which the relay's
    delivery thread calls at their due times.
:class:`ScheduledInput` (lane events)
    Which vehicle's controls a relay's link carries, period by period, taken in stamp order
    across the sources, so that the link model draws as for one input; when the source changes
    at period n, the copies the link still holds are dropped before tick n.
"""
import heapq
import itertools
from typing import NamedTuple

from platoon_ros.core.delay import LinkConfig, LinkModel, LinkStatistics
from platoon_ros.core.lane import next_in_lane, predecessor_at


def used_in_run(stamp_ns, theta_ns, end_ns):
    """
    Tell whether a follower uses the control stamped ``stamp_ns`` before the run ends.

    The law takes ``u_{k-1}(t - theta)``, so at ``stamp + theta``; the last sample, at
    ``end_ns``, computes no control, and a relay that delays by theta still holds those sent in
    the last theta seconds when the run ends (all times integer ns).
    """
    return stamp_ns + theta_ns < end_ns


class Held(NamedTuple):
    """
    A copy waiting for its due time.

    Ordered (as a tuple, in the heap) by due time, then stamp, then arrival ``seq``, which is
    unique, so the later fields are never compared.

    :param due_ns: origin + delay (ns).
    :param stamp_ns: the message's stamp (ns).
    :param seq: arrival number of the copy on its link.
    :param origin_ns: when the radio took the message (ns).
    :param delay_ns: the delay its fate drew (ns).
    :param payload: what the link carries, opaque.
    """

    due_ns: int
    stamp_ns: int
    seq: int
    origin_ns: int
    delay_ns: int
    payload: object


class Link:
    """
    What a link of either clock shares: fates, statistics and the held copies (module docstring).

    :param config: the link's :class:`~platoon_ros.core.delay.LinkConfig`.
    :param seed: seed of its :class:`~platoon_ros.core.delay.LinkModel`, an int >= 0.
    :param forge: ``forge(stamp_ns, payload) -> payload``, what an attack makes of each message
        (module docstring); None: the values pass unchanged.
    """

    def __init__(self, config: LinkConfig, seed: int, forge=None) -> None:
        self.config = config
        self.forge = forge
        self.model = LinkModel(config, seed)
        self.stats = LinkStatistics()
        self._held: list[Held] = []
        self._arrivals = itertools.count()
        self._first_origin_ns: int | None = None  # link time 0, for the outages

    @property
    def held(self) -> int:
        """How many copies wait for their due time."""
        return len(self._held)

    def drop_held(self) -> None:
        """Discard every held copy (not counted as delivered)."""
        self._held = []

    def _copies(self, stamp_ns: int, origin_ns: int, payload) -> list[Held]:
        """
        Draw the fate of a message that reached the link at ``origin_ns`` and count it.

        The copies that arrive, original first (none if it is lost).
        """
        if self._first_origin_ns is None:
            self._first_origin_ns = origin_ns
        if self.forge is not None:
            payload = self.forge(stamp_ns, payload)
        fate = self.model.draw((origin_ns - self._first_origin_ns) / 1e9)
        self.stats.record_received(fate)
        if fate.lost:
            return []
        delays_s = (fate.delay_s, ) if fate.duplicate_delay_s is None else (fate.delay_s,
                                                                            fate.duplicate_delay_s)
        copies = []
        for delay_s in delays_s:
            delay_ns = int(round(delay_s * 1e9))
            copies.append(
                Held(origin_ns + delay_ns, stamp_ns, next(self._arrivals), origin_ns, delay_ns,
                     payload))
        return copies

    def _release(self, held: Held, release_ns: int, late: bool):
        """Count the release of ``held`` at ``release_ns`` (ns) and return its payload."""
        self.stats.record_delivery((release_ns - held.origin_ns) / 1e9, held.delay_ns / 1e9, late,
                                   held.stamp_ns)
        return held.payload


class Output(NamedTuple):
    """
    What a :class:`LockstepLink` call gives out, to be published in this order.

    :param released: the payloads released, in release order.
    :param watermarks: the ticks (ns) for which a watermark is due, in tick order.
    """

    released: list
    watermarks: list[int]


class LockstepLink(Link):
    """
    A link on the sim clock of /clock ticks (module docstring).

    :param config: the link's LinkConfig.
    :param seed: seed of its LinkModel, an int >= 0.
    :param period_ns: control period (ns): the step between ticks and between stamps.
    :param theta_ns: the delay the follower compensates (ns); < 0: a watermark at every tick.
    :param forge: what an attack makes of each message (:class:`Link`), or None.
    """

    def __init__(self, config: LinkConfig, seed: int, period_ns: int, theta_ns: int,
                 forge=None) -> None:
        super().__init__(config, seed, forge)
        self.period_ns = int(period_ns)
        self.theta_ns = int(theta_ns)
        self._first_tick_ns: int | None = None
        self._latest_tick_ns: int | None = None
        self._previous_tick_ns: int | None = None
        self._latest_input_ns: int | None = None  # stamp of the newest message received
        self._decided_ns: int | None = None       # the newest tick decided for watermarks
        self._released: set[int] = set()          # stamps released that a tick still needs

    @property
    def latest_tick_ns(self) -> int | None:
        """Return the newest tick (ns), None before the first."""
        return self._latest_tick_ns

    def on_input(self, stamp_ns: int, payload) -> Output:
        """
        Return a message stamped ``stamp_ns`` (ns) reaches the link.

        Its fate, then what goes out at once (copies of delay 0, overdue copies) and the watermarks
        it decides.
        """
        latest, previous = self._latest_tick_ns, self._previous_tick_ns
        released = []
        for held in self._copies(stamp_ns, stamp_ns, payload):
            if held.delay_ns == 0:
                released.append(
                    self._release(held,
                                  held.due_ns if latest is None else max(held.due_ns, latest),
                                  False))
            elif latest is not None and held.due_ns <= latest:
                released.append(
                    self._release(held, latest, previous is not None and held.due_ns <= previous))
            else:
                heapq.heappush(self._held, held)
        if self._latest_input_ns is None or stamp_ns > self._latest_input_ns:
            self._latest_input_ns = stamp_ns
        return Output(released, self._watermarks())

    def on_tick(self, tick_ns: int) -> Output:
        """
        Return the tick ``tick_ns`` (ns).

        Every held copy due by then, in stamp order, and the watermarks it decides.
        """
        if self._first_tick_ns is None:
            self._first_tick_ns = tick_ns
        self._previous_tick_ns, self._latest_tick_ns = self._latest_tick_ns, tick_ns
        held = self._held
        if not held or held[0].due_ns > tick_ns:
            return Output([], self._watermarks())
        due = []
        while held and held[0].due_ns <= tick_ns:
            due.append(heapq.heappop(held))
        if len(due) > 1:
            due.sort(key=lambda h: (h.stamp_ns, h.seq))  # a copy after its original
        return Output([self._release(copy, tick_ns, False) for copy in due], self._watermarks())

    def _release(self, held: Held, release_ns: int, late: bool):
        self._released.add(held.stamp_ns)
        return super()._release(held, release_ns, late)

    def _watermarks(self) -> list[int]:
        """
        Decide every tick up to min(latest tick, newest stamp).

        Those at which the message stamped tick - theta has not been released (with theta < 0:
        every one).
        """
        if self._latest_tick_ns is None or self._latest_input_ns is None:
            return []
        if self._decided_ns is None:
            self._decided_ns = self._first_tick_ns - self.period_ns
        until_ns = min(self._latest_tick_ns, self._latest_input_ns)
        # half of the calls: a tick before its control, or the converse
        if until_ns <= self._decided_ns:
            return []
        theta_ns, released, due = self.theta_ns, self._released, []
        for tick_ns in range(self._decided_ns + self.period_ns, until_ns + 1, self.period_ns):
            needed_ns = tick_ns - theta_ns
            if theta_ns < 0 or (needed_ns >= 0 and needed_ns not in released):
                due.append(tick_ns)
            released.discard(needed_ns)
            self._decided_ns = tick_ns
        if len(released) > 256:  # stamps released after the tick that needed them
            self._released = {stamp for stamp in released if stamp > self._decided_ns - theta_ns}
        return due


class RealtimeLink(Link):
    """
    A link on the wall clock (module docstring).

    The caller holds a lock around its calls if a delivery thread shares it.
    """

    def receive(self, stamp_ns: int, now_ns: int, payload) -> list:
        """
        Return a message stamped ``stamp_ns`` reaches the link at ``now_ns`` (ns, its origin).

        The payloads released at once (delay 0); the other copies are held.
        """
        released = []
        for held in self._copies(stamp_ns, now_ns, payload):
            if held.delay_ns == 0:
                released.append(self._release(held, now_ns, False))
            else:
                heapq.heappush(self._held, held)
        return released

    def next_due_ns(self) -> int | None:
        """Due time (ns) of the first held copy, None if none is held."""
        return self._held[0].due_ns if self._held else None

    def release_due(self, now_ns: int) -> list:
        """
        Return the payloads of every held copy due at or before ``now_ns`` (ns).

        In due-time order.
        """
        released = []
        while self._held and self._held[0].due_ns <= now_ns:
            released.append(self._release(heapq.heappop(self._held), now_ns, False))
        return released


class ScheduledInput:
    """
    The controls one link carries under lane events.

    In each period only those of the vehicle the schedule gives (none while the follower is outside
    the lane), taken in stamp order across the sources; a control that comes before those of
    earlier periods waits for them.

    :param schedule: ``((from_period, source), ...)`` (platoon_ros.core.lane.predecessor_schedules;
        source -1: none).
    :param period_ns: control period (ns); stamps are ``n * period_ns`` (lockstep, t0 = 0).
    """

    def __init__(self, schedule, period_ns: int) -> None:
        self.schedule = tuple(schedule)
        self.period_ns = int(period_ns)
        self.sources = sorted({source for _, source in self.schedule if source >= 0})
        self._expected = next_in_lane(self.schedule, 0)  # the next period to take; None: no more
        self._waiting: dict[int, tuple[int, object]] = {}

    def retargets_at(self, n: int) -> bool:
        """
        Whether the link carries another vehicle's controls from period n on than before it.

        Then what it holds of the old one is dropped before tick n (:meth:`Link.drop_held`), as the
        offline string does when the follower retargets (platoon_ros.core.network).
        """
        return n > 0 and predecessor_at(self.schedule, n) != predecessor_at(self.schedule, n - 1)

    def offer(self, source: int, stamp_ns: int, payload) -> list[tuple[int, object]]:
        """
        Return a control of ``source`` stamped ``stamp_ns`` (ns).

        The ``(stamp_ns, payload)`` now to be sent into the link, in stamp order (empty if it is
        not the link's or must wait).
        """
        n = stamp_ns // self.period_ns
        if predecessor_at(self.schedule,
                          n) != source or self._expected is None or n < self._expected:
            return []
        self._waiting[n] = (stamp_ns, payload)
        ready = []
        while self._expected is not None and self._expected in self._waiting:
            n = self._expected
            ready.append(self._waiting.pop(n))
            self._expected = next_in_lane(self.schedule, n + 1)
        return ready
