"""
A vehicle's stamped inputs, gathered period by period: what may reach its control law.

Readings (the speedometer; a follower's LIDAR gap and gap rate) and the predecessor's controls
arrive as messages stamped with their sample time ``t0 + n * period``
(platoon_ros.nodes.interfaces). An input is *accepted* only if its value is finite, its stamp lies
on that grid, its period has not been computed yet (readings) or is not in the past (controls), it
is at most :data:`MAX_AHEAD_PERIODS` ahead of the next period to compute, and it is the first of
its kind for its period. Anything else is rejected, counted by reason (:data:`REJECTIONS`), and
never reaches ``u_k``:

``non_finite``
    NaN or infinite value.
``off_grid``
    A stamp between two sample times, or before ``t0``.
``stale``
    A reading of a period already computed (arrived too late or out of order).
``duplicate``
    A second reading of the same kind for the same period: the first one stands.
``ahead``
    A stamp more than :data:`MAX_AHEAD_PERIODS` periods ahead (it would only fill memory).

A period whose reading was rejected as non-finite is not stuck waiting for it: unless a valid one
still comes, it is computed with that reading's value of the previous period, counted as
``substituted`` (in period 0 there is nothing to substitute and the period waits for a valid one).
Inputs that arrive before ``t0`` is known are kept and judged once it is
(:meth:`PeriodInputs.start`).
"""
import math

#: Why an input was rejected (the keys of :attr:`PeriodInputs.rejected`).
REJECTIONS = ('non_finite', 'off_grid', 'stale', 'duplicate', 'ahead')
#: How far ahead of the next period to compute an input may be stamped (periods): 100 s at 10 ms.
MAX_AHEAD_PERIODS = 10_000


def period_of(stamp_ns, t0_ns, period_ns):
    """
    Return the period ``n`` of a stamp (ns) on the grid ``t0 + n * period``.

    Or None off the grid (between two sample times, or before ``t0``).
    """
    n, rest = divmod(stamp_ns - t0_ns, period_ns)
    return n if rest == 0 and n >= 0 else None


class PeriodInputs:
    """
    The readings of a vehicle, gathered by period, checked as the module docstring says.

    :param period_ns: control period (ns).
    :param keys: the readings a period needs (``('speed',)`` for the leader, ``('gap', 'rate',
        'speed')`` for a follower).
    """

    def __init__(self, period_ns, keys):
        self.period_ns = int(period_ns)
        self.keys = tuple(keys)
        self.t0_ns = None
        self.next_period = 0
        self.rejected = dict.fromkeys(REJECTIONS, 0)
        self.substituted = 0
        self._early = []     # (stamp ns, key, value) offered before t0 was known
        self._pending = {}   # period -> {key: value}
        self._last = {}      # key -> its value in the last period taken
        self._bad = {}       # period -> keys rejected as non-finite for it

    def start(self, t0_ns):
        """
        Set the start time ``t0`` (ns) and judge the inputs offered before it.

        Returns False, and changes nothing, for a second start time different from the first.
        """
        if self.t0_ns is not None:
            return self.t0_ns == t0_ns
        self.t0_ns = int(t0_ns)
        early, self._early = self._early, []
        for stamp_ns, key, value in early:
            self.offer(stamp_ns, key, value)
        return True

    def offer(self, stamp_ns, key, value):
        """
        Offer one reading ``key`` stamped ``stamp_ns`` (ns).

        Returns None if accepted (or kept until ``t0`` is known), else the reason it was rejected
        (one of :data:`REJECTIONS`).
        """
        if self.t0_ns is None:
            self._early.append((stamp_ns, key, value))
            return None
        n = period_of(stamp_ns, self.t0_ns, self.period_ns)
        reason = self._check(n, key, value)
        if reason == 'non_finite':
            self._bad.setdefault(n, set()).add(key)
        if reason is not None:
            self.rejected[reason] += 1
            return reason
        self._pending.setdefault(n, {})[key] = float(value)
        return None

    def _check(self, n, key, value):
        if n is None:
            return 'off_grid'
        if n < self.next_period:
            return 'stale'
        if n > self.next_period + MAX_AHEAD_PERIODS:
            return 'ahead'
        if key in self._pending.get(n, ()):
            return 'duplicate'
        if not math.isfinite(value):
            return 'non_finite'
        return None

    def complete(self, n):
        """Whether period n has every reading (accepted, or substitutable for a non-finite one)."""
        if self.t0_ns is None:
            return False
        have = self._pending.get(n)
        if have is not None and len(have) == len(self.keys):
            return True
        bad = self._bad.get(n)
        if bad is None:  # the common case: readings still to come
            return False
        have = have or {}
        return all(key in have or (key in bad and key in self._last) for key in self.keys)

    def take(self, n):
        """
        Return the readings ``{key: value}`` of period n.

        Which must be :meth:`complete` and the next period; afterwards readings of period n and
        earlier are stale.
        """
        if n != self.next_period or not self.complete(n):
            raise ValueError(f'period {n}: expected the next complete period {self.next_period}')
        readings = self._pending.pop(n, {})
        for key in self._bad.pop(n, ()):
            if key not in readings:
                readings[key] = self._last[key]
                self.substituted += 1
        self._last.update(readings)
        self.next_period = n + 1
        return readings

    def skip_to(self, n):
        """
        Start at period n (a vehicle that joins a running platoon).

        The readings of earlier periods are dropped, and those still to come for them are stale.
        """
        if n > self.next_period:
            for old in [p for p in self._pending if p < n]:
                del self._pending[old]
            for old in [p for p in self._bad if p < n]:
                del self._bad[old]
            self.next_period = n

    def stamp_ns(self, n):
        """Return the sample time of period n (ns)."""
        return self.t0_ns + n * self.period_ns


