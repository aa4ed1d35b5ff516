"""One follower's law over time, as a vehicle node runs it: readings and the predecessor's controls
arrive as messages, keyed by control period; the law is evaluated once per period, in order.

The arithmetic is the core's (:func:`~platoon_ros.core.controller.local_control`,
:class:`~platoon_ros.core.measurements.MeasurementHistory`), so a chain of vehicle nodes computes
exactly what the offline simulator computes for the whole string.

Missing predecessor control: the degraded modes. Period n needs ``u_{k-1}(t - theta)``, the
predecessor's control of period ``n - m`` (``m = theta / period``; with theta = 0 the same period).
Before ``t = theta`` it is the history control of
:func:`~platoon_ros.core.measurements.history_control`. When the sample is not there when period n
must be computed (lost, or delayed beyond theta: in lockstep the relay's watermark says it will not
come by then, in realtime the wait is over), the follower is in one of three modes, each counted
per period in :attr:`Follower.counts` and shown by :attr:`Follower.mode`:

``cooperative`` (sources ``received`` and ``history``)
    The law of the paper with the sample for ``t - theta``.
``holding`` (source ``held``)
    The sample is missing, and the newest one received for an earlier period is at most
    ``hold_limit_s`` older than the one needed: the law runs with that one instead. Before any
    control arrived, the history control stands for the predecessor's period -1.
``autonomous`` (source ``autonomous``)
    Nothing received, or what was received is older than ``hold_limit_s``: the follower drops the
    predecessor's control and applies :func:`~platoon_ros.core.controller.autonomous_control`,
    the local law on its own instantaneous readings with the potential's minimum moved
    ``fallback_margin_m`` further back (a larger safety margin; it needs no communication).

The follower returns to ``cooperative`` at the first period whose sample is there again. The mode,
the period it began (:attr:`Follower.mode_since`), why (:attr:`Follower.mode_reason`) and the number
of changes (:attr:`Follower.mode_changes`) are kept for diagnostics.

Bad predecessor controls (the checks of :mod:`platoon_ros.core.inputs`): a non-finite value, a
stamp off the period grid, a period not newer than the last one used (``stale``; one that is late
but newer is kept, to be held), a second control for the same period (``duplicate``) or one more
than MAX_AHEAD_PERIODS ahead is rejected and counted; it never reaches ``u_k``.
"""
import math

import numpy as np

from platoon_ros.core.controller import autonomous_control, autonomous_gains, follower_control, local_control
from platoon_ros.core.inputs import REJECTIONS, LinkSamples
from platoon_ros.core.measurements import MeasurementHistory, history_control

RECEIVED, HISTORY, HELD, AUTONOMOUS = 'received', 'history', 'held', 'autonomous'
COOPERATIVE, HOLDING = 'cooperative', 'holding'
#: The mode each source of ``u_{k-1}`` belongs to.
MODE_OF = {RECEIVED: COOPERATIVE, HISTORY: COOPERATIVE, HELD: HOLDING, AUTONOMOUS: AUTONOMOUS}
#: Defaults of the degraded modes: how old a held sample may be (s), how much further back the
#: autonomous law keeps its gap (m).
HOLD_LIMIT_S = 0.1
FALLBACK_MARGIN_M = 5.0