class LinkSamples:
    """
    The samples one link brings, keyed by control period.

    A predecessor's controls, the leader's command or speed (platoon_ros.core.follower,
    platoon_ros.core.baselines).

    A sample is rejected, counted by reason in ``counts`` (a dict with the keys of
    :data:`REJECTIONS`, shared with the caller's own counts), and never used when its stamp is off
    the period grid (``n`` None), its period is not newer than the newest one already used or
    passed over (``stale``; a late one that is newer is kept, to be held), its period already has a
    sample (``duplicate``), it is more than :data:`MAX_AHEAD_PERIODS` ahead of the next period
    needed, or its value is not finite.
    """

    def __init__(self, counts):
        self.counts = counts
        self._values = {}
        #: ``(period, value)``: the newest sample used or passed over, what a missing one is held
        #: at.
        self.held = None

    def add(self, n, value, next_needed):
        """
        Store the sample of period ``n`` (None: off the grid).

        ``next_needed`` being the period the next computation needs. Returns None if stored, else
        why it was rejected.
        """
        if n is None:
            reason = 'off_grid'
        elif self.held is not None and n <= self.held[0]:
            reason = 'stale'
        elif n in self._values:
            reason = 'duplicate'
        elif n > next_needed + MAX_AHEAD_PERIODS:
            reason = 'ahead'
        elif not math.isfinite(value):
            reason = 'non_finite'
        else:
            self._values[n] = value
            return None
        self.counts[reason] += 1
        return reason

    def has(self, needed):
        """Whether the sample of period ``needed`` is in (always true before period 0: history)."""
        return needed < 0 or needed in self._values

    def take(self, needed):
        """
        Return the sample of period ``needed`` (>= 0), or None if it is missing.

        Samples of earlier periods are dropped, the newest of them (or the one taken) becoming
        :attr:`held`.
        """
        for old in [p for p in self._values if p < needed]:
            value = self._values.pop(old)
            if self.held is None or old > self.held[0]:
                self.held = (old, value)
        if needed in self._values:
            self.held = (needed, self._values.pop(needed))
            return self.held[1]
        return None