class Follower:
    """The law of follower k over successive control periods."""

    def __init__(self, own, gains, terms, delay_periods, period_s, history, hold_limit_s=HOLD_LIMIT_S,
                 fallback_margin_m=FALLBACK_MARGIN_M):
        """
        :param own: VehicleModel of this vehicle (gamma, drag).
        :param gains: FollowerGains (beta, sigma, potential_c).
        :param terms: ControlTerms.
        :param delay_periods: theta in control periods.
        :param period_s: control period (s).
        :param history: ``frozen`` or ``moving`` (platoon_ros.core.measurements).
        :param hold_limit_s: oldest a held predecessor control may be, relative to the one needed (s).
        :param fallback_margin_m: how much larger the autonomous law's equilibrium gap is (m).
        """
        self.own = own
        self.gains = gains
        self.terms = terms
        self.delay_periods = int(delay_periods)
        self.period_s = float(period_s)
        self.history = history
        self.hold_limit_periods = int(math.floor(hold_limit_s / self.period_s + 1e-9))
        self.fallback_gains = autonomous_gains(gains, fallback_margin_m)
        self.predecessor = None
        self._readings = None
        self._history_u = None
        self.counts = {RECEIVED: 0, HISTORY: 0, HELD: 0, AUTONOMOUS: 0, **dict.fromkeys(REJECTIONS, 0)}
        self._controls = LinkSamples(self.counts)
        self.next_period = 0
        self.origin_period = 0  # the predecessor's controls before it are the history control
        self.mode = COOPERATIVE
        self.mode_since = 0
        self.mode_reason = 'start'
        self.mode_changes = 0
        self.last = {}

    def join_at(self, n):
        """Start at period n of a run already going (a restarted node): the measurement history
        before the first reading is the ``moving`` convention (constant speeds), whatever the
        configured one, since the string is not at rest at its t = 0."""
        self.next_period = n
        self.history = 'moving'
        self.mode_since, self.mode_reason = n, f'joined the running platoon at period {n}'

    def retarget(self, n, predecessor_model, reason=None):
        """Follow another predecessor from period n on (a lane event, platoon_ros.core.lane).

        The measurement history restarts from the first new reading with the ``moving`` convention
        (the regulated gaps would otherwise mix two predecessors), and the predecessor's controls
        for periods before n are the history control of that reading, ``-f_{k-1}(v_{k-1})``, as at
        the start of a run: the new predecessor sent its earlier controls to someone else. The
        predecessor link restarts empty; a control stamped before n is rejected as ``stale``.

        :param n: first period with the new predecessor.
        :param predecessor_model: VehicleModel of the new predecessor.
        :param reason: the mode reason to record (default: says the period).
        """
        self.predecessor = predecessor_model
        self.next_period = self.origin_period = int(n)
        self.history = 'moving'
        self._readings = None
        self._history_u = None
        self._controls = LinkSamples(self.counts)
        if self.mode != COOPERATIVE:
            self.mode_changes += 1
        self.mode = COOPERATIVE
        self.mode_since, self.mode_reason = n, reason or f'new predecessor from period {n}'

    def needed_period(self, n):
        """Period of the predecessor control that period n uses."""
        return n - self.delay_periods

    def add_predecessor_control(self, n, u):
        """Store the predecessor's control of period n (m/s^2; n None: a stamp off the period
        grid). Returns None if stored, else why it was rejected (counted in :attr:`counts`)."""
        if n is not None and n < self.origin_period:
            self.counts['stale'] += 1
            return 'stale'
        return self._controls.add(n, u, self.needed_period(self.next_period))

    def add_sample(self, link, n, value):
        """:meth:`add_predecessor_control` under the name BaselineFollower shares (``link`` must be
        ``'predecessor'``, the paper's law's only link)."""
        if link != 'predecessor':
            raise ValueError(f"link: the paper's law has only the predecessor link, got {link!r}")
        return self.add_predecessor_control(n, value)

    def has_predecessor_control(self, n):
        """True when period n can be computed cooperatively: the sample is in, or t < theta."""
        needed = self.needed_period(n)
        return needed < self.origin_period or self._controls.has(needed)

    def missing(self, n):
        """The links whose sample period n needs is not in: ``('predecessor',)`` or ``()`` (the name
        :class:`~platoon_ros.core.baselines.BaselineFollower` shares)."""
        return () if self.has_predecessor_control(n) else ('predecessor',)

    def control(self, n, gap_m, rel_speed_mps, speed_mps):
        """Push period n's readings and return ``(u_k, u_local, z, z_v, source)`` (m/s^2, m/s^2, m,
        m/s, how ``u_{k-1}`` was obtained: received, history, held or autonomous). Periods must come
        in order, each once; call it when the sample is in or known to be missing."""
        if self.predecessor is None:
            raise RuntimeError('Follower.control() before the predecessor model is known')
        if self._readings is None:
            self._readings = MeasurementHistory(self.delay_periods, self.period_s, gap_m, rel_speed_mps, speed_mps,
                                                self.history)
            self._history_u = history_control(self.predecessor, rel_speed_mps, speed_mps, self.history)
        self._readings.push(gap_m, rel_speed_mps, speed_mps)
        if self.terms.delay_compensation:
            z, z_v = self._readings.regulated()
        else:
            z, z_v = np.float64(gap_m), np.float64(rel_speed_mps)
        u_prev, source = self._predecessor_control(self.needed_period(n))
        if source == AUTONOMOUS:
            z, z_v = np.float64(gap_m), np.float64(rel_speed_mps)
            u_local = autonomous_control(z, z_v, speed_mps, self.own, self.predecessor, self.fallback_gains,
                                         self.terms)
            u = u_local
        else:
            u_local = local_control(z, z_v, speed_mps, self.own, self.predecessor, self.gains, self.terms)
            u = follower_control(u_prev, u_local, self.terms)
        self.counts[source] += 1
        self._set_mode(n, source)
        self.next_period = n + 1
        self.last = {'period': n, 'u': float(u), 'u_local': float(u_local), 'z': float(z), 'z_v': float(z_v),
                     'source': source}
        return u, u_local, z, z_v, source

    def _predecessor_control(self, needed):
        if needed < self.origin_period:
            return self._history_u, HISTORY
        u = self._controls.take(needed)
        if u is not None:
            return u, RECEIVED
        # Before any control arrived, the history control stands for the predecessor's period -1.
        held = (self._controls.held if self._controls.held is not None
                else (self.origin_period - 1, self._history_u))
        if needed - held[0] <= self.hold_limit_periods:
            return held[1], HELD
        return None, AUTONOMOUS

    def _set_mode(self, n, source):
        mode = MODE_OF[source]
        if mode == self.mode:
            return
        needed = self.needed_period(n)
        held = self._controls.held
        if mode == COOPERATIVE:
            reason = f'the predecessor control of period {needed} is in'
        elif mode == HOLDING and held is None:
            reason = f'no predecessor control received up to period {needed}: holding the history control'
        elif mode == HOLDING:
            reason = f'no predecessor control for period {needed}: holding that of period {held[0]}'
        elif held is None:
            reason = f'no predecessor control received up to period {needed}'
        else:
            reason = (f'no predecessor control for period {needed}; the newest, of period {held[0]}, is older '
                      f'than the hold limit of {self.hold_limit_periods} periods')
        self.mode, self.mode_since, self.mode_reason = mode, n, reason
        self.mode_changes += 1
